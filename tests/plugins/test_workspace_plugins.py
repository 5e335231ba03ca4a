"""Workspace constraints as plugins: a third-party constraint registered through the hook and kept by
a design, `dynid plugins` listing them, and the conformance checker over the built-ins and bad ones."""

from __future__ import annotations

import numpy as np
import pytest

import dynid_env.plugins.registry as registry
from dynid_env.cli import main
from dynid_env.design.collision import MinDistance, Sphere
from dynid_env.design.optimizer import design_trajectory
from dynid_env.design.workspace import Floor
from dynid_env.model.base_parameters import compute_base_parameters
from dynid_env.model.kinematics import link_frames
from dynid_env.model.robots import load_robot
from dynid_env.plugins import PluginHost, hookimpl
from dynid_env.plugins.checks_workspace import WorkspaceConstraintCheckError, check_workspace_constraint
from dynid_env.plugins.workspace import WorkspaceConstraint


class Wall(WorkspaceConstraint):
    """The last link's origin on the near side of the plane x = x_max."""

    name = "wall"
    defaults = {"x_max": 0.1}

    @property
    def labels(self):
        return ["the tip"]

    def clearance(self, q):
        return self.x_max - link_frames(self.model, q)[1][:, -1, :1]


class _Plugin:
    @hookimpl
    def dynid_add_workspace_constraints(self):
        return [Wall]


@pytest.fixture(scope="module")
def planar2():
    robot = load_robot("planar2")
    return robot, compute_base_parameters(robot, seed=0)


def test_a_plugin_constraint_registered_through_the_hook_is_kept(planar2):
    robot, base = planar2
    host = PluginHost(autoload=False)   # the built-ins (criteria, floor, min_distance) and the test plugin
    host.register(_Plugin(), "acme-wall")
    assert host.workspace_constraints.names() == ["floor", "min_distance", "wall"]
    assert host.workspace_constraints.info("wall").dist is None
    kw = dict(n_harmonics=3, period=6.0, rate=10.0, starts=1, screen=2, shortlist=1, maxiter=100, seed=0,
              torque_fraction=None, q_home="zero")
    t = np.linspace(0.0, 6.0, 6001)
    free = design_trajectory(base, "dopt", **kw).best.trajectory
    assert link_frames(robot, free.sample(t)[0])[1][:, -1, 0].max() > 0.2   # swings out to x = 0.3
    res = design_trajectory(base, "dopt", workspace=[("wall", {"x_max": 0.1})], host=host, **kw)
    x = link_frames(robot, res.trajectory.sample(t)[0])[1][:, -1, 0]
    assert res.best.feasible and x.max() <= 0.1
    assert res.best.workspace[0]["name"] == "wall" and res.best.workspace[0]["x_max"] == 0.1
    with pytest.raises(Exception, match=r"unknown workspace constraint 'wal'; did you mean 'wall'\?"):
        design_trajectory(base, "dopt", workspace=["wal"], host=host, **kw)


def test_dynid_plugins_lists_the_workspace_constraints(capsys):
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    section = out[out.index("workspace_constraints ("):]
    assert "floor" in section and "min_distance (self_collision)" in section and "dynid_env.design.collision" in section


def test_the_cli_takes_a_plugin_constraint(planar2, tmp_path, monkeypatch, capsys):
    host = PluginHost(autoload=False)
    host.register(_Plugin(), "acme-wall")
    monkeypatch.setattr(registry, "_default_host", host)
    out = tmp_path / "d"
    spheres = tmp_path / "s.toml"
    spheres.write_text('[[sphere]]\nname = "elbow"\nlink = "link2"\ncentre = [0.05, 0, 0]\nradius = 0.02\n\n'
                       '[[pair]]\na = "elbow"\nb = "link1"\ndistance = 0.01\n')
    # planar2's paper model has no chain: the CLI binds the constraints to the robot
    rc = main(["design", "-r", "planar2", "-c", "dopt", "-N", "3", "-T", "6", "--rate", "10", "--starts", "1",
               "--home", "zero", "--floor", "-1", "--spheres", str(spheres), "--min-distance", "link2:base:0.05",
               "--constraint", "wall:x_max=0.1", "-o", str(out)])
    assert rc == 0
    import json

    summary = json.loads((out / "summary.json").read_text())
    floor, pairs, wall = summary["settings"]["workspace"]
    assert floor == {"name": "floor", "height": -1.0, "normal": [0.0, 0.0, 1.0]} and wall == {"name": "wall", "x_max": 0.1}
    assert pairs["pairs"] == [["elbow", "link1", 0.01], ["link2", "base", 0.05]]
    start = summary["starts"][summary["best_index"]]
    assert start["feasible"] and all(w["clearance"] >= 0 for w in start["workspace"])
    meta = json.loads((out / "trajectory.json").read_text())
    assert [w["name"] for w in meta["metadata"]["workspace"]] == ["floor", "min_distance", "wall"]
    assert main(["design", "-r", "planar2", "--constraint", "wall:x_mx=0.1", "-o", str(out)]) == 2
    assert "--constraint wall:x_mx=0.1: workspace constraint 'wall' got an unknown option 'x_mx'; did you mean " \
           "'x_max'?" in capsys.readouterr().err
    assert main(["design", "-r", "planar2", "--min-distance", "link3:base:0.1", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--min-distance/--spheres: expected part a of pair link3:base" in err and "(base, link1, link2)" in err
    assert main(["design", "-r", "planar2", "--min-distance", "link2:base", "-o", str(out)]) == 2
    assert "expected --min-distance A:B:METRES" in capsys.readouterr().err


def test_the_builtins_pass_the_conformance_checks():
    robot = load_robot("kuka_iiwa")
    up = np.zeros((1, 7))
    down = np.array([[0, 2.0, 0, 0, 0, 0, 0]])
    check_workspace_constraint(Floor(height=0.1), robot, allowed=up, violating=down)
    pair = MinDistance(spheres=[Sphere("hand", "lbr_iiwa_link_7", (0, 0, 0.1), 0.05)],
                       pairs=[("hand", "lbr_iiwa_link_2", 0.5)])
    folded = np.array([[0, 0, 0, 2.0, 0, -2.0, 0]])   # surface distance 0.21 m (straight: 0.95 m)
    check_workspace_constraint(pair, robot, allowed=up, violating=folded)
    for info in registry.get_host().workspace_constraints.infos():   # every discovered one that has defaults
        try:
            inst = info.obj()
        except Exception:  # noqa: BLE001 - needs options (min_distance: a pair), checked above
            continue
        check_workspace_constraint(inst, robot)


def test_the_checker_catches_a_broken_complex_step_and_a_flipped_sign():
    robot = load_robot("kuka_iiwa")

    class Abs(Wall):
        name = "abs_wall"

        def clearance(self, q):
            return self.x_max - np.abs(link_frames(self.model, q)[1][:, -1, :1])

    with pytest.raises(WorkspaceConstraintCheckError, match=r"\[complex step\].*no abs"):
        check_workspace_constraint(Abs(x_max=0.5), robot)

    class Flipped(Wall):
        name = "flipped"

        def clearance(self, q):
            return link_frames(self.model, q)[1][:, -1, :1] - self.x_max

    with pytest.raises(WorkspaceConstraintCheckError, match=r"\[sign\]: allowed posture 1"):
        check_workspace_constraint(Flipped(x_max=0.5), robot, allowed=np.zeros((1, 7)))
