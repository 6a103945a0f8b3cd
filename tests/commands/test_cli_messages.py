"""What a new user reads: --version, -h, one-line warnings, distinct escape statuses."""

from __future__ import annotations

import json

import numpy as np
import pytest

from securezone import __version__
from securezone.cli import main
from securezone.errors import InputWarning
from securezone.world.sea import World


def test_version_and_short_help(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"securezone {__version__}"
    assert main(["-h"]) == 0
    assert "observe" in capsys.readouterr().out
    assert main(["run", "-h"]) == 0
    assert "--set" in capsys.readouterr().out


def test_self_intersecting_world_is_repaired_with_a_warning(tmp_path):
    bowtie = {"type": "Polygon", "coordinates": [[[0, 0], [1000, 1000], [1000, 0], [0, 1000], [0, 0]]]}
    p = tmp_path / "bowtie.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": bowtie}]}))
    with pytest.warns(InputWarning, match="not valid.*make_valid"):
        w = World.from_geojson(p)
    assert w.geometry.is_valid and w.geometry.area > 0


def test_cells_coarser_than_the_range_warn_in_one_line(tmp_path, capsys):
    tracks = tmp_path / "t.csv"
    rows = ["t,robot,x,y"] + [f"{t},r0,{100 + 10 * t},500" for t in range(5)]
    tracks.write_text("\n".join(rows) + "\n")
    rc = main(["observe", str(tracks), "--bbox", "0,0,1000,1000", "--range", "50",
               "--intruder-speed", "1", "--cell", "40", "--out", str(tmp_path / "o"),
               "--no-progress", "--no-gis"])
    assert rc == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("securezone: warning: cells of 40 m are too coarse")
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    # as the warning says: at most a few coastal cells (the sea part of a cell at the
    # world's edge can fit in a disk), nothing of the open sea
    assert np.max(s["secure_area_km2"]) < 0.01 * s["world_area_km2"]
