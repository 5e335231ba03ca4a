"""docs/examples/consistent_quickstart.py runs and shows what docs/physical-consistency.md says."""

import importlib.util
from pathlib import Path

import numpy as np

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "consistent_quickstart.py"


def test_consistent_quickstart_runs(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("consistent_quickstart", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    result, checked, identified = mod.main(tmp_path)
    out = capsys.readouterr().out
    assert "every link physically consistent" in out and "reproduced by this consistent arm" in out
    assert checked.realisable
    np.testing.assert_allclose(identified.theta, checked.standard_theta, rtol=1e-12, atol=1e-14)
    assert (tmp_path / "planar2_identified.urdf").is_file() and (tmp_path / "result.json").is_file()
