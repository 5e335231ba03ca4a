import pybullet as p
import pytest


@pytest.fixture
def bullet():
    """A private PyBullet DIRECT client, closed after the test."""
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)
