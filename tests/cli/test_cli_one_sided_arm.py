"""The flow of docs/your-arm.md from the command line on an arm whose shoulder and elbow ranges exclude
0 (the built-in z1_like: joint 2 in [0, 2.97], joint 3 in [-2.88, 0]; issue 17): the designs rest at
the home posture inside the limits, collect runs them without a safety refusal, the estimate agrees
with the simulated truth within its own uncertainty and the validation residual is the sensor noise.

"Within 3 sigma" for 48 parameters from one seeded run is checked the way it can hold by design:

* the Mahalanobis distance ``d2 = (theta - truth)' cov^-1 (theta - truth)`` below the chi-square
  quantile of 48 degrees of freedom at 0.999 (all parameters jointly, correlations included);
* max |z| below the Bonferroni-corrected 3-sigma equivalent: each of the n parameters at the two-sided
  level 0.27 % / n (z = 4.03 for n = 48), so that all n together are within it with the probability
  one parameter is within 3 sigma.  A plain max |z| <= 3 over 48 independent-ish z fails for about
  one seed in eight even when every standard deviation is right.
"""

import json

import numpy as np
from scipy import stats

from dynid_env.cli import main
from dynid_env.experiment.recording import Recording
from dynid_env.model.robots import load_robot
from dynid_env.trajectory.fourier import FourierTrajectory

NOISE = 0.2  # N m, the torque sensors' std


def test_the_your_arm_flow_on_an_arm_with_one_sided_ranges(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    model = load_robot("z1_like")
    lower, upper = model.limits.lower, model.limits.upper
    assert lower[1] == 0 and upper[2] == 0  # the ranges this test is about
    size = ["-N", "3", "-T", "8", "--rate", "10", "--acceleration-limit", "5", "--quiet"]
    assert main(["design", "-r", "z1_like", "--random", "0.8", *size, "--seed", "1", "-o", "random"]) == 0
    assert main(["design", "-r", "z1_like", "-c", "dopt", "--starts", "1", "--maxiter", "40", *size,
                 "-o", "design"]) == 0
    assert main(["design", "-r", "z1_like", "--random", "0.8", *size, "--seed", "7", "-o", "validation"]) == 0
    home = (lower + upper) / 2  # --home mid, the default
    t = np.linspace(0.0, 8.0, 801)
    for name in ("random", "design", "validation"):
        traj = FourierTrajectory.load_json(tmp_path / name / "trajectory.json")
        q, dq, _ = traj.sample(np.array([0.0, 8.0]))
        np.testing.assert_allclose(q, [home, home], atol=1e-9)  # starts and ends at the home posture ...
        np.testing.assert_allclose(dq, 0.0, atol=1e-9)          # ... at rest
        qs = traj.sample(t)[0]
        assert np.all(qs >= lower - 1e-9) and np.all(qs <= upper + 1e-9), name  # and stays inside the ranges
    summary = json.loads((tmp_path / "design" / "summary.json").read_text())
    assert summary["starts"][summary["best_index"]]["feasible"]

    noise = ["--noise-std", str(NOISE), "--quiet"]
    for traj, out, periods, seed in (("random", "noise.npz", 2, 1), ("design", "ident.npz", 5, 2),
                                     ("validation", "val.npz", 1, 3)):
        assert main(["collect", f"{traj}/trajectory.json", "-r", "z1_like", "-o", out, "--periods", str(periods),
                     "--seed", str(seed), *noise]) == 0
        meta = Recording.load(out).metadata
        assert meta["complete"] and meta["safety"]["reason"] is None and meta["safety"]["events"] == [], out
        assert meta["safety"]["clamped_steps"] == 0, out

    assert main(["identify", "ident.npz", "--noise-from", "noise.npz", "-o", "result.json", "--no-consistency"]) == 0
    res = json.loads((tmp_path / "result.json").read_text())
    theta, truth, cov = np.array(res["theta"]), np.array(res["truth"]), np.array(res["cov"])
    n = theta.size
    assert n == 48
    err = theta - truth
    d2 = err @ np.linalg.solve(cov, err)
    assert d2 < stats.chi2.ppf(0.999, n), d2
    z = err / np.sqrt(np.diag(cov))
    bonferroni = stats.norm.isf(2 * stats.norm.sf(3.0) / (2 * n))
    assert 4.0 < bonferroni < 4.1
    assert np.abs(z).max() < bonferroni, (res["param_names"][int(np.argmax(np.abs(z)))], np.abs(z).max())

    capsys.readouterr()
    assert main(["validate", "result.json", "val.npz", "--json"]) == 0
    rms = np.array(json.loads(capsys.readouterr().out)["rms"])
    assert np.all(np.abs(rms / NOISE - 1) < 0.1), rms  # the residual is the sensor noise, within 10 %


def test_the_robot_option_help_names_every_builtin():
    import re

    from dynid_env.cli._common import ROBOT_HELP
    from dynid_env.model.robots import BUILTIN_ROBOTS

    assert re.search(r"\((.*)\)", ROBOT_HELP).group(1).split(", ") == list(BUILTIN_ROBOTS)
