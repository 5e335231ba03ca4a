"""A real-like controller log from import to held-out validation: CLI route vs Python, accuracy, wall times.

The log comes from :mod:`dynid_env.backends.synthetic_log` (franka_panda, 21 s at a nominal
1 kHz, 1.5 periods of a Fourier excitation, logger jitter 0.7-8.8 ms, stale rows, the torque
4 ms late, position-locked ripple, an unknown Coulomb offset per joint).  Printed:

1. each CLI step's wall time (``dynid import``, ``dynid identify``, ``dynid validate``, each
   a fresh process, so the interpreter start and imports count);
2. the held-out relative error ||r||/||tau|| of the CLI route against the same computation in
   Python (the whole log processed once, then sliced), and against halves processed by hand
   (untrimmed cut edges) and as separate recordings (ends trimmed by the settling time);
3. the identified base parameters against the truth: |z| with the estimator's white-noise
   covariance and with ``--cov robust``.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/real_log.py [--seed 0] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from dynid_env.backends.synthetic_log import write_real_like_log  # noqa: E402
from dynid_env.experiment.log_import import load_foreign_csv  # noqa: E402
from dynid_env.identification.identify import identify, resolve_model  # noqa: E402
from dynid_env.processing.pipeline import ProcessingSettings, process, process_recording  # noqa: E402
from dynid_env.validation.torque_validation import log_validation_settings, validate_model  # noqa: E402

HOLDOUT = 0.3
FRICTION = "viscous,coulomb,offset"
DECIMATE = 5  # after the 5 Hz low-pass, 200 Hz of the 1 kHz samples carry the same information


def dynid(*argv, cwd) -> tuple[float, str]:
    exe = Path(sys.executable).with_name("dynid")
    t0 = time.perf_counter()
    out = subprocess.run([str(exe), *argv], cwd=cwd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise SystemExit(f"dynid {' '.join(argv)} failed:\n{out.stderr}")
    return wall, out.stdout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", metavar="DIR", help="work in DIR and keep the files")
    a = ap.parse_args()
    work = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="dynid-real-log-"))
    work.mkdir(parents=True, exist_ok=True)
    log = write_real_like_log(work / "log", seed=a.seed)
    print(f"log: {log.info['rows']} rows x {log.model.n_dof} joints ({log.info['stale_rows']} stale), steps "
          f"{1e3 * log.info['step_min']:.2f}-{1e3 * log.info['step_max']:.2f} ms, {log.robot}, seed {a.seed}")

    # -- 1. the CLI route, each step a fresh process ------------------------------------------------
    t_imp, _ = dynid("import", "log/log.csv", "--mapping", "log/mapping.toml", "-o", "rec.npz", "-r", log.robot,
                     cwd=work)
    ident = ["identify", "rec.npz", "--holdout", str(HOLDOUT), "--friction", FRICTION, "--cov", "robust"]
    t_id1, _ = dynid(*ident, "-o", "result_1khz.json", cwd=work)
    t_id, _ = dynid(*ident, "--decimate", str(DECIMATE), "-o", "result.json", cwd=work)
    t_val0, _ = dynid("validate", "result.json", "rec.npz", cwd=work)
    t_val, _ = dynid("validate", "result.json", "rec.npz", "-o", "validation.json", "--plots", "plots", cwd=work)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"wall time (s, a fresh process each; load average {load:.1f} on {os.cpu_count()} cores): import "
          f"{t_imp:.2f}, identify {t_id:.2f} (--decimate {DECIMATE}; {t_id1:.2f} at 1 kHz), validate {t_val0:.2f} "
          f"({t_val:.2f} with --plots)")
    val = json.loads((work / "validation.json").read_text())
    res = json.loads((work / "result.json").read_text())
    cli_raw, cli_proc = val["runs"]["raw"]["relative_error"], val["runs"]["processed"]["relative_error"]

    # -- 2. the same in Python: the whole log processed once, then sliced ---------------------------------
    rec = load_foreign_csv(log.log_path, log.mapping_path, robot=log.robot)
    model = resolve_model(log.robot, "base", friction=FRICTION)
    settings = ProcessingSettings(average=False, derivative="measured", decimate=DECIMATE)
    whole = process_recording(rec, settings)
    a0, b0 = whole.span
    cut = b0 - HOLDOUT * (b0 - a0)
    py = identify(whole, model, settings, "wls", window=(None, cut), covariance="robust")
    errs, vals = {}, {}
    for kind in ("raw", "processed"):
        p = process_recording(rec, log_validation_settings(settings, raw=kind == "raw"))
        vals[kind] = validate_model(model, py.theta, p, window=(cut, None))
        errs[kind] = vals[kind].relative_error
    print(f"held-out window [{cut:.4g}, {b0:.4g}) s, relative error ||r||/||tau||:")
    for kind, e_cli in (("raw", cli_raw), ("processed", cli_proc)):
        print(f"  {kind:9s} CLI {100 * e_cli:.4g} %, Python (processed once, sliced) {100 * errs[kind]:.4g} %: "
              f"differ by {100 * abs(e_cli - errs[kind]) / errs[kind]:.3g} % of it")

    # hand-split: each part filtered and differentiated on its own, cut edges kept (trim=0) or trimmed
    k = int(np.searchsorted(rec.t, cut))
    for label, trim, der in (("halves processed by hand, cut edges kept", 0.0, "measured"),
                             ("the same with numerical derivatives of q", 0.0, "numerical"),
                             ("separate recordings, ends trimmed by the settling time", None, "measured")):
        s = ProcessingSettings(average=False, derivative=der, trim=trim, decimate=DECIMATE)
        parts = [process(rec.t[lo:hi], rec.q[lo:hi], rec.tau_measured[lo:hi], s,
                         dq_measured=rec.dq[lo:hi] if der == "measured" else None)
                 for lo, hi in ((0, k), (k, rec.n_samples))]
        fit = identify(parts[0], model, s, "wls")
        raw = ProcessingSettings.from_dict(dict(s.to_dict(), filter_torque=False))
        test = process(rec.t[k:], rec.q[k:], rec.tau_measured[k:], raw,
                       dq_measured=rec.dq[k:] if der == "measured" else None)
        v = validate_model(model, fit.theta, test)
        print(f"  {label}: raw {100 * v.relative_error:.4g} %, max |r| {np.abs(v.residuals).max():.3g} N m "
              f"(whole log processed once, sliced: {100 * errs['raw']:.4g} %, max |r| "
              f"{np.abs(vals['raw'].residuals).max():.3g} N m)")

    # -- 3. the parameters against the truth --------------------------------------------------------
    truth = model.from_standard(log.theta)
    theta, std = np.array(res["theta"]), np.array(res["std"])
    std_white = np.array(res["extras"]["covariance"]["std_estimator"])
    z_r, z_w = (theta - truth) / std, (theta - truth) / std_white
    n = theta.size
    r1 = json.loads((work / "result_1khz.json").read_text())
    z1 = (np.array(r1["theta"]) - truth) / np.array(r1["std"])
    print(f"at 1 kHz (no decimation): max |z| {np.abs(z1).max():.2f} (--cov robust)")
    print(f"parameters ({n} base, CLI result) vs truth: --cov robust max |z| {np.abs(z_r).max():.2f}, "
          f"{int(np.sum(np.abs(z_r) <= 3))}/{n} within 3 sigma, rms z {np.sqrt(np.mean(z_r ** 2)):.2f}; "
          f"white-noise covariance max |z| {np.abs(z_w).max():.1f}, {int(np.sum(np.abs(z_w) <= 3))}/{n} within 3 sigma")
    off = [i for i, name in enumerate(res["param_names"]) if name.startswith("OFF")]
    print("Coulomb offsets (N m), estimate / truth: "
          + ", ".join(f"{res['param_names'][i]} {theta[i]:.3f}/{truth[i]:.3f}" for i in off))
    if not a.keep:
        import shutil

        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
