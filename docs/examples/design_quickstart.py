"""Design an excitation trajectory for the paper's 2-DOF arm and save it for the controller.

Run:  OMP_NUM_THREADS=1 python docs/examples/design_quickstart.py [out_dir]
"""

import sys
import tempfile
from pathlib import Path

from dynid_env.design.optimizer import design_trajectory
from dynid_env.model.planar2_paper import Planar2PaperModel
from dynid_env.trajectory.fourier import FourierTrajectory, TrajectoryLimits


def main(out_dir: Path) -> dict:
    model = Planar2PaperModel()                                   # the paper's 9 base parameters p1..p9
    limits = TrajectoryLimits.symmetric(2, position=3.14, velocity=5.2, acceleration=4.5)
    # F4: min cond(W) s.t. -log det(W^T Sigma^-1 W) <= omega2.  A coarse 10 Hz grid keeps the
    # example fast; Sigma is scaled by 200/2000 so F2 keeps the scale of the paper's 100 Hz setup.
    result = design_trajectory(model, "cond_dopt", options={"omega2": -72.0}, limits=limits,
                               n_harmonics=5, period=20.0, rate=10.0, Sigma=[0.50832, 0.00499],
                               starts=2, seed=0)
    best = result.best
    print(f"cond = {best.criteria['cond']:.3f}, F2 = {best.criteria['dopt']:.3f}, "
          f"grid violation = {best.grid['max_violation']:.1e}, 10x grid = {best.fine['relative_violation']:.1e}")
    traj = result.trajectory
    traj.save_json(out_dir / "f4.json", limits=limits, criteria=best.criteria)
    traj.save_csv(out_dir / "f4.csv", rate=100.0)                # t, q1, q2, dq1, dq2, ddq1, ddq2
    again = FourierTrajectory.load_json(out_dir / "f4.json")
    assert (again.to_vector() == traj.to_vector()).all()
    return best.criteria


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
    main(out)
