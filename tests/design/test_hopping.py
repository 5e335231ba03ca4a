"""Basin hopping inside a start (dynid_env.design.hopping): never worse, feasible, certified, seeded."""

import numpy as np
import pytest

from dynid_env.design.hopping import HOP_DEFAULTS, resolve_hops
from dynid_env.design.optimizer import design_trajectory
from dynid_env.errors import InputError
from dynid_env.model.planar2_paper import Planar2PaperModel
from dynid_env.trajectory.fourier import TrajectoryLimits

LIM = TrajectoryLimits.symmetric(2, 3.14, 5.2, 4.5)
HOPS = {"hops": 3, "scale": 0.3, "iterations": 30}
SMALL = dict(limits=LIM, n_harmonics=5, period=20.0, rate=10.0, Sigma=[0.50832, 0.00499], starts=2, screen=4,
             shortlist=1, limit_rows="peaks", seed=3)


@pytest.fixture(scope="module")
def runs():
    model = Planar2PaperModel()
    plain = design_trajectory(model, "dopt", hops=0, **SMALL)
    reports = []
    hopped = design_trajectory(model, "dopt", hops=HOPS, progress_interval=1e-9,
                               progress=lambda i, n, r: reports.append(r), **SMALL)
    again = design_trajectory(model, "dopt", hops=HOPS, **SMALL)
    return plain, hopped, again, reports


def test_a_hop_never_makes_a_start_worse_and_keeps_it_feasible_and_certified(runs):
    plain, hopped, _, _ = runs
    for a, b in zip(plain.starts, hopped.starts):
        assert b.value <= a.value
        assert b.feasible
        assert b.grid["max_violation"] <= 1e-6
        assert b.fine["max_violation"] <= 0.0  # certified: within the limits between samples too
        assert b.boundary_residual < 1e-9
        assert b.iterations > a.iterations  # the hops ran
    assert any(b.value < a.value for a, b in zip(plain.starts, hopped.starts))


def test_hops_are_deterministic_for_a_seed_and_report_their_phase(runs):
    _, hopped, again, reports = runs
    for a, b in zip(hopped.starts, again.starts):
        np.testing.assert_array_equal(a.z, b.z)
    phases = {r.phase for r in reports if r.__class__.__name__ == "DesignProgress"}
    assert "search" in phases
    assert any(p.startswith("hop ") for p in phases)


def test_a_time_shift_hop_is_never_worse_either():
    model = Planar2PaperModel()
    plain = design_trajectory(model, "dopt", **SMALL)  # the default: no hops
    shifted = design_trajectory(model, "dopt", hops={"hops": 2, "kind": "shift", "scale": 0.1, "schedule": "last"},
                                **SMALL)
    for a, b in zip(plain.starts, shifted.starts):
        assert b.value <= a.value and b.feasible and b.fine["max_violation"] <= 0.0


def test_hop_settings_are_checked():
    assert resolve_hops(0)["hops"] == 0
    assert resolve_hops({"hops": 2, "scale": 0.1}) == {**HOP_DEFAULTS, "hops": 2, "scale": 0.1}
    for bad, match in ((-1, "non-negative"), (1.5, "non-negative"), ({"hop": 1}, "unknown hop settings"),
                       ({"hops": 1, "kind": "swap"}, "kind"), ({"hops": 1, "scale": 0}, "scale")):
        with pytest.raises(InputError, match=match):
            resolve_hops(bad)


def test_dynid_design_takes_hops_and_records_them(tmp_path, capsys):
    from dynid_env.cli import main

    out = tmp_path / "d"
    args = ["design", "-r", "planar2", "-c", "dopt", "--starts", "1", "-T", "10", "--rate", "10", "-o", str(out)]
    assert main([*args, "--hops", "1"]) == 0
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"]["hops"]["hops"] == 1
    with pytest.raises(SystemExit):
        main([*args, "--hops", "x"])
    assert "--hops" in capsys.readouterr().err
    assert main([*args, "--hops", "-1"]) == 2
    assert "hops" in capsys.readouterr().err
