"""Backends: the arm behind the environment (simulated, replayed, or real).

The interface is :class:`dynid_env.plugins.backend.Backend`; backends are looked up by
name through the plugin host (``dynid_env.plugins.get_host().backends.get("pybullet")``),
see :func:`get_backend_class`.  Importing this package loads no simulator.
"""

from __future__ import annotations


def get_backend_class(name: str) -> type:
    """The backend class registered under ``name`` (e.g. ``"pybullet"``, ``"fake"``, ``"replay"``).

    Raises :class:`~dynid_env.errors.UnknownPluginError` with close matches for a typo.
    """
    from dynid_env.plugins.registry import get_host

    return get_host().backends.get(name)


def make_backend(name: str, **options):
    """Instantiate the backend ``name`` with keyword ``options`` (see each backend's docstring)."""
    return get_backend_class(name)(**options)


__all__ = ["get_backend_class", "make_backend"]
