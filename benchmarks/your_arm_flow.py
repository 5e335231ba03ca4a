"""The whole flow of docs/your-arm.md from the command line, per arm, with the figures of issue 17.

For every arm, in a temporary folder, the commands of docs/your-arm.md are run as subprocesses
(``dynid design`` random / D-optimal / validation, ``dynid collect`` with torque-sensor noise,
``dynid identify --noise-from``, ``dynid validate``) and this is printed:

* design: the best start's feasibility, F2 and cond, the home posture (first sample) inside the
  limits, wall time;
* collect: the safety verdict of each run (stop reason, events, clamped steps; ``any refusal``),
  the tracking line ``dynid collect`` prints;
* identify: the number of base parameters, max |z| against the simulation truth (the result's
  ``truth``: the URDF's own base parameters, the arm that was simulated), the Mahalanobis distance
  ``d2 = (theta - truth)' cov^-1 (theta - truth)`` with the chi-square 99 % quantile of as many
  degrees of freedom, and the Bonferroni 3-sigma-equivalent bound on max |z|;
* with ``--noise-seeds 11,12``: the identification run again with those noise seeds (d2, max |z|);
* the same identification run without sensor noise: the Mahalanobis distance of its estimate (in
  the noisy run's covariance) is the part of the distance the simulation itself causes (bias);
* validate: the residual RMS per joint over the sensor noise std (1 = the noise only);
* the wall time of every step.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/your_arm_flow.py [--arms z1_like,so100_like] [--json out.json]

Default: franka_panda, kuka_iiwa, xarm6, z1_like, so100_like (about 10 minutes on 2 busy cores).
Wall times depend on the machine's load.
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
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

#: per arm: the torque-sensor noise std (N m) and the design's acceleration bound (rad/s^2)
ARMS = {
    "franka_panda": {"noise_std": 0.5, "acc": 5.0},
    "kuka_iiwa": {"noise_std": 0.5, "acc": 5.0},
    "xarm6": {"noise_std": 0.5, "acc": 5.0},
    "z1_like": {"noise_std": 0.2, "acc": 5.0},
    "so100_like": {"noise_std": 0.02, "acc": 5.0},
}


def dynid_command() -> list[str]:
    exe = shutil.which("dynid", path=str(Path(sys.executable).parent)) or shutil.which("dynid")
    return [exe] if exe else [sys.executable, "-m", "dynid_env.cli"]


def run(args: list[str], cwd: Path, log: list) -> tuple[str, float]:
    """Run ``dynid ARGS`` in ``cwd``; returns (stdout, wall seconds).  A failure raises with stderr."""
    t0 = time.perf_counter()
    proc = subprocess.run(dynid_command() + args, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    log.append({"command": "dynid " + " ".join(args), "status": proc.returncode, "wall": wall})
    if proc.returncode != 0:
        raise RuntimeError(f"`dynid {' '.join(args)}` exited with {proc.returncode}:\n{proc.stderr.strip()}")
    return proc.stdout, wall


def z_figures(result: dict, level: float = 0.99) -> dict:
    """max |z|, the Mahalanobis distance of the estimate from the truth, its chi-square quantile and the
    Bonferroni-corrected 3-sigma-equivalent bound on max |z| (two-sided 0.27 % shared by n parameters)."""
    theta, truth = np.array(result["theta"]), np.array(result["truth"])
    cov = np.array(result["cov"])
    err = theta - truth
    z = err / np.sqrt(np.diag(cov))
    n = err.size
    d2 = float(err @ np.linalg.solve(cov, err))
    alpha3 = 2 * stats.norm.sf(3.0)
    return {"n": n, "max_abs_z": float(np.abs(z).max()), "worst": result["param_names"][int(np.argmax(np.abs(z)))],
            "mahalanobis2": d2, "chi2_quantile": float(stats.chi2.ppf(level, n)), "level": level,
            "bonferroni_z": float(stats.norm.isf(alpha3 / (2 * n)))}


def safety_of(path: Path) -> dict:
    """The safety record ``dynid collect`` wrote into the recording's metadata."""
    from dynid_env.experiment.recording import Recording

    meta = Recording.load(path).metadata
    s = meta.get("safety", {})
    return {"complete": meta.get("complete"), "reason": s.get("reason"), "clamped_steps": s.get("clamped_steps"),
            "events": [e.get("reason") for e in s.get("events", [])]}


