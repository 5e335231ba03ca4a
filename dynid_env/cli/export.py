"""``dynid export``: an identification result -> a URDF (and JSON) of physically consistent parameters."""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np

from dynid_env.files import atomic_write
from dynid_env.cli._common import add_output_option, add_robot_options, model_of_result

__all__ = ["register", "run", "export_result", "plot_estimates"]


def register(sub) -> None:
    p = sub.add_parser(
        "export",
        help="write the identified model as a URDF (consistent masses, CoMs, inertias, friction) and/or JSON",
        description="Load a result JSON from `dynid identify`, find the physically consistent standard parameters "
                    "that reproduce it (a standard-parameter result is used as it is; base or paper parameters "
                    "through the SDP of docs/physical-consistency.md), print their per-link consistency report and "
                    "write the robot's URDF with the identified <inertial> and <dynamics> elements.",
    )
    p.add_argument("result", help="result JSON written by `dynid identify`")
    add_robot_options(p, default_help="the robot the result names; give it to use another copy of the URDF "
                                      "(the parameters must match)")
    add_output_option(p, None, "write the identified URDF here")
    p.add_argument("--json", action="store_true",
                   help="print the standard parameters (per link mass, CoM, inertia at the CoM, friction) and the "
                        "consistency report as JSON instead of text")
    p.add_argument("--plot", metavar="PNG", help="plot each parameter's estimate +- std beside the URDF value")
    p.add_argument("--samples", type=int, default=100, help="random states for the reload check [100]")
    p.set_defaults(func=run)


def export_result(result, model, *, out=None, plot_path=None, n_check: int = 100) -> dict:
    """Consistent standard parameters of ``result`` -> URDF / plot.

    Returns a dict: ``consistency`` (:class:`~dynid_env.model.consistency.ResultConsistency`),
    ``standard_parameters`` (JSON-ready, :func:`~dynid_env.model.urdf_export.standard_parameters_dict`),
    ``notes``, and ``out``/``reload_relative_error``, ``plot`` for what was written.
    """
    from dynid_env.errors import InputError
    from dynid_env.model.base_parameters import random_states
    from dynid_env.model.consistency import check_result, robot_of
    from dynid_env.model.robots import load_robot
    from dynid_env.model.urdf import LockedJointWarning
    from dynid_env.model.urdf_export import standard_parameters_dict, write_urdf

    if list(model.param_names) != list(result.param_names):
        raise InputError(f"the result's parameters {result.param_names[:4]}... do not match the model's")
    checked = check_result(result, model)
    robot = robot_of(model)
    theta = checked.standard_theta
    done = {"consistency": checked, "notes": []}
    if not checked.report.consistent:
        bad = [k.name for k in checked.report.links if not k.consistent]
        raise InputError(f"the result's standard parameters are not physically consistent (links {bad}); "
                         "identify with the model kind 'base' or estimator 'sdp' to get a consistent arm")
    if out:
        done["notes"] = write_urdf(robot, theta, out)
        with warnings.catch_warnings():
            # the built-in's locked joints (franka's fingers) are part of its definition
            warnings.simplefilter("ignore", LockedJointWarning)
            back = load_robot(out, tip_link=robot.tip_link)
        q, dq, ddq = random_states(robot, n_check, np.random.default_rng(0))
        ref = robot.regressor(q, dq, ddq) @ theta
        done["reload_relative_error"] = float(np.abs(back.inverse_dynamics(q, dq, ddq) - ref).max()
                                              / max(float(np.abs(ref).max()), 1e-300))
        done["out"] = str(out)
    done["standard_parameters"] = standard_parameters_dict(
        robot, theta, source_result=result.estimator, consistency=checked.report.to_dict(),
        max_mismatch_std=checked.max_mismatch_std, notes=list(done["notes"]))
    if plot_path:
        P = np.eye(robot.n_params) if model is robot else None
        exported = theta if P is not None else _model_params(model, robot, theta)
        urdf = _model_params(model, robot, robot.theta) if P is None else robot.theta
        plot_estimates(result.param_names, result.theta, np.sqrt(np.clip(np.diag(result.cov), 0, None)), urdf,
                       plot_path, exported=exported, title=f"{robot.name}: {result.estimator} estimate vs URDF")
        done["plot"] = str(plot_path)
    return done


def _model_params(model, robot, theta):
    from dynid_env.model.consistency import standard_structure

    P = standard_structure(model)["standard_map"]
    return theta if P is None else P @ theta


def plot_estimates(names, estimate, std, urdf, path, *, exported=None, title: str = ""):
    """One row per parameter: the estimate +- std, the URDF value and (optionally) the exported arm's value.

    The value axis is symmetric-logarithmic, so masses (kg) and inertias (kg m^2) share it.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(names)
    y = np.arange(n)[::-1]
    fig, ax = plt.subplots(figsize=(7.5, 1.2 + 0.22 * n))
    ax.errorbar(estimate, y, xerr=std, fmt="o", ms=3, color="C0", capsize=2, label="estimate ± std")
    ax.plot(urdf, y, "x", color="C3", label="URDF")
    if exported is not None:
        ax.plot(exported, y, "|", ms=9, color="C2", label="exported (consistent)")
    scale = np.abs(np.concatenate([np.asarray(estimate), np.asarray(urdf)]))
    ax.set_xscale("symlog", linthresh=max(1e-3 * float(scale.max()), 1e-9))
    ax.set_yticks(y, labels=list(names), fontsize=7)
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.6 / (1.2 + 0.22 * n)), ncol=3)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, dpi=110, format=path.suffix.lstrip(".") or "png")
    plt.close(fig)
    return path


def run(args: argparse.Namespace) -> int:
    from dynid_env.errors import InputError
    from dynid_env.identification.identify import IdentificationResult
    from dynid_env.model.consistency import format_consistency_report

    if not (args.out or args.json or args.plot):
        raise InputError("nothing to write: give -o/--out URDF, --json and/or --plot PNG")
    from dynid_env.files import check_writable

    for path, what in ((args.out, "URDF"), (args.plot, "plot")):
        if path:
            check_writable(path, what=what)
    result = IdentificationResult.load_json(args.result)
    model = model_of_result(args, result, args.result)
    done = export_result(result, model, out=args.out, plot_path=args.plot, n_check=args.samples)
    if args.json:
        print(json.dumps(done["standard_parameters"], indent=2))
        return 0
    print(format_consistency_report(done["consistency"]))
    for note in done["notes"]:
        print(f"note: {note}")
    if "out" in done:
        print(f"wrote {done['out']} (reloaded: inverse dynamics match the exported parameters to "
              f"{done['reload_relative_error']:.1e} relative)")
    if "plot" in done:
        print(f"wrote {done['plot']}")
    return 0
