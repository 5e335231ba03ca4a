"""Stage 1, the model: a serial arm as a URDF chain, its rigid-body regressor Y(q, dq, ddq),
base parameters, and the paper's closed-form planar2 model.

``load_robot`` (:mod:`.robots`) is the way in; the parameter order is in :mod:`.robot_model`.
"""

__all__: list[str] = []
