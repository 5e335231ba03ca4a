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

from dynid_env.trajectory.fourier import FourierTrajectory

__all__ = ["run_paper"]

# design-study column -> identification-study label
_DESIGN_FOR = {"F1": "traj_F1.json", "F2": "traj_F2.json", "F3": "traj_F3.json", "F4": "traj_F4_omega2-75.json"}


def run_paper(out_dir, *, quick: bool = False, seed: int = 0, starts: int | None = None, source: str = "pybullet",
              progress=None) -> dict:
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
    progress : callable(str), optional
        Receives one line per finished step.
    """
    from dynid_env.paper.design_study import run_design_study
    from dynid_env.paper.identification_study import run_identification_study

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
                                     trajectories=trajectories, progress=say)
    wall = time.perf_counter() - t0
    summary = {"quick": quick, "seed": seed, "starts": starts, "source": source, "wall_time": wall,
               "design": {k: design[k] for k in ("medians", "targets", "targets_met", "worst_constraints",
                                                 "median_start_time_s") if k in design},
               "identification": {k: ident[k] for k in ("noise_sigma2", "table4", "table5_spread", "table6")
                                  if k in ident}}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    _write_index(out, summary, design, ident)
    return summary


def _write_index(out: Path, summary: dict, design: dict, ident: dict) -> None:
    d, i = out / "design", out / "identification"
    lines = [
        "# The paper's study, reproduced in simulation",
        "",
        f"planar2, seed {summary['seed']}, {summary['starts']} design start(s) per criterion, "
        f"identification data from {summary['source']}{', quick run' if summary['quick'] else ''}; "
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
    for stem in ("table4", "table5", "table6"):
        if (i / f"{stem}.md").exists():
            lines += [(i / f"{stem}.md").read_text(), ""]
    for fig in sorted(i.glob("figure*.png")):
        lines += [f"![{fig.stem}](identification/{fig.name})", ""]
    lines += ["CSV of every table and the trajectories (JSON) are beside the Markdown files; "
              "`summary.json` holds the numbers."]
    (out / "README.md").write_text("\n".join(lines) + "\n")