def flow(robot: str, work: Path, *, noise_std: float, acc: float, period: float, rate: float, starts: int,
         periods: int, clean: bool = True, extra_seeds=(), control_rate: float | None = None) -> dict:
    """docs/your-arm.md on ``robot`` in ``work``; returns the figures."""
    log: list = []
    walls: dict = {}
    common = ["-T", f"{period:g}", "--rate", f"{rate:g}", "--acceleration-limit", f"{acc:g}"]
    noise = ["--noise-std", f"{noise_std:g}"] + ([] if control_rate is None else ["--control-rate", f"{control_rate:g}"])
    _, walls["design random"] = run(["design", "-r", robot, "--random", "0.8", *common, "--seed", "1", "-o", "random",
                                     "--quiet"], work, log)
    _, walls["design dopt"] = run(["design", "-r", robot, "-c", "dopt", "--starts", str(starts), *common, "-o",
                                   "design", "--quiet"], work, log)
    _, walls["design validation"] = run(["design", "-r", robot, "--random", "0.8", *common, "--seed", "7", "-o",
                                         "validation", "--quiet"], work, log)
    summary = json.loads((work / "design" / "summary.json").read_text())
    best = summary["starts"][summary["best_index"]]
    lim = summary["settings"]["limits"]
    home = np.array(summary["settings"]["q_home"])
    homes = {}
    for name in ("random", "design", "validation"):
        rows = [r for r in (work / name / "trajectory.csv").read_text().splitlines() if not r.startswith("#")]
        header, first = rows[0].split(","), np.array(rows[1].split(","), float)
        cols = [i for i, h in enumerate(header) if h.startswith("q")]
        homes[name] = bool(np.allclose(first[cols], home, atol=1e-9))  # and at rest there: the design checks it
    inside = bool(np.all((home > np.array(lim["lower"])) & (home < np.array(lim["upper"]))))
    tracking, safety = {}, {}
    for traj, out, n_periods, seed in (("random", "noise.npz", 2, 1), ("design", "ident.npz", periods, 2),
                                       ("validation", "val.npz", 1, 3)):
        stdout, walls[f"collect {out}"] = run(["collect", f"{traj}/trajectory.json", "-r", robot, "-o", out,
                                                "--periods", str(n_periods), *noise, "--seed", str(seed), "--quiet"],
                                               work, log)
        tracking[out] = [line for line in stdout.splitlines() if line.startswith(("tracking", "warning"))]
        safety[out] = safety_of(work / out)
    _, walls["identify"] = run(["identify", "ident.npz", "--noise-from", "noise.npz", "-o", "result.json"], work, log)
    result = json.loads((work / "result.json").read_text())
    stdout, walls["validate"] = run(["validate", "result.json", "val.npz", "--json"], work, log)
    rms = np.array(json.loads(stdout)["rms"])
    others = []
    for seed in extra_seeds:  # the same identification run with other noise draws: how the distance spreads
        _, walls[f"collect+identify seed {seed}"] = run(["collect", "design/trajectory.json", "-r", robot, "-o",
                                                         f"ident{seed}.npz", "--periods", str(periods), *noise,
                                                         "--seed", str(seed), "--quiet"], work, log)
        _, wall = run(["identify", f"ident{seed}.npz", "--noise-from", "noise.npz", "-o", f"result{seed}.json",
                       "--no-consistency"], work, log)
        walls[f"collect+identify seed {seed}"] += wall
        others.append({"seed": seed, **z_figures(json.loads((work / f"result{seed}.json").read_text()))})
    bias = None
    if clean:  # the same run without sensor noise: what the simulation itself puts between estimate and truth
        _, walls["collect clean.npz"] = run(["collect", "design/trajectory.json", "-r", robot, "-o", "clean.npz",
                                             "--periods", str(periods), "--seed", "2", "--quiet", *noise[2:]], work, log)
        _, walls["identify clean"] = run(["identify", "clean.npz", "--noise-var", f"{noise_std ** 2:g}", "-o",
                                          "clean.json", "--no-consistency"], work, log)
        err = np.array(json.loads((work / "clean.json").read_text())["theta"]) - np.array(result["truth"])
        cov = np.array(result["cov"])
        z0 = err / np.sqrt(np.diag(cov))
        bias = {"mahalanobis2": float(err @ np.linalg.solve(cov, err)), "max_abs_z": float(np.abs(z0).max()),
                "worst": result["param_names"][int(np.argmax(np.abs(z0)))]}
    refused = any(s["reason"] is not None or not s["complete"] for s in safety.values())
    return {
        "robot": robot, "noise_std": noise_std, "control_rate": control_rate or 1000.0,
        "design": {"feasible": bool(best["feasible"]), "F2": best["criteria"]["dopt"], "cond": best["criteria"]["cond"],
                   "torque_relative_max": max(best["torque"]["relative"]) if best.get("torque") else None,
                   "home": home.tolist(), "home_inside_limits": inside, "trajectories_start_at_home": homes},
        "safety": safety, "any_refusal": refused, "tracking": tracking,
        "identify": {**z_figures(result), "sigma2_measured": result["sigma2_assumed"], "noise_free": bias,
                     "other_seeds": others},
        "validate": {"rms": rms.tolist(), "ratio": (rms / noise_std).tolist(), "max_ratio": float((rms / noise_std).max())},
        "wall": walls, "commands": log,
    }


