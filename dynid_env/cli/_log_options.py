"""Options of ``dynid identify`` / ``dynid validate`` for logs that are not periodic experiments:
time windows of one recording (``--train``, ``--test``, ``--holdout``, ``--trim``), the friction
model (``--friction``), the covariance (``--cov``), and processing defaults read from the
recordings (``--derivative auto``).  A helper module (its name starts with ``_``), not a command.
"""

from __future__ import annotations

from pathlib import Path

from dynid_env.errors import InputError

__all__ = ["add_log_options", "auto_processing", "choose_windows", "describe_trim", "same_file"]


def add_log_options(p) -> None:
    """Add the window, friction and covariance options to the ``identify`` parser."""
    g = p.add_argument_group("windows of one recording (the log is processed whole once, then sliced)")
    g.add_argument("--train", metavar="START:END", help="fit on this time window (s; either side may be empty)")
    g.add_argument("--test", metavar="START:END",
                   help="held-out window, recorded in the result for `dynid validate` (must not overlap --train)")
    g.add_argument("--holdout", type=float, metavar="FRACTION",
                   help="hold out the last FRACTION of the (trimmed) recording; fit on the rest")
    g.add_argument("--trim", type=float, metavar="SECONDS",
                   help="seconds dropped at each end of a non-averaged recording [the Butterworth's settling time "
                        "plus the derivative stencil, computed from the filter]")
    m = p.add_argument_group("model and uncertainty")
    m.add_argument("--friction", default="viscous,coulomb", metavar="TERMS",
                   help="friction terms per joint: viscous,coulomb[,offset] (offset: a constant Coulomb offset) "
                        "[viscous,coulomb]")
    m.add_argument("--cov", choices=("estimator", "robust"), default="estimator",
                   help="parameter covariance: the estimator's (white residuals), or robust to correlated "
                        "residuals (Newey-West; ols/wls) for filtered logs with unmodelled ripple [estimator]")
    m.add_argument("--bandwidth", type=float, metavar="SECONDS",
                   help="Bartlett bandwidth of --cov robust [0.3]")


def auto_processing(args, recs) -> tuple[bool, str, list[str]]:
    """``(average, derivative, notes)``: what ``--no-average`` / ``--derivative auto`` mean for these
    recordings.  Averaging needs periods (``--period`` or period boundaries); ``auto`` takes the
    reference derivative when every recording has ``dq_ref``/``ddq_ref``, else the measured
    velocity when every one has ``dq``, else numerical derivatives of the filtered position."""
    notes = []
    average = not args.no_average
    if average and args.period is None and any(r.period_boundaries is None for r in recs):
        average = False
        notes.append("no period boundaries and no --period: periods not averaged")
    derivative = args.derivative
    if derivative == "auto":
        if all(r.ddq_ref is not None for r in recs):
            derivative = "reference"
        elif all(r.dq is not None for r in recs):
            derivative = "measured"
            notes.append("no reference trajectory: velocities from the measured dq (--derivative measured)")
        else:
            derivative = "numerical"
            notes.append("no reference trajectory, no measured dq: derivatives of the filtered position "
                         "(--derivative numerical)")
    if (args.train or args.test or args.holdout) and average:
        raise InputError("--train/--test/--holdout slice one recording in time: use them with --no-average "
                         "(or a recording without periods)")
    return average, derivative, notes


def choose_windows(args, spans) -> tuple[tuple | None, tuple | None]:
    """``(train, test)`` windows in s from ``--train/--test/--holdout`` and the processed spans."""
    from dynid_env.processing.windows import holdout_windows, parse_window

    train, test = parse_window(args.train), parse_window(args.test)
    if args.holdout is not None:
        if train or test:
            raise InputError("give either --holdout or --train/--test, not both")
        if len(spans) != 1:
            raise InputError(f"--holdout splits one recording; {len(spans)} were given (use --train/--test)")
        train, test = holdout_windows(*spans[0], args.holdout)
    if test is not None and train is None:
        a, b = spans[0]
        if test[0] is not None and test[0] > a and (test[1] is None or test[1] >= b):
            train = (None, test[0])  # the held-out window is the tail: fit on what precedes it
        elif test[1] is not None and (test[0] is None or test[0] <= a):
            train = (test[1], None)  # ... or the head
        else:
            raise InputError(f"--test {args.test} lies inside the recording: give --train too")
    if train and test:
        lo = max(train[0] if train[0] is not None else -1e300, test[0] if test[0] is not None else -1e300)
        hi = min(train[1] if train[1] is not None else 1e300, test[1] if test[1] is not None else 1e300)
        if hi > lo:
            raise InputError(f"the training window {_fmt(train)} and the held-out window {_fmt(test)} overlap")
    return train, test


def _fmt(w) -> str:
    return "[" + ", ".join("" if x is None else f"{x:.6g}" for x in w) + ") s"


def describe_trim(settings, fs: float, trimmed: float) -> str:
    """One line: how much was trimmed at each end, and where the number comes from."""
    from dynid_env.processing.windows import settling_time

    if not trimmed:
        return "no samples trimmed at the ends"
    if settings.trim is not None:
        return f"{trimmed:.3g} s trimmed at each end (--trim)"
    parts = []
    if settings.cutoff_hz is not None and (settings.filter_position or settings.filter_torque):
        parts.append(f"Butterworth order {settings.filter_order} at {settings.cutoff_hz:g} Hz settles in "
                     f"{settling_time(fs, settings.cutoff_hz, settings.filter_order):.3g} s (step response within 0.1 %)")
    if settings.derivative in ("numerical", "measured"):
        parts.append("plus the derivative stencil")
    return f"{trimmed:.3g} s trimmed at each end: " + ", ".join(parts)


def same_file(a, b) -> bool:
    try:
        return Path(a).resolve() == Path(b).resolve()
    except OSError:
        return False
