"""Cleaners: robots of a fronts plan that read the secure zone and look into leaks.

The mission test uses a basin whose north coast has two hooks (walls 100 m thick): the
far end of the cove behind each is beyond the detection range of every robot passing its
entrance, and the observer's possible set (eq. 2: dilated by ``vbar dt`` = 120 m, then
cut to O) crosses walls that thin, so the coves' X flows out behind the chain (measured:
27 % of the basin proven at the end without cleaners, 62 % with two). The loss is the
dilation's, not the intruders': the continuous line-of-sight oracle loses the same with
eq. (2)'s dilation (31.5 % proven) and nothing when X is dilated in four steps of 30 m,
each cut to O (an intruder cannot cross the wall).
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from test_fronts import H, W, _basin, _ctx, _scenario, _world_file

from securezone.errors import InputError
from securezone.fleet.strategies import FrontsParams, FrontsStrategy
from securezone.fleet.strategies.base import SecureZoneView
from securezone.mission.runner import run_mission
from securezone.world.grid import Grid
from securezone.world.sea import World


def _planned(cleaners: int = 2, robots: int = 14) -> FrontsStrategy:
    sea, mouth = _basin(0)
    st = FrontsStrategy(FrontsParams(seeds=(), knot_dt=120.0, cleaners=cleaners))
    st.configure(_ctx())
    st.x0 = st.reset(World(geometry=sea, mouth=mouth), robots)
    return st


def _zone(st: FrontsStrategy, t: float, leak_xy=None, r: float = 500.0) -> SecureZoneView:
    """A secure zone: everything the fronts swept, less a disk of X around ``leak_xy``."""
    g: Grid = st._grid
    xc, yc = g.centers()
    X, Y = np.meshgrid(xc, yc)
    secure = st._T <= st.level_at(t)
    if leak_xy is not None:
        secure &= np.hypot(X - leak_xy[0], Y - leak_xy[1]) > r
    return SecureZoneView(t=t, grid=g, secure=secure, fraction=float(secure.mean()))


def test_cleaners_are_robots_kept_back_and_need_the_zone():
    st = _planned(cleaners=2, robots=14)
    assert st.needs_secure_zone
    assert st.x0.shape == (14, 4)
    assert st.plan.points.shape[1] == 12  # the plan has the others
    assert st.info()["cleaners"] == 2
    assert not _planned(cleaners=0).needs_secure_zone
    with pytest.raises(InputError, match="cleaners"):
        _planned(cleaners=14, robots=14)


def test_a_cleaner_goes_to_a_leak_behind_the_front():
    st = _planned()
    t = 0.6 * st.duration
    leak = np.array([3000.0, 0.8 * H])  # far behind the front (it started at x = 0)
    assert st._T[st._grid.cell_of(*leak)] < st.level_at(t) - 3600
    ref = st.references(t, st.x0, _zone(st, t, leak))
    here = ref.w[12:]
    later = st.references(t + 300.0, st.x0, _zone(st, t, leak)).w[12:]
    d0 = np.linalg.norm(here - leak, axis=1)
    d1 = np.linalg.norm(later - leak, axis=1)
    q = int(np.argmin(d1 - d0))
    assert d1[q] < d0[q] - 300.0  # at least 300 m closer in 300 s (1.7 m/s)
    assert st.squad.log["assignments"] >= 1
    # without the leak it would not have gone there
    st2 = _planned()
    st2.references(t, st2.x0, _zone(st2, t))
    later2 = st2.references(t + 300.0, st2.x0, _zone(st2, t)).w[12:]
    assert np.linalg.norm(later2 - leak, axis=1).min() > d1.min()


def test_cleaners_stand_by_near_the_ends_of_the_fronts():
    st = _planned()
    t = 0.5 * st.duration
    st.references(t, st.x0, _zone(st, t))
    goals = np.array([c.path[-1] for c in st.squad.cleaners])
    ends = np.vstack([p[[0, -1]] for p in st.front_points(t - st.squad.lag_s)])
    d = np.min(np.linalg.norm(goals[:, None, :] - ends[None, :, :], axis=2), axis=1)
    assert d.max() <= 2 * st._grid.h
    # the fronts' ends lie on the north and south coasts, both get one
    assert {bool(y > H / 2) for y in goals[:, 1]} == {True, False}


def test_cleaners_never_read_the_fleet_state():
    st = _planned()
    t = 0.6 * st.duration
    z = _zone(st, t, (3000.0, 0.8 * H))
    a = st.references(t, st.x0, z)
    st2 = _planned()
    junk = st2.x0 + np.random.default_rng(0).normal(0, 5000.0, st2.x0.shape)
    b = st2.references(t, junk, z)
    np.testing.assert_array_equal(a.w, b.w)


def _hooks_world(tmp_path) -> str:
    walls = []
    for x0 in (7000.0, 15000.0):
        walls += [shapely.box(x0, H - 1500, x0 + 100, H), shapely.box(x0, H - 1500, x0 + 1500, H - 1400)]
    sea = shapely.box(0, 0, W, H).difference(shapely.union_all(walls))
    return _world_file(tmp_path, "hooks", sea, shapely.LineString([(0, 0), (0, H)]))


def test_cleaners_recover_what_hidden_coves_leak(tmp_path):
    path = _hooks_world(tmp_path)
    frac = {}
    for k in (0, 2):
        sc = _scenario(path, 8, strategy={"name": "fronts", "seeds": [], "knot_dt": 120.0, "cleaners": k})
        assert sc.occlusion  # line of sight: land hides the coves
        res = run_mission(sc, tmp_path / f"hooks{k}", outputs=False)
        frac[k] = res.summary["secured_fraction_final"]
        dist = shapely.distance(res.world.geometry, shapely.points(res.positions.reshape(-1, 2)))
        assert dist.max() <= res.raster.grid.h  # cleaners too stay at sea
    # measured 0.27 without and 0.62 with two cleaners
    assert frac[0] < 0.5
    assert frac[2] > frac[0] + 0.25


def test_the_online_observer_is_the_forward_pass(tmp_path):
    # a strategy that reads the zone runs the observer in the fleet loop; its record is
    # the mission's forward pass (not run again): the same as running it afterwards
    from securezone.mission.runner import observer_settings
    from securezone.observer.pipeline import run_pass

    sc = _scenario(_hooks_world(tmp_path), 8, duration_s=5400.0,
                   strategy={"name": "fronts", "seeds": [], "knot_dt": 120.0, "cleaners": 2})
    res = run_mission(sc, tmp_path / "online", outputs=False)
    wr = res.raster
    pos = [res.positions[k][res.reported[k]] for k in range(len(res.times))]
    ref = run_pass(wr, observer_settings(sc, res.world, wr.grid), res.times, pos, store_possible=True)
    np.testing.assert_array_equal(res.forward.secure_area, ref.secure_area)
    np.testing.assert_array_equal(res.forward.secure_area_outer, ref.secure_area_outer)
    for k in range(len(res.times)):
        np.testing.assert_array_equal(res.forward.possible[k], ref.possible[k])
    np.testing.assert_array_equal(res.forward.inner, ref.inner)
