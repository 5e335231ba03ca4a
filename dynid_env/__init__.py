"""dynid-env: dynamic parameter identification of robot manipulators.

The pipeline, one subpackage per stage (data flows one way, see ``docs/architecture.md``)::

    model -> trajectory -> design -> experiment -> backends -> envs
          -> processing -> identification -> validation -> paper / suite -> cli

The names a user needs are here, loaded on first use, so ``import dynid_env`` (and with it
``import dynid_env.plugins``) stays cheap::

    import dynid_env as di
    model = di.load_robot("planar2")
    design = di.design_trajectory(model, "cond")

Importing the package also makes ``gymnasium.make("dynid_env/TorqueArm-v0")`` work, without
importing gymnasium itself (:mod:`dynid_env.envs.registration`).
"""

from __future__ import annotations

from importlib import import_module

# public name -> module that defines it
_LAZY = {
    # model
    "load_robot": "dynid_env.model.robots",
    "RobotModel": "dynid_env.model.robot_model",
    "JointLimits": "dynid_env.model.robot_model",
    "LinearModel": "dynid_env.model.contract",
    "compute_base_parameters": "dynid_env.model.base_parameters",
    "Planar2PaperModel": "dynid_env.model.planar2_paper",
    # trajectory and design
    "FourierTrajectory": "dynid_env.trajectory.fourier",
    "TrajectoryLimits": "dynid_env.trajectory.fourier",
    "design_trajectory": "dynid_env.design.optimizer",
    "random_excitation": "dynid_env.design.optimizer",
    # experiment
    "Recording": "dynid_env.experiment.recording",
    "load_foreign_csv": "dynid_env.experiment.recording",
    "run_experiment": "dynid_env.experiment.runner",
    "SafetySupervisor": "dynid_env.experiment.safety",
    "check_trajectory": "dynid_env.experiment.safety",
    "run_supervised": "dynid_env.experiment.supervised_run",
    "make_backend": "dynid_env.backends",
    "TorqueArmEnv": "dynid_env.envs.torque_arm",
    # processing, identification, validation
    "ProcessingSettings": "dynid_env.processing.pipeline",
    "process_recording": "dynid_env.processing.pipeline",
    "identify": "dynid_env.identification.identify",
    "IdentificationResult": "dynid_env.identification.identify",
    "characterise_noise": "dynid_env.identification.noise",
    "validate_model": "dynid_env.validation.torque_validation",
    # plugins
    "get_host": "dynid_env.plugins",
    "hookimpl": "dynid_env.plugins",
    "DynIdError": "dynid_env.errors",
}

__all__ = ["__version__", *_LAZY]


def _version() -> str:
    # importlib.metadata costs ~25 ms to import: only when the version is asked for
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("dynid-env")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "0+unknown"


def __getattr__(name: str):
    if name == "__version__":
        globals()["__version__"] = value = _version()
        return value
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'dynid_env' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY) | {"__version__"})


from dynid_env.envs.registration import register_envs_when_gymnasium_loads as _register  # noqa: E402

_register()
