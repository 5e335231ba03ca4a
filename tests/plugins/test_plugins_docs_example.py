"""The plugin-host example in docs/plugins.md runs and does what the text says."""

from __future__ import annotations

import runpy
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "plugins_quickstart.py"


def test_plugins_quickstart_runs(capsys):
    namespace = runpy.run_path(str(EXAMPLE), run_name="plugins_quickstart")
    host = namespace["main"]()
    out = capsys.readouterr().out
    assert "trace_demo from notebook" in out
    assert "did you mean 'trace_demo'?" in out
    assert host.criteria.get("trace_demo").name == "trace_demo"
