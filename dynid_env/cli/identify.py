"""``dynid identify``: recordings -> identified parameters (result JSON with covariance, relative std, processing)."""

from __future__ import annotations

__all__ = ["register", "run", "add_processing_arguments", "settings_from_args", "recorded_robot", "parse_options"]

import argparse
import json
from pathlib import Path

from dynid_env import paper_setup
from dynid_env.cli._common import (add_noise_options, add_output_option, add_robot_options, limit_overrides,
                                   noise_variances, robot_options)
from dynid_env.cli._log_options import add_log_options


def parse_options(items) -> dict:
    """``["key=value", ...]`` -> dict; values are parsed as JSON when possible (numbers, lists, true/false)."""
    from dynid_env.errors import InputError

    out = {}
    for item in items or []:
        if "=" not in item:
            raise InputError(f"expected --option KEY=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def add_processing_arguments(p) -> None:
    g = p.add_argument_group("processing")
    g.add_argument("--period", type=float, help="excitation period T in s [from the recording's period boundaries]")
    g.add_argument("--no-average", action="store_true", help="do not average the periods")
    g.add_argument("--skip-periods", type=int, default=1, help="periods dropped at the start (transient) [1]")
    g.add_argument("--cutoff", type=float, default=paper_setup.CUTOFF_HZ,
                   help=f"Butterworth cut-off in Hz; 0 disables the filter [{paper_setup.CUTOFF_HZ:g}]")
    g.add_argument("--order", type=int, default=2, help="Butterworth order [2]")
    g.add_argument("--no-filter-torque", action="store_true", help="filter the position only")
    g.add_argument("--no-parallel-filter", action="store_true",
                   help="do not give the regressor columns the torque's low-pass (biases Coulomb terms)")
    g.add_argument("--derivative", choices=("auto", "reference", "numerical", "fft", "measured"), default="auto",
                   help="velocity/acceleration source: the reference trajectory's, numerical derivatives of the "
                        "filtered position, FFT of the averaged period, or the measured dq and its derivative; "
                        "auto = reference if the recordings have one, else measured if they have dq, else "
                        "numerical [auto]")
    g.add_argument("--savgol-window", type=int, help="Savitzky-Golay window for --derivative numerical")
    g.add_argument("--decimate", type=int, default=1, help="keep every n-th sample after filtering [1]")


def settings_from_args(args, average: bool | None = None, derivative: str | None = None):
    """The :class:`ProcessingSettings` the options say; ``average``/``derivative`` as resolved for
    the recordings (:func:`dynid_env.cli._log_options.auto_processing`), else from the options."""
    from dynid_env.processing.pipeline import ProcessingSettings

    average = (not args.no_average) if average is None else average
    derivative = derivative or ("reference" if args.derivative == "auto" else args.derivative)
    return ProcessingSettings(period=args.period, average=average, skip_periods=args.skip_periods if average else 0,
                              filter_order=args.order, cutoff_hz=args.cutoff or None, derivative=derivative,
                              filter_torque=not args.no_filter_torque, filter_regressor=not args.no_parallel_filter,
                              savgol_window=args.savgol_window, decimate=args.decimate,
                              trim=getattr(args, "trim", None))


def register(sub) -> None:
    p = sub.add_parser(
        "identify",
        help="identify base parameters from recordings (WLS/MLE, OLS, constrained WLS, RLS, EKF)",
        description="Process one or more recordings (period averaging, zero-phase Butterworth, derivatives), "
                    "stack the regressor and estimate the parameters with an estimator plugin. Writes a result "
                    "JSON (estimates, covariance, relative std, processing settings) and torque plots.",
    )
    p.add_argument("recordings", nargs="+", help="recording files (.npz or .csv, see docs/data-format.md)")
    add_robot_options(p, default_help="the robot the recordings name in their metadata, else planar2", limits=True)
    p.add_argument("--model", choices=("auto", "paper", "base", "standard"), default="auto",
                   help="parameter set: the paper's 9 (planar2 only), numerical base parameters, standard; "
                        "'auto' = paper for planar2, base otherwise [auto]")
    p.add_argument("--estimator", default="wls", help="estimator plugin name (see `dynid plugins`) [wls]")
    p.add_argument("--option", action="append", metavar="KEY=VALUE", help="estimator hyperparameter (repeatable)")
    noise = add_noise_options(p, default_help="of one raw sample, before averaging; not given: the "
                                              "estimator's own estimate from the residuals", old=("--sigma", "--sigma2"))
    noise.add_argument("--noise-from", metavar="RECORDING",
                       help="estimate the variances by an LS fit on this (random-trajectory) recording (paper 4.2)")
    add_processing_arguments(p)
    add_log_options(p)
    add_output_option(p, "result.json", "result JSON path [result.json]")
    p.add_argument("--plots", metavar="DIR", help="write fit.png (and noise.png with --noise-from) here")
    p.add_argument("--json", action="store_true", help="print the result JSON instead of a table")
    p.add_argument("--no-consistency", dest="consistency", action="store_false",
                   help="skip the physical-consistency report (an SDP solve; needs the 'sdp' extra)")
    p.set_defaults(func=run)


def consistency_lines(result, model) -> tuple[list[str], dict]:
    """The physical-consistency report of ``result`` (docs/physical-consistency.md), as printed
    lines and a JSON-ready summary; a model without link structure or a missing solver is a note."""
    from dynid_env.errors import DynIdError
    from dynid_env.model.consistency import check_result, format_consistency_report

    try:
        checked = check_result(result, model)
    except (DynIdError, ImportError) as exc:
        return [f"physical consistency: not checked ({exc})"], {"checked": False, "reason": str(exc)}
    rep = checked.report
    summary = {"checked": True, "consistent": bool(rep.consistent), "realisable": bool(checked.realisable),
               "max_mismatch_std": float(checked.max_mismatch_std), "method": rep.method,
               "inconsistent_links": [k.name for k in rep.links if not k.consistent]}
    return format_consistency_report(checked).splitlines(), summary


def recorded_robot(recordings) -> tuple[str, str | None] | None:
    """``(robot, tip_link)`` the recordings' metadata names (``dynid collect`` writes them), if they agree."""
    from dynid_env.errors import InputError

    found = {(r.metadata.get("robot"), r.metadata.get("tip_link")) for r in recordings
             if isinstance(r.metadata, dict) and r.metadata.get("robot")}
    if len(found) > 1:
        raise InputError(f"the recordings come from different robots {sorted(name for name, _ in found)}; "
                         "pass --robot")
    return found.pop() if found else None


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from dynid_env.identification.identify import default_model_kind, identify, resolve_model
    from dynid_env.validation.torque_validation import plot_torques, validate_model
    from dynid_env.identification.noise import characterise_noise, plot_noise
    from dynid_env.processing.pipeline import process_recording
    from dynid_env.experiment.recording import Recording
    from dynid_env.cli._log_options import auto_processing, choose_windows, describe_trim

    from dynid_env.files import check_writable

    check_writable(args.out, what="-o/--out")  # before any computation (issue 14 §2)
    if args.plots:
        check_writable(args.plots, what="--plots", folder=True)
    recs = [Recording.load(path) for path in args.recordings]
    average, derivative, notes = auto_processing(args, recs)
    settings = settings_from_args(args, average, derivative)
    recorded = recorded_robot(recs) if not args.robot else None
    robot = args.robot or (recorded[0] if recorded else paper_setup.ROBOT)
    tip_link = args.tip_link or (recorded[1] if recorded else None)
    # what the recordings say the chain's end was made of (dynid collect records it), unless given
    end = robot_options(args, {k: recs[0].metadata.get(k) for k in ("beyond_tip", "payload")}
                        if recorded and isinstance(recs[0].metadata, dict) else None)
    kind = args.model if args.model != "auto" else default_model_kind(robot)
    if args.model == "auto" and kind == "paper" and "offset" in args.friction:
        kind = "base"  # the paper's 9 parameters have no offset term
    model = resolve_model(robot, kind, tip_link=tip_link, friction=args.friction, limits=limit_overrides(args),
                          beyond_tip=end["beyond_tip"], payload=end["payload"])
    sigma2 = noise_variances(args, model.n_dof, robot=robot)
    sigma2 = None if sigma2 is None else np.array(sigma2)
    nc = None
    if args.noise_from:
        nc = characterise_noise(Recording.load(args.noise_from), model)
        sigma2 = nc.sigma2
    processed = [process_recording(r, settings) for r in recs]  # each recording whole, once
    train, test = (None, None) if average else choose_windows(args, [p.span for p in processed])
    result = identify(processed, model, settings, args.estimator, sigma2=sigma2,
                      estimator_options=parse_options(args.option), window=train, covariance=args.cov,
                      bandwidth=args.bandwidth)
    if "windows" in result.extras:
        result.extras["windows"].update(train=None if train is None else list(train),
                                        test=None if test is None else list(test),
                                        recordings=[str(Path(r).resolve()) for r in args.recordings])
    if nc is not None:
        result.extras["noise_characterisation"] = nc.to_dict()
    truth_note = simulated_truth(result, model, recs)
    consistency = consistency_lines(result, model) if args.consistency else None
    if consistency is not None:
        result.extras["consistency"] = consistency[1]
    path = result.save_json(args.out)
    if args.plots:
        out = Path(args.plots)
        fit = validate_model(model, result.theta, processed[0], window=train)
        plot_torques(fit, out / "fit.png", title=f"{result.estimator} fit on {Path(args.recordings[0]).name}")
        if nc is not None:
            plot_noise(nc, out / "noise.png")
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
        return 0
    for note in notes:
        print(note)
    terms = result.model.get("friction")  # recorded only when it is not the default viscous,coulomb
    print(f"{result.estimator} on {len(recs)} recording(s) of {robot} ({kind} parameters"
          f"{', friction ' + ','.join(terms) if terms else ''}), {result.n_samples} samples "
          f"({f'{result.n_periods} period(s) averaged' if settings.average else 'not averaged'}); residual variances "
          f"{np.round(result.sigma2, 5).tolist()}")
    if "windows" in result.extras:
        w = result.extras["windows"]
        fs = settings.decimate / float(np.mean(np.diff(processed[0].t)))  # the rate the filter ran at
        print(describe_trim(settings, fs, w["trimmed"]))
        spans = "; ".join(f"[{a:.6g}, {b:.6g}) s" for a, b in w["spans"])
        print(f"fitted on {spans}" + ("" if test is None else
              f"; held out [{'' if test[0] is None else f'{test[0]:.6g}'}, "
              f"{'' if test[1] is None else f'{test[1]:.6g}'}) s: `dynid validate {args.out} {args.recordings[0]}` "
              "uses it"))
    if args.cov == "estimator" and not settings.average and settings.cutoff_hz is not None:
        print("note: the residuals of a low-passed log that is not averaged are correlated, so the std below "
              "assumes too many independent samples; --cov robust gives honest ones (docs/real-log.md)")
    if args.cov == "robust":
        print(f"covariance: autocorrelation-robust (Newey-West, bandwidth {result.extras['covariance']['bandwidth_s']:g} s)")
    if "tau_period_spread" in result.extras:
        print(f"per-period spread (std over periods): torque {np.round(result.extras['tau_period_spread'], 4).tolist()} "
              f"N m, position {np.format_float_scientific(max(result.extras['q_period_spread']), 2)} rad (max)")
    # the model's own values are the truth only for data the model's simulation produced
    simulated = all(r.metadata.get("deterministic") is True or r.metadata.get("source") == "model" for r in recs)
    print(result.table("truth" if simulated else "URDF"))
    if truth_note:
        print(truth_note)
    if consistency is not None:
        print("\n".join(consistency[0]))
    print(f"wrote {path}")
    return 0


def simulated_truth(result, model, recs) -> str | None:
    """Make ``result.truth`` the arm PyBullet simulated when that is not the URDF's: PyBullet gives a link
    whose inertia tensor breaks the triangle inequality a zero central inertia on load (pybullet_data's
    xarm6: link2, link3), so the URDF's values are not the truth of such a simulation.  Only for
    recordings that all come from the ``pybullet`` backend; returns the note to print, or None."""
    if result.truth is None or not recs or not all(r.metadata.get("backend") == "pybullet" for r in recs):
        return None
    standard, from_standard = getattr(model, "model", None), getattr(model, "from_standard", None)
    if standard is None or from_standard is None:
        return None  # the paper's model of planar2, whose links are consistent
    from dynid_env.backends.bullet.reference import like_pybullet_theta

    rigid, zeroed = like_pybullet_theta(standard)
    if not zeroed:
        return None
    theta = standard.theta.copy()
    cols = standard.inertial_columns()
    theta[cols] = rigid[cols]  # friction and actuator terms as the model's: the backend simulates those
    result.truth = from_standard(theta)
    result.extras["truth"] = {"simulated_zero_inertia": list(zeroed)}
    return (f"note: the truth is the arm PyBullet simulated: {', '.join(zeroed)} with a zero inertia about the "
            "centre of mass (the URDF's tensor breaks the triangle inequality, which PyBullet replaces on load)")
