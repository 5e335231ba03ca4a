"""Pool workers that do not outlive the run that started them.

A process pool's workers wait for work from their parent; if the parent is killed with
``kill -9`` nothing tells them, and they would sit (or keep computing) forever.
:func:`watch_parent` is the pool's ``initializer``:

* on Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` makes the kernel kill the worker the moment
  its parent dies;
* everywhere, a daemon thread checks twice a second that the parent still runs (the parent's
  sentinel from :func:`multiprocessing.parent_process`, and on POSIX whether the worker was
  re-parented) and ends the worker with ``os._exit`` if not.
"""

from __future__ import annotations

import os
import sys
import threading

__all__ = ["POLL_SECONDS", "watch_parent"]

POLL_SECONDS = 0.5
_PR_SET_PDEATHSIG = 1


def _parent_death_signal() -> None:
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - no prctl: the thread below still works
        pass


def _parent_gone(parent_pid: int, parent) -> bool:
    if parent is not None and not parent.is_alive():
        return True
    return os.name == "posix" and os.getppid() != parent_pid


def watch_parent(parent_pid: int) -> None:
    """Pool initializer: end this worker process when process ``parent_pid`` is gone."""
    import multiprocessing

    parent = multiprocessing.parent_process()
    if os.name == "posix" and os.getppid() == parent_pid:
        # the death signal follows the *direct* parent; set it only when that is the run itself
        _parent_death_signal()
    if _parent_gone(parent_pid, parent):  # died before the signal was armed
        os._exit(1)

    def watch():
        ev = threading.Event()
        while not ev.wait(POLL_SECONDS):
            if _parent_gone(parent_pid, parent):
                os._exit(1)

    threading.Thread(target=watch, name="dynid-parent-watch", daemon=True).start()
