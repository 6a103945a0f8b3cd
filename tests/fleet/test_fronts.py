"""Geodesic fronts: the chains stay closed behind islands and straits, robots stay at sea.

The observer (eq. 2, tested on its own against the exact shapely oracle) is the judge of
whether a front leaked; what the strategy promises is checked against geometry computed
here independently (shapely distances to O, the swept region recomputed from scratch).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely

from securezone.errors import InputError
from securezone.fleet.strategies import FrontsParams, FrontsStrategy, MissionContext, make_strategy
from securezone.fleet.strategies.fronts import _share, arc_slots, sea_distance
from securezone.mission.runner import run_mission
from securezone.mission.scenario import Scenario
from securezone.observer.pipeline import unpack
from securezone.world.sea import World

W, H = 24000.0, 12000.0  # a 24 x 12 km basin, open (mouth) on its west side


def _islands(k: int, rng: np.random.Generator, r=(500.0, 1200.0)) -> list:
    out: list = []
    while len(out) < k:
        c = rng.uniform([4000, 2000], [W - 2000, H - 2000])
        rad = rng.uniform(*r)
        disk = shapely.Point(c).buffer(rad, quad_segs=8)
        if all(disk.distance(o) > 1200 for o in out):
            out.append(disk)
    return out


def _world_file(tmp_path, name: str, sea, mouth) -> str:
    feats = [{"type": "Feature", "properties": {}, "geometry": shapely.geometry.mapping(sea)},
             {"type": "Feature", "properties": {"mouth": True}, "geometry": shapely.geometry.mapping(mouth)}]
    p = tmp_path / f"{name}.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    return str(p)


def _basin(islands: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    box = shapely.box(0, 0, W, H)
    sea = box.difference(shapely.union_all(_islands(islands, rng))) if islands else box
    return sea, shapely.LineString([(0, 0), (0, H)])


def _strait():
    """Two basins joined by a strait 1.2 km wide and 4 km long."""
    a = shapely.box(0, 0, 10000, H)
    b = shapely.box(14000, 0, W, H)
    s = shapely.box(9000, 5400, 15000, 6600)
    return shapely.union_all([a, b, s]), shapely.LineString([(0, 0), (0, H)])


def _scenario(path: str, robots: int = 30, **kw) -> Scenario:
    base = dict(name="fronts-test", world=path, robots=robots, range_m=2000.0, cell_m=200.0,
                dt_s=120.0, control_dt_s=30.0, max_substep_s=10.0, intruder_speed_mps=1.0,
                hold_s=600.0, waist_cells=5.0, smoother=False,
                robot={"speed_max_mps": 2.0, "turn_rate_max_radps": 0.1, "accel_max_mps2": 0.05},
                strategy={"name": "fronts", "seeds": [], "knot_dt": 120.0})
    base.update(kw)
    return Scenario(**base)


def _ctx(**kw) -> MissionContext:
    d = dict(range_m=2000.0, cell_m=200.0, dt_s=120.0, intruder_speed_mps=1.0, speed_max_mps=2.0,
             waist_cells=5.0)
    d.update(kw)
    return MissionContext(**d)


def _check_mission(tmp_path, name, sea, mouth, robots=30):
    res = run_mission(_scenario(_world_file(tmp_path, name, sea, mouth), robots), tmp_path / name,
                      outputs=False)
    st, wr = res.strategy, res.raster
    g = wr.grid
    # 1. robot positions at sea (shapely distance, not the raster): none more than one
    # cell outside O (issue 12; measured 0.40-0.77 cell at most on these worlds)
    pts = res.positions.reshape(-1, 2)
    dist = shapely.distance(res.world.geometry, shapely.points(pts))
    assert dist.max() <= g.h, f"a robot was {dist.max():.0f} m outside the sea"
    assert res.summary["robots_on_land_fraction"] == pytest.approx(np.mean(dist > g.h))
    # 2. no leak: the region the fronts have swept (recomputed here from the plan's
    # arrival times, one sample and three cells of margin behind the front) is secure
    xc, yc = g.centers()
    pg = st._grid
    i, j = pg.cell_of(xc[None, :].repeat(g.ny, 0), yc[:, None].repeat(g.nx, 1))
    ok = (i >= 0) & (i < pg.ny) & (j >= 0) & (j < pg.nx)
    T = np.full(g.shape, np.inf)
    T[ok] = st._T[i[ok], j[ok]]
    v = st.plan.info["advance_speed_mps"]
    band = (3 * g.h) / v + res.scenario.dt_s
    worst = 0
    for k, t in enumerate(res.times):
        X = unpack(res.forward.possible[k], g.nx)
        behind = wr.inner & (T <= st.level_at(float(t)) - band)
        worst = max(worst, int((X & behind).sum()))
    assert worst == 0, f"{worst} cells behind the front may hold an intruder"
    assert res.summary["secured_fraction_final"] > 0.9
    return res


@pytest.mark.parametrize("islands", [1, 3])
def test_front_stays_closed_around_islands(tmp_path, islands):
    sea, mouth = _basin(islands, seed=islands)
    res = _check_mission(tmp_path, f"isl{islands}", sea, mouth)
    assert res.strategy.plan.info["fronts_max"] >= 2  # the front did split


def test_front_stays_closed_around_twenty_islands(tmp_path):
    rng = np.random.default_rng(20)
    box = shapely.box(0, 0, W, H)
    sea = box.difference(shapely.union_all(_islands(20, rng, r=(200.0, 500.0))))
    _check_mission(tmp_path, "isl20", sea, shapely.LineString([(0, 0), (0, H)]), robots=40)


def test_front_stays_closed_through_a_narrow_strait(tmp_path):
    sea, mouth = _strait()
    _check_mission(tmp_path, "strait", sea, mouth)


def test_split_conserves_robots():
    sea, mouth = _basin(1, seed=1)
    st = FrontsStrategy(FrontsParams(seeds=(), knot_dt=120.0))
    st.configure(_ctx())
    st.reset(World(geometry=sea, mouth=mouth), 30)
    act = st.plan.active.sum(axis=1)
    fr = st.plan.fronts
    assert st.plan.points.shape[1] == 30 and np.isfinite(st.plan.points).all()  # robots conserved
    assert act[0] == 30 and act.max() <= 30
    splits = np.flatnonzero(np.diff(fr) > 0)
    assert len(splits) > 0
    for k in splits:  # a split hands every robot of its front to the branches
        assert act[k + 1] == act[k]
    # the largest gap of every chain stays within the spacing that keeps it closed
    assert st.plan.max_gap.max() <= st.plan.info["spacing_max_m"] + 1e-6


def test_share_conserves_and_gives_each_front_one():
    for n, w in [(10, [1.0, 5.0, 0.5]), (3, [1.0, 1.0, 1.0, 1.0]), (7, [0.0, 2.0, 3.0])]:
        m = _share(n, w)
        assert sum(m) == min(n, n)
        if n >= len(w):
            assert all(x >= 1 for x, wi in zip(m, w, strict=True) if wi > 0)


def test_references_are_pure():
    sea, mouth = _basin(1)
    st = FrontsStrategy(FrontsParams(seeds=(), knot_dt=120.0))
    st.configure(_ctx())
    x = st.reset(World(geometry=sea, mouth=mouth), 30)
    rng = np.random.default_rng(0)
    ts = rng.uniform(0, st.duration, 20)
    first = [st.references(float(t), x) for t in ts]
    for t, r in zip(ts[::-1], first[::-1], strict=True):  # another order, another state
        r2 = st.references(float(t), x + rng.normal(0, 500, x.shape), None)
        np.testing.assert_array_equal(r.w, r2.w)
        np.testing.assert_array_equal(r.dw, r2.dw)
    # derivatives consistent with the positions
    t = 0.4 * st.duration
    e = 1.0
    num = (st.references(t + e, x).w - st.references(t - e, x).w) / (2 * e)
    np.testing.assert_allclose(num, st.references(t, x).dw, atol=1e-3)
    # reference points move at the reference speed (1.7 m/s); the shape-preserving spline
    # may go faster within a step where the fronts pause, and a lagging point put back in
    # the sea jumps: in 99 % of the samples no point is faster than the robots' 2 m/s by
    # more than a fifth (the controller then lags a little)
    ts = np.linspace(0, st.duration, 300)
    sp = [np.linalg.norm(st.references(float(t), x).dw, axis=1).max() for t in ts]
    assert np.median(sp) <= 0.85 * 2.0 + 1e-6
    assert np.quantile(sp, 0.99) <= 1.2 * 2.0


def test_distance_goes_around_an_island():
    sea = np.ones((40, 40), bool)
    sea[5:35, 20] = False  # a wall, open at both ends
    src = np.zeros_like(sea)
    src[20, 10] = True
    D = sea_distance(sea, 1.0, src)
    # around the wall: from (20, 10) to (20, 30) at least via the wall's end
    lower = math.hypot(15, 10) + math.hypot(15, 10)
    assert D[20, 30] >= lower - 1e-9
    assert D[20, 30] <= 1.04 * lower  # the 16-neighbour stencil's metric error
    assert np.isinf(D[~sea]).all()


def test_arc_slots_are_evenly_spaced():
    pts = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    s = arc_slots(pts, False, 4, end_ext=0.0)
    d = np.linalg.norm(np.diff(s, axis=0), axis=1)
    np.testing.assert_allclose(d[[0, 2]], 5.0)
    np.testing.assert_allclose(s[0], [2.5, 0.0])


def test_planner_refuses_too_few_robots_and_says_how_many():
    sea, mouth = _basin(0)
    st = FrontsStrategy(FrontsParams(seeds=()))
    st.configure(_ctx())
    with pytest.raises(InputError, match=r"use at least (\d+) robots") as e:
        st.reset(World(geometry=sea, mouth=mouth), 2)
    need = int(e.value.args[0].split("use at least ")[1].split()[0])
    # the arithmetic: a 12 km front, spacing 2 sqrt(d_eff^2 - waist^2/4)
    d_eff = 2000 - math.sqrt(2) * 200
    c = 2 * math.sqrt(d_eff**2 - 500**2)
    assert need >= math.ceil(H / c)
    st.reset(World(geometry=sea, mouth=mouth), need)  # and that many are enough


def test_planner_refuses_a_long_sample_period():
    st = FrontsStrategy(FrontsParams(seeds=()))
    st.configure(_ctx(dt_s=1200.0))
    sea, mouth = _basin(0)
    with pytest.raises(InputError, match="sample at least every"):
        st.reset(World(geometry=sea, mouth=mouth), 30)


def test_make_strategy_parses_fronts_parameters():
    st = make_strategy("fronts", {"seeds": [[1.0, 2.0]], "max_seeds": 1, "knot_dt": 60})
    assert isinstance(st, FrontsStrategy) and st.params.seeds == ((1.0, 2.0),)
    with pytest.raises(InputError, match="unknown parameter"):
        make_strategy("fronts", {"nope": 1})
    with pytest.raises(InputError):
        make_strategy("fronts", {"seeds": "somewhere"})


def test_plan_command_prints_the_arithmetic_and_refuses_too_few(tmp_path, capsys):
    from securezone.cli import main

    sea, mouth = _basin(0)
    world = _world_file(tmp_path, "basin", sea, mouth)
    text = (f"world: {world}\nrobots: 30\nrange_m: 2000\ncell_m: 200\ndt_s: 120\ncontrol_dt_s: 30\n"
            "intruder_speed_mps: 1.0\nstrategy:\n  name: fronts\n  seeds: []\n")
    (tmp_path / "ok.yaml").write_text(text)
    assert main(["plan", str(tmp_path / "ok.yaml")]) == 0
    out = capsys.readouterr().out
    assert "d_eff" in out and "robots needed" in out and "OK" in out
    (tmp_path / "few.yaml").write_text(text.replace("robots: 30", "robots: 2"))
    assert main(["plan", str(tmp_path / "few.yaml")]) == 2
    err = capsys.readouterr().err
    assert "use at least" in err and len(err.strip().splitlines()) == 1


def test_seto_world_is_a_closed_archipelago():
    from securezone.world.sea import builtin_world

    w = builtin_world("seto")
    assert w.mouth is None and w.geometry.is_valid
    # 18,093 km² within the cuts (tools/derive_seto.py), against an independent
    # ellipsoidal area of the shipped lon/lat polygon
    import importlib.resources

    from pyproj import Geod
    from shapely.geometry import shape

    res = importlib.resources.files("securezone") / "data" / "seto.geojson"
    fc = json.loads(res.read_text())
    sea = shape(fc["features"][0]["geometry"])
    area = abs(Geod(ellps="WGS84").geometry_area_perimeter(sea)[0]) / 1e6
    assert area == pytest.approx(w.area / 1e6, rel=2e-3)
    assert 15_000 < area < 25_000
    holes = sum(len(p.interiors) for p in getattr(w.geometry, "geoms", [w.geometry]))
    assert holes >= 100  # islands are holes
    assert "LGPL" in fc["features"][0]["properties"]["licence"]


def test_plan_exposes_arrival_times_and_slots():
    sea, mouth = _basin(1, seed=1)
    st = FrontsStrategy(FrontsParams(seeds=(), knot_dt=120.0))
    st.configure(_ctx())
    st.reset(World(geometry=sea, mouth=mouth), 30)
    grid, T = st.arrival_times()
    assert T.shape == grid.shape and np.isfinite(T).any()
    # arrival times grow away from the mouth (the west side), an independent check
    xc, _ = grid.centers()
    fin = np.isfinite(T)
    ok = fin.any(axis=0)
    col = np.where(fin, T, 0.0).sum(axis=0)[ok] / fin.sum(axis=0)[ok]
    assert np.corrcoef(xc[ok], col)[0, 1] > 0.95
    own = st.plan.owner
    assert own.shape == st.plan.active.shape and (own[0] >= 0).sum() == 30


def _fjord_world() -> World:
    """The basin with a fjord 600 m wide and 6 km deep off its east side."""
    sea = shapely.box(0, 0, W, H).union(shapely.box(W - 10, 5700, W + 6000, 6300))
    return World(geometry=sea, mouth=shapely.LineString([(0, 0), (0, H)]))


def test_a_deep_inlet_gets_a_sentinel_or_a_warning():
    from securezone.errors import InputWarning

    st = FrontsStrategy(FrontsParams(seeds=(), knot_dt=120.0))
    st.configure(_ctx())
    st.reset(_fjord_world(), 30)
    info = st.plan.info
    assert info["sentinels"] >= 1 and info["unguarded_inlets"] == 0
    s = np.asarray(info["sentinels_m"])
    assert np.all(np.abs(s[:, 1] - 6000.0) < 1000.0)  # at the fjord, not elsewhere
    st = FrontsStrategy(FrontsParams(seeds=(), knot_dt=120.0, max_sentinels=0))
    st.configure(_ctx())
    with pytest.warns(InputWarning, match="1 inlet"):
        st.reset(_fjord_world(), 30)
    assert st.plan.info["unguarded_inlets"] == 1 and st.plan.info["unguarded_inlets_km2"] > 1.0


def test_linear_references_plan_too():
    """`spline: linear` (references on the chords) plans and stays pure."""
    sea, mouth = _basin(3, seed=3)
    st = FrontsStrategy(FrontsParams(seeds=(), knot_dt=120.0, spline="linear"))
    st.configure(_ctx())
    x = st.reset(World(geometry=sea, mouth=mouth), 30)
    t = 0.5 * st.duration
    np.testing.assert_array_equal(st.references(t, x).w, st.references(t, None).w)


def test_fronts_may_start_at_the_mouth_line():
    # deploy_radius 0 starts the fronts on the start set itself (a planning cell out:
    # no level line traces D = 0); it used to fail with "found no front in the sea"
    sea, mouth = _basin(0)
    st = FrontsStrategy(FrontsParams(seeds=(), knot_dt=120.0, deploy_radius=0.0))
    st.configure(_ctx())
    x = st.reset(World(geometry=sea, mouth=mouth), 12)
    assert np.isfinite(x).all()
    # the mouth's cells (within 1.5 cells of its line) plus a cell
    assert x[:, 0].max() <= 3 * st._grid.h
    st2 = FrontsStrategy(FrontsParams(seeds=(), knot_dt=120.0))
    st2.configure(_ctx())
    assert st2.reset(World(geometry=sea, mouth=mouth), 12)[:, 0].min() > x[:, 0].max()
