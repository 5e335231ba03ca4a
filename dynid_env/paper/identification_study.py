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
   WLS with :math:`\hat\Sigma / K` gives :math:`p_b` and the estimator's relative
   standard deviations (in %), shown beside the paper's recipe (post-processing
   residual variances divided by ``K`` again, see :mod:`dynid_env.paper.like_for_like`)
   and a coverage check over re-simulations of the F4 experiment.  F3 uses the
   paper's goals (8, -75); "F3 own optima" the run's own F1/F2 optima.
4. **Noise sensitivity** (Table 5): the F2 and F4 estimates with the assumed
   noise (5.0832, 0.0499), (0.0516, 0.0161) and (8, 1).
5. **Validation** (Table 6, Figures 7 and 8): the F4 estimate predicts the
   torques of its own and of a different (the F1) trajectory from the measured
   positions; RMS per joint on raw and on processed torque (the paper's), each
   beside the RMS the sensor noise alone leaves.
6. **The abstract's statistics**, computed from Tables 4 and 6.

Each table is written as Markdown and CSV with the paper's numbers beside the
simulated ones; the truth is known in simulation and shown too.  The data
source is PyBullet (``source="pybullet"``, the default) or the model itself
plus Gaussian noise (``source="model"``, fast, for tests).
"""

from __future__ import annotations

import functools
import json
import time
from pathlib import Path

import numpy as np

from dynid_env import paper_setup
from dynid_env.errors import InputError
from dynid_env.files import write_text
from dynid_env.paper.tables import write_coverage, write_table, write_table4
from dynid_env.paper.like_for_like import (ABSTRACT_FORMULAS, abstract_statistics, filter_noise_gain, noise_only_rms,
                                           recipe_covariance, relative_std, rms_sampling_spread)
from dynid_env.identification.identify import build_data, identify, resolve_model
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
            "F4": ("F4", {"omega2": paper_setup.F4_DOPT_BOUND}),
            # the variant: goals from this run's own F1 and F2 optima (set when designing)
            "F3 own optima": ("F3", None)}
#: Table 4's columns with a paper column
PAPER_LABELS = ("F1", "F2", "F3", "F4")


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
                       paper_model=None, arm=None, robot=None) -> Recording:
    """Run ``trajectory`` for ``periods`` periods: on PyBullet, or on the model itself plus Gaussian torque noise.

    ``arm`` (a :class:`~dynid_env.paper.realistic.RealisticArm`, PyBullet only) adds its encoders and
    PID tracking; ``robot`` is the arm simulated (default planar2's URDF), e.g. ``arm.perturb(...)[0]``.
    """
    noise_std = np.asarray(noise_std, dtype=float)
    if (arm is not None or robot is not None) and source != "pybullet":
        raise InputError(f"a realistic arm or a changed robot needs source='pybullet', got source={source!r}")
    if source == "pybullet":
        from dynid_env.backends.pybullet_backend import PyBulletBackend
        from dynid_env.experiment.runner import run_experiment

        options = {} if arm is None else arm.backend_options()
        if robot is not None:
            options["model"] = robot
        backend = PyBulletBackend(torque_noise_std=noise_std, **options)
        try:
            return run_experiment(backend, trajectory, periods=periods, seed=seed,
                                  controller=None if arm is None else arm.controller())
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


def _recipe(pm, processed, result) -> dict:
    """The paper's standard deviations for one criterion: residual variances after processing, / K."""
    data = build_data(pm, processed)
    k = int(processed.n_periods)
    cov, s2_post = recipe_covariance(data.W, data.tau - data.W @ result.theta, pm.n_dof, k)
    # the same recipe with the paper's own stated post-processing variances and its 15 periods
    cov_p, _ = recipe_covariance(data.W, None, pm.n_dof, paper_setup.PERIODS_AVERAGED,
                                 sigma2_post=paper_setup.POST_PROCESSING_SIGMA2)
    rel, rel_p = relative_std(cov, result.theta), relative_std(cov_p, result.theta)
    return {"sigma2_post": s2_post.tolist(), "periods_averaged": k, "rel_std_recipe": rel.tolist(),
            "mean_rel_std_recipe": float(np.mean(rel)), "rel_std_recipe_paper_sigma": rel_p.tolist(),
            "mean_rel_std_recipe_paper_sigma": float(np.mean(rel_p))}


def _coverage(pm, trajectory, n_runs: int, *, periods, sim, sigma2, settings, seed) -> dict:
    """Re-simulate one experiment ``n_runs`` times (new noise) and count the estimates within
    +-2 honest and +-2 recipe standard deviations of the truth."""
    truth = pm.theta
    z_h, z_r = [], []
    for n in range(int(n_runs)):
        rec = sim(trajectory, periods=periods, seed=seed + n)
        proc = process_recording(rec, settings)
        res = identify(proc, pm, settings, "wls", sigma2=sigma2)
        data = build_data(pm, proc)
        cov_r, _ = recipe_covariance(data.W, data.tau - data.W @ res.theta, pm.n_dof, int(proc.n_periods))
        z_h.append((res.theta - truth) / res.std)
        z_r.append((res.theta - truth) / np.sqrt(np.diag(cov_r)))
    z_h, z_r = np.array(z_h), np.array(z_r)
    return {"criterion": "F4", "runs": int(n_runs), "seeds": [int(seed + n) for n in range(int(n_runs))],
            "estimates": int(z_h.size), "honest": float(np.mean(np.abs(z_h) <= 2.0)),
            "recipe": float(np.mean(np.abs(z_r) <= 2.0)), "expected": 0.9545,
            "rms_z_honest": float(np.sqrt(np.mean(z_h ** 2))), "rms_z_recipe": float(np.sqrt(np.mean(z_r ** 2)))}


def run_identification_study(out_dir, *, quick: bool = False, seed: int = 0, source: str = "pybullet",
                             periods: int | None = None, starts: int | None = None, trajectories: dict | None = None,
                             coverage_runs: int | None = None, realistic=False, progress=None) -> dict:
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
        ``{"F1": FourierTrajectory, ...}`` to use instead of designing (e.g. saved designs); labels are
        ``F1, F2, F3`` (the paper's goals), ``F4`` and ``F3 own optima``.
    coverage_runs : int, optional
        Re-simulations of the F4 experiment (new noise each) for the coverage check of the two
        standard deviations (default 4, quick; 10 otherwise; 0 skips it).
    realistic : bool or RealisticArm
        Simulate :class:`~dynid_env.paper.realistic.RealisticArm` (perturbed inertials, PID
        tracking, encoders, derivatives from measured positions) instead of the ideal arm; the
        truth is then the perturbed arm's parameters.  PyBullet only.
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
    if coverage_runs is not None and int(coverage_runs) < 0:
        raise InputError(f"coverage_runs must be >= 0, got {coverage_runs!r}")
    starts = int(starts or (1 if quick else 2))
    robot = load_robot(paper_setup.ROBOT)
    pm = resolve_model(paper_setup.ROBOT, "paper")  # carries the robot's limits and, as theta, its truth
    arm, robot_sim = None, None
    if realistic:
        from dynid_env.model.planar2_paper import Planar2PaperModel
        from dynid_env.paper.realistic import RealisticArm

        if source != "pybullet":
            raise InputError(f"realistic=True simulates the arm in PyBullet; got source={source!r}")
        arm = realistic if isinstance(realistic, RealisticArm) else RealisticArm()
        robot_sim, deviations = arm.perturb(robot, seed=seed)
        nominal = pm.theta
        # the truth is the perturbed arm's; the identification model's structure is the same
        pm = Planar2PaperModel.for_robot(robot_sim, spec=getattr(pm, "spec", None))
        summary_realistic = {"arm": arm.to_dict(), "deviations": deviations, "nominal": nominal.tolist(),
                             "truth": pm.theta.tolist()}
    settings = ProcessingSettings.paper(PERIOD, skip_periods=1) if arm is None else arm.processing_settings(PERIOD)
    truth = pm.theta
    noise_std = np.sqrt(np.asarray(PAPER_SIGMA2))  # simulated sensor noise = the paper's Σ
    summary = {"source": source, "quick": quick, "seed": seed, "periods": periods, "starts": starts,
               "truth": truth.tolist(), "param_names": list(pm.param_names), "sensor_noise_std": noise_std.tolist(),
               "processing": settings.to_dict()}
    if arm is not None:
        summary["realistic"] = summary_realistic
    sim = functools.partial(simulate_recording, noise_std=noise_std, source=source, paper_model=pm, arm=arm,
                            robot=robot_sim)

    # 1. noise characterisation on a random trajectory (raw samples, 2 periods)
    rand = random_trajectory(robot.limits, seed=seed)
    rec_rand = sim(rand, periods=2, seed=seed + 100)
    nc = characterise_noise(rec_rand, pm, raw_settings())
    plot_noise(nc, out / "figure4.png",
               title=f"Random trajectory LS fit: sigma^2 = ({nc.sigma2[0]:.4g}, {nc.sigma2[1]:.4g}) N^2m^2 "
                     f"(paper: {PAPER_SIGMA2[0]}, {PAPER_SIGMA2[1]})")
    sigma2 = nc.sigma2
    summary["noise_sigma2"] = sigma2.tolist()
    say(f"noise characterised: sigma2 = {np.round(sigma2, 4).tolist()}")

    # 2.-3. designs and identification
    trajs, recs, results, designs = {}, {}, {}, {}
    for i, (label, (crit, opts)) in enumerate(CRITERIA.items()):
        if trajectories and label not in trajectories and label not in PAPER_LABELS:
            continue  # the caller chose the trajectories; a variant it did not give is left out
        if trajectories and label in trajectories:
            trajs[label] = trajectories[label]
            designs[label] = _criteria_of(pm, trajs[label], sigma2)
        else:
            # F1/F2 converge in few iterations; F3/F4's constraints need the full budget.
            # F3/F4 start from the F2 optimum, which meets their F2 target (the paper
            # takes omega2 from the F2 optimisation), so SLSQP starts feasible.
            initial = trajs.get("F2") if crit in ("F3", "F4") else None
            if label == "F3 own optima":
                opts = {"goal_cond": designs["F1"]["cond"], "goal_dopt": designs["F2"]["dopt"]}
            d = design_trajectory(pm, crit, options=opts, Sigma=sigma2, starts=starts, seed=seed, initial=initial,
                                  maxiter=100 if quick and label in ("F1", "F2") else 300, relax=None)
            trajs[label] = d.trajectory
            designs[label] = {k: float(v) for k, v in d.criteria.items()}
        trajs[label].save_json(out / f"trajectory_{label.replace(' ', '_')}.json")
        recs[label] = sim(trajs[label], periods=periods, seed=seed + i)
        results[label] = identify(recs[label], pm, settings, "wls", sigma2=sigma2)
        results[label].save_json(out / f"result_{label.replace(' ', '_')}.json")
        say(f"{label}: cond = {designs[label].get('cond', float('nan')):.3g}, "
            f"F2 = {designs[label].get('dopt', float('nan')):.4g}")
    summary["designs"] = designs

    # Table 4: the estimator's (honest) std beside the paper's recipe, and a coverage check
    processed = {label: process_recording(rec, settings) for label, rec in recs.items()}
    recipe = {label: _recipe(pm, processed[label], results[label]) for label in results}
    write_table4(out, results, recipe, truth, source, periods, PAPER_TABLE4, PAPER_LABELS)
    summary["table4"] = {label: {"theta": r.theta.tolist(), "rel_std": r.rel_std.tolist(),
                                 "z": r.z_scores().tolist(), "mean_rel_std": float(np.mean(r.rel_std)),
                                 **recipe[label]}
                         for label, r in results.items()}
    n_cov = int(coverage_runs if coverage_runs is not None else (4 if quick else 10))
    if n_cov > 0:
        cov4 = _coverage(pm, trajs["F4"], n_cov, periods=periods, sim=sim, sigma2=sigma2, settings=settings,
                         seed=seed + 1000)
        summary["coverage"] = cov4
        write_coverage(out, cov4)
        say(f"coverage over {n_cov} re-simulations of F4: honest {cov4['honest']:.0%}, "
            f"recipe {cov4['recipe']:.0%} within +-2 std")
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
    write_table(out, "table5", ["criterion", "noise (s1, s2)"] + [f"p{k + 1}" for k in range(9)] + [""]
                 + [f"paper p{k + 1}" for k in range(9)], rows5,
                 "Table 5: sensitivity of the F2 and F4 estimates to the assumed noise",
                 "'spread' rows: (max - min) / |mean| over the three assumed noise levels, in %.")
    summary["table5"] = t5
    summary["table5_spread"] = spread

    # Table 6 and Figures 7, 8: validation of the F4 estimate, on raw and on processed torque
    theta4 = results["F4"].theta
    v_id = validate_model(pm, theta4, recs["F4"], validation_settings())
    v_id_proc = validate_model(pm, theta4, processed["F4"])
    v_val = validate_model(pm, theta4, recs["F1"], validation_settings())
    v_val_proc = validate_model(pm, theta4, processed["F1"])
    plot_torques(v_id_proc, out / "figure7.png",
                 title="F4 trajectory (averaged, filtered): measured, predicted, residual torques")
    plot_torques(v_val, out / "figure8.png", show_position=True, window=(PERIOD, 2 * PERIOD),
                 title="Validation (F1 trajectory, raw samples, one period shown): position, measured/predicted "
                       "torque, residual")
    k_avg = int(processed["F1"].n_periods)
    gain = filter_noise_gain(RATE, settings.cutoff_hz, settings.filter_order, processed["F1"].n_samples)
    spread = rms_sampling_spread(RATE, settings.cutoff_hz, settings.filter_order, processed["F1"].n_samples)
    expect_raw = noise_only_rms(noise_std ** 2)
    expect_proc = noise_only_rms(noise_std ** 2, n_periods=k_avg, gain=gain)
    # the validation residual also carries the estimate's own noise: theta4 - truth, through the
    # (filtered) validation regressor, of covariance W_val cov4 W_val^T
    W_val = build_data(pm, processed["F1"]).W
    pred_var = np.sum((W_val @ results["F4"].cov) * W_val, axis=1).reshape(-1, pm.n_dof).mean(axis=0)
    expect_val = np.sqrt(expect_proc ** 2 + pred_var)
    ratio = v_val_proc.rms / expect_proc
    ratio_val = v_val_proc.rms / expect_val
    paper_post = np.sqrt(paper_setup.POST_PROCESSING_SIGMA2)
    # the paper's post-processing residual variances against white noise of its Sigma after its 15
    # periods and the filter: how much more than sensor noise its processed residuals hold
    paper_excess = np.asarray(paper_setup.POST_PROCESSING_SIGMA2) / (
        np.asarray(PAPER_SIGMA2) * gain / paper_setup.PERIODS_AVERAGED)
    rows6 = [[f"Joint{j + 1}", float(v_id.rms[j]), float(v_val.rms[j]), float(expect_raw[j]),
              float(v_id_proc.rms[j]), float(v_val_proc.rms[j]), float(expect_proc[j]), float(expect_val[j]),
              float(ratio[j]), float(ratio_val[j]),
              PAPER_TABLE6["F4"][j], PAPER_TABLE6["validation"][j], float(paper_post[j])] for j in range(2)]
    write_table(out, "table6", ["joint", "F4 raw", "validation raw", "noise-only raw", "F4 processed",
                                 "validation processed", "noise-only processed", "noise-only processed + estimate",
                                 "validation processed / noise-only", "validation processed / (noise-only + estimate)",
                                 "paper F4", "paper validation", "paper sqrt(sigma2 post)"], rows6,
                 "Table 6: RMS of measured minus predicted torque (N m)",
                 f"The F4 estimate on its own (F4) and on the F1 trajectory (validation). 'raw': every sample, "
                 f"no filter; 'processed': {k_avg} averaged periods and the {settings.cutoff_hz:g} Hz "
                 f"order-{settings.filter_order} zero-phase Butterworth, as the paper - its columns compare with "
                 f"these. Noise-only: the RMS a perfect model leaves on the simulated sensor noise sigma^2 = "
                 f"({noise_std[0] ** 2:.4g}, {noise_std[1] ** 2:.4g}) N^2m^2: raw sqrt(sigma^2), processed "
                 f"sqrt(g sigma^2 / K) with K = {k_avg} and the filter's noise gain "
                 f"g = mean_k |H(exp(2 pi i k/M))|^4 = {gain:.4f} (M = {processed['F1'].n_samples}); "
                 f"'+ estimate' adds the F4 estimate's own noise on the validation trajectory, "
                 f"mean_k diag(W_val cov W_val^T) per joint (on the F4 trajectory the fit absorbs part of the "
                 f"noise instead, so F4 processed sits slightly below noise-only). One period of filtered noise "
                 f"is few independent samples: a processed RMS scatters by {spread:.1%} (1 std) about its "
                 f"expectation, sqrt(mean|H|^8 / (2 M g^2)). The paper's "
                 f"F4 column equals the square root of its stated post-processing residual variances "
                 f"{paper_setup.POST_PROCESSING_SIGMA2} (last column); those are "
                 f"{paper_excess[0]:.3g} and {paper_excess[1]:.3g} times what white noise of its Sigma "
                 f"{PAPER_SIGMA2} leaves after its {paper_setup.PERIODS_AVERAGED} periods and the filter, "
                 f"g sigma^2 / 15.")
    summary["table6"] = {"F4_raw": v_id.rms.tolist(), "F4_processed": v_id_proc.rms.tolist(),
                         "validation_raw": v_val.rms.tolist(), "validation_processed": v_val_proc.rms.tolist(),
                         "noise_only_raw": expect_raw.tolist(), "noise_only_processed": expect_proc.tolist(),
                         "noise_only_processed_with_estimate": expect_val.tolist(),
                         "validation_processed_over_noise_only": ratio.tolist(),
                         "validation_processed_over_noise_only_with_estimate": ratio_val.tolist(),
                         "filter_noise_gain": gain, "processed_rms_relative_spread": spread,
                         "paper_post_over_white_noise": paper_excess.tolist(),
                         "periods_averaged": k_avg}

    # The abstract's figures, computed the way the abstract compares them
    means = {label: float(np.mean(r.rel_std)) for label, r in results.items()}
    means_recipe = {label: recipe[label]["mean_rel_std_recipe"] for label in results}
    abstract = {"honest std, processed RMS": abstract_statistics(means, v_id_proc.rms, v_val_proc.rms),
                "recipe std, processed RMS": abstract_statistics(means_recipe, v_id_proc.rms, v_val_proc.rms),
                "honest std, raw RMS": abstract_statistics(means, v_id.rms, v_val.rms),
                "paper": abstract_statistics({k: v[-1] for k, v in PAPER_TABLE4.items()}, PAPER_TABLE6["F4"],
                                             PAPER_TABLE6["validation"])}
    summary["abstract"] = {"figures": abstract, "formulas": dict(ABSTRACT_FORMULAS),
                           "F4_below_F1": means["F4"] < means["F1"], "F4_below_F3": means["F4"] < means["F3"]}
    keys = list(ABSTRACT_FORMULAS)
    write_table(out, "abstract", ["figure", "formula"] + list(abstract),
                 [[k, ABSTRACT_FORMULAS[k]] + [float(v[k]) for v in abstract.values()] for k in keys],
                 "The abstract's statistics, from this run",
                 "The abstract: 'the mean relative standard deviation was 0.04 and 0.3 lower [with F4] than in F1 "
                 "and F3', 'the average of RMS is 0.038'. Positive differences mean F4 is better. F3 is the "
                 "paper-goals F3. The 'paper' column recomputes the abstract from the paper's Tables 4 and 6.")
    summary["wall_time"] = time.perf_counter() - t_start
    write_text(out / "summary.json", json.dumps(summary, indent=2))
    index = ["# Identification study (simulation)", "", f"source: {source}, seed {seed}, quick={quick}", ""]
    for stem in ("table4", "table4_coverage", "table5", "table6", "abstract"):
        if (out / f"{stem}.md").exists():
            index.append((out / f"{stem}.md").read_text())
    index += ["![Figure 4](figure4.png)", "", "![Figure 7](figure7.png)", "", "![Figure 8](figure8.png)", ""]
    write_text(out / "README.md", "\n".join(index))
    say(f"done in {summary['wall_time']:.1f} s")
    return summary
