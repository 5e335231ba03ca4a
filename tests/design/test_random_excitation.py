"""Random (not optimised) trajectories for the noise measurement: `random_excitation`, `dynid design --random`."""

import json

import numpy as np
import pytest

from dynid_env.cli import main
from dynid_env.design.optimizer import random_excitation
from dynid_env.errors import InputError
from dynid_env.model.planar2_paper import Planar2PaperModel
from dynid_env.trajectory.fourier import FourierTrajectory, TrajectoryLimits

LIM = TrajectoryLimits.symmetric(2, 3.14, 5.2, 4.5)


def _peak_share(traj):
    q, dq, ddq = traj.sample(np.linspace(0.0, traj.period, 200_001))
    return max(np.abs(q).max(axis=0).max() / 3.14, np.abs(dq).max() / 5.2, np.abs(ddq).max() / 4.5)


@pytest.mark.parametrize("fill", [0.3, 0.8, 1.0])
def test_random_excitation_fills_its_share_of_the_limits(fill):
    traj, criteria = random_excitation(Planar2PaperModel(), limits=LIM, fill=fill, seed=4)
    share = _peak_share(traj)
    assert fill * 0.999 <= share <= fill  # never above, and within the certified margin of it
    assert traj.boundary_residual() < 1e-12  # starts at rest at q = 0, like every design
    assert np.isfinite(criteria["cond"]) and set(criteria) >= {"cond", "dopt", "hadamard"}
    again, _ = random_excitation(Planar2PaperModel(), limits=LIM, fill=fill, seed=4)
    np.testing.assert_array_equal(again.a, traj.a)
    other, _ = random_excitation(Planar2PaperModel(), limits=LIM, fill=fill, seed=5)
    assert not np.allclose(other.a, traj.a)


def test_fill_outside_zero_one_is_refused():
    with pytest.raises(InputError, match="fill must be in"):
        random_excitation(Planar2PaperModel(), limits=LIM, fill=1.5)


def test_dynid_design_random(tmp_path, capsys):
    out = tmp_path / "rnd"
    assert main(["design", "-r", "planar2", "--random", "0.6", "--seed", "2", "-o", str(out)]) == 0
    assert "random trajectory (seed 2, 0.6 of the limits)" in capsys.readouterr().out
    record = json.loads((out / "trajectory.json").read_text())
    assert record["metadata"]["random_fill"] == 0.6 and record["metadata"]["robot"] == "planar2"
    assert {p.name for p in out.iterdir()} == {"trajectory.json", "trajectory.csv", "trajectory.png", "workspace.png",
                                               "summary.json"}
    traj = FourierTrajectory.load_json(out / "trajectory.json")
    assert 0.6 * 0.999 <= _peak_share(traj) <= 0.6
