"""The paper's whole study in one call (``dynid paper``): design, noise, identification, validation.

Order of the paper: the design study (Tables 2-3, Figures 5-6) gives one
trajectory per criterion; the identification study characterises the noise on
a random trajectory (Figure 4), runs each criterion's trajectory on the
simulated arm, identifies with WLS (Table 4), repeats F2/F4 under three assumed
noise levels (Table 5) and validates the F4 estimate on another trajectory
(Table 6, Figures 7-8).  Every table shows the paper's numbers beside ours.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from dynid_env.errors import InputError
from dynid_env.files import write_text
from dynid_env.trajectory.fourier import FourierTrajectory

__all__ = ["run_paper"]

# design-study column -> identification-study label
_DESIGN_FOR = {"F1": "traj_F1.json", "F2": "traj_F2.json", "F3": "traj_F3.json", "F4": "traj_F4_omega2-75.json",
               "F3 own optima": "traj_F3_own_optima.json"}


def run_paper(out_dir, *, quick: bool = False, seed: int = 0, starts: int | None = None, source: str = "pybullet",
              coverage_runs: int | None = None, realistic=False, progress=None) -> dict:
    """Write the paper's study to ``out_dir`` and return a summary dict.

    Parameters
    ----------
    quick : bool
        A smoke version (fewer design starts and samples, fewer periods).
    seed : int
        Seeds every design start, trajectory and noise draw.
    starts : int, optional
        Design starts per criterion (default 8, quick 2).
    source : {"pybullet", "model"}
        Where the identification data come from: the simulated arm, or the model itself.
    coverage_runs : int, optional
        Re-simulations of the F4 experiment for Table 4's coverage check (default 4 quick, 10).
    realistic : bool or RealisticArm
        Identify on :class:`~dynid_env.paper.realistic.RealisticArm` (perturbed inertials, PID,
        encoders, derivatives from measured positions) instead of the ideal arm; PyBullet only.
    progress : callable(str), optional
        Receives one line per finished step.
    """
    from dynid_env.paper.design_study import run_design_study
    from dynid_env.paper.identification_study import run_identification_study

    if coverage_runs is not None and (not isinstance(coverage_runs, int) or coverage_runs < 0):
        raise InputError(f"coverage_runs must be an int >= 0, got {coverage_runs!r}")
    if realistic and source != "pybullet":
        raise InputError(f"realistic needs source='pybullet' (the arm is simulated), got source={source!r}")
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda msg: None)
    starts = int(starts or (2 if quick else 8))
    say(f"design study: {starts} start(s) per criterion{' (quick)' if quick else ''}")
    design = run_design_study(out / "design", starts=starts, seed=seed, quick=quick, progress=say)
    trajectories = {label: FourierTrajectory.load_json(out / "design" / name)
                    for label, name in _DESIGN_FOR.items() if (out / "design" / name).exists()}
    say("identification study: noise characterisation, F1-F4 experiments, WLS, validation")
    ident = run_identification_study(out / "identification", quick=quick, seed=seed, source=source,
                                     trajectories=trajectories, coverage_runs=coverage_runs, realistic=realistic,
                                     progress=say)
    wall = time.perf_counter() - t0
    summary = {"quick": quick, "seed": seed, "starts": starts, "source": source, "realistic": bool(realistic),
               "wall_time": wall,
               "design": {k: design[k] for k in ("medians", "medians_f3", "f3_own_goals", "targets", "targets_met",
                                                 "worst_constraints", "median_start_time_s") if k in design},
               "identification": {k: ident[k] for k in ("noise_sigma2", "table4", "coverage", "table5_spread",
                                                        "table6", "abstract", "realistic") if k in ident}}
    write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))
    _write_index(out, summary, design, ident)
    return summary


def _write_index(out: Path, summary: dict, design: dict, ident: dict) -> None:
    d, i = out / "design", out / "identification"
    lines = [
        "# The paper's study, reproduced in simulation",
        "",
        f"planar2, seed {summary['seed']}, {summary['starts']} design start(s) per criterion, "
        f"identification data from {summary['source']}{' (the realistic arm)' if summary['realistic'] else ''}"
        f"{', quick run' if summary['quick'] else ''}; "
        f"{summary['wall_time']:.0f} s in all.",
        "",
        "## Design (paper section 4.2-4.3)",
        "",
    ]
    for stem in ("table2", "table3"):
        if (d / f"{stem}.md").exists():
            lines += [(d / f"{stem}.md").read_text(), ""]
    med = summary["design"].get("medians", {})
    if med:
        lines += ["Medians over starts: " + ", ".join(f"{k} = {v:.4g}" for k, v in med.items()), ""]
    for fig in sorted(d.glob("figure*.png")):
        lines += [f"![{fig.stem}](design/{fig.name})", ""]
    lines += ["## Identification and validation (paper sections 4.2, 4.4, 5)", ""]
    for stem in ("table4", "table4_coverage", "table5", "table6", "abstract"):
        if (i / f"{stem}.md").exists():
            lines += [(i / f"{stem}.md").read_text(), ""]
    for fig in sorted(i.glob("figure*.png")):
        lines += [f"![{fig.stem}](identification/{fig.name})", ""]
    lines += _like_for_like_paragraphs(summary["identification"])
    lines += ["CSV of every table and the trajectories (JSON) are beside the Markdown files; "
              "`summary.json` holds the numbers."]
    write_text(out / "README.md", "\n".join(lines) + "\n")


def _like_for_like_paragraphs(ident: dict) -> list[str]:
    """Why the two standard deviations and the two RMS differ, with this run's numbers."""
    out = []
    t4, cov, t6 = ident.get("table4", {}), ident.get("coverage"), ident.get("table6", {})
    real = ident.get("realistic")
    if real:
        dev = "; ".join(f"{link}: " + ", ".join(f"{k} {100 * v:+.1f} %" for k, v in d.items())
                        for link, d in real["deviations"].items())
        a = real["arm"]
        out += [f"**The realistic arm.** Inertials and friction drawn within mass ±{100 * a['mass_tolerance']:g} %, "
                f"centre of mass ±{100 * a['com_tolerance']:g} %, inertia about the centre of mass "
                f"±{100 * a['inertia_tolerance']:g} %, friction ±{100 * a['friction_tolerance']:g} % ({dev}); the "
                f"truth of Tables 4-5 is the perturbed arm's. PID tracking without model feed-forward, encoders "
                f"with {a['encoder_counts']} counts per motor revolution and {a['position_noise_std']:g} rad noise, "
                f"velocity and acceleration from the averaged measured position (FFT). The noise-only columns of "
                f"Table 6 are still what the torque sensor's white noise alone would leave: the excess is the "
                f"arm's realism.", ""]
    if "F4" in t4:
        f4 = t4["F4"]
        text = (f"**Why Table 4 has two standard deviations.** The estimator's ('honest') std comes from "
                f"(W^T Sigma^-1 W)^-1 with Sigma = the raw-sample noise variance measured on the random trajectory "
                f"divided by the K = {f4['periods_averaged']} averaged periods. The paper's relative standard "
                f"deviations (about 1.4 %) are reproduced instead by the recipe: Sigma = the residual variances "
                f"left *after* averaging and filtering, divided by K once more. Those residual variances are "
                f"already the noise divided by K (and by the filter's 1/g), so the recipe counts the noise "
                f"reduction twice and shrinks every std by about sqrt(g/K). For F4 here: honest "
                f"{f4['mean_rel_std']:.3g} %, recipe {f4['mean_rel_std_recipe']:.3g} % (with the paper's own "
                f"post-processing variances and 15 periods: {f4['mean_rel_std_recipe_paper_sigma']:.3g} %; the "
                f"paper: 1.37 %).")
        if cov:
            text += (f" Which one the estimates obey: over {cov['runs']} re-simulations of the F4 experiment, "
                     f"{cov['honest']:.0%} of the estimates lie within 2 honest std of the truth and "
                     f"{cov['recipe']:.0%} within 2 recipe std (calibrated: {cov['expected']:.0%}; RMS of z "
                     f"{cov['rms_z_honest']:.2f} vs {cov['rms_z_recipe']:.2f}).")
        out += [text, ""]
    if t6:
        rv, ev = t6["validation_processed"], t6["noise_only_processed"]
        out += [f"**Table 6 like for like.** The paper's RMS are on processed torque (its F4 column is the square "
                f"root of its stated post-processing residual variances). Processed, the validation RMS is "
                f"{rv[0]:.4g} / {rv[1]:.4g} N m against the noise-only expectation sqrt(g sigma^2 / K) = "
                f"{ev[0]:.4g} / {ev[1]:.4g} N m (g = {t6['filter_noise_gain']:.4f}, K = {t6['periods_averaged']}; "
                f"ratio {t6['validation_processed_over_noise_only'][0]:.3f} / "
                f"{t6['validation_processed_over_noise_only'][1]:.3f}, sampling spread "
                f"{t6['processed_rms_relative_spread']:.1%}); raw, it is the sensor noise itself.", ""]
    return out
