"""Writing files so that nothing is lost or half-written: every file the project writes goes
through :func:`atomic_write` (a temporary file in the same folder, flushed to disk, then renamed
over the target: a reader sees the old file or the whole new one, never a torn one, even when
the process is killed or the disk fills up mid-write), and commands call :func:`check_writable`
on their outputs before any motion or long computation.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from dynid_env.errors import InputError

__all__ = ["atomic_write", "write_text", "check_writable"]


@contextlib.contextmanager
def atomic_write(path, mode: str = "w", *, newline: str | None = None, encoding: str | None = "utf-8"):
    """Open a temporary file beside ``path`` for writing; on a clean exit it replaces ``path``.

    On an exception the temporary file is removed and ``path`` is left as it was.  The folder of
    ``path`` is created if missing.  ``mode`` is ``"w"`` (text) or ``"wb"`` (binary).
    """
    if mode not in ("w", "wb"):
        raise InputError(f"atomic_write: expected mode 'w' or 'wb', got {mode!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        # mkstemp makes the file 0600; give it the mode open() would have: the replaced file's,
        # or 0666 less the umask for a new one
        try:
            os.chmod(tmp, path.stat().st_mode & 0o7777)
        except FileNotFoundError:
            os.chmod(tmp, 0o666 & ~_umask())
        if mode == "wb":
            fh = os.fdopen(fd, "wb")
        else:
            fh = os.fdopen(fd, "w", newline=newline, encoding=encoding)
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write`); returns the path."""
    with atomic_write(path) as fh:
        fh.write(text)
    return Path(path)


def check_writable(path, *, what: str = "output", folder: bool = False) -> Path:
    """Refuse, before any work, an output that cannot be written.

    ``path`` is a file (``folder=False``: its folder must exist or be creatable, and no folder
    may stand at ``path``) or a folder (``folder=True``: it may exist or be creatable).  A
    folder that does not exist yet is checked through its nearest existing ancestor; nothing is
    created.  Raises :class:`~dynid_env.errors.InputError` naming ``what`` and the path.
    """
    path = Path(path)
    if not folder and path.is_dir():
        raise InputError(f"{what}: {str(path)!r} is a folder; expected a file path")
    if folder and path.exists() and not path.is_dir():
        raise InputError(f"{what}: {str(path)!r} is a file; expected a folder")
    probe = path if folder else path.parent
    probe = probe if str(probe) else Path(".")
    ancestor = probe
    while not ancestor.exists():
        if ancestor.parent == ancestor:
            break
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(f"{what}: cannot create {str(probe)!r}: {str(ancestor)!r} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError(f"{what}: cannot write into {str(ancestor)!r} (permission denied); choose another path")
    if path.exists() and not folder and not os.access(path, os.W_OK):
        raise InputError(f"{what}: {str(path)!r} exists and is not writable")
    return path
