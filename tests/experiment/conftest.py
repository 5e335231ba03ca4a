"""Fixtures for the experiment tests: robot models."""

from __future__ import annotations

import pytest

from dynid_env.robots import load_robot


@pytest.fixture(scope="session")
def planar2():
    return load_robot("planar2")


@pytest.fixture(scope="session")
def kuka():
    return load_robot("kuka_iiwa")
