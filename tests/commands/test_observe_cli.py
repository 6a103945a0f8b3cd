"""``securezone observe`` end to end: outputs, and one-line errors with exit status 2."""

import json
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import shape

from securezone.cli import main
from securezone.io import write_tracks

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "patrol.csv"


def _run(args, capsys):
    rc = main(args)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_observe_example_writes_every_output(tmp_path, capsys):
    out = tmp_path / "o"
    rc, so, se = _run(
        [
            "observe",
            str(EXAMPLE),
            "--range",
            "900",
            "--intruder-speed",
            "1",
            "--bbox",
            "0,0,20000,8000",
            "--out",
            str(out),
            "--at",
            "600",
            "--no-progress",
        ],
        capsys,
    )
    assert rc == 0, se
    s = json.loads((out / "summary.json").read_text())
    for key in (
        "times_s",
        "secure_area_km2",
        "secure_area_outer_km2",
        "world_area_km2",
        "cell_m",
        "samples",
        "elapsed_s",
    ):
        assert key in s
    assert len(s["times_s"]) == len(s["secure_area_km2"]) == len(s["secure_area_outer_km2"]) == s["samples"]
    assert all(
        a <= b + 1e-12 for a, b in zip(s["secure_area_km2"], s["secure_area_outer_km2"], strict=True)
    )
    assert s["world_area_km2"] == pytest.approx(160)
    # the sweep ends at the far wall: the whole strait is proven free
    assert s["secure_area_km2"][-1] > 0.95 * s["world_area_km2"]
    gj = json.loads((out / "secure_zone.geojson").read_text())
    geom = shapely.union_all([shape(f["geometry"]) for f in gj["features"]])
    assert geom.area / 1e6 == pytest.approx(s["secure_area_km2"][-1], rel=1e-6)
    at = json.loads((out / "secure_zone_t600.geojson").read_text())
    k = s["times_s"].index(600.0)
    assert shape(at["features"][0]["geometry"]).area / 1e6 == pytest.approx(
        s["secure_area_km2"][k], rel=1e-6
    )
    assert (out / "secure_zone.png").stat().st_size > 1000
    assert (out / "run.json").exists() and (out / "run.npz").exists()


def test_observe_lonlat_tracks_and_world(tmp_path, capsys):
    lon = np.array([-3.0, -2.99, -2.98, -2.97])
    tr = tmp_path / "ll.csv"
    write_tracks(tr, [0, 60, 120, 180], ["a"] * 4, lon, [46.0] * 4, geographic=True)
    world = tmp_path / "w.geojson"
    world.write_text(
        json.dumps(
            {
                "type": "Feature",
                "properties": {},
                "geometry": shapely.geometry.mapping(shapely.box(-3.05, 45.95, -2.9, 46.05)),
            }
        )
    )
    out = tmp_path / "o"
    rc, so, se = _run(
        [
            "observe",
            str(tr),
            "--range",
            "500",
            "--intruder-speed",
            "1",
            "--world",
            str(world),
            "--out",
            str(out),
            "--cell",
            "50",
            "--no-progress",
        ],
        capsys,
    )
    assert rc == 0, se
    gj = json.loads((out / "secure_zone.geojson").read_text())
    g = shape(gj["features"][0]["geometry"])
    lo0, la0, lo1, la1 = g.bounds
    assert -3.05 < lo0 < lo1 < -2.9 and 45.95 < la0 < la1 < 46.05  # back in lon/lat


@pytest.mark.parametrize(
    "csv, extra, what",
    [
        ("t,robot,x,y\n0,a,1,2\n1,a,zz,2\n", [], ":3: column x"),
        ("t,robot,x,y\n0,a,1,2\n1,a,99999,2\n", [], ":3: robot a"),
        ("t,robot,x,y\n", [], ":2: no data"),
        ("t,robot,x,y\n0,a,1,2\n", ["--range", "-5"], "--range"),
        ("t,robot,x,y\n0,a,1,2\n", ["--at", "7"], "--at 7"),
        ("t,robot,x,y\n0,a,1,2\n", ["--cell", "0.0001"], "GiB"),
    ],
)
def test_observe_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, csv, extra, what):
    p = tmp_path / "bad.csv"
    p.write_text(csv)
    out = tmp_path / "o"
    args = [
        "observe",
        str(p),
        "--range",
        "100",
        "--intruder-speed",
        "1",
        "--bbox",
        "0,0,1000,1000",
        "--out",
        str(out),
        "--no-progress",
    ]
    # later options win in typer: put overrides at the end
    rc, so, se = _run(args + extra, capsys)
    assert rc == 2
    lines = [line for line in se.splitlines() if line.strip()]
    assert len(lines) == 1 and what in lines[0], se
    assert not out.exists()
