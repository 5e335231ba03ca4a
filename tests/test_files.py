"""Atomic writes and early output checks (dynid_env.files)."""

import os

import pytest

from dynid_env.errors import InputError
from dynid_env.files import atomic_write, check_writable, write_text


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "result.json"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_write(target) as fh:
            fh.write("half of the new")
            raise RuntimeError("disk full")
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["result.json"]


def test_a_write_creates_the_folder_and_replaces_the_file(tmp_path):
    target = tmp_path / "a" / "b" / "rec.bin"
    with atomic_write(target, "wb") as fh:
        fh.write(b"\x00\x01")
    assert target.read_bytes() == b"\x00\x01"
    write_text(target, "text")
    assert target.read_text() == "text" and os.listdir(target.parent) == ["rec.bin"]


def test_check_writable_names_the_output_and_the_reason(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match=r"--out: cannot create .*file' is not a folder"):
        check_writable(tmp_path / "file" / "rec.npz", what="--out")
    with pytest.raises(InputError, match=r"-o: .* is a folder; expected a file path"):
        check_writable(tmp_path, what="-o")
    with pytest.raises(InputError, match="is a file; expected a folder"):
        check_writable(tmp_path / "file", what="--out", folder=True)
    assert check_writable(tmp_path / "new" / "deeper" / "rec.npz") == tmp_path / "new" / "deeper" / "rec.npz"
    assert not (tmp_path / "new").exists()  # nothing is created by the check


def test_a_written_file_has_the_mode_open_would_give(tmp_path):
    """A new file gets 0666 less the umask (not mkstemp's 0600); a replaced file keeps its mode."""
    import os
    import stat

    old = os.umask(0o022)
    try:
        new = write_text(tmp_path / "new.json", "{}")
        assert stat.S_IMODE(new.stat().st_mode) == 0o644
        kept = tmp_path / "kept.json"
        kept.write_text("old")
        kept.chmod(0o640)
        write_text(kept, "new")
        assert stat.S_IMODE(kept.stat().st_mode) == 0o640 and kept.read_text() == "new"
    finally:
        os.umask(old)
