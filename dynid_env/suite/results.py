"""``results.jsonl``: one JSON object per finished cell, appended and flushed as it arrives.

A crash or ``kill -9`` while a line is being written leaves a *torn* last line (no newline,
not valid JSON).  :func:`repair_results` cuts the file back to the end of its last complete
record before a resumed run appends to it; otherwise the next record would be glued onto the
fragment and both would be lost (or, worse, misread).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

__all__ = ["RESULTS", "read_results", "repair_results"]

RESULTS = "results.jsonl"


def _record(line: bytes) -> dict | None:
    try:
        rec = json.loads(line)
    except (ValueError, UnicodeDecodeError):
        return None
    return rec if isinstance(rec, dict) and isinstance(rec.get("key"), str) else None


def read_results(path, *, notes: list | None = None) -> dict:
    """Finished cells of a results file by key (a later record of a key wins).

    A line that is not a complete record (a torn last line, or garbage) is skipped; with
    ``notes`` one sentence per skipped line is appended to it.
    """
    path = Path(path)
    done: dict = {}
    if not path.exists():
        return done
    with path.open("rb") as fh:
        for number, line in enumerate(fh, 1):
            if not line.strip():
                continue
            rec = _record(line)
            if rec is None:
                if notes is not None:
                    notes.append(f"{path.name} line {number} is not a complete record; ignored (its cell is "
                                 "computed again)")
                continue
            done[rec["key"]] = rec
    return done


def repair_results(path) -> str | None:
    """Make ``path`` end with a complete record and a newline; returns what was done, or ``None``.

    A complete record that only lacks its newline gets one; a torn tail is truncated away
    (the file is cut to the end of its last complete line).
    """
    path = Path(path)
    if not path.exists():
        return None
    size = path.stat().st_size
    if size == 0:
        return None
    with path.open("rb+") as fh:
        # the tail after the last newline; read backwards in blocks (the file may be large)
        end, block, tail = size, 1 << 16, b""
        while end > 0:
            start = max(0, end - block)
            fh.seek(start)
            chunk = fh.read(end - start)
            nl = chunk.rfind(b"\n")
            if nl >= 0:
                tail = chunk[nl + 1:] + tail
                cut = start + nl + 1
                break
            tail = chunk + tail
            end = start
        else:
            cut = 0
        if not tail:
            return None
        if _record(tail) is not None:
            fh.seek(0, os.SEEK_END)
            fh.write(b"\n")
            fh.flush()
            os.fsync(fh.fileno())
            return f"{path.name}: the last record had no newline; added it"
        fh.truncate(cut)
        fh.flush()
        os.fsync(fh.fileno())
    return (f"{path.name}: repaired a torn last line ({len(tail)} bytes of an unfinished record, "
            f"left by a crash or kill); the file now ends with its last complete record")
