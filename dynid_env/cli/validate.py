"""``dynid validate``: an identification result + another recording -> RMS per joint and torque plots."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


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
    model = resolve_model(spec["robot"], spec.get("kind", "paper"), tip_link=spec.get("tip_link"))
    if list(model.param_names) != list(result.param_names):
        raise InputError(f"the result's parameters {result.param_names} do not match the model's {model.param_names}")
    rec = Recording.load(args.recording)
    settings = result.processing if args.processed else validation_settings()
    v = validate_model(model, result.theta, rec, settings)
    if args.plots:
        plot_torques(v, Path(args.plots) / "validation.png", show_position=True,
                     title=f"Validation on {Path(args.recording).name}")
    if args.json:
        print(json.dumps({"rms": v.rms.tolist(), "joints": rec.joint_names, **v.to_dict()}, indent=2))
        return 0
    print(v.table("raw" if not args.processed else "processed"))
    return 0
