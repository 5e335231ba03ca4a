"""How :class:`~dynid_env.envs.torque_arm.TorqueArmEnv` builds, supervises and calls its backend."""

from __future__ import annotations

from dynid_env.errors import InputError
from dynid_env.plugins.backend import Backend

__all__ = ["make_backend", "supervise", "unchecked_step"]


def make_backend(backend, backend_options: dict, robot, tip_link) -> Backend:
    """``backend`` itself if it is an instance, else the named backend built with ``backend_options``
    (and ``model=load_robot(robot, tip_link=tip_link)`` unless the options give a model)."""
    if isinstance(backend, Backend):
        if backend_options:
            raise InputError("backend_options apply only when backend is given by name")
        return backend
    from dynid_env.backends import get_backend_class

    cls = get_backend_class(backend)
    backend_options = dict(backend_options)
    if "model" not in backend_options:
        # the Backend contract: constructors take model= (a simulator needs it, others check joints)
        from dynid_env.model.robots import load_robot

        backend_options["model"] = load_robot(robot, tip_link=tip_link)
    return cls(**backend_options)


def supervise(backend: Backend, safety) -> tuple[Backend, bool]:
    """``(backend, supervised)``: ``backend`` wrapped in a safety supervisor as ``safety`` says
    (``None``: only nondeterministic backends; ``True``; ``False``; a dict of supervisor options)."""
    from dynid_env.experiment.safety import SafetySupervisor

    if isinstance(backend, SafetySupervisor):
        return backend, True
    if safety is None:
        safety = not backend.deterministic
    if safety is False:
        return backend, False
    if safety is not True and not isinstance(safety, dict):
        raise InputError(f"safety must be None, True, False or a dict of SafetySupervisor options, got {safety!r}")
    return SafetySupervisor(backend, **(safety if isinstance(safety, dict) else {})), True


def unchecked_step(backend):
    """``backend.step_floats`` (no input checks) where it is safe, else ``backend.step``.

    The env validates actions itself, so a backend's unchecked fast path avoids checking twice.
    It is used only if the class that defines the backend's ``step`` also defines
    ``step_floats``: a subclass or wrapper (a safety supervisor) that overrides ``step`` -- or
    forwards attributes to an inner backend -- is never bypassed.
    """
    for klass in type(backend).__mro__:
        if "step" in vars(klass):
            return backend.step_floats if "step_floats" in vars(klass) else backend.step
    return backend.step
