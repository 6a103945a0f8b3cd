"""Missions: scenario files (errors name key and line), the quick mission end to end, the
tracks' round trip through ``securezone observe``, and (slow) the default Biscay mission."""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from securezone.cli import main
from securezone.errors import InputError
from securezone.fleet.strategies.barrier import barrier_arithmetic
from securezone.mission.runner import run_mission
from securezone.mission.scenario import (
    OutputSpec,
    Scenario,
    builtin_scenarios,
    load_scenario,
    resolve_scenario,
)
from securezone.units import parse_duration

SUMMARY_KEYS = {
    "world_area_km2", "robots", "range_m", "robot_speed_mps", "intruder_speed_mps", "cell_m", "times_s",
    "secure_area_km2", "secure_area_outer_km2", "secure_area_smoothed_km2", "sweep_efficiency", "elapsed_s",
    "time_to_95_percent_s", "robot_hours", "robots_on_land_fraction", "sweep_limit_s", "time_to_capture_s",
}


# ---------------------------------------------------------------- scenario files
def _err(tmp_path: Path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(InputError) as e:
        load_scenario(p)
    return str(e.value)


@pytest.mark.parametrize(
    "text, line, words",
    [
        ("name: x\nrobots: 10\nrobot:\n  speed_max_mps: 2\n  speed_mx: 3\n", 5,
         ["robot.speed_mx", "unknown key", "speed_max_mps"]),
        ("name: x\nrange_m: -5\n", 2, ["range_m", "greater than 0"]),
        ("name: x\nrobots: many\n", 2, ["robots", "integer"]),
        ("dt_s: 600\ncontrol_dt_s: 7\n", 2, ["control_dt_s", "whole multiple"]),
        ("robots: [1,\n", 2, ["not valid YAML"]),
        ("robots: 3\nrobots: 4\n", 2, ["robots", "twice", "line 1"]),
        ("duration_s: 3 weeks\n", 1, ["duration_s", "not a duration"]),
        ("robot:\n  turn_rate_max_radps: 0.5\nmax_substep_s: 10\n", 3, ["max_substep_s", "1 rad"]),
        ("strategy:\n  name: barrier\n  minor_axis: -3\n", 3, ["strategy.minor_axis", "out of range"]),
        ("strategy:\n  name: spiral\n", 2, ["strategy.name", "unknown strategy"]),
        ("strategy:\n  name: barrier\n  sentinels:\n    - [1, 2, 3]\n", 3, ["strategy.sentinels"]),
        ("strategy:\n  speed: 3\n", 2, ["strategy.speed", "unknown parameter"]),
    ],
)
def test_yaml_errors_name_the_key_and_the_line(tmp_path, text, line, words):
    msg = _err(tmp_path, "bad.yaml", text)
    assert msg.startswith(f"{tmp_path / 'bad.yaml'}:{line}: "), msg
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize(
    "text, line, words",
    [
        ('name = "x"\n[robot]\nspeed_max_mps = "fast"\n', 3, ["robot.speed_max_mps", "number"]),
        ('name = "x"\nrobots = [1,\n', 2, ["not valid TOML"]),
        ('name = "x"\ncell_m = 0\n', 2, ["cell_m", "greater than 0"]),
        ('name = "x"\n[strategy]\nname = "barrier"\nphase = 2\n', 4, ["strategy.phase"]),
    ],
)
def test_toml_errors_name_the_key_and_the_line(tmp_path, text, line, words):
    msg = _err(tmp_path, "bad.toml", text)
    assert msg.startswith(f"{tmp_path / 'bad.toml'}:{line}: "), msg
    for w in words:
        assert w in msg, msg


def test_cli_reports_a_bad_scenario_on_one_line_and_exits_2(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text("name: x\nrange_m: zero\n")
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{p}:2: range_m" in err
    assert main(["run", "no-such-mission", "--out", str(tmp_path / "o")]) == 2
    assert "neither a built-in scenario" in capsys.readouterr().err


def test_toml_and_yaml_give_the_same_scenario(tmp_path):
    y = tmp_path / "m.yaml"
    y.write_text("name: m\nrobots: 12\nrobot:\n  speed_max_mps: 1.5\ndt_s: 10 min\nstrategy:\n"
                 "  name: barrier\n  sentinels: [[-1.05, 45.6]]\n")
    t = tmp_path / "m.toml"
    t.write_text('name = "m"\nrobots = 12\ndt_s = "10 min"\n[robot]\nspeed_max_mps = 1.5\n'
                 '[strategy]\nname = "barrier"\nsentinels = [[-1.05, 45.6]]\n')
    a, b = load_scenario(y), load_scenario(t)
    assert a.model_dump() == b.model_dump()
    assert a.dt_s == 600.0 and a.robot.speed_max_mps == 1.5


def test_builtin_scenarios_are_valid_and_within_the_brief():
    found = builtin_scenarios()
    assert {"biscay", "biscay-quick", "biscay-fronts", "seto"} <= set(found)
    for path in found.values():
        load_scenario(path)
    sc = resolve_scenario(None)
    assert sc.name == "biscay"
    assert sc.robots <= 100 and sc.range_m <= 6000 and sc.robot.speed_max_mps <= 2.0
    assert sc.intruder_speed_mps >= 1.0
    # the parameters are justified in the file
    text = found["biscay"].read_text()
    assert text.count("#") > 30


def test_scenarios_command_lists_the_builtins(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert "biscay " in out and "biscay-quick" in out
    assert main(["scenarios", "--show", "biscay"]) == 0
    assert "range_m: 6000" in capsys.readouterr().out


def test_parse_duration():
    assert parse_duration("10 min") == 600
    assert parse_duration("5.5 d") == 5.5 * 86400
    assert parse_duration(42) == 42.0
    with pytest.raises(ValueError):
        parse_duration("soon")


def test_barrier_arithmetic_of_the_default_mission():
    a = barrier_arithmetic(6000, 1000, 5, 600, 1.0)
    assert a["d_eff"] == pytest.approx(6000 - 1000 * np.sqrt(2))
    assert a["max_spacing"] == pytest.approx(2 * np.sqrt(a["d_eff"] ** 2 - 2500**2))
    assert a["max_advance_speed"] == pytest.approx(3000 / 600 - 1.0)
    with pytest.raises(InputError, match="smaller cells"):
        barrier_arithmetic(3000, 2000, 5, 600, 1.0)


# ---------------------------------------------------------------- the quick mission
@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """biscay-quick over its first 20 hours, all outputs."""
    sc = resolve_scenario("biscay-quick")
    sc = sc.model_copy(update={"duration_s": 20 * 3600.0, "outputs": OutputSpec(animation_frames=6)})
    out = tmp_path_factory.mktemp("quick")
    t0 = time.perf_counter()
    res = run_mission(sc, out, progress=False)
    return sc, out, res, time.perf_counter() - t0


def test_quick_mission_writes_every_output(quick):
    sc, out, res, elapsed = quick
    for name in ("summary.json", "map.png", "area.png", "frames.png", "secure_zone.geojson", "tracks.csv",
                 "world.geojson", "run.json", "run.npz", "scenario.json", "secure_zone.gpkg",
                 "secure_zone.tif", "secure_zone.kml", "report.html"):
        assert (out / name).stat().st_size > 0, name
    anim = [p for p in out.iterdir() if p.suffix in (".gif", ".mp4")]
    assert len(anim) == 1
    s = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(s)
    K = len(s["times_s"])
    assert K == int(round(20 * 3600 / sc.dt_s)) + 1
    for key in ("secure_area_km2", "secure_area_outer_km2", "secure_area_smoothed_km2"):
        assert len(s[key]) == K
    inner, outer, smooth = (np.array(s[k]) for k in ("secure_area_km2", "secure_area_outer_km2",
                                                     "secure_area_smoothed_km2"))
    assert np.all(inner <= outer + 1e-9) and np.all(smooth >= inner - 1e-9)
    assert inner[-1] > inner[0] > 0
    assert 0 < s["sweep_efficiency"] < 1
    assert s["robots"] == 32 and s["cell_m"] == 4000 and s["range_m"] == 20000
    assert s["world_area_km2"] == pytest.approx(176_300, rel=0.01)
    for name in ("map.png", "area.png"):
        with Image.open(out / name) as im:
            assert im.size[0] > 400
    with Image.open(anim[0]) as im:
        assert getattr(im, "n_frames", 1) >= 6


def test_quick_mission_geojson_is_lonlat_rfc7946(quick):
    import shapely
    from shapely.geometry import shape

    sc, out, res, _ = quick
    fc = json.loads((out / "secure_zone.geojson").read_text())
    g = shape(fc["features"][0]["geometry"])
    lon0, lat0, lon1, lat1 = g.bounds
    assert -10 < lon0 < lon1 < 0 and 43 < lat0 < lat1 < 48.5
    for poly in getattr(g, "geoms", [g]):
        assert poly.exterior.is_ccw  # RFC 7946: exterior rings counter-clockwise
        assert all(not r.is_ccw for r in poly.interiors)
    # its area, back in the metric frame, is the summary's last causal area
    m = res.world.frame.geometry_to_metric(g)
    s = json.loads((out / "summary.json").read_text())
    got = shapely.area(m.intersection(res.world.geometry)) / 1e6
    assert got == pytest.approx(s["secure_area_km2"][-1], rel=0.01)


def test_quick_mission_keeps_its_world_in_lonlat(quick):
    from shapely.geometry import shape

    sc, out, res, _ = quick
    fc = json.loads((out / "world.geojson").read_text())
    kinds = [f["geometry"]["type"] for f in fc["features"]]
    sea = shape(fc["features"][0]["geometry"])
    lon0, lat0, lon1, lat1 = sea.bounds
    assert -10 < lon0 < lon1 < 0 and 43 < lat0 < lat1 < 48.5
    for poly in getattr(sea, "geoms", [sea]):
        assert poly.exterior.is_ccw
    # the same sea as the run's, back in the metric frame (area within 0.1%)
    m = res.world.frame.geometry_to_metric(sea)
    assert m.area == pytest.approx(res.world.geometry.area, rel=1e-3)
    assert "LineString" in kinds  # the mouth line
    s = json.loads((out / "summary.json").read_text())
    # the sweep limit: area / (2 n d V), and the robot-hours of the mission
    assert s["sweep_limit_s"] == pytest.approx(s["world_area_km2"] * 1e6 / (2 * 32 * 20000 * 4.0))
    assert s["robot_hours"] == pytest.approx(32 * s["times_s"][-1] / 3600)
    assert 0 <= s["robots_on_land_fraction"] <= s["robots_outside_sea_fraction"] <= 1


def test_quick_mission_tracks_and_run_record(quick):
    from securezone.proof.run import Run

    sc, out, res, _ = quick
    with open(out / "tracks.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t", "robot", "lon", "lat"]
    assert len(rows) - 1 == len(res.times) * sc.robots
    rec = Run.load(out)
    assert rec.possible is not None and rec.possible_backward is not None
    assert rec.possible.shape[0] == len(res.times)
    assert rec.meta["smoothed"] and rec.meta["command"] == "run"
    np.testing.assert_allclose(rec.positions_at(len(res.times) - 1), res.positions[-1][np.argsort(
        [f"r{i:03d}" for i in range(sc.robots)])], atol=1e-6)


def test_tracks_round_trip_through_observe(quick, tmp_path):
    """`securezone observe DIR/tracks.csv --world biscay ...` proves the same secure zone."""
    sc, out, res, _ = quick
    o = tmp_path / "obs"
    rc = main(["observe", str(out / "tracks.csv"), "--world", "biscay", "--range", f"{sc.range_m:g}",
               "--intruder-speed", f"{sc.intruder_speed_mps:g}", "--cell", f"{sc.cell_m:g}",
               "--out", str(o), "--no-progress"])
    assert rc == 0
    sa = json.loads((out / "summary.json").read_text())
    sb = json.loads((o / "summary.json").read_text())
    from securezone.io.exports import summary_common

    shared = set(summary_common(times=[0.0], secure_area_m2=[0.0], secure_area_outer_m2=[0.0],
                                world_area_m2=1.0,
                                cell_m=1.0, grid_shape=(1, 1), range_m=1.0, intruder_speed_mps=1.0,
                                position_error_m=0.0, open_boundary=False, epoch0=None))
    assert shared <= set(sa) and shared <= set(sb)  # one summary schema for run and observe
    assert sa["command"] == "run" and sb["command"] == "observe"
    a = sa["secure_area_km2"]
    b = np.array(sb["secure_area_km2"])
    assert len(a) == len(b)
    np.testing.assert_allclose(b, a, rtol=0.005)
    assert b[-1] == pytest.approx(a[-1], rel=0.005)


def test_run_command_writes_to_out(tmp_path, capsys):
    p = tmp_path / "tiny.yaml"
    src = builtin_scenarios()["biscay-quick"].read_text()
    p.write_text(src.replace("duration_s: auto", "duration_s: 4 h").replace("animation_frames: 40",
                                                                           "animation_frames: 3"))
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "proven secure" in out and (tmp_path / "o" / "summary.json").exists()


def test_open_boundary_lets_intruders_in_through_the_mouth(quick, tmp_path):
    sc, out, res, _ = quick
    sc2 = sc.model_copy(update={"open_boundary": True, "smoother": False,
                                "outputs": OutputSpec(animation=False)})
    r2 = run_mission(sc2, tmp_path / "open", progress=False)
    closed = np.array(res.summary["secure_area_km2"])
    opened = np.array(r2.summary["secure_area_km2"])
    assert np.all(opened <= closed + 1e-6)
    assert opened[-1] < closed[-1] - 1000  # the water behind the barrier is lost again
    # the mouth cells are never secure
    causal, _ = r2.masks(len(r2.times) - 1)
    from securezone.world.grid import boundary_cells

    mouth = boundary_cells(r2.raster.grid, r2.world.mouth.buffer(1.0)) & r2.raster.outer
    assert not (causal & mouth).any()
    # and the tracks give the same answer through `securezone observe --open-boundary`
    o = tmp_path / "obs"
    assert main(["observe", str(tmp_path / "open" / "tracks.csv"), "--world", "biscay", "--open-boundary",
                 "--range", f"{sc.range_m:g}", "--intruder-speed", f"{sc.intruder_speed_mps:g}",
                 "--cell", f"{sc.cell_m:g}", "--out", str(o), "--no-progress"]) == 0
    b = np.array(json.loads((o / "summary.json").read_text())["secure_area_km2"])
    np.testing.assert_allclose(b, opened, rtol=0.005)


def test_a_strategy_that_needs_the_secure_zone_gets_it(tmp_path):
    from securezone.fleet.control.tracking import Reference
    from securezone.fleet.strategies import STRATEGIES, Strategy

    seen = []

    class Parked(Strategy):
        name = "parked"
        needs_secure_zone = True

        def __init__(self, params=None):
            self.params = params

        def reset(self, world, robots, *, t0=0.0):
            self.c = np.array(world.geometry.representative_point().coords[0])
            return np.array([[*self.c, 0.0, 0.5]] * robots)

        def references(self, t, fleet_state, secure_zone=None):
            seen.append(secure_zone)
            om = 0.5 / 2000.0
            ph = om * t
            w = self.c + 2000.0 * np.array([np.cos(ph), np.sin(ph)]) - [2000.0, 0.0]
            dw = 2000.0 * om * np.array([-np.sin(ph), np.cos(ph)])
            return Reference(w[None], dw[None], (-om * om * (w - self.c + [2000.0, 0.0]))[None])

    from dataclasses import dataclass

    @dataclass(frozen=True)
    class NoParams:
        pass

    STRATEGIES["parked"] = (Parked, NoParams)
    try:
        sc = Scenario(world="biscay", robots=1, range_m=20000, cell_m=5000, dt_s=3600, control_dt_s=600,
                      duration_s=4 * 3600.0, smoother=False, strategy={"name": "parked"})
        r = run_mission(sc, tmp_path, progress=False, outputs=False)
    finally:
        del STRATEGIES["parked"]
    assert all(v is not None for v in seen)
    assert seen[-1].fraction > 0 and seen[-1].secure.shape == r.raster.grid.shape


# ---------------------------------------------------------------- the default mission
@pytest.mark.slow
def test_default_biscay_mission(tmp_path):
    """`securezone run --no-occlusion`: >= 80% of the bay proven secure, in under 5 minutes.

    With plain disks (the paper's footprints). With line of sight (the default) the
    barrier proves 0.1 %: its end robots sweep the rias over land, where they see
    nothing (docs/visibility.md; a strategy that keeps its robots at sea: issue 12).
    """
    t0 = time.perf_counter()
    assert main(["run", "--out", str(tmp_path), "--no-progress", "--no-occlusion"]) == 0
    elapsed = time.perf_counter() - t0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["robots"] <= 100 and s["range_m"] <= 6000 and s["robot_speed_mps"] <= 2.0
    assert s["intruder_speed_mps"] >= 1.0 and s["times_s"][-1] <= 7 * 86400
    assert s["secure_area_km2"][-1] >= 0.8 * s["world_area_km2"]
    assert elapsed < 300
    assert (tmp_path / "map.png").exists() and (tmp_path / "tracks.csv").exists()


def test_biscay_fine_closes_its_chain_on_fine_cells_only(tmp_path, capsys):
    """biscay-fine's 54 robots close the barrier on 250 m cells (the plan is accepted and
    the first hour runs); on 1 km cells the arithmetic asks for 76 and stops, one line,
    exit 2, nothing written."""
    short = ["--set", "duration_s=1 h", "--no-occlusion", "--no-progress"]
    out = tmp_path / "fine"
    assert main(["run", "biscay-fine", *short, "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robots"] == 54 and summary["cell_m"] == 250
    capsys.readouterr()
    coarse = tmp_path / "coarse"
    code = main(["run", "biscay-fine", *short, "--set", "cell_m=1000", "--set", "waist_cells=5",
                 "--out", str(coarse)])
    err = capsys.readouterr().err
    assert code == 2 and "use at least 76 robots" in err and len(err.strip().splitlines()) == 1
    assert not coarse.exists() or not any(coarse.iterdir())
