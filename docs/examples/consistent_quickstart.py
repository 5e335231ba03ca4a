"""Physically consistent identification quick start: sdp vs wls, the consistency report, URDF export,
and the simulator following the identified model.

Run: ``python docs/examples/consistent_quickstart.py [OUT_DIR]`` (tested by
tests/consistency/test_consistent_docs_example.py).  Needs the ``sdp`` extra
(``pip install "dynid-env[sdp]"``).
"""

import sys
from pathlib import Path

import numpy as np

from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.experiment.runner import run_experiment
from dynid_env.identification.identify import identify, resolve_model
from dynid_env.model.consistency import check_result, format_consistency_report
from dynid_env.model.robots import load_robot
from dynid_env.model.urdf_export import write_urdf
from dynid_env.paper.identification_study import random_trajectory
from dynid_env.processing.pipeline import ProcessingSettings


def main(out_dir="consistent_out"):
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    robot = load_robot("planar2")
    model = resolve_model("planar2", "base")               # 10 base parameters
    noise = np.sqrt([5.0832, 0.0499])                        # the paper's torque noise (N m)
    backend = PyBulletBackend(model=robot, torque_noise_std=noise)
    try:
        rec = run_experiment(backend, random_trajectory(robot.limits, seed=1), periods=2, seed=0)
    finally:
        backend.close()
    raw = ProcessingSettings(average=False, cutoff_hz=None)

    # 1. the consistent estimate: base parameters of an arm whose every link is physically possible
    result = identify(rec, model, raw, "sdp", sigma2=noise**2, estimator_options={"prior_weight": 1e-4})
    wls = identify(rec, model, raw, "wls", sigma2=noise**2)
    print("sdp - wls (in wls std):", np.round((result.theta - wls.theta) / wls.std, 3))

    # 2. the per-link report (for base parameters: of the consistent arm nearest the URDF that reproduces them)
    checked = check_result(result, model)
    print(format_consistency_report(checked))

    # 3. the identified arm as a URDF (what `dynid export result.json -o arm.urdf` writes)
    result.save_json(out / "result.json")
    write_urdf(robot, checked.standard_theta, out / "planar2_identified.urdf")
    identified = load_robot(str(out / "planar2_identified.urdf"))

    # 4. the simulator follows a model with changed parameters (no URDF file needed)
    sim = PyBulletBackend(model=robot.with_theta(checked.standard_theta))
    sim.close()
    return result, checked, identified


if __name__ == "__main__":
    main(*sys.argv[1:])
