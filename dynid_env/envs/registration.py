"""Registers the environments with Gymnasium (called once by ``import dynid_env``).

``gymnasium.make("dynid_env/TorqueArm-v0", robot="kuka_iiwa", backend="pybullet", ...)``
builds a :class:`~dynid_env.envs.torque_arm.TorqueArmEnv`; every keyword goes
to its constructor.  Episodes are truncated after 20 000 steps (one 20 s
period of the paper at 1 kHz) unless ``max_episode_steps=`` says otherwise.
"""

from __future__ import annotations

ENV_IDS = ("dynid_env/TorqueArm-v0",)


def register_envs() -> None:
    """Register ``dynid_env/TorqueArm-v0`` (a no-op if already registered)."""
    import gymnasium

    if ENV_IDS[0] in gymnasium.registry:  # re-registering would warn (an error under -W error)
        return
    gymnasium.register(
        id=ENV_IDS[0],
        entry_point="dynid_env.envs.torque_arm:TorqueArmEnv",
        max_episode_steps=20_000,
        nondeterministic=False,
    )
