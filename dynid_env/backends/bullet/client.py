"""A private PyBullet connection whose functions are bound to it.

Like :class:`pybullet_utils.bullet_client.BulletClient`, with two differences
that matter here: it never tries ``SHARED_MEMORY`` first (BulletClient does,
and would silently attach to another process's GUI server if one is running),
and it passes no ``options`` string (which makes PyBullet print ``argv[0]=``
on stdout at every connection).
"""

from __future__ import annotations

import functools
import inspect

from dynid_env.errors import BackendError

__all__ = ["PrivateBulletClient"]

# pybullet functions that take no physicsClientId (pure maths)
_UNBOUND = frozenset({"invertTransform", "multiplyTransforms", "getMatrixFromQuaternion", "getEulerFromQuaternion",
                      "computeViewMatrixFromYawPitchRoll", "computeProjectionMatrixFOV", "getQuaternionFromEuler",
                      "computeViewMatrix", "computeProjectionMatrix", "getDifferenceQuaternion",
                      "getAxisAngleFromQuaternion", "getQuaternionSlerp", "getAxisDifferenceQuaternion"})


class PrivateBulletClient:
    """``client.loadURDF(...)`` etc. run in this connection; ``client.disconnect()`` closes it."""

    def __init__(self, connection_mode: int | None = None) -> None:
        import pybullet

        self._p = pybullet
        mode = pybullet.DIRECT if connection_mode is None else connection_mode
        self._client = pybullet.connect(mode)
        if self._client < 0:
            raise BackendError("PyBullet could not open a connection (a GUI needs a display; use DIRECT)")

    @property
    def client_id(self) -> int:
        return self._client

    def __getattr__(self, name: str):
        attr = getattr(self._p, name)
        if inspect.isbuiltin(attr) and name not in _UNBOUND:
            attr = functools.partial(attr, physicsClientId=self._client)
        if name != "disconnect":
            self.__dict__[name] = attr  # bind once: later look-ups skip __getattr__
        return attr

    def disconnect(self) -> None:
        if self._client >= 0:
            try:
                self._p.disconnect(physicsClientId=self._client)
            except self._p.error:  # already gone
                pass
            self._client = -1

    def __del__(self) -> None:
        try:
            self.disconnect()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
