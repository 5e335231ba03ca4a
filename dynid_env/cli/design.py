"""``dynid design``: optimise an excitation trajectory for a criterion under joint limits."""

from __future__ import annotations

__all__ = ["register", "run", "build_setting", "parse_options"]

import argparse
import json
import sys

from dynid_env import paper_setup
from dynid_env.cli._common import (add_noise_options, add_output_option, add_robot_options, add_seed_option,
                                   limit_overrides, noise_variances, robot_options)
from dynid_env.cli._workspace_options import add_workspace_options

EPILOG = f"""\
examples:
  dynid design                                   # planar2, F4 (cond s.t. F2 <= {paper_setup.F4_DOPT_BOUND:g}), the paper's setup
  dynid design --criterion cond --starts 4 -o f1_design
  dynid design --criterion cond_dopt --option omega2=-70
  dynid design --criterion goal_attainment --option goal_cond=5 --option goal_dopt=-70
  dynid design -r kuka_iiwa --criterion dopt --period 10 --rate 20 --acceleration-limit 5 --starts 1
  dynid design -r franka_panda -c dopt -T 10 --rate 20 --acceleration-limit 5 --home mid --torque-fraction 0.8
  dynid design -r kuka_iiwa -c dopt -T 10 --rate 20 --acceleration-limit 5 --floor 0.1
  dynid design -r kuka_iiwa -c dopt -T 10 --rate 20 --min-distance lbr_iiwa_link_7:lbr_iiwa_link_2:0.3
  dynid design -r kuka_iiwa -c dopt -T 10 --rate 20 --spheres docs/examples/iiwa_spheres.toml --constraint floor:height=0.1
  dynid design -r franka_panda --random 0.8 -T 10 --rate 20 --acceleration-limit 5 --upper=,,,-0.2,,,
  dynid design -r franka_panda -c dopt --position-limit=2:2.5,1.5,2,-3:-0.2,2,0:3.5,2 --home=0,0,0,-1.6,0,1.7,0
  (values starting with '-' need the --option=VALUE form)
  dynid design --criterion dopt --noise-var 0.5,0.05   # torque-noise variances (N^2 m^2) per joint

criteria (lower is better; `dynid plugins` lists installed ones):
  armstrong 1/lambda_min(W^T W) | cond (F1) | gautier_khalil | presse_gautier | dopt (F2)
  hadamard | goal_attainment (F3) | cond_dopt (F4)

outputs in -o/--out: trajectory.json (coefficients, limits, criterion values), trajectory.csv
(t, q, dq, ddq per joint at --csv-rate), trajectory.png, summary.json (every start: all
Table 1 criteria and F2, limit margins on the grid and the 10x grid, iterations, time).
"""


#: seconds between the progress lines inside a long start
PROGRESS_INTERVAL = 3.0


