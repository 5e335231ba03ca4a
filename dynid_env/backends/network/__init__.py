"""Network bridge to a real (or loopback) robot controller.

* :mod:`.protocol` -- the versioned binary wire protocol (stdlib only; a
  controller-side shim may copy it),
* :mod:`.backend` -- :class:`~.backend.NetworkBackend`, the ``"network"`` backend,
* :mod:`.server` -- :class:`~.server.RobotServer`, a loopback controller that
  runs any backend (PyBullet by default) behind the protocol, for tests and demos,
* :mod:`.lossy_link` -- :class:`~.lossy_link.LossyLink`, a UDP relay that drops,
  duplicates, delays, reorders or corrupts datagrams, for fault tests.

See ``docs/real-robot.md`` for the byte-by-byte specification.
"""

__all__ = []
