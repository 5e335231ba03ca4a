"""docs/examples/identify_quickstart.py runs and shows what docs/identification.md says."""

import importlib.util
import sys
from pathlib import Path

import numpy as np

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "identify_quickstart.py"


def test_quickstart_runs(tmp_path, capsys, monkeypatch):
    spec = importlib.util.spec_from_file_location("identify_quickstart", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    # importable by name while it runs, as a plugin module is (the conformance check pickles it)
    monkeypatch.setitem(sys.modules, "identify_quickstart", mod)
    spec.loader.exec_module(mod)
    result, v = mod.main(tmp_path)
    out = capsys.readouterr().out
    assert "per-joint noise variances" in out and "| p1 |" in out and "ridge vs wls" in out
    assert np.all(np.abs(result.z_scores()) < 4)
    np.testing.assert_allclose(v.rms, np.sqrt([5.0832, 0.0499]), rtol=0.1)
    assert (tmp_path / "result.json").is_file() and (tmp_path / "validation.png").is_file()
