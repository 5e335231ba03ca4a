"""Entry point ``dynid:backends``: registers the built-in backends through the public hook."""

from plugins.hookspecs import hookimpl


@hookimpl
def dynid_add_backends():
    """The built-in backends: ``pybullet``, ``fake``, ``replay`` and ``network`` (the real-robot bridge)."""
    from ..network.backend import NetworkBackend
    from .fake_backend import FakeBackend
    from .pybullet_backend import PyBulletBackend
    from .replay_backend import ReplayBackend

    return [PyBulletBackend, FakeBackend, ReplayBackend, NetworkBackend]
