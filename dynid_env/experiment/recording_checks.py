"""Reading recording files defensively: a truncated, corrupted, renamed or edited file is a named
error (the file and the array or field), never a ``BadZipFile``/``EOFError``/``zlib.error``
traceback (issue 14 §2).  Used by the loaders of :mod:`dynid_env.experiment.recording`.
"""

from __future__ import annotations

import json
from pathlib import Path

from dynid_env.errors import DynIdError, RecordingError

__all__ = ["read_npz_arrays", "metadata_of", "checked_build"]


def read_npz_arrays(path: Path, data, *, format_name: str, max_version: int, required, fields):
    """``(metadata text, t, period_boundaries, joint_names, extras, joint fields)`` of the open NPZ
    recording ``data``, or a RecordingError naming ``path`` and the array that failed."""
    with data:
        keys = set(data.files)
        current = "format"

        def read(name):
            nonlocal current
            current = name
            return data[name]

        try:
            fmt = str(read("format")) if "format" in keys else None
            if fmt != format_name:
                raise RecordingError(f"{path} is not a dynid-env recording (format {fmt!r}, expected {format_name!r})")
            version = int(read("version"))
            if version > max_version:
                raise RecordingError(f"{path} has recording format version {version}; this dynid-env reads <= {max_version}")
            missing = [k for k in required if k not in keys]
            if missing:
                raise RecordingError(f"{path} lacks the array(s) {missing}")
            kwargs = {name: read(name) for name in fields if name in keys}
            t = read("t")
            boundaries = read("period_boundaries") if "period_boundaries" in keys else None
            joint_names = [str(s) for s in read("joint_names")] if "joint_names" in keys else None
            meta_text = str(read("metadata_json")) if "metadata_json" in keys else "{}"
            extras = {k[len("extra_"):]: read(k) for k in sorted(keys) if k.startswith("extra_")}
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 - BadZipFile, EOFError, zlib.error, a SyntaxError of a
            # damaged .npy header...: whatever numpy trips on inside a damaged file, the user gets its name
            raise RecordingError(f"{path}: array {current!r} cannot be read (truncated or corrupted file?): "
                                 f"{type(exc).__name__}: {exc}") from exc
    return meta_text, t, boundaries, joint_names, extras, kwargs


def metadata_of(path: Path, text: str, where: str) -> dict:
    """The metadata JSON object of a recording file, or a RecordingError naming the file and ``where``."""
    try:
        meta = json.loads(text)
    except ValueError as exc:  # JSONDecodeError
        raise RecordingError(f"{path}: {where} is not valid JSON (truncated or edited?): {exc}") from exc
    if not isinstance(meta, dict):
        raise RecordingError(f"{path}: {where} must be a JSON object, got {type(meta).__name__}")
    return meta


def checked_build(path: Path, build):
    """``build()`` with its errors naming ``path``: a DynIdError keeps its class, anything else from
    malformed contents (wrong types or shapes) becomes a RecordingError."""
    try:
        return build()
    except DynIdError as exc:
        try:
            named = type(exc)(f"{path}: {exc}")
        except TypeError:  # an error class with a different constructor: keep it as it is
            raise exc from None
        raise named from exc
    except (TypeError, ValueError, KeyError, AttributeError) as exc:
        raise RecordingError(f"{path}: malformed recording contents: {type(exc).__name__}: {exc}") from exc
