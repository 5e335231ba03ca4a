"""Registers the environments with Gymnasium (called once by ``import dynid_env``).

``gymnasium.make("dynid_env/TorqueArm-v0", robot="kuka_iiwa", backend="pybullet", ...)``
builds a :class:`~dynid_env.envs.torque_arm.TorqueArmEnv`; every keyword goes
to its constructor.  ``dynid_env/TorqueArmNetwork-v0`` is the real-robot variant.  Episodes are truncated after 20 000 steps (one 20 s
period of the paper at 1 kHz) unless ``max_episode_steps=`` says otherwise.
"""

from __future__ import annotations

ENV_IDS = ("dynid_env/TorqueArm-v0", "dynid_env/TorqueArmNetwork-v0")


def register_envs() -> None:
    """Register the environments (a no-op for ids already registered).

    * ``dynid_env/TorqueArm-v0``: deterministic (simulated or replayed backends).
    * ``dynid_env/TorqueArmNetwork-v0``: the same env with ``backend="network"`` (a real
      robot's controller; give ``backend_options={"address": "host:port"}``), marked
      nondeterministic so that Gymnasium's checker does not expect equal episodes.
    """
    import gymnasium

    for env_id, nondeterministic, kwargs in ((ENV_IDS[0], False, {}), (ENV_IDS[1], True, {"backend": "network"})):
        if env_id in gymnasium.registry:  # re-registering would warn (an error under -W error)
            continue
        gymnasium.register(
            id=env_id,
            entry_point="dynid_env.envs.torque_arm:TorqueArmEnv",
            max_episode_steps=20_000,
            nondeterministic=nondeterministic,
            # TorqueArmEnv refuses step() before reset() itself (InputError) and renders before
            # reset, so Gymnasium's OrderEnforcing wrapper would only add a call per step.
            order_enforce=False,
            kwargs=kwargs,
        )