def verdicts(f: dict) -> list[str]:
    """What fails among the issue's figures."""
    out = []
    d, i = f["design"], f["identify"]
    if not d["feasible"]:
        out.append("design infeasible")
    if not (d["home_inside_limits"] and all(d["trajectories_start_at_home"].values())):
        out.append("home posture")
    if f["any_refusal"]:
        out.append("safety refusal")
    if i["max_abs_z"] > 3:
        out.append(f"max|z| {i['max_abs_z']:.2f} > 3 ({i['worst']})")
    if i["mahalanobis2"] > i["chi2_quantile"]:
        out.append(f"Mahalanobis {i['mahalanobis2']:.1f} > chi2 {i['chi2_quantile']:.1f}")
    if f["validate"]["max_ratio"] > 1.1:
        out.append(f"RMS/noise {f['validate']['max_ratio']:.2f} > 1.1")
    return out


def report(f: dict) -> str:
    d, i, v = f["design"], f["identify"], f["validate"]
    lines = [f"== {f['robot']} (noise std {f['noise_std']:g} N m, control rate {f['control_rate']:g} Hz)",
             f"design: feasible {d['feasible']}, F2 {d['F2']:.2f}, cond {d['cond']:.1f}, peak torque "
             f"{d['torque_relative_max']:.2f} of the limit, home inside the limits {d['home_inside_limits']}, "
             f"every trajectory starts at home {all(d['trajectories_start_at_home'].values())}",
             "collect: " + "; ".join(f"{k} reason={s['reason']} complete={s['complete']} clamped={s['clamped_steps']} "
                                     f"events={s['events']}" for k, s in f["safety"].items())
             + f" -> any refusal: {f['any_refusal']}",
             *(f"  {k}: {line}" for k, lines_ in f["tracking"].items() for line in lines_),
             f"identify: {i['n']} base parameters, max |z| {i['max_abs_z']:.2f} ({i['worst']}; Bonferroni 3-sigma "
             f"bound {i['bonferroni_z']:.2f}), Mahalanobis d2 {i['mahalanobis2']:.1f} (chi2_{i['n']} "
             f"{i['level']:.0%} quantile {i['chi2_quantile']:.1f})",
             *([] if i["noise_free"] is None else [
                 f"  noise-free recording's estimate (the simulation's own bias, in the noisy run's std): "
                 f"Mahalanobis d2 {i['noise_free']['mahalanobis2']:.1f}, max |z| {i['noise_free']['max_abs_z']:.2f} "
                 f"({i['noise_free']['worst']})"]),
             *([] if not i["other_seeds"] else [
                 f"  other noise seeds {[o['seed'] for o in i['other_seeds']]}: Mahalanobis d2 "
                 f"{[round(o['mahalanobis2'], 1) for o in i['other_seeds']]}, max |z| "
                 f"{[round(o['max_abs_z'], 2) for o in i['other_seeds']]}"]),
             f"validate: RMS / noise std per joint {np.round(v['ratio'], 3).tolist()} (max {v['max_ratio']:.3f})",
             "wall (s): " + ", ".join(f"{k} {w:.1f}" for k, w in f["wall"].items()),
             "verdict: " + ("; ".join(verdicts(f)) or "all figures pass")]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", default=",".join(ARMS), help="comma-separated built-in names or URDF paths")
    ap.add_argument("--period", "-T", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--starts", type=int, default=1)
    ap.add_argument("--periods", type=int, default=16, help="periods of the identification run")
    ap.add_argument("--noise-std", type=float, default=None, help="override every arm's noise std (N m)")
    ap.add_argument("--noise-seeds", default="", help="extra noise seeds of the identification run, comma "
                    "separated (the distance's spread over draws; seed 2 is the flow's own)")
    ap.add_argument("--control-rate", type=float, default=None, help="collect's --control-rate (Hz) [collect's 1000]")
    ap.add_argument("--no-clean", action="store_true", help="skip the noise-free run (the simulation's bias)")
    ap.add_argument("--json", default=None, help="write the figures to this JSON file")
    ap.add_argument("--keep", default=None, help="run in this folder (kept) instead of a temporary one")
    a = ap.parse_args(argv)
    figures, failed = [], []
    root = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="dynid-your-arm-"))
    try:
        for robot in a.arms.split(","):
            spec = ARMS.get(robot, {"noise_std": 0.5, "acc": 5.0})
            work = root / Path(robot).stem
            work.mkdir(parents=True, exist_ok=True)
            try:
                f = flow(robot, work, noise_std=a.noise_std or spec["noise_std"], acc=spec["acc"], period=a.period,
                         rate=a.rate, starts=a.starts, periods=a.periods, clean=not a.no_clean,
                         extra_seeds=[int(x) for x in a.noise_seeds.split(",") if x],
                         control_rate=a.control_rate)
            except RuntimeError as exc:
                print(f"== {robot}: FAILED\n{exc}", flush=True)
                failed.append({"robot": robot, "error": str(exc)})
                continue
            figures.append(f)
            print(report(f), flush=True)
    finally:
        if not a.keep:
            shutil.rmtree(root, ignore_errors=True)
    if a.json:
        Path(a.json).write_text(json.dumps({"figures": figures, "failed": failed}, indent=1))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
