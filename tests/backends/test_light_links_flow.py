"""Issue 17 section 6: a simulated arm with a light wrist and its URDF friction tracks and identifies.

The xArm7-like arm (tests/data/xarm7_like.urdf: link 7 of 0.2 kg, ZZ7 = 1.4e-4 kg m^2, URDF
damping 2 and friction 1 on every joint) through the command-line flow of docs/your-arm.md:
random trajectories for the noise and the estimate, ``collect`` with 0.5 N m sensor noise,
``identify --noise-from``.  With the explicit friction update this test's runs had (before the
implicit update; sub-steps of 0.1 ms, Coulomb smoothed over 0.58 rad/s on joint 7) joint 7 off
its reference by 0.32 rad (noise run) and 0.51 rad, FC7 = 0.15 for 1.0 (40 std off) and a
squared Mahalanobis distance of 2385; now 0.11 mrad at most, max |z| 2.02, distance² 53.8 for
57 parameters.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dynid_env.cli import main
from dynid_env.experiment.recording import Recording

XARM7 = str(Path(__file__).resolve().parents[1] / "data" / "xarm7_like.urdf")


def test_xarm7_like_with_its_urdf_friction_tracks_and_identifies_within_three_sigma(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    common = ["-r", XARM7, "--random", "0.8", "-T", "6", "--rate", "20", "--acceleration-limit", "5", "--quiet"]
    assert main(["design", *common, "--seed", "1", "-o", "random"]) == 0
    assert main(["design", *common, "--seed", "5", "-o", "ident"]) == 0
    assert main(["collect", "random/trajectory.json", "-r", XARM7, "-o", "noise.npz", "--periods", "2",
                 "--noise-std", "0.5", "--seed", "1", "--quiet"]) == 0
    assert main(["collect", "ident/trajectory.json", "-r", XARM7, "-o", "ident.npz", "--periods", "4",
                 "--noise-std", "0.5", "--seed", "2", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "tracking: max |q - q_ref|" in out and "warning" not in out
    for name in ("noise.npz", "ident.npz"):
        rec = Recording.load(tmp_path / name)
        assert rec.metadata["physics_dt"] == 1e-3  # no sub-steps needed
        q_err = np.abs(rec.q - rec.q_ref).max(axis=0)
        assert q_err.max() < 3e-3, q_err  # was 0.32 rad (noise) and 0.51 rad (ident) on joint 7
    assert main(["identify", "ident.npz", "--noise-from", "noise.npz", "-o", "result.json"]) == 0
    res = json.loads((tmp_path / "result.json").read_text())
    theta, truth, cov = np.array(res["theta"]), np.array(res["truth"]), np.array(res["cov"])
    z = (theta - truth) / np.sqrt(np.diag(cov))
    names = res["param_names"]
    assert len(z) == 57 and np.abs(z).max() < 3.0, dict(zip(names, np.round(z, 2)))
    d2 = float((theta - truth) @ np.linalg.solve(cov, theta - truth))
    assert d2 < 100.0, d2  # chi-square with 57 degrees of freedom: mean 57, 99.9 % quantile 99.6
    j = names.index("FC7")
    assert abs(theta[j] - 1.0) < 0.05  # was 0.15


def test_computed_torque_keeps_its_stiffness_on_a_friction_dominated_link(tmp_path):
    """A 1.4e-4 kg m^2 rotor with Fv = 2 N m s/rad, held at 0 from a 10 mrad error at 1 kHz.

    The inertia-scaled PD alone gives M ë + (Fv + M kd) ė + M kp e = 0: a slow pole at
    M kp / Fv = 0.06 rad/s, the error barely moves in 0.5 s.  friction_stiffness adds Fv kp/kd e:
    the slow pole is then near -kp/kd = -15 rad/s, exp(-7.5) after 0.5 s.
    """
    import warnings

    from dynid_env.backends.pybullet_backend import PyBulletBackend
    from dynid_env.experiment.controllers import ComputedTorque
    from dynid_env.model.robots import load_robot
    from test_implicit_friction import rotor_urdf

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = load_robot(rotor_urdf(tmp_path, inertia=1.4e-4, damping=2.0, friction=0.0))
    k = 500
    ref = (np.arange(k) * 1e-3, np.zeros((k, 1)), np.zeros((k, 1)), np.zeros((k, 1)))
    final = {}
    for stiff in (False, True):
        ctrl = ComputedTorque(model, friction_stiffness=stiff)
        ctrl.plan(*ref, 1e-3)
        with PyBulletBackend(model=model) as b:
            s = b.reset([0.01])
            errs = []
            for i in range(k):
                s = b.step(ctrl(i, s.q, s.dq))
                errs.append(-s.q[0])
        errs = np.abs(errs)
        assert np.all(np.diff(errs) <= 1e-12)  # monotone decay, no ringing, in both cases
        final[stiff] = errs[-1]
    assert final[False] > 0.9 * 0.01  # 0.06 rad/s: exp(-0.03)
    assert final[True] < 0.01 * np.exp(-7.5) * 1.5
    assert "friction_stiffness=False" in repr(ComputedTorque(model, friction_stiffness=False))
