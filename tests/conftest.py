"""Suite-wide test settings.

Hypothesis is derandomized (examples follow from the test's source), so every
run of the suite -- a developer's or CI's -- checks the same cases: the brief
asks for seeded randomness.  Set DYNID_HYPOTHESIS_PROFILE=explore to search
with fresh random examples locally.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("DYNID_HYPOTHESIS_PROFILE", "ci"))


import pytest  # noqa: E402

from dynid_env.model.robots import load_robot  # noqa: E402


@pytest.fixture(scope="session")
def planar2():
    """The built-in planar2 model (shared by every folder's tests)."""
    return load_robot("planar2")


@pytest.fixture(scope="session")
def kuka():
    """pybullet_data's KUKA iiwa model."""
    return load_robot("kuka_iiwa")
