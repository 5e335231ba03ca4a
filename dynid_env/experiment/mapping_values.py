"""The values of a foreign-log column mapping, checked before any is used (issue 14 §2).

:func:`check_mapping_values` is called by ``load_foreign_csv`` right after the mapping is read;
a value of the wrong type or out of range (``counts_per_rev = 0``, ``unit = ["deg"]``,
``[q] = "p1"``, ``skip_rows = -1``, ``scale = "x"``) raises a
:class:`~dynid_env.errors.RecordingError` naming the mapping's source, the section and the key,
what was expected and what came -- instead of a ``ZeroDivisionError``, ``AttributeError`` or
``TypeError`` from deep inside the loader.  Keys this module does not know are left to the
loader (which refuses unknown ones).
"""

from __future__ import annotations

import math
from numbers import Real

from dynid_env.errors import RecordingError

__all__ = ["check_mapping_values"]

#: Sections that map log columns to a signal (``[time]`` included).
SIGNAL_SECTIONS = ("time", "q", "dq", "tau", "tau_measured", "tau_commanded", "q_ref", "dq_ref", "ddq_ref")


def _number(value) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool)


def check_mapping_values(spec, source: str = "mapping") -> None:
    """Raise :class:`RecordingError` for the first malformed value of the mapping ``spec``.

    ``source`` names the mapping in the message (its file, or ``"mapping"`` for a dict).
    """

    def bad(where: str, expected: str, got) -> RecordingError:
        return RecordingError(f"{source}: {where}: expected {expected}, got {got!r}")

    if not isinstance(spec, dict):
        raise bad("the mapping", "a table (TOML) / object (JSON) of sections", spec)
    if "delimiter" in spec and not (isinstance(spec["delimiter"], str) and len(spec["delimiter"]) == 1):
        raise bad("delimiter", "one character such as ',' or ';'", spec["delimiter"])
    if "comment" in spec and not (isinstance(spec["comment"], str) and spec["comment"]):
        raise bad("comment", "a non-empty string such as '#'", spec["comment"])
    if "skip_rows" in spec:
        v = spec["skip_rows"]
        if not (isinstance(v, int) and not isinstance(v, bool) and v >= 0):
            raise bad("skip_rows", "a whole number of lines >= 0", v)
    for key, what in (("counts_per_rev", "joint-side encoder counts per revolution"),
                      ("period", "the excitation period in s"),
                      ("sampling_tolerance", "the accepted jitter as a fraction of the time step")):
        if key in spec:
            v = spec[key]
            if not (_number(v) and math.isfinite(v) and v > 0):
                raise bad(key, f"a finite number > 0 ({what})", v)
    if "metadata" in spec and not isinstance(spec["metadata"], dict):
        raise bad("[metadata]", "a table of values to copy into the recording", spec["metadata"])
    if "joint_names" in spec:
        v = spec["joint_names"]
        if not (isinstance(v, list) and all(isinstance(n, str) for n in v)):
            raise bad("joint_names", "a list of strings", v)
    for section in SIGNAL_SECTIONS:
        if section not in spec:
            continue
        sec = spec[section]
        if not isinstance(sec, dict):
            raise bad(f"[{section}]", "a table with columns (or column), unit and scale", sec)
        if "column" in sec and not isinstance(sec["column"], str):
            raise bad(f"[{section}] column", "a column name (string)", sec["column"])
        if "columns" in sec and not (isinstance(sec["columns"], list) and sec["columns"]
                                     and all(isinstance(c, str) for c in sec["columns"])):
            raise bad(f"[{section}] columns", "a non-empty list of column names (one per joint)", sec["columns"])
        if "unit" in sec and not isinstance(sec["unit"], str):
            raise bad(f"[{section}] unit", "a unit name (string) such as 'deg' or 'N*m'", sec["unit"])
        if "shift" in sec and not (_number(sec["shift"]) and math.isfinite(sec["shift"])):
            raise bad(f"[{section}] shift", "a finite time shift in s", sec["shift"])
        if "scale" in sec:
            v = sec["scale"]
            values = v if isinstance(v, list) else [v]
            if not values or not all(_number(x) and math.isfinite(x) for x in values):
                raise bad(f"[{section}] scale", "a finite number, or one per column", v)
            n = len(sec["columns"]) if isinstance(sec.get("columns"), list) else 1
            if isinstance(v, list) and len(v) not in (1, n):
                raise bad(f"[{section}] scale", f"1 or {n} numbers (one per column)", v)
