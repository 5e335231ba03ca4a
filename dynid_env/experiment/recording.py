"""Recordings of identification experiments: what was measured, commanded and tracked.

A :class:`Recording` holds ``M`` samples of an ``n_dof`` arm on a uniform time
grid, validated when it is built.  It saves to and loads from NPZ and CSV
(schema in ``docs/data-format.md``), and :func:`load_foreign_csv` (in
:mod:`dynid_env.experiment.log_import`, re-exported here) turns any controller's
CSV log into one from a small column mapping (TOML, JSON or a dict), without code.

Alignment: row ``k`` pairs the state ``(t_k, q_k, dq_k)`` with the torque the
sensor read while the arm moved on from that state (see
:mod:`dynid_env.plugins.backend`), so ``tau_measured[k] = Y(q_k, dq_k, ddq_k) theta + noise`` with
the motion's velocity and acceleration at ``t_k``.  (In the PyBullet simulation that velocity is the
step's mean, ``dq_k + dt/2 * ddq_k`` with the recorded state velocity ``dq_k`` half a physics step
behind it: see :mod:`dynid_env.backends.pybullet_backend`.)
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dynid_env.files import atomic_write
from dynid_env.errors import NonFiniteError, RecordingError, ShapeError
from dynid_env.json_safe import to_jsonable
from dynid_env.experiment.recording_checks import checked_build, metadata_of, read_npz_arrays

__all__ = ["Recording", "load_foreign_csv", "FORMAT", "FORMAT_VERSION", "UNITS"]  # the last two from log_import

FORMAT = "dynid-env/recording"
FORMAT_VERSION = 1

#: per-joint array fields, in file order; the first two and ``t`` are required
JOINT_FIELDS = ("q", "dq", "tau_measured", "tau_commanded", "q_ref", "dq_ref", "ddq_ref")
REQUIRED = ("q", "tau_measured")



@dataclass
class Recording:
    r"""Samples of one experiment on a uniform time grid.

    Attributes
    ----------
    t : array of shape (M,)
        Sample times in s, strictly increasing, uniform (jitter up to
        ``sampling_tolerance`` of the period is accepted; a larger step is a gap).
    q : array of shape (M, n_dof)
        Measured joint positions (rad).
    tau_measured : array of shape (M, n_dof)
        Joint-torque sensor readings (N*m).
    dq : array of shape (M, n_dof) or None
        Measured joint velocities (rad/s), if the backend gives them.
    tau_commanded : array of shape (M, n_dof) or None
        Torques the controller asked for (before saturation).
    q_ref, dq_ref, ddq_ref : arrays of shape (M, n_dof) or None
        The tracked reference (rad, rad/s, rad/s²).
    period_boundaries : int array of shape (P + 1,) or None
        Sample indices where each period starts, the last being ``M``:
        period ``i`` is rows ``period_boundaries[i]:period_boundaries[i+1]``.
    joint_names : list of str
        One name per joint (default ``joint1 ... jointn``).
    metadata : dict
        JSON-serialisable facts: robot, rates, noise, seed, package version...
    extras : dict of str -> array of shape (M, n_dof)
        Further per-joint signals, e.g. the simulator's ground truth
        ``truth_q``, ``truth_dq``, ``truth_ddq``, ``truth_tau``.
    """

    t: np.ndarray
    q: np.ndarray
    tau_measured: np.ndarray
    dq: np.ndarray | None = None
    tau_commanded: np.ndarray | None = None
    q_ref: np.ndarray | None = None
    dq_ref: np.ndarray | None = None
    ddq_ref: np.ndarray | None = None
    period_boundaries: np.ndarray | None = None
    joint_names: list[str] | None = None
    metadata: dict = field(default_factory=dict)
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    sampling_tolerance: float = 0.5

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.shape[0] < 2:
            raise ShapeError(f"expected t of shape (M,) with M >= 2 samples, got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            row = int(np.flatnonzero(~np.isfinite(t))[0])
            raise NonFiniteError(f"column 't' is {float(t[row])!r} at row {row}; every time stamp must be finite")
        self.t = t
        m = t.shape[0]
        q = np.asarray(self.q, dtype=float)
        if q.ndim != 2 or q.shape[0] != m:
            raise ShapeError(f"expected q of shape ({m}, n_dof) (one row per time stamp), got {q.shape}")
        n = q.shape[1]
        for name in JOINT_FIELDS:
            value = getattr(self, name)
            if value is None:
                if name in REQUIRED:
                    raise RecordingError(f"a recording needs {name}; got None")
                continue
            setattr(self, name, self._joint_array(value, name, m, n))
        self.extras = {str(k): self._joint_array(v, k, m, n) for k, v in dict(self.extras).items()}
        if self.joint_names is None:
            self.joint_names = [f"joint{j + 1}" for j in range(n)]
        self.joint_names = [str(s) for s in self.joint_names]
        if len(self.joint_names) != n:
            raise ShapeError(f"expected {n} joint_names, got {len(self.joint_names)}: {self.joint_names}")
        self._check_time()
        if self.period_boundaries is not None:
            b = np.asarray(self.period_boundaries)
            if b.ndim != 1 or b.size < 2 or not np.issubdtype(b.dtype, np.integer) and not np.all(b == np.round(b)):
                raise RecordingError(f"period_boundaries must be integer sample indices of shape (P+1,), got {b!r}")
            b = b.astype(int)
            if b[0] < 0 or b[-1] > m or np.any(np.diff(b) <= 0):
                raise RecordingError(f"period_boundaries must increase within [0, {m}], got {b.tolist()}")
            self.period_boundaries = b
        try:
            json.dumps(to_jsonable(self.metadata))
        except TypeError as exc:
            raise RecordingError(f"metadata must be JSON-serialisable: {exc}") from exc

    @staticmethod
    def _joint_array(value, name: str, m: int, n: int) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.shape != (m, n):
            raise ShapeError(f"expected {name} of shape ({m}, {n}), got {arr.shape}")
        finite = np.isfinite(arr)
        if not finite.all():
            row, col = (int(i) for i in np.argwhere(~finite)[0])
            bad_rows = np.flatnonzero(~finite.all(axis=1))
            shown = ", ".join(str(r) for r in bad_rows[:10]) + (" ..." if bad_rows.size > 10 else "")
            raise NonFiniteError(f"column '{name}_{col + 1}' is {float(arr[row, col])!r} at row {row}; "
                                 f"{bad_rows.size} row(s) hold NaN/inf in {name}: {shown}. "
                                 "Remove or interpolate those samples first.")
        return arr

    def _check_time(self) -> None:
        dt = np.diff(self.t)
        back = np.flatnonzero(dt <= 0)
        if back.size:
            k = int(back[0]) + 1
            raise RecordingError(f"column 't' is not strictly increasing: row {k} has t={float(self.t[k])!r} "
                                 f"after t={float(self.t[k - 1])!r} at row {k - 1}")
        period = float(np.median(dt))
        tol = self.sampling_tolerance
        off = np.flatnonzero(np.abs(dt - period) > tol * period)
        if off.size:
            k = int(off[0]) + 1
            kind = "gap" if dt[k - 1] > period else "irregular sampling"
            raise RecordingError(f"column 't' has a {kind} between rows {k - 1} and {k}: step {dt[k - 1]:.6g} s, "
                                 f"expected {period:.6g} s ({1.0 / period:.6g} Hz) within {tol:.0%} "
                                 f"({off.size} such step(s) in all)")

    # -- sizes and views -------------------------------------------------------------------------
    @property
    def n_samples(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_dof(self) -> int:
        return int(self.q.shape[1])

    @property
    def sample_period(self) -> float:
        """Mean sampling period (s)."""
        return float((self.t[-1] - self.t[0]) / (self.n_samples - 1))

    @property
    def sample_rate(self) -> float:
        """Sampling rate (Hz)."""
        return 1.0 / self.sample_period

    @property
    def n_periods(self) -> int:
        return 0 if self.period_boundaries is None else int(self.period_boundaries.size - 1)

    def by_period(self, name: str) -> np.ndarray:
        """Field ``name`` cut into periods, shape (P, samples per period, n_dof).

        Needs equal-length periods (as :func:`~dynid_env.experiment.runner.run_experiment` records).
        """
        if self.period_boundaries is None:
            raise RecordingError("this recording has no period_boundaries; cannot cut it into periods")
        lengths = np.diff(self.period_boundaries)
        if np.any(lengths != lengths[0]):
            raise RecordingError(f"periods have different lengths {sorted(set(lengths.tolist()))}; cannot stack them")
        arr = self.t[:, None] if name == "t" else self._field(name)
        b = self.period_boundaries
        return np.stack([arr[b[i]:b[i + 1]] for i in range(self.n_periods)])

    def select_periods(self, start: int = 0, stop: int | None = None) -> "Recording":
        """A new recording holding periods ``start:stop`` (e.g. ``select_periods(1)`` drops the first).

        Times keep their values; ``period_boundaries`` are re-based; metadata is copied with
        ``selected_periods = [start, stop]``.
        """
        if self.period_boundaries is None:
            raise RecordingError("this recording has no period_boundaries; cannot select periods")
        p = self.n_periods
        stop = p if stop is None else stop
        if not (0 <= start < stop <= p) or int(start) != start or int(stop) != stop:
            raise RecordingError(f"select_periods({start}, {stop}): need 0 <= start < stop <= {p} (whole periods)")
        b = self.period_boundaries
        rows = slice(int(b[start]), int(b[stop]))
        fields = {f: None if getattr(self, f) is None else getattr(self, f)[rows] for f in JOINT_FIELDS}
        meta = dict(self.metadata, selected_periods=[int(start), int(stop)])
        return Recording(t=self.t[rows], period_boundaries=b[start:stop + 1] - b[start], joint_names=list(self.joint_names),
                         metadata=meta, extras={k: v[rows] for k, v in self.extras.items()},
                         sampling_tolerance=self.sampling_tolerance, **fields)

    def _field(self, name: str) -> np.ndarray:
        if name in JOINT_FIELDS:
            value = getattr(self, name)
        else:
            value = self.extras.get(name)
        if value is None:
            known = [f for f in JOINT_FIELDS if getattr(self, f) is not None] + list(self.extras)
            raise RecordingError(f"this recording has no {name!r}; it has {', '.join(known)}")
        return value

    def columns(self) -> dict[str, np.ndarray]:
        """All per-joint signals present, field name -> (M, n_dof) array (extras included)."""
        out = {f: getattr(self, f) for f in JOINT_FIELDS if getattr(self, f) is not None}
        out.update(self.extras)
        return out

    # -- NPZ ---------------------------------------------------------------------------------
    def save_npz(self, path) -> Path:
        """Write an NPZ file (schema in ``docs/data-format.md``); returns the path."""
        path = Path(path)
        arrays = {"format": np.array(FORMAT), "version": np.array(FORMAT_VERSION), "t": self.t,
                  "joint_names": np.array(self.joint_names),
                  "metadata_json": np.array(json.dumps(to_jsonable(self.metadata)))}
        for name in JOINT_FIELDS:
            if getattr(self, name) is not None:
                arrays[name] = getattr(self, name)
        for name, value in self.extras.items():
            arrays[f"extra_{name}"] = value
        if self.period_boundaries is not None:
            arrays["period_boundaries"] = self.period_boundaries
        with atomic_write(path, "wb") as fh:  # a crash or a full disk never leaves a torn file
            np.savez_compressed(fh, **arrays)
        return path

    @classmethod
    def load_npz(cls, path) -> "Recording":
        """Read a file written by :meth:`save_npz` (validated like any recording).

        A truncated, corrupted or renamed file, or one whose arrays or metadata are not what
        :meth:`save_npz` writes, raises :class:`~dynid_env.errors.RecordingError` naming the file
        and the array (never a ``BadZipFile``/``EOFError``/``zlib.error`` traceback).
        """
        path = Path(path)
        try:
            fh = open(path, "rb")  # ours, so that a failing np.load cannot leak it
        except OSError as exc:
            raise RecordingError(f"cannot read {path} as an NPZ recording: {exc}") from exc
        with fh:
            try:
                data = np.load(fh, allow_pickle=False)
            except Exception as exc:  # noqa: BLE001 - a damaged file fails in numpy, zipfile, zlib, ast...: name it
                raise RecordingError(f"cannot read {path} as an NPZ recording (truncated, corrupted or not an NPZ "
                                     f"file?): {type(exc).__name__}: {exc}") from exc
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise RecordingError(f"{path} holds a single .npy array, not an NPZ recording (a renamed file?)")
            meta_text, t, boundaries, joint_names, extras, kwargs = read_npz_arrays(
                path, data, format_name=FORMAT, max_version=FORMAT_VERSION, required=("t",) + REQUIRED,
                fields=JOINT_FIELDS)
        metadata = metadata_of(path, meta_text, "metadata_json")
        return checked_build(path, lambda: cls(t=t, period_boundaries=boundaries, joint_names=joint_names,
                                          metadata=metadata, extras=extras, **kwargs))

    # -- CSV ---------------------------------------------------------------------------------
    def save_csv(self, path) -> Path:
        """Write a CSV: two ``#`` lines (format, metadata JSON) then ``t,q_1,..`` columns."""
        path = Path(path)
        cols = self.columns()
        header = ["t"] + [f"{name}_{j + 1}" for name in cols for j in range(self.n_dof)]
        table = np.column_stack([self.t] + list(cols.values()))
        meta = {"metadata": to_jsonable(self.metadata), "joint_names": self.joint_names,
                "period_boundaries": None if self.period_boundaries is None else self.period_boundaries.tolist(),
                "extras": list(self.extras)}
        with atomic_write(path, "w", newline="") as fh:
            fh.write(f"# {FORMAT} v{FORMAT_VERSION}\n")
            fh.write(f"# {json.dumps(meta)}\n")
            writer = csv.writer(fh)
            writer.writerow(header)
            for row in table:
                writer.writerow([repr(float(v)) for v in row])
        return path

    @classmethod
    def load_csv(cls, path) -> "Recording":
        """Read a file written by :meth:`save_csv`.  For other CSV logs use :func:`load_foreign_csv`."""
        path = Path(path)
        comments, header, cells = _read_table(path, delimiter=",", comment="#")
        if not comments or not comments[0].startswith(FORMAT):
            raise RecordingError(f"{path} does not start with '# {FORMAT} v{FORMAT_VERSION}'; "
                                 "for a controller log use load_foreign_csv(path, mapping)")
        table = cells.numeric(range(len(header)))
        meta = metadata_of(path, comments[1] if len(comments) > 1 else "{}", "line 2 (the metadata JSON)")
        for key, kind in (("metadata", dict), ("extras", list), ("joint_names", list), ("period_boundaries", list)):
            if meta.get(key) is not None and not isinstance(meta[key], kind):
                raise RecordingError(f"{path}: line 2 (the metadata JSON): {key!r} must be a JSON "
                                     f"{'object' if kind is dict else 'list'}, got {meta[key]!r}")
        if "t" not in header:
            raise RecordingError(f"{path} has no 't' column; columns are {header}")
        groups: dict[str, list[tuple[int, int]]] = {}
        for i, col in enumerate(header):
            if col == "t":
                continue
            base, sep, j = col.rpartition("_")
            if not sep or not j.isdigit():
                raise RecordingError(f"{path}: column {col!r} is not of the form <signal>_<joint number>")
            groups.setdefault(base, []).append((int(j), i))
        extras_names = set(meta.get("extras", []))
        fields, extras = {}, {}
        for base, members in groups.items():
            members.sort()
            if [j for j, _ in members] != list(range(1, len(members) + 1)):
                raise RecordingError(f"{path}: columns of {base!r} must be numbered 1..n, got {[j for j, _ in members]}")
            arr = table[:, [i for _, i in members]]
            if base in JOINT_FIELDS:
                fields[base] = arr
            elif base in extras_names or base.startswith("truth_"):
                extras[base] = arr
            else:
                raise RecordingError(f"{path}: unknown signal {base!r}; known: {', '.join(JOINT_FIELDS)}")
        for name in REQUIRED:
            if name not in fields:
                raise RecordingError(f"{path} lacks the columns {name}_1..{name}_n")
        _check_table_finite(path, header, table)
        return checked_build(path, lambda: cls(t=table[:, header.index("t")], period_boundaries=meta.get("period_boundaries"),
                                          joint_names=meta.get("joint_names"), metadata=meta.get("metadata") or {},
                                          extras=extras, **fields))

    @classmethod
    def load(cls, path) -> "Recording":
        """Load ``.npz`` or ``.csv`` (native format) by extension."""
        suffix = Path(path).suffix.lower()
        if suffix == ".npz":
            return cls.load_npz(path)
        if suffix == ".csv":
            return cls.load_csv(path)
        raise RecordingError(f"cannot tell the format of {path}: expected a .npz or .csv file")

    def save(self, path) -> Path:
        """Save as ``.npz`` or ``.csv`` by extension."""
        suffix = Path(path).suffix.lower()
        if suffix == ".npz":
            return self.save_npz(path)
        if suffix == ".csv":
            return self.save_csv(path)
        raise RecordingError(f"cannot tell the format of {path}: expected a .npz or .csv file")

    def __repr__(self) -> str:
        have = ", ".join(self.columns())
        return (f"<Recording {self.n_samples} samples x {self.n_dof} joints at {self.sample_rate:.6g} Hz, "
                f"{self.n_periods} periods; {have}>")


