"""``dynid collect``: run a designed trajectory on the simulated (or a real) arm and save the recording.

Example::

    dynid collect traj.json -o rec.npz --periods 15 --noise paper --seed 0

``--noise`` takes the torque-sensor noise standard deviations in N*m, one per
joint (``2.25,0.22``) or one for all, ``off`` (default), or ``paper`` for the
paper's residual variances 5.0832 and 0.0499 N²m² (planar2 only).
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

import argparse
import math
import sys

from dynid_env.errors import DynIdError, InputError

#: the paper's per-joint torque-residual variances (N^2 m^2), section 4.2
PAPER_SIGMA2 = (5.0832, 0.0499)


def _floats(text: str, what: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{what} must be comma-separated numbers, got {text!r}") from None


def parse_noise(text: str, n_dof: int) -> list[float]:
    """``"off"`` -> zeros, ``"paper"`` -> sqrt of the paper's variances, else comma-separated std devs."""
    if text in ("off", "0", "none"):
        return [0.0] * n_dof
    if text == "paper":
        if n_dof != len(PAPER_SIGMA2):
            raise InputError(f"--noise paper gives {len(PAPER_SIGMA2)} joints' values; this robot has {n_dof}")
        return [math.sqrt(v) for v in PAPER_SIGMA2]
    values = _floats(text, "--noise")
    if len(values) == 1:
        values = values * n_dof
    if len(values) != n_dof or any(v < 0 or not math.isfinite(v) for v in values):
        raise InputError(f"--noise needs {n_dof} standard deviations >= 0 (N*m), got {text!r}")
    return values


def register(subparsers) -> None:
    p = subparsers.add_parser("collect", help="run a trajectory on the simulated or real arm (safety-supervised) and record it",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("trajectory", help="trajectory JSON (as written by `dynid design` / FourierTrajectory.save_json)")
    p.add_argument("-o", "--output", required=True, help="recording to write (.npz or .csv)")
    p.add_argument("--periods", type=int, default=1, help="number of periods to run (default 1)")
    p.add_argument("--robot", default=None,
                   help="built-in robot name or URDF path (default: the robot the trajectory was designed for, "
                        "as `dynid design` records it, else planar2)")
    p.add_argument("--tip-link", default=None, help="last link of the chain, for branching URDFs "
                   "(default: the trajectory's)")
    p.add_argument("--backend", default="pybullet", help="backend name (default pybullet)")
    p.add_argument("--noise", default="off", help="torque-sensor noise std (N*m): off, paper, or s1,s2,...")
    p.add_argument("--bias", default="0", help="torque-sensor bias (N*m), one or one per joint")
    p.add_argument("--position-noise", type=float, default=0.0, help="encoder noise std (rad)")
    p.add_argument("--encoder-counts", default="model",
                   help="motor encoder counts per revolution, 'model' (robot's, default) or 'off'")
    p.add_argument("--control-rate", type=float, default=1000.0, help="control rate in Hz (default 1000)")
    p.add_argument("--log-rate", type=float, default=100.0, help="logging rate in Hz (default 100)")
    p.add_argument("--controller", choices=("computed_torque", "pid"), default="computed_torque")
    p.add_argument("--seed", type=int, default=0, help="sensor-noise seed (default 0)")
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

    record = load_json_record(args.trajectory)
    trajectory = FourierTrajectory.from_dict(record)
    designed_for = record.get("metadata") or {}
    robot = args.robot or designed_for.get("robot") or "planar2"
    tip_link = args.tip_link or (designed_for.get("tip_link") if not args.robot else None)
    model = load_robot(robot, tip_link=tip_link)
    if trajectory.n_dof != model.n_dof:
        raise InputError(f"{args.trajectory} has {trajectory.n_dof} joints, robot {robot!r} has {model.n_dof}")
    if args.output.rsplit(".", 1)[-1].lower() not in ("npz", "csv"):
        raise InputError(f"-o {args.output}: expected a .npz or .csv file name")
    if not args.control_rate > 0:
        raise InputError(f"--control-rate must be > 0 Hz, got {args.control_rate}")
    bias = _floats(args.bias, "--bias")
    counts = {"model": "model", "off": None}.get(args.encoder_counts)
    if counts is None and args.encoder_counts != "off":
        counts = _floats(args.encoder_counts, "--encoder-counts")[0]
    if args.backend == "network":
        if not args.address:
            raise InputError("--backend network needs --address HOST:PORT of the robot controller")
        options = dict(model=model, address=args.address)
    else:
        if args.address:
            raise InputError("--address applies to --backend network only")
        options = dict(model=model, control_dt=1.0 / args.control_rate,
                       torque_noise_std=parse_noise(args.noise, model.n_dof),
                       torque_bias=bias[0] if len(bias) == 1 else bias, position_noise_std=args.position_noise,
                       encoder_counts=counts)
    backend = get_backend_class(args.backend)(**options)
    controller = PID(feedforward=model) if args.controller == "pid" else ComputedTorque(model)

    def progress(done: int, total: int) -> None:
        if not args.quiet:
            print(f"dynid collect: period {done}/{total} done ({done * trajectory.period:g} s simulated)",
                  file=sys.stderr, flush=True)

    try:
        rec = run_supervised(backend, trajectory, model=model, periods=args.periods, out_path=args.output,
                             controller=controller, log_rate=args.log_rate, seed=args.seed, progress=progress,
                             metadata={"trajectory_file": args.trajectory, "noise": args.noise},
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
    print(f"wrote {args.output}: {rec.n_samples} samples x {rec.n_dof} joints, {rec.n_periods} periods "
          f"at {rec.sample_rate:g} Hz")
    return 0
