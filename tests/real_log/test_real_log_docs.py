"""docs/real-log.md, run: every command of its console blocks, in order, in a fresh folder; the
printed lines the page shows must be what the commands print."""

import re
import shlex
from pathlib import Path

import pytest

from dynid_env.backends import synthetic_log
from dynid_env.cli import main

PAGE = Path(__file__).resolve().parents[2] / "docs" / "real-log.md"


def console_blocks():
    """(argv, shown output lines) for each ``$ `` command of the page's console blocks."""
    blocks, fenced, current = [], False, None
    for line in PAGE.read_text().splitlines():
        if line.startswith("```"):
            fenced = line.strip() == "```console" if not fenced else False
            current = None
            continue
        if not fenced:
            continue
        if line.startswith("$ "):
            current = (shlex.split(line[2:]), [])
            blocks.append(current)
        elif current is not None:
            current[1].append(line)
    return blocks


def test_the_tutorial_runs_from_import_to_held_out_validation(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    ran = []
    for argv, shown in console_blocks():
        if argv[:3] == ["python", "-m", "dynid_env.backends.synthetic_log"]:
            assert synthetic_log.main(argv[3:]) == 0
        elif argv[0] == "dynid":
            assert main(argv[1:]) == 0, argv
        else:
            continue  # the benchmark: too slow for the suite (benchmarks/real_log.py)
        out = capsys.readouterr().out.splitlines()
        ran.append(argv[1] if argv[0] == "dynid" else "log")
        # every line the page shows is printed, apart from '...' elisions and numbered table rows
        # whose last digits depend on the machine's floating point
        for line in shown:
            if line == "..." or (line.startswith("| ") and re.search(r"\d", line)):
                continue
            assert line in out, f"{argv}: the page shows {line!r}; printed:\n" + "\n".join(out)
        if argv[:2] == ["dynid", "validate"]:
            rel = [float(m.group(1)) for m in map(re.compile(r"relative error \|\|r\|\|/\|\|tau\|\| = ([\d.]+) %").search, out) if m]
            assert len(rel) == 2 and rel[0] < 1.5 and rel[1] < 0.8  # raw, processed, held out
    assert ran == ["log", "import", "identify", "validate"]
    assert (tmp_path / "plots" / "validation.png").stat().st_size > 10_000


def test_a_unit_mistake_stops_the_import(tmp_path, capsys):
    import numpy as np

    log = synthetic_log.write_real_like_log(tmp_path, duration=3.0, periods=0.5, seed=0)
    lines = log.log_path.read_text().splitlines()
    header = lines[0].split(",")
    cols = [header.index(f"q{j + 1}") for j in range(7)]
    rows = [lines[0]]
    for line in lines[1:]:
        cells = line.split(",")
        for c in cols:
            cells[c] = repr(float(np.degrees(float(cells[c]))))
        rows.append(",".join(cells))
    (tmp_path / "deg.csv").write_text("\n".join(rows) + "\n")
    assert main(["import", str(tmp_path / "deg.csv"), "--mapping", str(log.mapping_path), "-o",
                 str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert re.search(r"joint 1 \('panda_joint1'\): q reaches [\d.]+ rad, range \[-2.97, 2.97\]; is it in degrees\? "
                     r"set unit = 'deg' in \[q\]", err), err


def test_velocity_and_torque_unit_mistakes_are_named(tmp_path):
    from dynid_env.errors import RecordingError
    from dynid_env.experiment.log_import import load_foreign_csv

    log = synthetic_log.write_real_like_log(tmp_path, duration=3.0, periods=0.5, seed=1)
    text = log.mapping_path.read_text()
    for old, new, message in (('unit = "rad/s"', 'unit = "deg/s"', r"the measured dq is 0.0174\d times the time "
                                                                     r"derivative of q"),
                              ('unit = "N*m"', 'unit = "kN*m"', r"tau reaches -?[\d.e+]+ N\*m, limit 87 N\*m "
                                                                r"\(x1.5 accepted\)")):
        path = tmp_path / "bad.toml"
        path.write_text(text.replace(old, new))
        with pytest.raises(RecordingError, match=message):
            load_foreign_csv(log.log_path, path, robot="franka_panda")
