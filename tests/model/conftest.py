import os

import pybullet as p
import pytest

from dynid_env.model import compiled_regressor
from model_urdfs import REVOLUTE_PRISMATIC_CONTINUOUS  # noqa: F401 - used by fixtures below


@pytest.fixture
def bullet():
    """A private PyBullet DIRECT client, closed after the test."""
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


def require_compiled_kernel():
    """Fail if the install did not build the compiled kernel -- unless the run asked for the
    numpy code (``DYNID_NO_COMPILED=1``, e.g. on a machine with no C compiler): then skip."""
    if os.environ.get(compiled_regressor.DISABLE_ENV, "").strip() not in ("", "0"):
        pytest.skip(f"{compiled_regressor.DISABLE_ENV} is set: this run uses the numpy code")
    if not compiled_regressor.built():
        pytest.fail(compiled_regressor.status())


@pytest.fixture
def compiled_kernel():
    """The compiled kernel module (see :func:`require_compiled_kernel`)."""
    require_compiled_kernel()
    return compiled_regressor._kernel


@pytest.fixture(params=["compiled", "numpy"])
def regressor_code(request, monkeypatch):
    """Run the test once with each code that computes model.regressor for real input."""
    if request.param == "numpy":
        monkeypatch.setenv(compiled_regressor.DISABLE_ENV, "1")
    else:
        require_compiled_kernel()
    return request.param





@pytest.fixture
def rp_urdf(tmp_path):
    """A revolute - prismatic - continuous chain with tilted frames and off-axis centres of mass."""
    path = tmp_path / "rp.urdf"
    path.write_text(REVOLUTE_PRISMATIC_CONTINUOUS)
    return path
