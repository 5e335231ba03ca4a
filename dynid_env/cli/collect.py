"""``dynid collect``: run a designed trajectory on the simulated (or a real) arm and save the recording.

Example::

    dynid collect traj.json -o rec.npz --periods 15 --noise-var paper --seed 0

``--noise-var`` takes the torque-sensor noise variances in N^2 m^2, one per joint
(``5.0832,0.0499``) or one for all, ``off`` (default), or ``paper`` for the
paper's residual variances (planar2 only); ``--noise-std`` takes the same as
standard deviations in N m.  The robot is the one the trajectory was designed
for (``dynid design`` records it) unless ``-r/--robot`` says otherwise.
Every run goes through the safety supervisor (:mod:`dynid_env.experiment.safety`): the
trajectory is checked against the position, velocity, acceleration and torque
limits on a fine grid before any motion, commands are clamped to the torque
limits, and a limit breach, lost or stale data or NaN stops the arm
(``--on-stop zero`` or ``hold``).  ``--backend network --address HOST:PORT``
drives a real controller through the network bridge (docs/real-robot.md).

Progress is reported per period on stderr; the summary goes to stdout.  If the
run stops early (a backend error, a safety stop), the samples recorded so far
are still written to the output, with ``metadata["complete"] = False`` and the
reason in ``metadata["stop_reason"]``; the exit status is then 2.
"""

from __future__ import annotations

__all__ = ["register", "run", "parse_noise"]

import argparse
import math
import sys

from dynid_env import paper_setup
from dynid_env.cli._common import (add_noise_options, add_output_option, add_robot_options, add_seed_option,
                                   noise_variances, parse_noise_level)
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
    add_robot_options(p, default_help="the robot (and tip link) the trajectory was designed for, as `dynid design` "
                                      "records it, else planar2")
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
    from dynid_env.experiment.supervised_run import run_supervised
    from dynid_env.model.robots import load_robot
    from dynid_env.trajectory.fourier import FourierTrajectory, load_json_record

    if args.out is None:
        raise InputError("-o/--out: expected the recording to write (a .npz or .csv file name), got nothing")
    if args.out.rsplit(".", 1)[-1].lower() not in ("npz", "csv"):
        raise InputError(f"-o/--out: expected a .npz or .csv file name, got {args.out!r}")
    record = load_json_record(args.trajectory)
    trajectory = FourierTrajectory.from_dict(record)
    designed_for = record.get("metadata") or {}
    robot = args.robot or designed_for.get("robot") or paper_setup.ROBOT
    tip_link = args.tip_link or (designed_for.get("tip_link") if not args.robot else None)
    model = load_robot(robot, tip_link=tip_link)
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
    backend = get_backend_class(args.backend)(**options)
    controller = PID(feedforward=model) if args.controller == "pid" else ComputedTorque(model)

    def progress(done: int, total: int) -> None:
        if not args.quiet:
            print(f"dynid collect: period {done}/{total} done ({done * trajectory.period:g} s simulated)",
                  file=sys.stderr, flush=True)

    try:
        rec = run_supervised(backend, trajectory, model=model, periods=args.periods, out_path=args.out,
                             controller=controller, log_rate=args.log_rate, seed=args.seed, progress=progress,
                             metadata={"trajectory_file": args.trajectory, "noise": noise_text},
                             on_stop=args.on_stop,
                             on_torque_limit="refuse" if args.refuse_over_torque else "clamp")
    except DynIdError as exc:
        # nothing recorded is lost: run_supervised saved the partial recording (marked incomplete)
        saved = getattr(exc, "saved_path", None)
        if saved is not None:
            print(f"dynid collect: stopped; saved the partial recording ({exc.partial_recording.n_samples} "
                  f"samples, marked incomplete) to {saved}", file=sys.stderr)
        raise
    finally:
        backend.close()
    print(f"wrote {args.out}: {rec.n_samples} samples x {rec.n_dof} joints, {rec.n_periods} periods "
          f"at {rec.sample_rate:g} Hz")
    return 0
