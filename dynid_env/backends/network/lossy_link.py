"""A UDP relay on 127.0.0.1 that misbehaves on purpose: loss, delay, duplicates, reordering, corruption.

Put it between a :class:`~dynid_env.backends.network.backend.NetworkBackend` and a
controller (the loopback :class:`~dynid_env.backends.network.server.RobotServer`, or a
real shim under test) to see how the pair copes with a bad link::

    with RobotServer() as server, LossyLink(server.address, drop=0.05, seed=1) as link:
        backend = NetworkBackend(address=link.address)

Faults are drawn per datagram from a seeded :class:`random.Random`, separately
for each direction (``"up"``: client to controller, ``"down"``: back).  The
probabilities and delays are plain attributes and may be changed while the
link runs (``link.drop = 1.0`` pulls the cable).
"""

from __future__ import annotations

import heapq
import itertools
import random
import selectors
import socket
import threading
import time

from dynid_env.errors import InputError

from dynid_env.backends.network.server import _loopback

__all__ = ["LossyLink"]

_DIRECTIONS = ("up", "down")


class LossyLink:
    """Relay datagrams between a client and ``upstream``, injecting faults.

    Parameters
    ----------
    upstream : (str, int)
        Address of the controller to relay to.
    drop, duplicate, corrupt, reorder : float
        Per-datagram probabilities: lose it; send it twice; flip one byte;
        hold it back by ``reorder_delay`` so that later datagrams overtake it.
    delay, jitter : float
        Fixed latency plus a uniform random extra in ``[0, jitter]`` (s).
    reorder_delay : float
        Hold-back time of a reordered datagram (s).
    directions : {"both", "up", "down"}
        Which direction the faults apply to.
    seed : int
        Seed of the fault generator.
    """

    def __init__(self, upstream, *, drop: float = 0.0, duplicate: float = 0.0, corrupt: float = 0.0,
                 reorder: float = 0.0, delay: float = 0.0, jitter: float = 0.0, reorder_delay: float = 0.005,
                 directions: str = "both", seed: int = 0, poll_s: float = 0.01) -> None:
        for key, value in (("drop", drop), ("duplicate", duplicate), ("corrupt", corrupt), ("reorder", reorder)):
            if not 0.0 <= value <= 1.0:
                raise InputError(f"{key} must be a probability in [0, 1], got {value}")
        if min(delay, jitter, reorder_delay) < 0:
            raise InputError(f"delay, jitter and reorder_delay must be >= 0, got {delay}, {jitter}, {reorder_delay}")
        if directions not in ("both", *_DIRECTIONS):
            raise InputError(f"directions must be 'both', 'up' or 'down', got {directions!r}")
        self.upstream = (_loopback(upstream[0]), int(upstream[1]))
        self.drop, self.duplicate, self.corrupt, self.reorder = drop, duplicate, corrupt, reorder
        self.delay, self.jitter, self.reorder_delay = delay, jitter, reorder_delay
        self.directions = directions
        self.poll_s = poll_s
        self._rng = random.Random(seed)
        self.stats = {d: {"in": 0, "dropped": 0, "duplicated": 0, "corrupted": 0, "reordered": 0}
                      for d in _DIRECTIONS}
        self._client_addr = None
        self._queue: list = []
        self._tie = itertools.count()
        self._stop = threading.Event()
        self._thread = None
        self._front = self._back = None

    @property
    def address(self) -> tuple[str, int]:
        """Where clients should send (after :meth:`start`)."""
        if self._front is None:
            raise InputError("the link is not started; call start() first")
        return self._front.getsockname()[:2]

    def start(self) -> "LossyLink":
        self._front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._front.bind(("127.0.0.1", 0))
        self._back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._back.bind(("127.0.0.1", 0))
        self._thread = threading.Thread(target=self._run, name="LossyLink", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
        for sock in (self._front, self._back):
            if sock is not None:
                sock.close()

    def __enter__(self) -> "LossyLink":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- relay ---------------------------------------------------------------------------
    def _faulty(self, direction: str) -> bool:
        return self.directions in ("both", direction)

    def _schedule(self, direction: str, data: bytes) -> None:
        stats = self.stats[direction]
        stats["in"] += 1
        now = time.monotonic()
        copies = [data]
        extra = 0.0
        if self._faulty(direction):
            rng = self._rng
            if rng.random() < self.drop:
                stats["dropped"] += 1
                return
            if rng.random() < self.corrupt and data:
                i = rng.randrange(len(data))
                copies[0] = data[:i] + bytes([data[i] ^ (1 << rng.randrange(8))]) + data[i + 1:]
                stats["corrupted"] += 1
            if rng.random() < self.duplicate:
                copies.append(copies[0])
                stats["duplicated"] += 1
            if rng.random() < self.reorder:
                extra = self.reorder_delay
                stats["reordered"] += 1
            extra += self.delay + (rng.uniform(0.0, self.jitter) if self.jitter else 0.0)
        for copy in copies:
            heapq.heappush(self._queue, (now + extra, next(self._tie), direction, copy))

    def _flush(self) -> None:
        now = time.monotonic()
        while self._queue and self._queue[0][0] <= now:
            _, _, direction, data = heapq.heappop(self._queue)
            try:
                if direction == "up":
                    self._back.sendto(data, self.upstream)
                elif self._client_addr is not None:
                    self._front.sendto(data, self._client_addr)
            except OSError:
                pass  # the far end is gone; that is the kind of thing this link is for

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._front, selectors.EVENT_READ, "up")
        sel.register(self._back, selectors.EVENT_READ, "down")
        try:
            while not self._stop.is_set():
                wait = self.poll_s
                if self._queue:
                    wait = max(0.0, min(wait, self._queue[0][0] - time.monotonic()))
                for key, _ in sel.select(wait):
                    try:
                        data, addr = key.fileobj.recvfrom(65535)
                    except OSError:
                        continue
                    if key.data == "up":
                        self._client_addr = addr
                    self._schedule(key.data, data)
                self._flush()
        finally:
            sel.close()
