"""``dynid collect``: run a designed trajectory on the simulated (or a real) arm and save the recording.

Example::

    dynid collect traj.json -o rec.npz --periods 15 --noise-var paper --seed 0

``--noise-var`` takes the torque-sensor noise variances in N^2 m^2, one per joint
(``5.0832,0.0499``) or one for all, ``off`` (default), or ``paper`` for the
paper's residual variances (planar2 only); ``--noise-std`` takes the same as
standard deviations in N m.  The robot, and so every limit the safety
supervisor enforces, is the one ``-r/--robot`` names (default planar2); the
robot a trajectory file names in its metadata (``dynid design`` records it) is
only checked against it: a mismatch stops the command before anything moves.
Every run goes through the safety supervisor (:mod:`dynid_env.experiment.safety`): the
trajectory is checked against the position, velocity, acceleration and torque
limits on a fine grid before any motion, commands are clamped to the torque
limits, and a limit breach, lost or stale data or NaN stops the arm
(``--on-stop zero`` or ``hold``).  ``--backend network --address HOST:PORT``
drives a real controller through the network bridge (docs/real-robot.md).

Progress is reported per period on stderr; the summary goes to stdout.  If the
run stops early (a backend error, a safety stop), the samples recorded so far
are still written to the output, with ``metadata["complete"] = False`` and the
reason in ``metadata["stop_reason"]``; the exit status is then 2.  The output
is checked before anything moves, and written atomically (temporary file, then
rename; if even that fails, to the system's temporary folder, named on stderr).

SIGINT (Ctrl-C, any number of times), SIGTERM and SIGHUP stop the run safely:
the supervisor commands zero torque (and DISABLE on the network bridge), the
samples so far are saved marked incomplete (``stop_reason`` "interrupted:
signal SIGTERM: ..."), and the exit status is 128 + the signal number
(130, 143, 129).
"""

from __future__ import annotations

__all__ = ["register", "run", "parse_noise", "robot_for_trajectory"]

import argparse
import math
import sys
from pathlib import Path

from dynid_env import paper_setup
from dynid_env.cli._common import (add_noise_options, add_output_option, add_robot_options, add_seed_option,
                                   limit_overrides, noise_variances, parse_noise_level, robot_options)
from dynid_env.cli._signals import SignalStop, StopOnSignal
from dynid_env.errors import DynIdError, InputError


