r"""The paper's identification study (Tables 4-6, Figures 4, 7, 8), reproduced in simulation.

:func:`run_identification_study` does, on the built-in planar2 arm with the
paper's 9 base parameters (:class:`~dynid_env.model.planar2_paper.Planar2PaperModel`):

1. **Noise characterisation** (§4.2, Figure 4): a random, non-optimised
   Fourier trajectory is run; OLS on the raw samples gives the per-joint
   residual variances :math:`\hat\sigma_j^2`.
2. **Designs**: F1 (cond), F2 (-log det FIM), F3 (goal attainment) and F4
   (cond s.t. F2 <= -75) trajectories from :func:`dynid_env.design.optimizer.design_trajectory`,
   with :math:`\hat\Sigma` from step 1.
3. **Identification** (Table 4): each trajectory is run for ``periods``
   periods, the first is dropped, the rest averaged, low-passed (2nd order,
   5 Hz, zero phase) and differentiated analytically through the reference;
   WLS with :math:`\hat\Sigma / K` gives :math:`p_b` and the relative standard
   deviations (in %).
4. **Noise sensitivity** (Table 5): the F2 and F4 estimates with the assumed
   noise (5.0832, 0.0499), (0.0516, 0.0161) and (8, 1).
5. **Validation** (Table 6, Figures 7 and 8): the F4 estimate predicts the
   torques of its own and of a different (the F1) trajectory from the measured
   positions; RMS per joint on raw samples.

Each table is written as Markdown and CSV with the paper's numbers beside the
simulated ones; the truth is known in simulation and shown too.  The data
source is PyBullet (``source="pybullet"``, the default) or the model itself
plus Gaussian noise (``source="model"``, fast, for tests).
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np

from dynid_env import paper_setup
from dynid_env.errors import InputError
from dynid_env.identification.identify import identify, resolve_model
from dynid_env.validation.torque_validation import plot_torques, validate_model, validation_settings
from dynid_env.identification.noise import characterise_noise, plot_noise, raw_settings
from dynid_env.processing.pipeline import ProcessingSettings, process_recording
from dynid_env.experiment.recording import Recording
from dynid_env.trajectory.fourier import FourierTrajectory

__all__ = ["run_identification_study", "PAPER_TABLE4", "PAPER_TABLE5", "PAPER_TABLE6", "PAPER_SIGMA2",
           "random_trajectory", "simulate_recording"]

# the paper's setup, from the one module that spells it (the names stay for callers)
PAPER_SIGMA2 = paper_setup.SIGMA2
PERIOD, RATE = paper_setup.PERIOD, paper_setup.RATE

#: Table 4 of the paper: criterion -> (p_b[9], sigma_i[9] in %, mean sigma)
PAPER_TABLE4 = {
    "F1": ([0.0157, 0.0894, 0.0023, 4.1514, 1.2168, 0.1253, 0.1982, 0.1123, 0.0692],
           [1.99, 0.2, 9.5, 0.009, 0.018, 0.34, 0.087, 0.37, 0.21], 1.41),
    "F2": ([0.0235, 0.0241, 0.0017, 3.9575, 1.2257, 0.0918, 0.0675, 0.0429, 0.1072],
           [0.94, 0.22, 4.5, 0.011, 0.017, 0.38, 0.46, 0.55, 0.23], 0.81),
    "F3": ([0.1161, 0.0216, 0.0363, 4.0847, 1.2357, 0.0146, 0.1390, 0.0273, 0.0767],
           [0.56, 0.95, 0.57, 0.036, 0.08, 6.91, 0.91, 3.37, 1.65], 1.67),
    "F4": ([0.1088, 0.0126, 0.0329, 4.0530, 1.2641, 0.0742, 0.2511, 0.0259, 0.0930],
           [0.81, 1.3, 0.86, 0.049, 0.11, 1.85, 0.69, 4.84, 1.84], 1.37),
}
#: Table 5: (criterion, noise) -> p_b[9]
NOISE_LEVELS = paper_setup.NOISE_LEVELS
PAPER_TABLE5 = {
    ("F2", NOISE_LEVELS[0]): [0.0235, 0.0241, 0.0017, 3.9575, 1.2257, 0.0918, 0.0675, 0.0429, 0.1072],
    ("F2", NOISE_LEVELS[1]): [0.0458, 0.0065, 0.0189, 3.9864, 1.2145, 0.0340, 0.0972, 0.0533, 0.1111],
    ("F2", NOISE_LEVELS[2]): [0.0384, 0.0123, 0.0132, 3.9776, 1.2161, 0.0526, 0.0876, 0.0486, 0.1083],
    ("F4", NOISE_LEVELS[0]): [0.1088, 0.0126, 0.0329, 4.0530, 1.2641, 0.0742, 0.2511, 0.0259, 0.0930],
    ("F4", NOISE_LEVELS[1]): [0.1072, 0.0100, 0.0313, 4.0530, 1.2492, 0.0747, 0.2509, 0.0280, 0.0923],
    ("F4", NOISE_LEVELS[2]): [0.1079, 0.0113, 0.0321, 4.0528, 1.2579, 0.0745, 0.2510, 0.0269, 0.0972],
}
#: Table 6: RMS (N m) per joint on the F4 and the validation trajectory
PAPER_TABLE6 = {"F4": (0.227, 0.127), "validation": (0.235, 0.195)}

CRITERIA = {"F1": ("F1", None), "F2": ("F2", None),
            "F3": ("F3", {"goal_cond": paper_setup.F3_GOALS[0], "goal_dopt": paper_setup.F3_GOALS[1]}),
            "F4": ("F4", {"omega2": paper_setup.F4_DOPT_BOUND})}


def random_trajectory(limits, *, seed: int = 0, n_harmonics: int = paper_setup.N_HARMONICS, period: float = PERIOD,
                      fill: float = 0.8) -> FourierTrajectory:
    """A random (non-optimised) Fourier trajectory filling ``fill`` of the tightest joint limit."""
    rng = np.random.default_rng(seed)
    n = len(limits.velocity)
    base = FourierTrajectory(rng.normal(size=(n, n_harmonics)), rng.normal(size=(n, n_harmonics)), np.zeros(n), period)
    t = np.arange(int(round(period * RATE)) * 4) / (4 * RATE)
    q, dq, ddq = base.sample(t)
    qmax = np.minimum(np.abs(limits.lower), np.abs(limits.upper))
    scale = fill * min(np.min(qmax / np.abs(q).max(axis=0)), np.min(limits.velocity / np.abs(dq).max(axis=0)),
                       np.min(limits.acceleration / np.abs(ddq).max(axis=0)))
    return FourierTrajectory(base.a * scale, base.b * scale, np.zeros(n), period)


def simulate_recording(trajectory, *, periods: int, noise_std, seed: int, source: str = "pybullet",
                       paper_model=None) -> Recording:
    """Run ``trajectory`` for ``periods`` periods: on PyBullet, or on the model itself plus Gaussian torque noise."""
    noise_std = np.asarray(noise_std, dtype=float)
    if source == "pybullet":
        from dynid_env.backends.pybullet_backend import PyBulletBackend
        from dynid_env.experiment.runner import run_experiment

        backend = PyBulletBackend(torque_noise_std=noise_std)
        try:
            return run_experiment(backend, trajectory, periods=periods, seed=seed)
        finally:
            close = getattr(backend, "close", None)
            if callable(close):
                close()
    if source != "model":
        raise InputError(f"source must be 'pybullet' or 'model', got {source!r}")
    m = int(round(trajectory.period * RATE))
    t = np.arange(periods * m) / RATE
    q, dq, ddq = trajectory.sample(t)
    tau = paper_model.inverse_dynamics(q, dq, ddq)
    tau = tau + np.random.default_rng(seed).normal(size=tau.shape) * noise_std
    return Recording(t=t, q=q, tau_measured=tau, dq=dq, q_ref=q, dq_ref=dq, ddq_ref=ddq,
                     period_boundaries=np.arange(periods + 1) * m, metadata={"source": "model", "seed": seed})


def _criteria_of(pm, trajectory, sigma2) -> dict:
    from dynid_env.design.optimizer import evaluate_all_criteria

    t = np.arange(int(round(trajectory.period * RATE))) / RATE
    q, dq, ddq = trajectory.sample(t)
    W = pm.regressor(q, dq, ddq).reshape(-1, pm.n_params)
    return {k: float(v) for k, v in evaluate_all_criteria(W, np.tile(sigma2, t.size)).items()}


def _write_table(out: Path, stem: str, header: list, rows: list, title: str, note: str = "") -> None:
    with open(out / f"{stem}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)

    def fmt(x):
        if isinstance(x, float):
            return f"{x:.4g}"
        return str(x)

    lines = [f"## {title}", ""]
    if note:
        lines += [note, ""]
    lines.append("| " + " | ".join(header) + " |")
    lines.append("|" + "|".join("---" if i == 0 else "---:" for i in range(len(header))) + "|")
    lines += ["| " + " | ".join(fmt(x) for x in r) + " |" for r in rows]
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")


def run_identification_study(out_dir, *, quick: bool = False, seed: int = 0, source: str = "pybullet",
                             periods: int | None = None, starts: int | None = None, trajectories: dict | None = None,
                             progress=None) -> dict:
    """Reproduce Tables 4-6 and Figures 4, 7, 8 in ``out_dir`` (Markdown, CSV, PNG); return a summary dict.

    Parameters
    ----------
    quick : bool
        Fewer periods (4 instead of 16), one design start, fewer F1/F2 iterations.
    seed : int
        Seeds the random trajectory, the designs and the sensor noise.
    source : {"pybullet", "model"}
        Where the recordings come from (see :func:`simulate_recording`).
    periods, starts : int, optional
        Override the periods per experiment (the first is dropped) and the design starts.
    trajectories : dict, optional
        ``{"F1": FourierTrajectory, ...}`` to use instead of designing (e.g. saved designs).
    progress : callable(str), optional
        Called with a short message after each stage.
    """
    from dynid_env.design.optimizer import design_trajectory
    from dynid_env.model.robots import load_robot

    t_start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda msg: None)
    periods = int(periods or (4 if quick else 16))
    if periods < 2:
        raise InputError(f"periods must be >= 2 (the first is dropped as transient), got {periods}")
    starts = int(starts or (1 if quick else 2))
    robot = load_robot(paper_setup.ROBOT)
    pm = resolve_model(paper_setup.ROBOT, "paper")  # carries the robot's limits and, as theta, its truth
    truth = pm.theta
    noise_std = np.sqrt(np.asarray(PAPER_SIGMA2))  # simulated sensor noise = the paper's Σ
    summary = {"source": source, "quick": quick, "seed": seed, "periods": periods, "starts": starts,
               "truth": truth.tolist(), "param_names": list(pm.param_names), "sensor_noise_std": noise_std.tolist()}

    # 1. noise characterisation on a random trajectory (raw samples, 2 periods)
    rand = random_trajectory(robot.limits, seed=seed)
    rec_rand = simulate_recording(rand, periods=2, noise_std=noise_std, seed=seed + 100, source=source, paper_model=pm)
    nc = characterise_noise(rec_rand, pm, raw_settings())
    plot_noise(nc, out / "figure4.png",
               title=f"Random trajectory LS fit: sigma^2 = ({nc.sigma2[0]:.4g}, {nc.sigma2[1]:.4g}) N^2m^2 "
                     f"(paper: {PAPER_SIGMA2[0]}, {PAPER_SIGMA2[1]})")
    sigma2 = nc.sigma2
    summary["noise_sigma2"] = sigma2.tolist()
    say(f"noise characterised: sigma2 = {np.round(sigma2, 4).tolist()}")

    # 2.-3. designs and identification
    settings = ProcessingSettings.paper(PERIOD, skip_periods=1)
    trajs, recs, results, designs = {}, {}, {}, {}
    for i, (label, (crit, opts)) in enumerate(CRITERIA.items()):
        if trajectories and label in trajectories:
            trajs[label] = trajectories[label]
            designs[label] = _criteria_of(pm, trajs[label], sigma2)
        else:
            # F1/F2 converge in few iterations; F3/F4's constraints need the full budget.
            # F3/F4 start from the F2 optimum, which meets their F2 target (the paper
            # takes omega2 from the F2 optimisation), so SLSQP starts feasible.
            initial = trajs.get("F2") if label in ("F3", "F4") else None
            d = design_trajectory(pm, crit, options=opts, Sigma=sigma2, starts=starts, seed=seed, initial=initial,
                                  maxiter=100 if quick and label in ("F1", "F2") else 300)
            trajs[label] = d.trajectory
            designs[label] = {k: float(v) for k, v in d.criteria.items()}
        trajs[label].save_json(out / f"trajectory_{label}.json")
        recs[label] = simulate_recording(trajs[label], periods=periods, noise_std=noise_std, seed=seed + i,
                                         source=source, paper_model=pm)
        results[label] = identify(recs[label], pm, settings, "wls", sigma2=sigma2)
        results[label].save_json(out / f"result_{label}.json")
        say(f"{label}: cond = {designs[label].get('cond', float('nan')):.3g}, "
            f"F2 = {designs[label].get('dopt', float('nan')):.4g}")
    summary["designs"] = designs

    # Table 4
    header = ["index", "truth"]
    for label in CRITERIA:
        header += [f"{label} p_b", f"{label} sigma_i (%)", f"{label} z", f"{label} paper p_b", f"{label} paper sigma_i"]
    rows = []
    for k in range(9):
        row = [f"p{k + 1}", float(truth[k])]
        for label, res in results.items():
            z = res.z_scores()
            row += [float(res.theta[k]), float(res.rel_std[k]), float(z[k]),
                    PAPER_TABLE4[label][0][k], PAPER_TABLE4[label][1][k]]
        rows.append(row)
    mean_row = ["mean", ""]
    for label, res in results.items():
        mean_row += ["", float(np.mean(res.rel_std)), "", "", PAPER_TABLE4[label][2]]
    rows.append(mean_row)
    _write_table(out, "table4", header, rows, "Table 4: identified parameters and relative standard deviations",
                 f"Simulated ({source}), WLS on {periods - 1} averaged periods; z = (estimate - truth) / std.")
    summary["table4"] = {label: {"theta": r.theta.tolist(), "rel_std": r.rel_std.tolist(),
                                 "z": r.z_scores().tolist(), "mean_rel_std": float(np.mean(r.rel_std))}
                         for label, r in results.items()}

    # Table 5: sensitivity to the assumed noise
    rows5, t5, spread = [], {}, {}
    for label in ("F2", "F4"):
        ests = []
        for noise in NOISE_LEVELS:
            r = identify(recs[label], pm, settings, "wls", sigma2=np.array(noise))
            ests.append(r.theta)
            rows5.append([label, f"({noise[0]}, {noise[1]})"] + [float(x) for x in r.theta] + ["paper"]
                         + PAPER_TABLE5[(label, noise)])
            t5[f"{label} {noise}"] = r.theta.tolist()
        # Robustness summary: the spread of each estimate over the assumed noise levels, in %.
        ests = np.array(ests)
        paper = np.array([PAPER_TABLE5[(label, nz)] for nz in NOISE_LEVELS])
        ours = 100 * np.ptp(ests, axis=0) / np.abs(ests.mean(axis=0))
        theirs = 100 * np.ptp(paper, axis=0) / np.abs(paper.mean(axis=0))
        spread[label] = {"ours": ours.tolist(), "paper": theirs.tolist()}
        rows5.append([label, "spread (%)"] + [float(x) for x in ours] + ["paper"] + [float(x) for x in theirs])
    _write_table(out, "table5", ["criterion", "noise (s1, s2)"] + [f"p{k + 1}" for k in range(9)] + [""]
                 + [f"paper p{k + 1}" for k in range(9)], rows5,
                 "Table 5: sensitivity of the F2 and F4 estimates to the assumed noise",
                 "'spread' rows: (max - min) / |mean| over the three assumed noise levels, in %.")
    summary["table5"] = t5
    summary["table5_spread"] = spread

    # Table 6 and Figures 7, 8: validation of the F4 estimate
    theta4 = results["F4"].theta
    v_id = validate_model(pm, theta4, recs["F4"], validation_settings())
    v_id_proc = validate_model(pm, theta4, process_recording(recs["F4"], settings))
    v_val = validate_model(pm, theta4, recs["F1"], validation_settings())
    plot_torques(v_id_proc, out / "figure7.png",
                 title="F4 trajectory (averaged, filtered): measured, predicted, residual torques")
    plot_torques(v_val, out / "figure8.png", show_position=True, window=(PERIOD, 2 * PERIOD),
                 title="Validation (F1 trajectory, raw samples, one period shown): position, measured/predicted "
                       "torque, residual")
    rows6 = [[f"Joint{j + 1}", float(v_id.rms[j]), float(v_id_proc.rms[j]), float(v_val.rms[j]), float(noise_std[j]),
              PAPER_TABLE6["F4"][j], PAPER_TABLE6["validation"][j]] for j in range(2)]
    _write_table(out, "table6", ["joint", "F4 raw", "F4 averaged+filtered", "validation raw", "sensor noise std",
                                 "paper F4", "paper validation"], rows6,
                 "Table 6: RMS of measured minus predicted torque (N m)")
    summary["table6"] = {"F4_raw": v_id.rms.tolist(), "F4_processed": v_id_proc.rms.tolist(),
                         "validation_raw": v_val.rms.tolist()}
    summary["wall_time"] = time.perf_counter() - t_start
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    index = ["# Identification study (simulation)", "", f"source: {source}, seed {seed}, quick={quick}", ""]
    for stem in ("table4", "table5", "table6"):
        index.append((out / f"{stem}.md").read_text())
    index += ["![Figure 4](figure4.png)", "", "![Figure 7](figure7.png)", "", "![Figure 8](figure8.png)", ""]
    (out / "README.md").write_text("\n".join(index))
    say(f"done in {summary['wall_time']:.1f} s")
    return summary
