"""Fixtures for the estimator tests (helpers live in estimator_helpers.py)."""

import pytest

from estimator_helpers import PaperPlanar2


@pytest.fixture(scope="session")
def paper_model():
    return PaperPlanar2()
