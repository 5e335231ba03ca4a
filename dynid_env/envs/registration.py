"""Registers the environments with Gymnasium.

``gymnasium.make("dynid_env/TorqueArm-v0", robot="kuka_iiwa", backend="pybullet", ...)``
builds a :class:`~dynid_env.envs.torque_arm.TorqueArmEnv`; every keyword goes
to its constructor.  ``dynid_env/TorqueArmNetwork-v0`` is the real-robot variant.  Episodes are
truncated by the env itself after ``max_episode_seconds`` of simulated time (20 s: one period of
the paper), whatever the control period and ``action_repeat``, so the registration sets no
``max_episode_steps`` (a step count would mean different durations at different rates);
``gymnasium.make(..., max_episode_steps=N)`` still adds Gymnasium's ``TimeLimit`` on top.

``import dynid_env`` calls :func:`register_envs_when_gymnasium_loads`: if gymnasium is already
imported the ids are registered at once, otherwise as soon as gymnasium is imported (a one-shot
post-import hook on ``sys.meta_path``).  Either import order works, and ``import dynid_env`` (or
``import dynid_env.plugins``) does not pay for importing gymnasium (about 0.1 s).
"""

from __future__ import annotations

import sys

ENV_IDS = ("dynid_env/TorqueArm-v0", "dynid_env/TorqueArmNetwork-v0")

__all__ = ["ENV_IDS", "register_envs", "register_envs_when_gymnasium_loads"]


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
            max_episode_steps=None,  # the env truncates after max_episode_seconds (see above)
            nondeterministic=nondeterministic,
            # TorqueArmEnv refuses step() before reset() itself (InputError) and renders before
            # reset, so Gymnasium's OrderEnforcing wrapper would only add a call per step.
            order_enforce=False,
            kwargs=kwargs,
        )


class _RegisterAfterGymnasiumImport:
    """A one-shot meta-path finder: lets the other finders find gymnasium, then wraps its
    loader's ``exec_module`` so that :func:`register_envs` runs right after gymnasium's
    ``__init__`` has executed.  It never changes which gymnasium is imported."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != "gymnasium":
            return None
        _remove_hook()
        from importlib.util import find_spec

        spec = find_spec(fullname)
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        original = loader.exec_module

        def exec_module(module):
            original(module)
            loader.exec_module = original  # leave the loader as it was
            register_envs()

        loader.exec_module = exec_module
        return spec


def _remove_hook() -> None:
    sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _RegisterAfterGymnasiumImport)]


def register_envs_when_gymnasium_loads() -> None:
    """Register now if gymnasium is imported, else as soon as it is (idempotent)."""
    if "gymnasium" in sys.modules:
        register_envs()
    elif not any(isinstance(f, _RegisterAfterGymnasiumImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _RegisterAfterGymnasiumImport())
