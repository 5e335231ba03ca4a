"""The simulator's own bias on identified parameters, per arm: noise-free and noisy Mahalanobis d².

For every arm, in a temporary folder: ``dynid design -c dopt --starts 1 -T 10 --rate 20
--acceleration-limit 5`` (``--design random``: ``--random 0.8 --seed 1``, whose covariance is
wide enough to hide the bias), then ``dynid collect`` over 16 periods without sensor noise and
with ``--noise-std 0.5 --seed 2`` (optionally at other ``--control-rate``), ``dynid identify`` of
both with ``--noise-var`` the true variance.  Printed per arm: the noisy run's Mahalanobis distance
``d2 = (theta - truth)' cov^-1 (theta - truth)`` against its chi-square 99 % quantile, and the
noise-free run's distance in the noisy run's covariance (the part the simulation itself causes).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/simulation_bias.py [--arms franka_panda,kuka_iiwa,URDF]
        [--control-rate 2000] [--json out.json]

Extra environment variables are passed on to the ``dynid`` subprocesses.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

DEFAULT_ARMS = ("franka_panda", "kuka_iiwa", str(ROOT / "tests" / "data" / "xarm7_like.urdf"))


def dynid(args: list[str], cwd: Path) -> float:
    exe = shutil.which("dynid", path=str(Path(sys.executable).parent)) or shutil.which("dynid")
    cmd = ([exe] if exe else [sys.executable, "-m", "dynid_env.cli"]) + args
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"`dynid {' '.join(args)}` exited with {proc.returncode}:\n{proc.stderr.strip()}")
    return time.perf_counter() - t0


def mahalanobis2(result: dict, theta) -> float:
    err = np.asarray(theta) - np.array(result["truth"])
    return float(err @ np.linalg.solve(np.array(result["cov"]), err))


def bias(robot: str, work: Path, *, noise_std: float, periods: int, control_rate: float | None,
         design: str, derivative: str = "auto") -> dict:
    rate = [] if control_rate is None else ["--control-rate", f"{control_rate:g}"]
    how = ["--random", "0.8", "--seed", "1"] if design == "random" else ["-c", "dopt", "--starts", "1"]
    dynid(["design", "-r", robot, *how, "-T", "10", "--rate", "20", "--acceleration-limit", "5",
           "-o", "random", "--quiet"], work)
    wall = {}
    for name, noise in (("clean", []), ("noisy", ["--noise-std", f"{noise_std:g}", "--seed", "2"])):
        wall[f"collect {name}"] = dynid(["collect", "random/trajectory.json", "-r", robot, "-o", f"{name}.npz",
                                         "--periods", str(periods), *noise, *rate, "--quiet"], work)
        dynid(["identify", f"{name}.npz", "--noise-var", f"{noise_std ** 2:g}", "-o", f"{name}.json",
               "--no-consistency", "--derivative", derivative], work)
    noisy = json.loads((work / "noisy.json").read_text())
    clean = json.loads((work / "clean.json").read_text())
    n = len(noisy["theta"])
    err = np.array(clean["theta"]) - np.array(noisy["truth"])
    z = err / np.sqrt(np.diag(np.array(noisy["cov"])))
    return {"robot": robot, "n": n, "control_rate": control_rate or 1000.0,
            "d2_noise_free": mahalanobis2(noisy, clean["theta"]), "d2_noisy": mahalanobis2(noisy, noisy["theta"]),
            "chi2_99": float(stats.chi2.ppf(0.99, n)), "max_abs_z_noise_free": float(np.abs(z).max()),
            "worst": noisy["param_names"][int(np.argmax(np.abs(z)))], "wall": wall}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", default=",".join(DEFAULT_ARMS), help="comma-separated built-in names or URDF paths")
    ap.add_argument("--noise-std", type=float, default=0.5)
    ap.add_argument("--periods", type=int, default=16)
    ap.add_argument("--control-rate", type=float, default=None, help="collect's --control-rate (Hz) [1000]")
    ap.add_argument("--design", choices=("dopt", "random"), default="dopt",
                    help="the identification trajectory: D-optimal (one start, as docs/your-arm.md) or random "
                         "(--random 0.8 --seed 1) [dopt]")
    ap.add_argument("--derivative", default="auto", help="identify's --derivative [auto: the reference's]")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    figures = []
    root = Path(tempfile.mkdtemp(prefix="dynid-bias-"))
    try:
        for robot in a.arms.split(","):
            robot = str(Path(robot).resolve()) if Path(robot).is_file() else robot
            work = root / Path(robot).stem
            work.mkdir()
            f = bias(robot, work, noise_std=a.noise_std, periods=a.periods, control_rate=a.control_rate,
                      design=a.design, derivative=a.derivative)
            figures.append(f)
            print(f"{Path(robot).stem} ({f['n']} base parameters, {f['control_rate']:g} Hz): noise-free d2 "
                  f"{f['d2_noise_free']:.2f} (max |z| {f['max_abs_z_noise_free']:.2f}, {f['worst']}), noisy d2 "
                  f"{f['d2_noisy']:.1f} (chi2 99 % {f['chi2_99']:.1f}); collect wall "
                  + ", ".join(f"{k} {v:.1f} s" for k, v in f["wall"].items()), flush=True)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    if a.json:
        Path(a.json).write_text(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
