"""``dynid design``: optimise an excitation trajectory for a criterion under joint limits."""

from __future__ import annotations

__all__ = ["register", "run", "build_setting", "parse_options"]

import argparse
import json
import sys

from dynid_env import paper_setup
from dynid_env.cli._common import (add_noise_options, add_output_option, add_robot_options, add_seed_option,
                                   limit_overrides, noise_variances)

EPILOG = f"""\
examples:
  dynid design                                   # planar2, F4 (cond s.t. F2 <= {paper_setup.F4_DOPT_BOUND:g}), the paper's setup
  dynid design --criterion cond --starts 4 -o f1_design
  dynid design --criterion cond_dopt --option omega2=-70
  dynid design --criterion goal_attainment --option goal_cond=5 --option goal_dopt=-70
  dynid design -r kuka_iiwa --criterion dopt --period 10 --rate 20 --acceleration-limit 5 --starts 1
  dynid design --criterion dopt --noise-var 0.5,0.05   # torque-noise variances (N^2 m^2) per joint

criteria (lower is better; `dynid plugins` lists installed ones):
  armstrong 1/lambda_min(W^T W) | cond (F1) | gautier_khalil | presse_gautier | dopt (F2)
  hadamard | goal_attainment (F3) | cond_dopt (F4)

outputs in -o/--out: trajectory.json (coefficients, limits, criterion values), trajectory.csv
(t, q, dq, ddq per joint at --csv-rate), trajectory.png, summary.json (every start: all
Table 1 criteria and F2, limit margins on the grid and the 10x grid, iterations, time).
"""


def register(sub) -> None:
    p = sub.add_parser(
        "design",
        help="optimise a Fourier excitation trajectory for a design criterion",
        description="Optimise the Fourier coefficients of a periodic excitation trajectory (q = dq = ddq = 0 at "
                    "t0) so that a criterion of the observation matrix W is minimal, under joint position, "
                    "velocity and acceleration limits, from several seeded random feasible starts.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_robot_options(p, default_help=paper_setup.ROBOT, positional_alias=True, limits=True)
    p.add_argument("--model", choices=("auto", "paper", "base"), default="auto",
                   help="parameter set: 'paper' = the paper's 9 planar2 parameters, 'base' = numerical base "
                        "parameters of the URDF; 'auto' = paper for planar2, base otherwise [auto]")
    p.add_argument("--criterion", "-c", default="cond_dopt",
                   help="criterion name or alias F1..F4 [cond_dopt]")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="criterion hyperparameter, repeatable, e.g. omega2=-75, goal_cond=5 (numbers or None)")
    p.add_argument("--harmonics", "-N", type=int, default=paper_setup.N_HARMONICS,
                   help=f"Fourier harmonics per joint N [{paper_setup.N_HARMONICS}]")
    p.add_argument("--period", "-T", type=float, default=paper_setup.PERIOD,
                   help=f"period T in s (omega_f = 2 pi/T) [{paper_setup.PERIOD:g}]")
    p.add_argument("--rate", type=float, default=paper_setup.RATE,
                   help=f"sampling rate of W in Hz, M = T*rate [{paper_setup.RATE:g}]")
    p.add_argument("--position-limit", metavar="RAD", help="symmetric |q| bound, one value or one per joint "
                   f"(comma separated); default: the robot's limits (planar2: {paper_setup.POSITION_LIMIT:g})")
    p.add_argument("--velocity-limit", metavar="RAD/S",
                   help=f"|dq| bound(s) [robot's; planar2: {paper_setup.VELOCITY_LIMIT:g}]")
    p.add_argument("--acceleration-limit", metavar="RAD/S2",
                   help=f"|ddq| bound(s) [robot's; planar2: {paper_setup.ACCELERATION_LIMIT:g}]")
    add_noise_options(p, default_help="paper for planar2, 1 for every joint otherwise; used by the "
                                      "statistical criteria", old=("--sigma", "--sigma2"))
    p.add_argument("--starts", type=int, default=8, help="random feasible starts [8]")
    add_seed_option(p, "seed; start i uses default_rng([seed, i])")
    p.add_argument("--maxiter", type=int, default=300, help="SLSQP iterations per stage [300]")
    p.add_argument("--csv-rate", type=float, help="rate of the CSV samples for the controller, Hz [--rate]")
    p.add_argument("--random", type=float, metavar="FILL", default=None,
                   help="write a random, not optimised, trajectory whose largest signal reaches FILL (0-1] of "
                        "its limit -- for measuring the noise (paper 4.2); uses --harmonics, --period, --rate, "
                        "--seed and the limits")
    add_output_option(p, "design_out", "output folder [design_out]", option_in_o=True)
    p.add_argument("--quiet", "-q", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=run)


