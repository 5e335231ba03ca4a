"""Input checks shared by every layer: shapes and finiteness, with messages that
say what was expected, what came, and where the first bad value is."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dynid_env.errors import InputError, NonFiniteError, ShapeError, UnknownOptionError

__all__ = ["as_float_array", "check_finite", "check_states", "per_joint", "check_limit_values",
    "reject_unknown"]


def as_float_array(x, name: str, *, ndim: int | None = None, shape: Sequence[int | None] | None = None,
                   allow_complex: bool = False) -> np.ndarray:
    """Return ``x`` as a float (or complex) ndarray, checking dimensions and shape.

    ``shape`` entries that are ``None`` are free.  The message names ``name`` and
    shows the expected and the actual shape.
    """
    arr = np.asarray(x)
    if not allow_complex or not np.iscomplexobj(arr):
        try:
            arr = np.asarray(arr, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"expected {name} to be numeric, got {type(x).__name__}") from exc
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
            raise ShapeError(f"expected {name} of shape {want}, got {arr.shape}")
    elif ndim is not None and arr.ndim != ndim:
        raise ShapeError(f"expected {name} with {ndim} dimension(s), got shape {arr.shape}")
    return arr


def check_finite(arr: np.ndarray, name: str, columns: Sequence[str] | None = None) -> np.ndarray:
    """Raise :class:`NonFiniteError` naming the column and first row holding NaN/inf.

    ``columns`` may also be a callable returning the names (built only for the message).
    """
    arr = np.asarray(arr)
    finite = np.isfinite(arr)
    if finite.all():
        return arr
    if callable(columns):
        columns = columns()
    bad = np.argwhere(~finite)[0]
    if arr.ndim == 0:
        raise NonFiniteError(f"{name} is {arr.item()!r}; expected a finite number")
    if arr.ndim == 1:
        raise NonFiniteError(f"{name}[{bad[0]}] is {float(arr[bad[0]].real)!r}; expected finite values (first bad row {bad[0]})")
    row, col = int(bad[0]), int(bad[1])
    col_name = columns[col] if columns is not None and col < len(columns) else f"column {col}"
    n_bad = int((~finite).any(axis=tuple(range(1, arr.ndim))).sum())
    raise NonFiniteError(
        f"{name} has non-finite value {float(arr[tuple(bad)].real)!r} in {col_name} at row {row} "
        f"({n_bad} bad row(s) in all); remove or interpolate those samples first"
    )


def check_states(q, dq, ddq, n_dof: int, *, allow_complex: bool = False):
    """Validate a batch of joint states; each of shape (M, n_dof) (a single (n_dof,) row is promoted)."""
    if (type(q) is np.ndarray and type(dq) is np.ndarray and type(ddq) is np.ndarray
            and q.dtype == dq.dtype == ddq.dtype == np.float64 and q.ndim == 2 and q.shape[1] == n_dof
            and q.shape == dq.shape == ddq.shape
            and np.isfinite(q).all() and np.isfinite(dq).all() and np.isfinite(ddq).all()):
        return q, dq, ddq  # the common case, checked in one go (a controller calls this every step)
    out = []
    m = None
    for name, x in (("q", q), ("dq", dq), ("ddq", ddq)):
        arr = np.asarray(x)
        if arr.ndim == 1:
            arr = arr[None, :]
        arr = as_float_array(arr, name, shape=(m, n_dof), allow_complex=allow_complex)
        if not np.iscomplexobj(arr):
            check_finite(arr, name, lambda: [f"joint {j + 1}" for j in range(n_dof)])
        m = arr.shape[0]
        out.append(arr)
    return tuple(out)


def per_joint(value, n: int, name: str) -> np.ndarray:
    """A scalar broadcast to every joint, or an array of shape ``(n,)``, as floats; the
    :class:`ShapeError` names ``name`` and the shape that came."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ShapeError(f"expected {name} as a scalar or of shape ({n},), got shape {arr.shape}")
    return arr


def check_limit_values(limits, positive: Sequence[str]) -> None:
    """Joint limits given as arrays by name (``limits[key]``): raise :class:`InputError` naming the
    first joint where one of ``positive`` is not > 0 (``inf`` = unbounded) or ``lower < upper`` fails."""
    for key in positive:
        bad = np.flatnonzero(~(np.asarray(limits[key]) > 0))
        if bad.size:
            j = bad[0]
            raise InputError(f"expected limits.{key} > 0 for every joint, joint {j + 1} has {float(limits[key][j])!r}; "
                             "give a positive bound (inf means unbounded)")
    bad = np.flatnonzero(~(np.asarray(limits["lower"]) < np.asarray(limits["upper"])))
    if bad.size:
        j = bad[0]
        raise InputError(f"expected limits.lower < limits.upper, joint {j + 1} has "
                         f"[{float(limits['lower'][j])!r}, {float(limits['upper'][j])!r}]")


def reject_unknown(kwargs: dict, where: str, allowed: Sequence[str]) -> None:
    """Raise :class:`UnknownOptionError` for any key of ``kwargs`` not in ``allowed``."""
    import difflib

    for key in kwargs:
        if key not in allowed:
            close = difflib.get_close_matches(key, list(allowed), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            known = ", ".join(sorted(allowed)) or "none"
            raise UnknownOptionError(f"{where} got an unknown option {key!r}{hint} (known: {known})")
