"""``dynid validate``: an identification result + another recording -> RMS per joint and torque plots."""

from __future__ import annotations

__all__ = ["register", "run"]

import argparse
import json
from pathlib import Path

from dynid_env.cli._common import add_output_option, add_robot_options


def register(sub) -> None:
    p = sub.add_parser(
        "validate",
        help="predict the torques of a recording with identified parameters; RMS per joint and plots",
        description="Load a result JSON from `dynid identify` and a recording of a different trajectory, "
                    "predict its torques from the measured positions and report the RMS residual per joint "
                    "(paper Table 6), with measured/predicted/residual plots (Figures 7, 8).",
    )
    p.add_argument("result", help="result JSON written by `dynid identify`")
    p.add_argument("recording", help="recording of the validation trajectory")
    add_robot_options(p, default_help="the robot the result names; give it to use another copy of the URDF "
                                      "(the parameters must match)")
    add_output_option(p, None, "also write the validation JSON (RMS per joint, residuals) to this file")
    p.add_argument("--processed", action="store_true",
                   help="validate on data processed like the identification (averaged, filtered) instead of raw samples")
    p.add_argument("--plots", metavar="DIR", help="write validation.png here")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dynid_env.errors import InputError
    from dynid_env.identification.identify import IdentificationResult, resolve_model
    from dynid_env.validation.torque_validation import plot_torques, validate_model, validation_settings
    from dynid_env.experiment.recording import Recording

    result = IdentificationResult.load_json(args.result)
    spec = result.model or {}
    if "robot" not in spec:
        raise InputError(f"{args.result} does not say which model it identified (no 'model' entry)")
    robot = args.robot or spec["robot"]
    tip_link = args.tip_link or (spec.get("tip_link") if not args.robot else None)
    model = resolve_model(robot, spec.get("kind", "paper"), tip_link=tip_link)
    if list(model.param_names) != list(result.param_names):
        where = f"-r/--robot {args.robot!r}" if args.robot else "the model"
        raise InputError(f"the result's parameters {result.param_names} do not match those of {where}: "
                         f"{model.param_names}")
    rec = Recording.load(args.recording)
    settings = result.processing if args.processed else validation_settings()
    v = validate_model(model, result.theta, rec, settings)
    if args.plots:
        plot_torques(v, Path(args.plots) / "validation.png", show_position=True,
                     title=f"Validation on {Path(args.recording).name}")
    doc = {"rms": v.rms.tolist(), "joints": rec.joint_names, **v.to_dict()}
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(doc, indent=2))
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    print(v.table("raw" if not args.processed else "processed"))
    return 0
