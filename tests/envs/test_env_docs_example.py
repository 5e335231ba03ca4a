"""docs/examples/env_quickstart.py runs and prints what docs/environment.md says it prints."""

from __future__ import annotations

import runpy
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "env_quickstart.py"


def test_env_quickstart_runs(capsys):
    runpy.run_path(str(EXAMPLE), run_name="__main__")
    out = capsys.readouterr().out
    assert "q after 0.5 s:" in out
    assert "<Recording 600 samples x 2 joints at 100 Hz, 3 periods" in out
    assert "periods: 3 samples per period: 200" in out
    noise = out.split("noise std per joint (N*m):")[1].split("\n")[0]
    values = [float(v) for v in noise.strip(" []").split()]
    assert abs(values[0] - 0.5) < 0.06 and abs(values[1] - 0.05) < 0.006
