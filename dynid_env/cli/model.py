"""``dynid model``: show a robot's parameters, base parameters and a check against PyBullet."""

from __future__ import annotations

__all__ = ["register", "run"]

import argparse
import json

from dynid_env import paper_setup
from dynid_env.cli._common import add_robot_options, add_seed_option, limit_overrides, robot_options


def register(sub) -> None:
    p = sub.add_parser(
        "model",
        help="show a robot model: joints, limits, standard and base parameters",
        description="Load a robot (built-in name or URDF path) and print its joints and limits, its standard "
                    "parameters (order and nominal values), its numerical base parameters with their definitions, "
                    "and optionally a check of the regressor against PyBullet's inverse dynamics.",
    )
    add_robot_options(p, default_help=paper_setup.ROBOT, positional_alias=True, limits=True)
    p.add_argument("--check", action="store_true", help="compare Y(q, dq, ddq) @ theta with pybullet.calculateInverseDynamics on random states")
    p.add_argument("--samples", type=int, default=200, help="random states for --check and the base parameters [200]")
    add_seed_option(p, "seed of the random states")
    p.add_argument("--json", action="store_true", help="print one JSON document instead of text")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dynid_env.model.base_parameters import compute_base_parameters
    from dynid_env.model.robots import load_robot

    model = load_robot(args.robot or paper_setup.ROBOT, **robot_options(args), limits=limit_overrides(args))
    base = compute_base_parameters(model, seed=args.seed)
    report = None
    if args.check:
        from dynid_env.model.compiled_regressor import status
        from dynid_env.backends.bullet.reference import compare_with_pybullet

        report = compare_with_pybullet(model, n_samples=args.samples, seed=args.seed)
        report["regressor_code"] = status()
    if args.json:
        print(json.dumps({
            "robot": model.name, "n_dof": model.n_dof, "joints": model.joint_names, "limits": model.limits.to_dict(),
            "standard_parameters": dict(zip(model.param_names, model.theta.tolist())),
            "base_parameters": [{"name": n, "definition": e.split(" = ", 1)[1], "value": float(v)}
                                for n, e, v in zip(base.param_names, base.expressions, base.true_params)],
            "pybullet_check": report,
        }, indent=2))
        return 0 if report is None or report["passed"] else 1
    print(model.summary())
    beyond = model.metadata.get("beyond_tip")
    if beyond:
        done = "merged into the last link" if beyond["mode"] == "merge" else "dropped"
        print(f"  beyond the tip {model.tip_link!r}: {', '.join(beyond['links'])} ({beyond['mass']:.4g} kg) {done}")
    payload = model.metadata.get("payload")
    if payload:
        print(f"  payload on {payload['link']!r}: {payload['mass']:.4g} kg at {payload['com']} m, inertia {payload['inertia']}")
    print(f"\nstandard parameters ({model.n_params}; per joint: {' '.join(model.per_joint_names)}):")
    for j in range(model.n_dof):
        chunk = model.per_joint_names
        vals = model.theta[j * len(chunk):(j + 1) * len(chunk)]
        print("  " + "  ".join(f"{n}{j + 1}={v:.5g}" for n, v in zip(chunk, vals)))
    print(f"\nbase parameters ({base.n_params}, QR rank tolerance {base.rank_tolerance:g}):")
    for expr, val in zip(base.expressions, base.true_params):
        print(f"  {expr:<60s} = {val:.6g}")
    if base.unidentifiable:
        print(f"  no effect on the torques: {', '.join(base.unidentifiable)}")
    if report:
        print(f"\nregressor vs PyBullet inverse dynamics on {report['n_samples']} random states: "
              f"max |error| = {report['max_abs_error']:.2e} N·m (relative {report['relative_error']:.2e}, "
              f"max |tau| = {report['max_abs_torque']:.3g} N·m)")
        print(f"  computed by: {report['regressor_code']}")
        for note in report["notes"]:
            print(f"  note: {note}")
        verdict = "PASS" if report["passed"] else "FAIL"
        print(f"  {verdict}: relative error {report['relative_error']:.2e} "
              f"{'<=' if report['passed'] else '>'} threshold {report['tolerance']:g}")
    return 0 if report is None or report["passed"] else 1
