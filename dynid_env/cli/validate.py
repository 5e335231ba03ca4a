"""``dynid validate``: an identification result + another recording (or a held-out window of the same one)
-> RMS and relative error per joint, and torque plots."""

from __future__ import annotations

__all__ = ["register", "run"]

import argparse
import json
from pathlib import Path

from dynid_env.cli._common import add_output_option, add_robot_options, model_of_result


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
                                      "(the parameters must match)", limits=True)
    add_output_option(p, None, "also write the validation JSON (RMS per joint, residuals) to this file")
    p.add_argument("--processed", action="store_true",
                   help="validate on data processed like the identification (averaged, filtered) instead of raw samples")
    p.add_argument("--window", metavar="START:END",
                   help="validate on this time window of the recording (s) [the result's held-out window when the "
                        "recording is the one it was identified on, else the whole recording]")
    p.add_argument("--plots", metavar="DIR", help="write validation.png here")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dynid_env.identification.identify import IdentificationResult
    from dynid_env.validation.torque_validation import plot_torques, validate_model, validation_settings
    from dynid_env.experiment.recording import Recording
    from dynid_env.cli._log_options import same_file
    from dynid_env.processing.pipeline import process_recording
    from dynid_env.processing.windows import parse_window
    from dynid_env.validation.torque_validation import log_validation_settings

    from dynid_env.files import check_writable, write_text

    if args.out:  # before any computation (issue 14 §2)
        check_writable(args.out, what="-o/--out")
    if args.plots:
        check_writable(args.plots, what="--plots", folder=True)
    result = IdentificationResult.load_json(args.result)
    model = model_of_result(args, result, args.result)
    rec = Recording.load(args.recording)
    notes = []
    windows = result.extras.get("windows") or {}
    window, why = parse_window(args.window), "--window"
    if window is None and windows.get("test") and any(same_file(args.recording, r)
                                                       for r in windows.get("recordings", [])):
        window, why = tuple(windows["test"]), f"the held-out window of {Path(args.result).name}"
    elif window is None and any(same_file(args.recording, r) for r in windows.get("recordings", [])):
        notes.append(f"note: {Path(args.result).name} was fitted on this recording and holds no held-out window; "
                     "this validation includes the training samples (identify with --test or --holdout)")
    if rec.ddq_ref is not None and result.processing.derivative == "reference" and window is None:
        # a designed experiment: raw samples with the reference's derivatives (paper Table 6)
        settings = result.processing if args.processed else validation_settings()
        runs = [("processed" if args.processed else "raw", validate_model(model, result.theta, rec, settings))]
    else:
        # a log: its kinematics processed as for the identification, whole, then the window sliced
        kinds = ("processed",) if args.processed else ("raw", "processed")
        derivative = None
        if result.processing.derivative == "reference" and rec.ddq_ref is None:
            derivative = "measured" if rec.dq is not None else "numerical"
            notes.append(f"{Path(args.recording).name} has no reference trajectory: velocities from "
                         f"{'its measured dq' if derivative == 'measured' else 'the filtered position'}")
        runs = [(k, validate_model(model, result.theta,
                                   process_recording(rec, log_validation_settings(result.processing, raw=k == "raw",
                                                                                  derivative=derivative)),
                                   window=window)) for k in kinds]
    v = runs[0][1]
    if args.plots:  # the first run: raw torque unless --processed (one figure: plotting is the slow part)
        plot_torques(v, Path(args.plots) / "validation.png", show_position=window is None,
                     title=f"Validation on {Path(args.recording).name}, {runs[0][0]} torque, "
                           f"t in [{v.span[0]:.4g}, {v.span[1]:.4g}) s")
    doc = {"rms": v.rms.tolist(), "joints": rec.joint_names, **v.to_dict(),
           "runs": {k: vk.to_dict() for k, vk in runs}}
    if args.out:
        write_text(args.out, json.dumps(doc, indent=2))
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    a, b = v.span
    for note in notes:
        print(note)
    print(f"window [{a:.6g}, {b:.6g}) s of {Path(args.recording).name}, {v.t.size} samples"
          + ("" if window is None else f" ({why})"))
    for k, vk in runs:
        print(vk.table(k))
        print(f"{k}: relative error ||r||/||tau|| = {100 * vk.relative_error:.3g} %")
    return 0
