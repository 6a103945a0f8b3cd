"""``securezone figures``: the paper's figures 1-6 are drawn (4 and 5 in the default run)."""

from __future__ import annotations

import pytest
from PIL import Image

from securezone.cli import main
from securezone.commands.figures import FIGURES, make_figures


def test_world_and_two_robot_figures(tmp_path):
    files = make_figures(tmp_path, [4, 5])
    assert [f.name for f in files] == [FIGURES[4], FIGURES[5]]
    for f in files:
        with Image.open(f) as im:
            assert im.size[0] > 500


def test_unknown_figure_is_an_input_error(tmp_path, capsys):
    assert main(["figures", "--out", str(tmp_path), "--only", "7"]) == 2
    assert "figures 1 to 6" in capsys.readouterr().err


@pytest.mark.slow
def test_all_six_figures(tmp_path):
    assert main(["figures", "--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.glob("*.png")) == sorted(FIGURES.values())
