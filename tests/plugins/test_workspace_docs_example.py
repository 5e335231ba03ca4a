"""The workspace-constraint plugin example in docs/plugins.md runs and does what the text says."""

from __future__ import annotations

import runpy
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "workspace_wall.py"


def test_workspace_wall_example_runs(capsys):
    namespace = runpy.run_path(str(EXAMPLE), run_name="workspace_wall")
    host = namespace["main"]()
    out = capsys.readouterr().out
    assert "workspace constraints: floor, min_distance, wall" in out
    assert "Wall passes check_workspace_constraint" in out
    assert host.workspace_constraints.get("wall") is namespace["Wall"]
