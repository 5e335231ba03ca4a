"""Every writing command checks its outputs before any motion or long computation (issue 14 §2)."""

from __future__ import annotations

import errno
import tempfile

import pytest
from trajectory_helpers import excitation

from dynid_env.cli import main
from dynid_env.experiment.recording import Recording


@pytest.fixture
def blocker(tmp_path):
    """A regular file: any output below it cannot be written."""
    path = tmp_path / "somefile"
    path.write_text("not a folder")
    return path


def one_error_line(capsys, option: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"error: {option}:" in err[0] and "somefile" in err[0] and "not a folder" in err[0], err
    return err[0]


def test_collect_refuses_before_any_backend_starts(tmp_path, blocker, capsys, monkeypatch):
    import dynid_env.backends as backends

    started = []
    monkeypatch.setattr(backends, "get_backend_class", lambda name: started.append(name))
    traj = excitation(2, 1.0).save_json(tmp_path / "traj.json")
    assert main(["collect", str(traj), "-o", str(blocker / "rec.npz")]) == 2
    one_error_line(capsys, "-o/--out")
    assert started == []


def test_design_refuses_before_the_optimisation(blocker, capsys, monkeypatch):
    import dynid_env.cli.design as design

    monkeypatch.setattr(design, "build_setting", lambda args: pytest.fail("the design started"))
    assert main(["design", "-o", str(blocker / "out")]) == 2
    one_error_line(capsys, "-o/--out")


@pytest.mark.parametrize("option", ["-o", "--plots"])
def test_identify_refuses_before_reading_anything(tmp_path, blocker, capsys, option):
    target = blocker / ("result.json" if option == "-o" else "plots")
    assert main(["identify", str(tmp_path / "missing.npz"), option, str(target)]) == 2
    one_error_line(capsys, "-o/--out" if option == "-o" else "--plots")


@pytest.mark.parametrize("option", ["-o", "--plots"])
def test_validate_refuses_before_reading_anything(tmp_path, blocker, capsys, option):
    target = blocker / ("validation.json" if option == "-o" else "plots")
    assert main(["validate", str(tmp_path / "r.json"), str(tmp_path / "rec.npz"), option, str(target)]) == 2
    one_error_line(capsys, "-o/--out" if option == "-o" else "--plots")


def test_paper_refuses_before_the_study(blocker, capsys, monkeypatch):
    import dynid_env.paper.report as report

    monkeypatch.setattr(report, "run_paper", lambda *a, **k: pytest.fail("the study started"))
    assert main(["paper", "--quick", "-o", str(blocker / "report")]) == 2
    one_error_line(capsys, "-o/--out")


def test_collect_on_a_full_disk_saves_to_the_temporary_folder(tmp_path, capsys, monkeypatch):
    real_save = Recording.save
    out_dir, spare = tmp_path / "full", tmp_path / "spare"
    out_dir.mkdir(), spare.mkdir()

    def save(self, path):
        if str(path).startswith(str(out_dir)):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_save(self, path)

    monkeypatch.setattr(Recording, "save", save)
    monkeypatch.setattr(tempfile, "tempdir", str(spare))
    traj = excitation(2, 1.0).save_json(tmp_path / "traj.json")
    assert main(["collect", str(traj), "-o", str(out_dir / "rec.npz"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "could not be written" in err and "Traceback" not in err
    kept = list(spare.glob("dynid-collect-*.npz"))
    assert len(kept) == 1 and str(kept[0]) in err and Recording.load(kept[0]).metadata["complete"] is True
    assert list(out_dir.iterdir()) == []  # no torn file, no temporary file left


def test_import_refuses_before_reading_the_log(tmp_path, blocker, capsys, monkeypatch):
    import dynid_env.experiment.log_import as log_import

    monkeypatch.setattr(log_import, "load_mapping", lambda path: pytest.fail("the mapping was read"))
    log = tmp_path / "log.csv"
    log.write_text("t,q\n0,0\n")
    assert main(["import", str(log), "-m", str(tmp_path / "map.toml"), "-o", str(blocker / "rec.npz")]) == 2
    one_error_line(capsys, "-o/--out")
