"""Gymnasium environments of dynid-env (registered by ``import dynid_env``)."""

from .registration import ENV_IDS, register_envs

__all__ = ["ENV_IDS", "register_envs", "TorqueArmEnv"]


def __getattr__(name):
    # Lazy: importing the package (done by ``import dynid_env``) must not import gymnasium's env machinery eagerly.
    if name == "TorqueArmEnv":
        from .torque_arm import TorqueArmEnv

        return TorqueArmEnv
    raise AttributeError(name)