def _floats(text: str, what: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{what} must be comma-separated numbers, got {text!r}") from None


def parse_noise(text: str, n_dof: int) -> list[float]:
    """Torque-noise standard deviations (N m) from ``--noise-std`` text: ``off``, ``paper`` or numbers
    (kept for callers of earlier releases; :func:`dynid_env.cli._common.parse_noise_level` parses)."""
    return [math.sqrt(v) for v in parse_noise_level(text, n_dof, option="--noise-std", std=True, allow_off=True)]


def register(subparsers) -> None:
    p = subparsers.add_parser("collect", help="run a trajectory on the simulated or real arm (safety-supervised) and record it",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("trajectory", help="trajectory JSON (as written by `dynid design` / FourierTrajectory.save_json)")
    add_output_option(p, None, "recording to write (.npz or .csv; required)", old_output=True)
    p.add_argument("--periods", type=int, default=1, help="number of periods to run (default 1)")
    add_robot_options(p, default_help=f"{paper_setup.ROBOT}; the safety limits come from this robot, and the robot the "
                                      "trajectory file names is only checked against it", limits=True)
    p.add_argument("--backend", default="pybullet", help="backend name (default pybullet)")
    add_noise_options(p, default_help="off", off=True, old=("--noise",))
    p.add_argument("--bias", default="0", help="torque-sensor bias (N*m), one or one per joint")
    p.add_argument("--position-noise", type=float, default=0.0, help="encoder noise std (rad)")
    p.add_argument("--encoder-counts", default="model",
                   help="motor encoder counts per revolution, 'model' (robot's, default) or 'off'")
    p.add_argument("--control-rate", type=float, default=1000.0, help="control rate in Hz (default 1000)")
    p.add_argument("--log-rate", type=float, default=100.0, help="logging rate in Hz (default 100)")
    p.add_argument("--controller", choices=("computed_torque", "pid"), default="computed_torque")
    add_seed_option(p, "sensor-noise seed")
    p.add_argument("--address", help="HOST:PORT of the robot controller, for --backend network")
    p.add_argument("--on-stop", choices=("zero", "hold"), default="zero",
                   help="what the safety supervisor does when it stops the arm (default zero torque)")
    p.add_argument("--refuse-over-torque", action="store_true",
                   help="stop instead of clamping when a command exceeds the torque limits")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def run(args) -> int:
    from dynid_env.backends import get_backend_class
    from dynid_env.experiment.controllers import PID, ComputedTorque
    from dynid_env.experiment.safety import SafetySupervisor
    from dynid_env.experiment.supervised_run import run_supervised, stop_summary
    from dynid_env.files import check_writable
    from dynid_env.trajectory.fourier import FourierTrajectory, load_json_record

    if args.out is None:
        raise InputError("-o/--out: expected the recording to write (a .npz or .csv file name), got nothing")
    if args.out.rsplit(".", 1)[-1].lower() not in ("npz", "csv"):
        raise InputError(f"-o/--out: expected a .npz or .csv file name, got {args.out!r}")
    out = check_writable(args.out, what="-o/--out")  # before anything moves (issue 14 §2)
    record = load_json_record(args.trajectory)
    trajectory = FourierTrajectory.from_dict(record)
    robot, model = robot_for_trajectory(args, record.get("metadata") or {}, args.trajectory)
    if trajectory.n_dof != model.n_dof:
        raise InputError(f"{args.trajectory} has {trajectory.n_dof} joints, robot {robot!r} has {model.n_dof}")
    if not args.control_rate > 0:
        raise InputError(f"--control-rate must be > 0 Hz, got {args.control_rate}")
    bias = _floats(args.bias, "--bias")
    counts = {"model": "model", "off": None}.get(args.encoder_counts)
    if counts is None and args.encoder_counts != "off":
        counts = _floats(args.encoder_counts, "--encoder-counts")[0]
    variances = noise_variances(args, model.n_dof, allow_off=True, robot=robot) or (0.0,) * model.n_dof
    noise_text = args.noise_std if args.noise_std is not None else args.noise_var or "off"
    if args.backend == "network":
        if not args.address:
            raise InputError("--backend network needs --address HOST:PORT of the robot controller")
        options = dict(model=model, address=args.address)
    else:
        if args.address:
            raise InputError("--address applies to --backend network only")
        options = dict(model=model, control_dt=1.0 / args.control_rate,
                       torque_noise_std=[math.sqrt(v) for v in variances],
                       torque_bias=bias[0] if len(bias) == 1 else bias, position_noise_std=args.position_noise,
                       encoder_counts=counts)
    backend_class = get_backend_class(args.backend)

    def progress(done: int, total: int) -> None:
        if not args.quiet:
            print(f"dynid collect: period {done}/{total} done ({done * trajectory.period:g} s simulated)",
                  file=sys.stderr, flush=True)

    rec = None
    with SignalStop() as signals:
        backend = backend_class(**options)
        try:
            # The supervisor is made here, not by run_supervised, so that a signal can use its public
            # stop path (emergency_stop: zero torque, then DISABLE) between two control steps.
            supervisor = SafetySupervisor(backend, model=model, on_stop=args.on_stop,
                                          on_torque_limit="refuse" if args.refuse_over_torque else "clamp")
            inner = PID(feedforward=model) if args.controller == "pid" else ComputedTorque(model)
            controller = StopOnSignal(inner, supervisor, signals)
            if signals.signum is None:
                rec = run_supervised(supervisor, trajectory, model=model, periods=args.periods,
                                     controller=controller, log_rate=args.log_rate, seed=args.seed,
                                     progress=progress,
                                     metadata={"trajectory_file": args.trajectory, "noise": noise_text})
        except DynIdError as exc:
            partial = getattr(exc, "partial_recording", None)
            exc.saved_path = None
            if partial is not None:
                try:
                    exc.saved_path = _save(partial, out)
                except DynIdError as save_exc:
                    exc.add_note(str(save_exc))
                    print(f"dynid collect: {save_exc}", file=sys.stderr)
            if signals.signum is not None:
                print(f"dynid collect: {stop_summary(exc)}", file=sys.stderr)
                return 128 + signals.signum
            if exc.saved_path is not None:
                # nothing recorded is lost: the partial recording is saved, marked incomplete
                print(f"dynid collect: stopped; saved the partial recording ({partial.n_samples} "
                      f"samples, marked incomplete) to {exc.saved_path}", file=sys.stderr)
            raise
        finally:
            backend.close()
        if rec is None:
            print(f"dynid collect: {signals.name} before any motion; nothing was run or recorded", file=sys.stderr)
            return 128 + signals.signum
        saved = _save(rec, out)
        print(f"wrote {saved}: {rec.n_samples} samples x {rec.n_dof} joints, {rec.n_periods} periods "
              f"at {rec.sample_rate:g} Hz")
        if rec.q_ref is not None:
            from dynid_env.experiment.tracking import tracking_report

            std = [math.sqrt(v) for v in variances] if variances else None
            for line in tracking_report(rec, model, noise_std=std).lines(rec.joint_names):
                print(line)
        if saved != out:
            print(f"dynid collect: error: -o/--out {str(out)!r} could not be written; the recording is in {saved}",
                  file=sys.stderr)
            return 2
        if signals.signum is not None:
            print(f"dynid collect: {signals.name} after the last step; the recording is complete", file=sys.stderr)
            return 128 + signals.signum
    return 0


def robot_for_trajectory(args, designed_for: dict, trajectory_file) -> tuple[str, object]:
    """``(robot reference, model)`` of the run: the robot named by ``-r/--robot`` (default planar2).

    The robot a trajectory file names in its metadata is only *checked* against it (a mismatch is an
    error naming both): the safety supervisor's limits come from the command line, never from a
    file that anyone may have edited.
    """
    from dynid_env.model.robots import canonical_robot, load_robot, robot_reference

    model = load_robot(args.robot or paper_setup.ROBOT, **robot_options(args), limits=limit_overrides(args))
    robot = robot_reference(model)
    named = designed_for.get("robot")
    if named is not None:
        named_ref = canonical_robot(str(named))
        named_tip = designed_for.get("tip_link")
        if named_ref != robot or (named_tip is not None and named_tip != model.tip_link):
            given = (f"-r/--robot {args.robot!r}" if args.robot else f"the default robot {paper_setup.ROBOT!r} "
                     "(no -r/--robot given)")
            tips = f" (tip link {named_tip!r} vs {model.tip_link!r})" if named_tip != model.tip_link else ""
            raise InputError(f"{trajectory_file} was designed for robot {named_ref!r}, but this run is on {robot!r} "
                             f"from {given}{tips}; the safety limits come from -r/--robot only: give -r/--robot "
                             f"{named_ref!r} (and --tip-link) if that is the arm, or design a trajectory for it")
    return robot, model


def _save(rec, out: Path) -> Path:
    """Write ``rec`` to ``out`` atomically (temporary file, then rename); if that fails (a full disk,
    a folder removed meanwhile), to a file in the system's temporary folder.  Returns where it went."""
    import os
    import tempfile

    def write(path: Path) -> Path:
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.part{path.suffix}")
        try:
            rec.save(tmp)
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()
        return path

    try:
        return write(out)
    except OSError as first:
        fallback = Path(tempfile.gettempdir()) / f"dynid-collect-{os.getpid()}{out.suffix}"
        try:
            return write(fallback)
        except OSError as second:
            raise InputError(f"-o/--out: could not write the recording to {str(out)!r} ({first}) nor to "
                             f"{str(fallback)!r} ({second}); nothing was saved") from first
