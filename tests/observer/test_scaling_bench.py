"""Smoke test of ``benchmarks/scaling.py --quick`` (the scaling table of issue 13)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest


@pytest.mark.bench
def test_scaling_quick(capsys):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import scaling

    assert scaling.main(["--quick"]) == 0
    rows = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("| ") and "²" in ln]
    assert len(rows) == len(scaling.cases(True, None))
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        guaranteed, opencv, ratio = float(cells[4]), float(cells[5]), float(cells[6])
        assert float(cells[7]) > 0  # the wall-clock ratio
        assert guaranteed > 0 and opencv > 0
        assert ratio == pytest.approx(guaranteed / opencv, rel=0.02)
        assert int(cells[8].replace(",", "")) > 0  # a front of X exists