def _floats(text, n, what):
    from dynid_env.errors import InputError

    if text is None:
        return None
    try:
        vals = [float(v) for v in str(text).split(",")]
    except ValueError as exc:
        raise InputError(f"expected {what} as a number or comma-separated numbers, got {text!r}") from exc
    if len(vals) == 1:
        vals = vals * n
    if len(vals) != n:
        raise InputError(f"expected 1 or {n} values for {what}, got {len(vals)}")
    return vals


def parse_options(items) -> dict:
    """``["omega2=-75", "weight_cond=None"]`` -> ``{"omega2": -75.0, "weight_cond": None}``."""
    from dynid_env.errors import InputError

    out = {}
    for item in items:
        if "=" not in item:
            raise InputError(f"expected --option KEY=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        key, value = key.strip(), value.strip()
        if value.lower() == "none":
            out[key] = None
            continue
        try:
            out[key] = float(value)
        except ValueError:
            out[key] = value
    return out


def build_setting(args):
    """Model, limits and Sigma from the command-line arguments."""
    import numpy as np

    from dynid_env.model.robots import load_robot
    from dynid_env.trajectory.fourier import TrajectoryLimits

    name = args.robot or paper_setup.ROBOT
    robot = load_robot(name, tip_link=args.tip_link, limits=limit_overrides(args))
    kind = args.model
    if kind == "auto":
        from dynid_env.identification.identify import default_model_kind

        kind = default_model_kind(name)
    if kind == "paper":
        from dynid_env.errors import InputError
        from dynid_env.model.planar2_paper import Planar2PaperModel

        if robot.n_dof != 2:
            raise InputError(f"--model paper is the planar2 9-parameter model; {name} has {robot.n_dof} joints")
        model = Planar2PaperModel()
    else:
        from dynid_env.model.base_parameters import compute_base_parameters

        model = compute_base_parameters(robot, seed=args.seed)
    n = robot.n_dof
    lim = robot.limits
    lower, upper = np.array(lim.lower, float), np.array(lim.upper, float)
    vel, acc = np.array(lim.velocity, float), np.array(lim.acceleration, float)
    pos = _floats(args.position_limit, n, "--position-limit")
    if pos is not None:
        lower, upper = -np.abs(pos), np.abs(pos)
    vel = np.array(_floats(args.velocity_limit, n, "--velocity-limit") or vel)
    acc = np.array(_floats(args.acceleration_limit, n, "--acceleration-limit") or acc)
    if paper_setup.is_paper_robot(name):
        # the paper's bounds unless overridden
        if pos is None:
            lower, upper = -paper_setup.POSITION_LIMIT * np.ones(n), paper_setup.POSITION_LIMIT * np.ones(n)
        if args.velocity_limit is None:
            vel = paper_setup.VELOCITY_LIMIT * np.ones(n)
        if args.acceleration_limit is None:
            acc = paper_setup.ACCELERATION_LIMIT * np.ones(n)
    limits = TrajectoryLimits(lower, upper, vel, acc)
    sigma = noise_variances(args, n, robot=name)
    if sigma is None:
        sigma = paper_setup.default_sigma2(name, n)
    return robot, model, limits, np.asarray(sigma, dtype=float)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from dynid_env.design.optimizer import design_trajectory
    from dynid_env.model.robots import robot_reference
    from dynid_env.trajectory.plot import plot_trajectory

    from dynid_env.files import check_writable, write_text

    check_writable(args.out, what="-o/--out", folder=True)  # before the optimisation (issue 14 §2)
    robot, model, limits, sigma = build_setting(args)
    name = args.robot or paper_setup.ROBOT
    options = parse_options(args.option)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    files = ["trajectory.json", "trajectory.csv", "trajectory.png", "summary.json"]
    if args.random is not None:
        from dynid_env.design.optimizer import random_excitation

        traj, criteria = random_excitation(model, limits=limits, n_harmonics=args.harmonics, period=args.period,
                                           rate=args.rate, fill=args.random, seed=args.seed)
        meta = {"robot": robot_reference(robot), "tip_link": robot.tip_link, "model": type(model).__name__,
                "criterion": None, "random_fill": args.random, "seed": args.seed}
        traj.save_json(out / "trajectory.json", limits=limits, criteria=criteria, metadata=meta)
        traj.save_csv(out / "trajectory.csv", rate=args.csv_rate or args.rate)
        plot_trajectory(traj, limits, out / "trajectory.png", rate=args.rate,
                        title=f"{name}: random trajectory at {args.random:g} of the limits "
                              f"(cond {criteria['cond']:.3f})")
        write_text(out / "summary.json", json.dumps({**meta, "criteria": criteria, "files": files}, indent=2))
        print(f"random trajectory (seed {args.seed}, {args.random:g} of the limits): cond = {criteria['cond']:.4f}, "
              f"F2 = {criteria['dopt']:.4f} (unit noise) -> {out}/")
        return 0

    def progress(i, n, res):
        if args.quiet:
            return
        bar = "#" * (i + 1) + "." * (n - i - 1)
        print(f"[{bar}] start {i + 1}/{n}: "
              f"value={res.value:.5g} cond={res.criteria['cond']:.4f} F2={res.criteria['dopt']:.4f} "
              f"{'feasible' if res.feasible else 'INFEASIBLE'} {res.iterations} it {res.wall_time:.1f}s",
              file=sys.stderr, flush=True)

    result = design_trajectory(model, args.criterion, options=options, limits=limits, n_harmonics=args.harmonics,
                               period=args.period, rate=args.rate, Sigma=sigma, starts=args.starts,
                               seed=args.seed, maxiter=args.maxiter, progress=progress)
    best = result.best
    meta = {"robot": robot_reference(robot), "tip_link": robot.tip_link, "model": type(model).__name__,
            "criterion": result.criterion.name,
            "options": result.criterion.options, "seed": args.seed, "start": best.index}
    traj = result.trajectory
    traj.save_json(out / "trajectory.json", limits=limits, criteria=best.criteria, metadata=meta)
    traj.save_csv(out / "trajectory.csv", rate=args.csv_rate or args.rate)
    plot_trajectory(traj, limits, out / "trajectory.png", rate=args.rate,
                    title=f"{name}: {result.criterion.name} optimum (cond {best.criteria['cond']:.3f}, "
                          f"F2 {best.criteria['dopt']:.3f})")
    summary = {**result.to_dict(), "robot": name, "model": type(model).__name__, "files": files}
    write_text(out / "summary.json", json.dumps(summary, indent=2, default=repr))
    print(f"best start {best.index}: {result.criterion.name} = {best.value:.6g}, cond = {best.criteria['cond']:.4f}, "
          f"F2 = {best.criteria['dopt']:.4f}, limit margin {best.grid['max_violation']:.1e} violation; "
          f"{len(result.starts)} start(s) in {result.wall_time:.1f}s -> {out}/")
    return 0
