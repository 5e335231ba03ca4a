"""docs/examples/safety_supervisor.py runs and prints what docs/real-robot.md says it prints."""

from __future__ import annotations

import runpy
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "safety_supervisor.py"


def test_safety_supervisor_example_runs(capsys):
    runpy.run_path(str(EXAMPLE), run_name="__main__")
    out = capsys.readouterr().out
    assert "refused: trajectory_limits" in out
    assert "clamped steps: 1  status: TORQUE_SATURATED" in out
    assert "stopped: timeout" in out
    assert "saved: 200 samples, complete = False" in out
    assert "stop reason: timeout" in out
    err = float(out.split("max |q - q_ref| (rad):")[1].split()[0])
    assert err < 0.01  # the tracked part is usable data
