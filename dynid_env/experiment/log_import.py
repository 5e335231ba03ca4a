r"""Foreign controller logs -> :class:`~dynid_env.experiment.recording.Recording`, through a column mapping.

:func:`load_foreign_csv` reads any controller's CSV given a mapping (TOML, JSON
or a dict; schema in ``docs/data-format.md``): columns, units, per-joint scales,
and for real loggers the timing fixes below.  :func:`check_units` compares the
result with a robot's limits and names the joint and the likely unit mistake.

Timing of real logs (the mapping's ``[resample]`` section)
-----------------------------------------------------------
Loggers repeat *stale* rows (the same values again under a new time stamp) and
skip ticks, so the time steps of a nominal 1 kHz log range from 0.7 to 9 ms.
With ``[resample]`` the import

1. finds, per signal group (``[q]``, ``[dq]``, ``[tau]``, ...), the rows whose
   values repeat the previous row exactly and drops them from that group (a
   repeated value belongs to the earlier time stamp).  Rows where *every*
   group repeats are reported as stale rows (count and longest run);
2. checks the steps between the remaining rows against ``sampling_tolerance``
   (a larger step is a gap, an error naming the rows);
3. adds each group's ``shift`` (s) to its time stamps: the value in the row
   stamped ``t`` was measured at ``t + shift`` (a torque logged 4 ms late has
   ``shift = -0.004``);
4. interpolates every group at the uniform times ``t0 + k / rate`` inside the
   span all groups cover, with ``method = "pchip"`` (default: piecewise cubic
   Hermite, monotone between samples, so it never overshoots the data) or
   ``"linear"``.

The effect on the signal: between two samples ``h`` apart, linear
interpolation of a sinusoid of frequency ``f`` is low by at most
:math:`(2\pi f h)^2 / 8` of its amplitude (0.012 % at 5 Hz across 1 ms,
0.95 % across an 8.8 ms skip); PCHIP is closer where the signal is smooth.
Interpolation also averages neighbouring noise samples: white sensor noise
comes out up to 2x lower in variance (midway between samples, linear) and
correlated over one step, a mild low-pass far above the 5 Hz band the
identification keeps.
"""

from __future__ import annotations

import difflib
import json
import math
import os
from pathlib import Path

import numpy as np

from dynid_env.errors import RecordingError
from dynid_env.experiment.recording import Recording, _check_table_finite, _read_table
from dynid_env.json_safe import to_jsonable

__all__ = ["load_foreign_csv", "load_mapping", "check_units", "describe_import", "resample_uniform", "UNITS", "RESAMPLE_METHODS"]

#: unit name -> factor to SI (rad, rad/s, N*m, s), per quantity; "counts" needs counts_per_rev
UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9, "min": 60.0},
    "angle": {"rad": 1.0, "mrad": 1e-3, "deg": math.pi / 180.0, "rev": 2.0 * math.pi},
    "angular_velocity": {"rad/s": 1.0, "mrad/s": 1e-3, "deg/s": math.pi / 180.0, "rpm": 2.0 * math.pi / 60.0,
                         "rev/s": 2.0 * math.pi},
    "torque": {"N*m": 1.0, "Nm": 1.0, "N.m": 1.0, "N·m": 1.0, "mN*m": 1e-3, "mNm": 1e-3, "N*mm": 1e-3,
               "Nmm": 1e-3, "kN*m": 1e3, "kNm": 1e3},
    "angular_acceleration": {"rad/s^2": 1.0, "rad/s2": 1.0, "deg/s^2": math.pi / 180.0, "deg/s2": math.pi / 180.0},
}
#: mapping section -> (Recording field, quantity)
_SECTIONS = {
    "q": ("q", "angle"),
    "dq": ("dq", "angular_velocity"),
    "tau": ("tau_measured", "torque"),
    "tau_measured": ("tau_measured", "torque"),
    "tau_commanded": ("tau_commanded", "torque"),
    "q_ref": ("q_ref", "angle"),
    "dq_ref": ("dq_ref", "angular_velocity"),
    "ddq_ref": ("ddq_ref", "angular_acceleration"),
}
_TOP_KEYS = {"delimiter", "skip_rows", "comment", "counts_per_rev", "period", "time", "metadata", "joint_names",
             "sampling_tolerance", "resample", "check_limits"}
