"""The built-in example arms with one-sided joint ranges (z1_like, so100_like; issue 17): they load
without a warning, every link is physically consistent, the regressor agrees with PyBullet, the
ranges the examples are about exclude 0, and the files are package data (shipped by a wheel)."""

import tomllib
from fnmatch import fnmatch
from pathlib import Path

import numpy as np
import pytest

from dynid_env.backends.bullet.reference import compare_with_pybullet
from dynid_env.model.robots import BUILTIN_ROBOTS, builtin_urdf_path, load_robot

ROOT = Path(__file__).resolve().parents[2]
#: joint index -> (lower, upper) of the ranges each example is about
ONE_SIDED = {"z1_like": {1: (0.0, 2.967), 2: (-2.88, 0.0)}, "so100_like": {1: (0.0, 3.32), 2: (0.0, 3.1)}}


@pytest.mark.parametrize("name", sorted(ONE_SIDED))
def test_example_arm_is_consistent_and_matches_pybullet(name):
    model = load_robot(name)  # pytest turns any warning (massless link, inertia, missing limit) into an error
    assert all(j.body.is_physically_consistent() for j in model.joints)
    assert np.all(model.friction_viscous > 0) and np.all(model.friction_coulomb > 0)
    assert np.all(np.isfinite(model.limits.effort)) and np.all(np.isfinite(model.limits.velocity))
    for j, (lo, hi) in ONE_SIDED[name].items():
        assert (model.limits.lower[j], model.limits.upper[j]) == (lo, hi)
    home = (model.limits.lower + model.limits.upper) / 2  # design's --home mid is strictly inside
    assert np.all(home > model.limits.lower) and np.all(home < model.limits.upper)
    check = compare_with_pybullet(model, n_samples=50)
    assert check["passed"] and not check["notes"], check


def test_example_arms_are_package_data():
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["dynid_env.data"]
    for name, spec in BUILTIN_ROBOTS.items():
        if spec.file.startswith("pybullet_data:"):
            continue
        path = ROOT / "dynid_env" / "data" / spec.file
        assert path.is_file() and Path(builtin_urdf_path(name)).name == spec.file, name
        assert any(fnmatch(path.name, g) for g in globs), (name, globs)