def register(sub) -> None:
    p = sub.add_parser(
        "design",
        help="optimise a Fourier excitation trajectory for a design criterion",
        description="Optimise the Fourier coefficients of a periodic excitation trajectory (centred on a home "
                    "posture, at rest there at t0 and T) so that a criterion of the observation matrix W is "
                    "minimal, under joint position, velocity, acceleration and torque limits, from several "
                    "seeded random feasible starts.",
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
    p.add_argument("--position-limit", metavar="RAD|LO:HI,...",
                   help="position limits per joint (comma separated): a symmetric bound RAD (|q| <= RAD) or a "
                        "range LO:HI; one entry for every joint or one per joint; default: the robot's "
                        f"lower/upper limits (planar2: {paper_setup.POSITION_LIMIT:g})")
    p.add_argument("--lower", metavar="LO1,LO2,...",
                   help="lower position limit per joint (rad), overriding the robot's; an empty entry keeps it "
                        "(e.g. ',,-1.5')")
    p.add_argument("--upper", metavar="HI1,HI2,...", help="upper position limit per joint (rad), like --lower")
    p.add_argument("--home", metavar="Q1,Q2,...|mid|zero", default="mid",
                   help="home posture the trajectory is centred on and starts and ends at rest at: 'mid' = the "
                        "middle of each joint's range, 'zero', or one position per joint (rad) [mid]")
    p.add_argument("--floor", metavar="HEIGHT", type=float, default=None,
                   help="keep every link origin above the horizontal plane z = HEIGHT (m, base frame), e.g. a "
                        "table or the mounting plate [no floor constraint]")
    add_workspace_options(p)
    p.add_argument("--torque-fraction", metavar="F", default=None,
                   help="keep the nominal model's torques (friction included) within F (0-1] of each joint's "
                        "effort limit; 'none' = no torque limit [0.8; planar2: none, as in the paper]")
    p.add_argument("--velocity-limit", metavar="RAD/S",
                   help=f"|dq| bound(s) [robot's; planar2: {paper_setup.VELOCITY_LIMIT:g}]")
    p.add_argument("--acceleration-limit", metavar="RAD/S2",
                   help=f"|ddq| bound(s) [robot's; planar2: {paper_setup.ACCELERATION_LIMIT:g}]")
    add_noise_options(p, default_help="paper for planar2, 1 for every joint otherwise; used by the "
                                      "statistical criteria", old=("--sigma", "--sigma2"))
    p.add_argument("--starts", type=int, default=8, help="random feasible starts [8]")
    add_seed_option(p, "seed; start i uses default_rng([seed, i])")
    p.add_argument("--maxiter", type=int, default=300, help="SLSQP iterations per stage [300]")
    p.add_argument("--hops", type=int, default=0, metavar="N",
                   help="basin hops per start: perturb the start's optimum, re-polish, keep it if better "
                        "(docs/design.md; about +1.2 s CPU per hop on a 7-joint arm) [0]")
    p.add_argument("--relax", choices=("auto", "none"), default="auto",
                   help="search first with the criterion's relaxation (F2: a ridge-relaxed F2; screens 64 "
                        "candidates and converges 2), then finish with the criterion; 'none': the criterion "
                        "throughout (docs/design.md) [auto]")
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


def _optional_floats(text, n, what):
    """``"-1,,2"`` -> ``[-1, nan, 2]``: one number per joint, an empty entry keeps the robot's value."""
    import numpy as np

    from dynid_env.errors import InputError

    parts = str(text).split(",")
    if len(parts) == 1:
        parts = parts * n
    if len(parts) != n:
        raise InputError(f"expected 1 or {n} values for {what}, got {len(parts)}")
    try:
        return np.array([float(v) if v.strip() else np.nan for v in parts])
    except ValueError as exc:
        raise InputError(f"expected {what} as comma-separated numbers (empty keeps the robot's), got {text!r}") from exc


def _position_ranges(text, n):
    """``--position-limit``: ``"RAD"`` or ``"LO:HI"`` entries -> (lower, upper) arrays, nan = the robot's."""
    import numpy as np

    from dynid_env.errors import InputError

    lower, upper = np.full(n, np.nan), np.full(n, np.nan)
    if text is None:
        return lower, upper
    parts = str(text).split(",")
    if len(parts) == 1:
        parts = parts * n
    if len(parts) != n:
        raise InputError(f"expected 1 or {n} entries for --position-limit, got {len(parts)}")
    for j, part in enumerate(parts):
        try:
            if ":" in part:
                lo, hi = part.split(":", 1)
                lower[j] = float(lo) if lo.strip() else np.nan
                upper[j] = float(hi) if hi.strip() else np.nan
            else:
                lower[j], upper[j] = -abs(float(part)), abs(float(part))
        except ValueError as exc:
            raise InputError(f"expected --position-limit entries RAD or LO:HI, got {part!r} for joint {j + 1}") from exc
    return lower, upper


def _home(text, n):
    from dynid_env.errors import InputError

    if text in ("mid", "zero"):
        return text
    try:
        vals = [float(v) for v in str(text).split(",")]
    except ValueError as exc:
        raise InputError(f"expected --home 'mid', 'zero' or {n} comma-separated positions, got {text!r}") from exc
    if len(vals) != n:
        raise InputError(f"expected --home with {n} positions (one per joint), got {len(vals)}")
    return vals


def _torque_fraction(text, paper: bool):
    from dynid_env.design.torque import DEFAULT_TORQUE_FRACTION
    from dynid_env.errors import InputError

    if text is None:
        return None if paper else DEFAULT_TORQUE_FRACTION
    if str(text).lower() == "none":
        return None
    try:
        return float(text)
    except ValueError as exc:
        raise InputError(f"expected --torque-fraction as a number in (0, 1] or 'none', got {text!r}") from exc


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
    from dynid_env.trajectory.limits import TrajectoryLimits, override_limits

    name = args.robot or paper_setup.ROBOT
    robot = load_robot(name, **robot_options(args), limits=limit_overrides(args))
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
    base = TrajectoryLimits.from_model(robot.limits)
    paper = paper_setup.is_paper_robot(name)
    if paper:
        # the paper's bounds (and no torque limit) unless overridden
        base = base.replaced(lower=-paper_setup.POSITION_LIMIT, upper=paper_setup.POSITION_LIMIT,
                             velocity=paper_setup.VELOCITY_LIMIT, acceleration=paper_setup.ACCELERATION_LIMIT)
        if args.torque_fraction is None:
            base = base.replaced(effort=np.inf)
    lower, upper = _position_ranges(args.position_limit, n)
    for given, option in ((args.lower, "--lower"), (args.upper, "--upper")):
        if given is not None:
            vals = _optional_floats(given, n, option)
            if option == "--lower":
                lower = np.where(np.isnan(vals), lower, vals)
            else:
                upper = np.where(np.isnan(vals), upper, vals)
    vel, acc = _floats(args.velocity_limit, n, "--velocity-limit"), _floats(args.acceleration_limit, n,
                                                                          "--acceleration-limit")
    limits = override_limits(base, lower=lower, upper=upper, velocity=vel, acceleration=acc,
                             joint_names=robot.joint_names)
    sigma = noise_variances(args, n, robot=name)
    if sigma is None:
        sigma = paper_setup.default_sigma2(name, n)
    return robot, model, limits, np.asarray(sigma, dtype=float)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from dynid_env.design.optimizer import DesignProgress, design_trajectory
    from dynid_env.model.robots import robot_reference
    from dynid_env.design.workspace_plot import plot_workspace
    from dynid_env.trajectory.plot import plot_trajectory

    from dynid_env.files import check_writable, write_text

    check_writable(args.out, what="-o/--out", folder=True)  # before the optimisation (issue 14 §2)
    robot, model, limits, sigma = build_setting(args)
    from dynid_env.cli._workspace_options import workspace_constraints

    workspace = workspace_constraints(args, robot)
    name = args.robot or paper_setup.ROBOT
    home = _home(args.home, robot.n_dof)
    torque_fraction = _torque_fraction(args.torque_fraction, paper_setup.is_paper_robot(name))
    options = parse_options(args.option)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    files = ["trajectory.json", "trajectory.csv", "trajectory.png", "workspace.png", "summary.json"]
    if args.random is not None:
        from dynid_env.design.optimizer import random_excitation

        traj, criteria = random_excitation(model, limits=limits, n_harmonics=args.harmonics, period=args.period,
                                           rate=args.rate, fill=args.random, seed=args.seed, q_home=home,
                                           torque_fraction=torque_fraction, workspace=workspace)
        meta = {"robot": robot_reference(robot), "tip_link": robot.tip_link, "model": type(model).__name__,
                "criterion": None, "random_fill": args.random, "seed": args.seed,
                "workspace": [c.describe() for c in workspace]}
        traj.save_json(out / "trajectory.json", limits=limits, criteria=criteria, metadata=meta)
        traj.save_csv(out / "trajectory.csv", rate=args.csv_rate or args.rate)
        plot_trajectory(traj, limits, out / "trajectory.png", rate=args.rate,
                        title=f"{name}: random trajectory at {args.random:g} of the limits "
                              f"(cond {criteria['cond']:.3f})")
        plot_workspace(robot, traj, out / "workspace.png", rate=args.rate, floor=args.floor, constraints=workspace)
        write_text(out / "summary.json", json.dumps({**meta, "criteria": criteria, "files": files}, indent=2))
        print(f"random trajectory (seed {args.seed}, {args.random:g} of the limits): cond = {criteria['cond']:.4f}, "
              f"F2 = {criteria['dopt']:.4f} (unit noise) -> {out}/")
        return 0

    def progress(i, n, res):
        if args.quiet:
            return
        if isinstance(res, DesignProgress):
            phase = "" if res.phase == "search" else f"{res.phase}, "
            print(f"  start {i + 1}/{n}: {phase}stage {res.stage + 1}, iteration {res.iteration}, objective "
                  f"{res.value:.6g}, {res.elapsed:.0f}s", file=sys.stderr, flush=True)
            return
        bar = "#" * (i + 1) + "." * (n - i - 1)
        print(f"[{bar}] start {i + 1}/{n}: "
              f"value={res.value:.5g} cond={res.criteria['cond']:.4f} F2={res.criteria['dopt']:.4f} "
              f"{'feasible' if res.feasible else 'INFEASIBLE'} {res.iterations} it {res.wall_time:.1f}s",
              file=sys.stderr, flush=True)

    result = design_trajectory(model, args.criterion, options=options, limits=limits, n_harmonics=args.harmonics,
                               period=args.period, rate=args.rate, Sigma=sigma, starts=args.starts,
                               seed=args.seed, maxiter=args.maxiter, q_home=home, torque_fraction=torque_fraction,
                               workspace=workspace, hops=args.hops, relax=None if args.relax == "none" else "auto",
                               progress=progress, progress_interval=PROGRESS_INTERVAL)
    best = result.best
    meta = {"robot": robot_reference(robot), "tip_link": robot.tip_link, "model": type(model).__name__,
            "criterion": result.criterion.name,
            "options": result.criterion.options, "seed": args.seed, "start": best.index,
            "workspace": result.settings["workspace"]}
    traj = result.trajectory
    traj.save_json(out / "trajectory.json", limits=limits, criteria=best.criteria, metadata=meta)
    traj.save_csv(out / "trajectory.csv", rate=args.csv_rate or args.rate)
    plot_trajectory(traj, limits, out / "trajectory.png", rate=args.rate,
                    title=f"{name}: {result.criterion.name} optimum (cond {best.criteria['cond']:.3f}, "
                          f"F2 {best.criteria['dopt']:.3f})")
    plot_workspace(robot, traj, out / "workspace.png", rate=args.rate, floor=args.floor, constraints=workspace)
    summary = {**result.to_dict(), "robot": name, "model": type(model).__name__, "files": files}
    write_text(out / "summary.json", json.dumps(summary, indent=2, default=repr))
    print(f"best start {best.index}: {result.criterion.name} = {best.value:.6g}, cond = {best.criteria['cond']:.4f}, "
          f"F2 = {best.criteria['dopt']:.4f}, limit margin {best.grid['max_violation']:.1e} violation; "
          f"{len(result.starts)} start(s) in {result.wall_time:.1f}s -> {out}/")
    return 0