_SECTION_KEYS = {"column", "columns", "unit", "scale", "shift"}
RESAMPLE_METHODS = ("pchip", "linear")
_RESAMPLE_KEYS = {"rate", "method", "stale"}


def load_mapping(mapping) -> dict:
    """A column mapping as a dict: a dict passes, a ``.toml`` / ``.json`` file is read."""
    if isinstance(mapping, dict):
        return mapping
    path = Path(os.fspath(mapping))
    try:
        if path.suffix.lower() == ".toml":
            import tomllib

            with open(path, "rb") as fh:
                return tomllib.load(fh)
        if path.suffix.lower() == ".json":
            return json.loads(path.read_text())
    except (OSError, ValueError) as exc:  # tomllib.TOMLDecodeError and JSONDecodeError are ValueErrors
        raise RecordingError(f"cannot read the column mapping {path}: {exc}") from exc
    raise RecordingError(f"column mapping {path} must be a .toml or .json file (or a dict)")


def _hint(word, choices) -> str:
    close = difflib.get_close_matches(str(word), list(choices), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def _unit_factor(section: str, spec: dict, quantity: str, counts_per_rev) -> float:
    unit = spec.get("unit", "s" if quantity == "time" else next(iter(UNITS[quantity])))
    if unit == "counts" and quantity == "angle":
        if counts_per_rev is None:
            raise RecordingError(f"mapping [{section}] uses unit 'counts' but gives no counts_per_rev "
                                 "(joint-side counts per revolution)")
        return 2.0 * math.pi / float(counts_per_rev)
    table = UNITS[quantity]
    if unit not in table:
        known = list(table) + (["counts"] if quantity == "angle" else [])
        raise RecordingError(f"mapping [{section}] has unknown {quantity.replace('_', ' ')} unit {unit!r}"
                             f"{_hint(unit, table)} (known: {', '.join(known)})")
    return table[unit]


def _columns(section: str, spec: dict, header: list[str], n: int | None) -> list[int]:
    names = spec.get("columns")
    if names is None and "column" in spec:
        names = [spec["column"]]
    if not isinstance(names, list) or not names or not all(isinstance(c, str) for c in names):
        raise RecordingError(f"mapping [{section}] needs columns = [\"name\", ...] (one per joint), got {names!r}")
    if n is not None and len(names) != n:
        raise RecordingError(f"mapping [{section}] lists {len(names)} columns, but [q] lists {n} (one per joint)")
    out = []
    for name in names:
        if name not in header:
            raise RecordingError(f"mapping [{section}] names column {name!r}, which the log does not have"
                                 f"{_hint(name, header)} (columns: {', '.join(header)})")
        out.append(header.index(name))
    return out


def _check_mapping_keys(spec: dict) -> None:
    unknown = sorted(set(spec) - _TOP_KEYS - set(_SECTIONS))
    if unknown:
        raise RecordingError(f"mapping has unknown key(s) {unknown}{_hint(unknown[0], _TOP_KEYS | set(_SECTIONS))}; "
                             f"known: {', '.join(sorted(_TOP_KEYS | set(_SECTIONS)))}")
    for section in ("time",) + tuple(_SECTIONS):
        sec = spec.get(section)
        if sec is None:
            continue
        if not isinstance(sec, dict):
            raise RecordingError(f"mapping [{section}] must be a table with columns/unit, got {sec!r}")
        bad = sorted(set(sec) - _SECTION_KEYS)
        if bad:
            raise RecordingError(f"mapping [{section}] has unknown key(s) {bad}{_hint(bad[0], _SECTION_KEYS)}; "
                                 f"known: {', '.join(sorted(_SECTION_KEYS))}")
    res = spec.get("resample")
    if res is not None:
        if not isinstance(res, dict):
            raise RecordingError(f"mapping [resample] must be a table (rate, method, stale), got {res!r}")
        bad = sorted(set(res) - _RESAMPLE_KEYS)
        if bad:
            raise RecordingError(f"mapping [resample] has unknown key(s) {bad}{_hint(bad[0], _RESAMPLE_KEYS)}; "
                                 f"known: {', '.join(sorted(_RESAMPLE_KEYS))}")
        if res.get("method", "pchip") not in RESAMPLE_METHODS:
            raise RecordingError(f"mapping [resample] method must be one of {RESAMPLE_METHODS}, "
                                 f"got {res.get('method')!r}")
        if res.get("stale", "drop") not in ("drop", "keep"):
            raise RecordingError(f"mapping [resample] stale must be 'drop' or 'keep', got {res.get('stale')!r}")
        if "rate" in res and not (isinstance(res["rate"], (int, float)) and res["rate"] > 0):
            raise RecordingError(f"mapping [resample] rate must be a positive number (Hz), got {res['rate']!r}")


def resample_uniform(t, x, t_new, method: str = "pchip") -> np.ndarray:
    """Interpolate ``x`` (M, n) sampled at increasing ``t`` (M,) at ``t_new`` (K,) inside ``[t[0], t[-1]]``.

    ``method="pchip"``: piecewise cubic Hermite (monotone between samples, no
    overshoot); ``"linear"``: straight lines between samples.
    """
    t, x, t_new = np.asarray(t, float), np.asarray(x, float), np.asarray(t_new, float)
    if method not in RESAMPLE_METHODS:
        raise RecordingError(f"resampling method must be one of {RESAMPLE_METHODS}, got {method!r}")
    if t_new.size and (t_new[0] < t[0] - 1e-12 or t_new[-1] > t[-1] + 1e-12):
        raise RecordingError(f"cannot resample outside the samples' span [{t[0]:g}, {t[-1]:g}] s "
                             f"(asked for [{t_new[0]:g}, {t_new[-1]:g}])")
    t_new = np.clip(t_new, t[0], t[-1])
    if method == "linear":
        return np.column_stack([np.interp(t_new, t, x[:, j]) for j in range(x.shape[1])])
    from scipy.interpolate import PchipInterpolator

    return PchipInterpolator(t, x, axis=0, extrapolate=False)(t_new)


def _runs(mask: np.ndarray) -> int:
    """Length of the longest run of True in ``mask``."""
    if not mask.any():
        return 0
    padded = np.concatenate([[0], mask.astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(padded))
    return int(np.max(edges[1::2] - edges[::2]))


def load_foreign_csv(path, mapping, *, sampling_tolerance: float | None = None, robot=None) -> Recording:
    """Turn a controller's CSV log into a :class:`Recording` using a column mapping.

    Parameters
    ----------
    path : path of the CSV log (header line required; ``#`` comment lines skipped).
    mapping : dict, or path of a ``.toml`` / ``.json`` file, with sections::

            delimiter = ","            # optional (sniffed from the header otherwise)
            skip_rows = 0              # optional: lines to drop before the header
            counts_per_rev = 327680    # only for unit = "counts" (joint-side counts)
            period = 20.0              # optional: excitation period (s) -> period_boundaries
            sampling_tolerance = 0.5   # optional: accepted time-step jitter, fraction of the step
            check_limits = true        # optional: with a robot, compare q, dq, tau with its limits
            [time]   column = "t_ms", unit = "ms"          (s, ms, us, ns, min)
            [q]      columns = ["p1", "p2"], unit = "deg"  (rad, mrad, deg, rev, counts)
            [tau]    columns = ["m1", "m2"], unit = "mN*m" (N*m, mN*m, N*mm, kN*m)
            [dq]     optional, unit rad/s, deg/s, rpm, ...
            [tau_commanded], [q_ref], [dq_ref], [ddq_ref]  optional
            [resample]  optional: rate (Hz), method ("pchip" | "linear"), stale ("drop" | "keep")
            [metadata]  optional, copied into the recording

       Every signal section takes an optional ``scale`` (a number or one per
       column) multiplied after the unit conversion, e.g. ``-1`` for a sensor
       mounted the other way round, and with ``[resample]`` a ``shift`` (s)
       added to its time stamps (see the module docstring).
    sampling_tolerance : accepted jitter of the time step, as a fraction of it
        (overrides the mapping's; default 0.5).  With ``[resample]`` it bounds
        the steps between fresh rows: ``10`` accepts 11 ms steps on a 1 kHz log.
    robot : robot name, URDF path or :class:`~dynid_env.model.robot_model.RobotModel`, optional
        Check the units against its limits (:func:`check_units`) unless the
        mapping says ``check_limits = false``.

    Returns
    -------
    Recording
        Its ``metadata["import"]`` holds the timing report: rows, stale rows
        (count, longest run, per signal), time steps, the resampling applied.

    Raises
    ------
    RecordingError
        Naming the mapping section, the column and the row: unknown column or
        unit, wrong column count on a row, non-numeric cell, non-monotonic time,
        gaps, a unit that the robot's limits contradict;
        :class:`~dynid_env.errors.NonFiniteError` for NaN/empty cells.
    """
    path = Path(path)
    spec = load_mapping(mapping)
    from dynid_env.experiment.mapping_values import check_mapping_values  # issue 14 §2: values before use

    check_mapping_values(spec, "mapping" if isinstance(mapping, dict) else f"column mapping {mapping}")
    _check_mapping_keys(spec)
    for needed in ("time", "q"):
        if needed not in spec:
            raise RecordingError(f"mapping needs a [{needed}] section")
    if "tau" not in spec and "tau_measured" not in spec:
        raise RecordingError("mapping needs a [tau] section (the measured joint torques)")
    tol = float(sampling_tolerance if sampling_tolerance is not None else spec.get("sampling_tolerance", 0.5))
    if not tol > 0:
        raise RecordingError(f"sampling_tolerance must be a positive fraction of the time step, got {tol!r}")
    _, header, cells = _read_table(path, delimiter=spec.get("delimiter"), comment=spec.get("comment", "#"),
                                   skip_rows=int(spec.get("skip_rows", 0)))
    time_spec = spec["time"]
    t_col = _columns("time", time_spec, header, None)
    if len(t_col) != 1:
        raise RecordingError(f"mapping [time] must name one column, got {len(t_col)}")
    used = [t_col[0]]
    groups: dict[str, tuple[str, list[int], np.ndarray, float]] = {}
    n = None
    for section in ("q",) + tuple(s for s in _SECTIONS if s != "q"):
        if section not in spec:
            continue
        sec = spec[section]
        field_name, quantity = _SECTIONS[section]
        cols = _columns(section, sec, header, n)
        n = len(cols) if n is None else n
        factor = _unit_factor(section, sec, quantity, spec.get("counts_per_rev"))
        scale = np.broadcast_to(np.asarray(sec.get("scale", 1.0), dtype=float), (n,))
        shift = float(sec.get("shift", 0.0))
        if shift and "resample" not in spec:
            raise RecordingError(f"mapping [{section}] has shift = {shift} s, which needs interpolation: "
                                 "add a [resample] section (rate, method)")
        groups[section] = (field_name, cols, factor * scale, shift)
        used += cols
    table = cells.numeric(used)
    _check_table_finite(path, [header[i] for i in used], table)
    t_factor = _unit_factor("time", time_spec, "time", None) * float(time_spec.get("scale", 1.0))
    t_raw = table[:, 0] * t_factor
    pos = {c: i for i, c in enumerate(used)}
    values = {s: table[:, [pos[c] for c in cols]] * factor for s, (_, cols, factor, _) in groups.items()}
    # A row repeats a group when every value of the group equals the previous row's.
    repeats = {s: np.concatenate([[False], np.all(v[1:] == v[:-1], axis=1)]) for s, v in values.items()}
    stale = np.logical_and.reduce(list(repeats.values()))
    report = {"rows": int(t_raw.size), "stale_rows": int(stale.sum()), "longest_stale_run": _runs(stale),
              "stale_per_signal": {s: int(r.sum()) for s, r in repeats.items()}}
    meta = dict(spec.get("metadata", {}))
    mapping_record = to_jsonable({k: v for k, v in spec.items() if k != "metadata"})
    where = f"{path} (time column {header[t_col[0]]!r})"
    if "resample" not in spec:
        steps = np.diff(t_raw)
        report.update(step_min=float(steps.min()), step_median=float(np.median(steps)), step_max=float(steps.max()),
                      resampled=False)
        meta.update({"source": str(path), "t0": float(t_raw[0]), "mapping": mapping_record, "import": report})
        try:
            rec = Recording(t=t_raw - t_raw[0], joint_names=spec.get("joint_names"), metadata=meta,
                            sampling_tolerance=tol, **{groups[s][0]: v for s, v in values.items()})
        except RecordingError as exc:
            hint = ""
            if "gap" in str(exc) or "irregular" in str(exc) or "increasing" in str(exc):
                hint = (f"; the log has {report['stale_rows']} stale (repeated) row(s). A jittery log can be "
                        "resampled onto a uniform grid: add a [resample] section to the mapping "
                        "(docs/data-format.md), or raise sampling_tolerance")
            raise RecordingError(f"{where}: {exc}{hint}") from None
    else:
        rec = _resampled(path, t_raw, values, repeats, stale, groups, spec, tol, where, report, meta, mapping_record)
    if "period" in spec:
        samples = float(spec["period"]) * rec.sample_rate
        if abs(samples - round(samples)) > 1e-6 * samples:
            raise RecordingError(f"period {spec['period']} s is not a whole number of samples at {rec.sample_rate:g} Hz")
        per = int(round(samples))
        rec.period_boundaries = np.arange(0, rec.n_samples // per + 1) * per
    if robot is not None and spec.get("check_limits", True):
        check_units(rec, robot)
    return rec


def _resampled(path, t_raw, values, repeats, stale, groups, spec, tol, where, report, meta, mapping_record) -> Recording:
    res = spec["resample"]
    method = res.get("method", "pchip")
    drop = res.get("stale", "drop") == "drop"
    fresh_rows = np.flatnonzero(~stale) if drop else np.arange(t_raw.size)
    t_fresh = t_raw[fresh_rows]
    steps = np.diff(t_fresh)
    back = np.flatnonzero(steps <= 0)
    if back.size:
        k = int(fresh_rows[back[0] + 1])
        raise RecordingError(f"{where}: column 't' is not strictly increasing: row {k} has t={t_raw[k]!r} after "
                             f"t={t_raw[fresh_rows[back[0]]]!r} at row {int(fresh_rows[back[0]])}")
    if steps.size < 1:
        raise RecordingError(f"{where}: fewer than 2 fresh rows; nothing to resample")
    rate = float(res["rate"]) if "rate" in res else float(f"{1.0 / np.median(steps):.3g}")
    nominal = 1.0 / rate
    off = np.flatnonzero(steps - nominal > tol * nominal)
    if off.size:
        i = int(off[np.argmax(steps[off])])
        a, b = int(fresh_rows[i]), int(fresh_rows[i + 1])
        raise RecordingError(f"{where}: column 't' has a gap between rows {a} and {b} (stale rows dropped): step "
                             f"{steps[i]:.6g} s, expected {nominal:.6g} s ({rate:g} Hz) within {tol:.0%} "
                             f"({off.size} such step(s) in all); raise sampling_tolerance in the mapping to "
                             "interpolate across them, or cut the log there")
    times, kept = {}, {}
    for s, v in values.items():
        rows = np.flatnonzero(~repeats[s]) if drop else np.arange(t_raw.size)
        times[s] = t_raw[rows] + groups[s][3]
        kept[s] = v[rows]
    start = max(tt[0] for tt in times.values())
    end = min(tt[-1] for tt in times.values())
    count = int(math.floor((end - start) * rate + 1e-9)) + 1
    if count < 2:
        raise RecordingError(f"{where}: the shifted signals overlap for {max(end - start, 0.0):.6g} s only")
    t_new = start + np.arange(count) / rate
    arrays = {groups[s][0]: resample_uniform(times[s], kept[s], t_new, method) for s in values}
    group_gap = {s: float(np.max(np.diff(tt))) for s, tt in times.items()}
    raw = np.diff(t_raw)
    report.update(step_min=float(raw.min()), step_median=float(np.median(raw)), step_max=float(raw.max()),
                  fresh_step_max=float(steps.max()), steps_over_1_5_nominal=int(np.sum(steps > 1.5 * nominal)), resampled=True, rate=rate,
                  method=method, stale=("dropped" if drop else "kept"), n_samples=count,
                  shifts={s: groups[s][3] for s in values if groups[s][3]}, longest_gap_per_signal=group_gap,
                  span=[float(start - t_raw[0]), float(end - t_raw[0])])
    meta.update({"source": str(path), "t0": float(start), "mapping": mapping_record, "import": report})
    return Recording(t=np.arange(count) / rate, joint_names=spec.get("joint_names"), metadata=meta, **arrays)


def describe_import(report: dict) -> list[str]:
    """Human-readable lines of a ``metadata["import"]`` report (for the CLI)."""
    lines = [f"{report['rows']} rows; {report['stale_rows']} stale (repeated) row(s), longest run "
             f"{report['longest_stale_run']}; time steps {1e3 * report['step_min']:.3g} to "
             f"{1e3 * report['step_max']:.3g} ms (median {1e3 * report['step_median']:.3g} ms)"]
    if report.get("resampled"):
        shifts = ", ".join(f"[{s}] {1e3 * v:+.3g} ms" for s, v in report.get("shifts", {}).items()) or "none"
        lines.append(f"longest step between fresh rows {1e3 * report['fresh_step_max']:.3g} ms; resampled "
                     f"({report['method']}, stale rows {report['stale']}) onto {report['n_samples']} uniform samples "
                     f"at {report['rate']:g} Hz; shifts: {shifts}")
    return lines


_SUGGEST = {
    "q": ("rad", {"deg": "degrees", "mrad": "milliradians"}),
    "dq": ("rad/s", {"deg/s": "degrees per second", "rpm": "revolutions per minute", "mrad/s": "mrad/s"}),
    "tau": ("N*m", {"mN*m": "mN*m", "N*mm": "N*mm"}),
}


def check_units(recording: Recording, robot, *, position_margin: float = 0.1, rate_factor: float = 1.5) -> None:
    """Compare a recording's ``q``, ``dq`` and torque with a robot's limits; an error names the joint and unit.

    ``q`` must lie within each joint's range widened by ``position_margin``
    (rad); ``|dq|`` and ``|tau|`` within ``rate_factor`` times the velocity
    and effort limits (infinite limits are not checked).  When dividing by a
    known unit factor would fit, the message suggests that unit, e.g.
    ``joint 4 ('panda_joint4'): q reaches 104 rad, range [-3.07, -0.07]; is it in degrees? set unit = 'deg' in [q]``.
    A measured ``dq`` that disagrees with the time derivative of ``q`` by a
    constant factor (a unit mix-up between the two) is an error too.
    """
    if isinstance(robot, (str, os.PathLike)):
        from dynid_env.model.robots import load_robot

        robot = load_robot(robot)
    lim = robot.limits
    if recording.n_dof != robot.n_dof:
        raise RecordingError(f"the recording has {recording.n_dof} joints, robot {getattr(robot, 'name', '')!r} "
                             f"{robot.n_dof}")
    names = robot.joint_names
    checks = [("q", recording.q, lim.lower - position_margin, lim.upper + position_margin)]
    if recording.dq is not None:
        checks.append(("dq", recording.dq, -rate_factor * lim.velocity, rate_factor * lim.velocity))
    checks.append(("tau", recording.tau_measured, -rate_factor * lim.effort, rate_factor * lim.effort))
    for section, x, lo, hi in checks:
        si, alternatives = _SUGGEST[section]
        for j in range(robot.n_dof):
            if not (np.isfinite(lo[j]) or np.isfinite(hi[j])):
                continue
            xj = x[:, j]
            over, under = xj.max() - hi[j], lo[j] - xj.min()
            if over <= 0 and under <= 0:
                continue
            worst = float(xj.max() if over >= under else xj.min())
            if section == "q":
                rng = f"range [{lim.lower[j]:.3g}, {lim.upper[j]:.3g}]"
            else:
                rng = f"limit {hi[j] / rate_factor:.3g} {si} (x{rate_factor:g} accepted)"
            table = UNITS[_SECTIONS[section][1]]
            # the mildest conversion that fits is the likeliest mistake (deg before mrad)
            fits = sorted((u for u in alternatives if lo[j] <= xj.min() * table[u] and xj.max() * table[u] <= hi[j]),
                          key=lambda u: -table[u])
            if fits:
                hint = f"is it in {alternatives[fits[0]]}? set unit = '{fits[0]}' in [{section}]"
            else:
                hint = (f"check the unit, the sign (scale) and the zero offset of [{section}], or the robot; "
                        "check_limits = false in the mapping skips this check")
            raise RecordingError(f"joint {j + 1} ({names[j]!r}): {section} reaches {worst:.4g} {si}, {rng}; {hint}")
    if recording.dq is not None and recording.n_samples > 4:
        dt = np.diff(recording.t)
        if np.ptp(dt) <= 1e-6 * dt.mean():  # the derivative below needs a uniform grid
            dq_num = np.gradient(recording.q, recording.t, axis=0)
            for j in range(robot.n_dof):
                den = float(dq_num[:, j] @ dq_num[:, j])
                if den <= 1e-12 * recording.n_samples:
                    continue
                ratio = float(recording.dq[:, j] @ dq_num[:, j]) / den
                if not 0.7 < ratio < 1.3:
                    raise RecordingError(
                        f"joint {j + 1} ({names[j]!r}): the measured dq is {ratio:.4g} times the time derivative of q "
                        f"(expected 1); [q] and [dq] units disagree (deg vs rad gives 57.3, rpm vs rad/s 9.55)")
