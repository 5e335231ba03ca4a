"""``dynid import``: a controller's CSV log + a column mapping -> a recording (NPZ or CSV).

Stale rows are reported, a jittery clock is resampled onto a uniform grid
(the mapping's ``[resample]``), signals are shifted in time (``shift``), and the
units are checked against the robot's limits (``docs/data-format.md``).
"""

from __future__ import annotations

import argparse
__all__ = ["register", "run"]


def register(sub) -> None:
    p = sub.add_parser(
        "import",
        help="turn a controller's CSV log into a recording (column mapping, resampling, unit checks)",
        description="Read a CSV log through a column mapping (TOML or JSON, docs/data-format.md): columns, units, "
                    "scales; with a [resample] section, drop stale (repeated) rows, interpolate every signal onto a "
                    "uniform time grid (PCHIP or linear) and apply per-signal time shifts. With a robot, check q, dq "
                    "and the torque against its limits (a joint far outside its range names the likely unit).",
    )
    p.add_argument("log", help="the controller's CSV log (header line required)")
    p.add_argument("-m", "--mapping", required=True, help="column mapping, .toml or .json")
    p.add_argument("-o", "--out", required=True, help="recording to write (.npz or .csv)")
    p.add_argument("-r", "--robot", default=None,
                   help="built-in robot name or URDF path, for the unit checks and the recording's metadata "
                        "[the mapping's [metadata] robot; none: no check]")
    p.add_argument("--tip-link", default=None, help="last link of the chain, for branching URDFs")
    p.add_argument("--beyond-tip", choices=("merge", "drop"), default=None,
                   help="what to do with links beyond --tip-link (docs/robots.md)")
    p.add_argument("--payload", metavar="M[,X,Y,Z[,IXX,IYY,IZZ[,IXY,IXZ,IYZ]]]", default=None,
                   help="a rigid payload on the tip link (docs/robots.md)")
    p.add_argument("--sampling-tolerance", type=float, default=None,
                   help="accepted time-step jitter as a fraction of the step [the mapping's, else 0.5]")
    p.add_argument("--no-limit-check", action="store_true", help="do not compare the signals with the robot's limits")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dynid_env.experiment.log_import import check_units, describe_import, load_foreign_csv, load_mapping
    from dynid_env.files import check_writable
    from dynid_env.cli._common import robot_options
    from dynid_env.model.robots import load_robot, robot_reference

    check_writable(args.out, what="-o/--out")  # before reading a large log
    mapping = load_mapping(args.mapping)
    robot = args.robot or mapping.get("metadata", {}).get("robot")
    rec = load_foreign_csv(args.log, mapping, sampling_tolerance=args.sampling_tolerance)
    for line in describe_import(rec.metadata["import"]):
        print(line)
    if robot is not None:
        model = load_robot(robot, **robot_options(args))
        rec.metadata["robot"] = robot_reference(model)
        if args.tip_link:
            rec.metadata["tip_link"] = args.tip_link
        end = robot_options(args)
        if end["beyond_tip"]:
            rec.metadata["beyond_tip"] = end["beyond_tip"]
        if end["payload"]:
            rec.metadata["payload"] = end["payload"]
        if args.no_limit_check or mapping.get("check_limits", True) is False:
            print(f"units not checked against {robot}'s limits (--no-limit-check / check_limits = false)")
        else:
            check_units(rec, model)
            print(f"units checked against {robot}'s limits: q within the joint ranges, "
                  f"{'dq, ' if rec.dq is not None else ''}torque within 1.5x the velocity/effort limits")
    else:
        print("no robot given (--robot or [metadata] robot): units not checked against joint limits")
    path = rec.save(args.out)
    print(f"wrote {path}: {rec.n_samples} samples x {rec.n_dof} joints at {rec.sample_rate:.6g} Hz, "
          f"{rec.t[-1] - rec.t[0]:.4g} s ({', '.join(rec.columns())})")
    return 0
