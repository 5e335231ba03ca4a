"""Entry point ``dynid:backends``: registers the built-in backends through the public hook."""

from dynid_env.plugins.hookspecs import hookimpl


@hookimpl
def dynid_add_backends():
    """The built-in backends: ``pybullet``, ``fake``, ``replay`` and ``network`` (the real-robot bridge)."""
    from dynid_env.backends.network.backend import NetworkBackend
    from dynid_env.backends.fake_backend import FakeBackend
    from dynid_env.backends.pybullet_backend import PyBulletBackend
    from dynid_env.backends.replay_backend import ReplayBackend

    return [PyBulletBackend, FakeBackend, ReplayBackend, NetworkBackend]