# -- CSV reading ---------------------------------------------------------------------------------
def _read_table(path: Path, *, delimiter: str | None, comment: str | None, skip_rows: int = 0):
    """Parse a CSV into (comment lines, header, float table), naming the line of any problem."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise RecordingError(f"{path} is not a text (UTF-8) CSV file (a binary or corrupted file?): {exc}") from exc
    if "\x00" in text:
        raise RecordingError(f"{path} holds NUL bytes: not a CSV text file (corrupted, or a binary file renamed?)")
    lines = text.splitlines()
    comments, body = [], []
    for lineno, line in enumerate(lines, start=1):
        if lineno <= skip_rows:
            continue
        stripped = line.strip()
        if not stripped:
            continue
        if comment and stripped.startswith(comment):
            comments.append(stripped[len(comment):].strip())
            continue
        body.append((lineno, line))
    if not body:
        raise RecordingError(f"{path} holds no header line")
    if delimiter is None:
        try:
            delimiter = csv.Sniffer().sniff(body[0][1], delimiters=",;\t").delimiter
        except csv.Error:
            delimiter = ","
    rows = list(csv.reader([line for _, line in body], delimiter=delimiter))
    header = [h.strip() for h in rows[0]]
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise RecordingError(f"{path}: duplicate column name(s) {dup} in the header (line {body[0][0]})")
    width = len(header)
    data, lines = rows[1:], [lineno for lineno, _ in body[1:]]
    for r, (row, lineno) in enumerate(zip(data, lines)):
        if len(row) != width:
            raise RecordingError(f"{path}: data row {r} (line {lineno}) has {len(row)} columns, the header has {width} "
                                 f"({', '.join(header)})")
    if len(data) < 2:
        raise RecordingError(f"{path} holds {len(data)} data row(s); a recording needs at least 2")
    return comments, header, _Cells(path, header, data, lines)


class _Cells:
    """The string cells of a CSV; columns become floats only when asked for (a log may hold text columns)."""

    def __init__(self, path, header, rows, lines):
        self.path, self.header, self.rows, self.lines = path, header, rows, lines

    def numeric(self, columns) -> np.ndarray:
        """Float array of shape (rows, len(columns)); empty cells become NaN; text is an error naming the cell."""
        columns = list(columns)
        try:  # fast path: numpy parses the strings; any odd cell sends us to the careful loop below
            return np.array([[row[c] for c in columns] for row in self.rows], dtype=str).astype(float)
        except ValueError:
            pass
        out = np.empty((len(self.rows), len(columns)))
        for c_out, c in enumerate(columns):
            for r, row in enumerate(self.rows):
                cell = row[c].strip()
                try:
                    out[r, c_out] = float(cell) if cell else math.nan
                except ValueError:
                    raise RecordingError(f"{self.path}: column {self.header[c]!r} holds {cell!r} at data row {r} "
                                         f"(line {self.lines[r]}); expected a number") from None
        return out


def _check_table_finite(path, header, table) -> None:
    finite = np.isfinite(table)
    if finite.all():
        return
    row, col = (int(i) for i in np.argwhere(~finite)[0])
    bad_rows = np.flatnonzero(~finite.all(axis=1))
    shown = ", ".join(str(r) for r in bad_rows[:10]) + (" ..." if bad_rows.size > 10 else "")
    raise NonFiniteError(f"{path}: column {header[col]!r} is empty or NaN at data row {row}; "
                         f"{bad_rows.size} row(s) hold NaN/inf: {shown}")


# -- foreign logs: dynid_env.experiment.log_import, re-exported here (lazily: that module imports this one)
def __getattr__(name):
    if name in ("load_foreign_csv", "UNITS"):
        from dynid_env.experiment import log_import

        return getattr(log_import, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
