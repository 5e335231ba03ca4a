"""Gymnasium environments of dynid-env (registered by ``import dynid_env``)."""

from dynid_env.envs.registration import ENV_IDS, register_envs

__all__ = ["ENV_IDS", "register_envs", "TorqueArmEnv"]


def __getattr__(name):
    # Lazy: importing the package (done by ``import dynid_env``) must not import gymnasium.
    if name == "TorqueArmEnv":
        from dynid_env.envs.torque_arm import TorqueArmEnv

        return TorqueArmEnv
    raise AttributeError(name)
