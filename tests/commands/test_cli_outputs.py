"""Output paths are checked before any computation (issue 10, item 7): an existing file
where a folder is expected, a folder where a file is expected, or a place nothing can be
written gives one line and exit status 2, and nothing is written."""

from __future__ import annotations

from pathlib import Path

import pytest

from securezone.cli import main

UNWRITABLE = Path("/proc/securezone-test/out")  # not even root can create this


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize("target", ["file", "unwritable"])
def test_run_refuses_a_bad_out_before_the_mission(tmp_path, capsys, target):
    out = tmp_path / "taken" if target == "file" else UNWRITABLE
    if target == "file":
        out.write_text("x")
    assert main(["run", "--out", str(out), "--no-progress"]) == 2
    assert str(out) in _one_line(capsys)


def test_figures_refuses_a_file_as_out(tmp_path, capsys):
    out = tmp_path / "taken"
    out.write_text("x")
    assert main(["figures", "--out", str(out)]) == 2
    assert "existing file" in _one_line(capsys)
    assert out.read_text() == "x"


@pytest.mark.parametrize("target", ["folder", "unwritable"])
def test_world_refuses_a_bad_out(tmp_path, capsys, target):
    out = tmp_path if target == "folder" else UNWRITABLE
    assert main(["world", "--bbox", "-5,47,-4,48", "--out", str(out), "-r", "c"]) == 2
    _one_line(capsys)
    assert not any(tmp_path.glob("*.geojson"))


def test_simulate_refuses_a_file_as_out(tmp_path, capsys):
    out = tmp_path / "taken"
    out.write_text("x")
    assert main(["simulate", "circle", "--out", str(out)]) == 2
    _one_line(capsys)
