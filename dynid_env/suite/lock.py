"""One run at a time per output folder: ``OUT/suite.lock``.

The lock is an OS lock (``fcntl.flock``) on the file, which the kernel drops when the holding
process dies however it dies (kill -9 included), plus the holder's PID, host and start time
written in the file so that a refused run can say who holds it.  A lock file left by a dead
process is therefore *stale* by construction: the next run takes it over and says so.

Where ``fcntl`` is missing (Windows) the file is created with ``O_EXCL`` and a lock naming a
PID of this host that no longer runs is stale; a lock from another host is never taken over
(its process cannot be checked from here): remove the file by hand once that run is gone.
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

from dynid_env.errors import SuiteLockedError

try:  # POSIX
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

__all__ = ["LOCK_NAME", "SuiteLockedError", "SuiteLock"]

LOCK_NAME = "suite.lock"


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    if os.name == "nt":  # pragma: no cover - os.kill(pid, 0) would terminate it on Windows
        import ctypes

        handle = ctypes.windll.kernel32.OpenProcess(0x1000, False, pid)  # PROCESS_QUERY_LIMITED_INFORMATION
        if not handle:
            return False
        ctypes.windll.kernel32.CloseHandle(handle)
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _describe(info: dict) -> str:
    when = info.get("started")
    since = f", since {time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(when))}" if isinstance(when, (int, float)) else ""
    return f"PID {info.get('pid', '?')} on host {info.get('host', '?')}{since}"


class SuiteLock:
    """Hold ``folder/suite.lock`` for the duration of a ``with`` block.

    ``taken_over`` is ``None`` or a sentence saying whose stale lock was taken over.
    Raises :class:`SuiteLockedError` naming the holder (PID, host) when a live run holds it.
    """

    def __init__(self, folder):
        self.path = Path(folder) / LOCK_NAME
        self.taken_over: str | None = None
        self._fd: int | None = None

    def _read(self) -> dict:
        try:
            return json.loads(self.path.read_text() or "{}")
        except (OSError, ValueError):
            return {}

    def _mine(self) -> bytes:
        return json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()}).encode()

    def acquire(self) -> "SuiteLock":
        if fcntl is None:  # pragma: no cover - Windows
            return self._acquire_exclusive()
        for _ in range(20):  # retried only when the file is replaced under us (see below)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                raise SuiteLockedError(
                    f"{self.path.parent}: another dynid compare run holds {self.path.name} "
                    f"({_describe(self._read())}); wait for it to finish or use another output folder") from None
            # the holder before us may have unlinked the file between our open() and flock():
            # then we locked a file nobody else will see; start again on the current one
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            old = os.read(fd, 4096)
            if old.strip():
                try:
                    info = json.loads(old)
                except ValueError:
                    info = {}
                self.taken_over = (f"took over the stale lock {self.path.name} of {_describe(info)}: "
                                   "that run is gone (it was killed or crashed)")
            os.lseek(fd, 0, os.SEEK_SET)
            os.ftruncate(fd, 0)
            os.write(fd, self._mine())
            os.fsync(fd)
            self._fd = fd
            return self
        raise SuiteLockedError(f"{self.path}: could not take the lock (the file keeps being replaced)")

    def _acquire_exclusive(self) -> "SuiteLock":  # pragma: no cover - Windows
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                info = self._read()
                if info.get("host") == socket.gethostname() and not _pid_alive(int(info.get("pid", -1))):
                    self.taken_over = (f"took over the stale lock {self.path.name} of {_describe(info)}: "
                                       "that process no longer runs")
                    os.unlink(self.path)
                    continue
                raise SuiteLockedError(
                    f"{self.path.parent}: another dynid compare run holds {self.path.name} ({_describe(info)}); "
                    "wait for it to finish, or delete the file if that run is gone") from None
            os.write(fd, self._mine())
            self._fd = fd
            return self
        raise SuiteLockedError(f"{self.path}: could not take the lock")

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            os.unlink(self.path)  # unlink first, then unlock: a waiting run re-checks the inode
        except FileNotFoundError:
            pass
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> "SuiteLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
