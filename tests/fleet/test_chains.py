"""Chains on moving fronts (securezone.fleet.strategies.chains): oracles are plain geometry."""

from __future__ import annotations

import math

import numpy as np
import shapely

from securezone.fleet.strategies.chains import (
    LinearPath,
    SeaSnap,
    chain_gaps,
    chain_slots,
    narrows,
    open_sea,
    simultaneous_peaks,
    smooth_polyline,
)
from securezone.fleet.strategies.fronts import sea_distance
from securezone.world.grid import Grid, rasterize


def _zigzag(n_teeth: int = 20, depth: float = 1000.0, width: float = 500.0) -> np.ndarray:
    """A straight 50 km front with narrow tongues (a front passing coves)."""
    pts = [(0.0, 0.0)]
    step = 50000.0 / n_teeth
    for k in range(n_teeth):
        x = k * step + 0.5 * step
        pts += [(x - width / 2, 0.0), (x - width / 2, depth), (x + width / 2, depth), (x + width / 2, 0.0)]
    pts.append((50000.0, 0.0))
    return np.array(pts)


def test_smoothing_cuts_across_narrow_tongues():
    raw = _zigzag()
    L_raw = float(np.linalg.norm(np.diff(raw, axis=0), axis=1).sum())
    sm = smooth_polyline(raw, False, 5000.0, 100.0)
    L_sm = float(np.linalg.norm(np.diff(sm, axis=0), axis=1).sum())
    # tongues shorter (in arc length) than the window are averaged away; deeper coves are
    # left out of the planning sea instead (open_sea)
    assert L_raw > 50000.0 + 20 * 2 * 1000.0 - 1.0
    assert L_sm < 1.1 * 50000.0
    np.testing.assert_allclose(sm[0], raw[0])
    np.testing.assert_allclose(sm[-1], raw[-1])


def test_chain_slots_keep_ranks_and_space_evenly():
    curve = np.column_stack([np.linspace(0, 40000, 401), np.zeros(401)])
    rng = np.random.default_rng(1)
    robots = np.column_stack([np.sort(rng.uniform(0, 40000, 8)), rng.normal(0, 300, 8)])
    slots, rank, gap = chain_slots(curve, False, robots, 0.0, math.inf)
    np.testing.assert_array_equal(rank, np.arange(8))  # no robot crosses another
    np.testing.assert_allclose(np.sort(slots[:, 0]), (np.arange(8) + 0.5) * 5000.0, atol=1e-6)
    assert gap == np.float64(gap) and abs(gap - 5000.0) < 1e-6
    # a budget limits the move along the front
    slots_b, _, _ = chain_slots(curve, False, robots, 0.0, 200.0)
    _, iv = shapely.STRtree([shapely.Point(p) for p in curve]).query_nearest(
        [shapely.Point(p) for p in robots], return_distance=True)
    assert np.all(np.abs(slots_b[:, 0] - robots[:, 0]) <= 200.0 + 100.0 + 1e-6)


def test_chain_gaps_counts_the_ends_and_the_widest_neighbours():
    p = np.array([[1000.0, 0.0], [4000.0, 0.0], [10000.0, 0.0]])
    ends = np.array([[0.0, 0.0], [12000.0, 0.0]])
    assert chain_gaps(p, np.arange(3), ends, 0.0) == 6000.0
    assert chain_gaps(p, np.arange(3), ends, 3000.0) == 2 * (2000.0 + 3000.0)


def test_simultaneous_peaks_count_recycled_robots_once():
    # one front (need 5) whose pocket (need 2) vanishes before a second pocket (need 3) opens
    needs = [np.array([5.0]), np.array([5.0, 2.0]), np.array([5.0]), np.array([5.0, 3.0]), np.array([5.0])]
    parents = [[[]], [[0], [0]], [[0]], [[0], [0]], [[0]]]
    peaks = simultaneous_peaks(needs, parents)
    assert peaks[0][0] == 8.0  # 5 + 3 at the same time, not 5 + 2 + 3
    assert peaks[1][1] == 2.0


def test_linear_path_never_faster_than_its_steps():
    t = np.array([0.0, 100.0, 300.0, 310.0])
    y = np.array([[0.0, 0.0], [150.0, 0.0], [150.0, 300.0], [160.0, 300.0]])
    lp = LinearPath(t, y)
    ts = np.linspace(0, 310, 3101)
    v = np.array([np.linalg.norm(lp(float(s), nu=1)) for s in ts])
    assert v.max() <= 1.5 + 1e-9
    np.testing.assert_allclose(lp(200.0), [150.0, 150.0])
    assert np.all(lp(50.0, nu=2) == 0)


def _bay_with_inlet():
    """A 30 x 20 km bay with a 1 km wide, 12 km long inlet and a 1 km cove."""
    bay = shapely.box(0, 0, 30000, 20000)
    inlet = shapely.box(29000, 9500, 42000, 10500)
    cove = shapely.box(10000, 19500, 11000, 21000)
    return shapely.union_all([bay, inlet, cove])


def test_open_sea_leaves_out_narrow_inlets_only():
    sea_poly = _bay_with_inlet()
    g = Grid.covering(sea_poly.bounds, 250.0)
    sea = rasterize(g, sea_poly).outer
    op = open_sea(sea, g.h, 1500.0)
    xc, yc = g.centers()
    X, Y = np.meshgrid(xc, yc)
    assert not op[(X > 31000) & (np.abs(Y - 10000) < 400)].any()  # the inlet is out
    assert op[(X > 2000) & (X < 28000) & (Y > 2000) & (Y < 18000)].all()  # the bay is in
    assert (op <= sea).all()


def test_narrows_guard_deep_inlets_and_see_shallow_coves():
    sea_poly = _bay_with_inlet()
    g = Grid.covering(sea_poly.bounds, 250.0)
    sea = rasterize(g, sea_poly).outer
    op = open_sea(sea, g.h, 1500.0)
    xc, yc = g.centers()
    X, Y = np.meshgrid(xc, yc)
    swept = np.isfinite(sea_distance(op, g.h, op & (X < 1000)))
    sent, guarded, seen = narrows(sea, swept, g, 4000.0, 3000.0, 5)
    assert len(sent) == 1  # one sentinel at the inlet's entrance
    assert abs(sent[0, 1] - 10000.0) < 600.0 and 28000.0 < sent[0, 0] < 31500.0
    # the sentinel's disk closes the inlet (its whole width at the entrance)
    entrance = shapely.LineString([(sent[0, 0], 9500.0), (sent[0, 0], 10500.0)])
    assert shapely.Point(sent[0]).buffer(3000.0).contains(entrance)
    assert guarded[(X > 35000) & (X < 41500) & (np.abs(Y - 10000) < 400)].all()
    assert not guarded[Y > 19600].any() and seen[Y > 20000].any()  # the cove is seen


def test_snap_moves_points_off_land_by_less_than_a_cell():
    sea_poly = shapely.box(0, 0, 10000, 10000).difference(shapely.box(4000, 4000, 6000, 6000))
    g = Grid.covering(sea_poly.bounds, 200.0)
    sea = rasterize(g, sea_poly).outer
    snap = SeaSnap(g, sea)
    pts = np.array([[5000.0, 5000.0], [1000.0, 1000.0], [4100.0, 5000.0]])
    out = snap(pts)
    np.testing.assert_array_equal(out[1], pts[1])  # at sea: unchanged
    d = shapely.distance(sea_poly, shapely.points(out))
    assert d.max() <= 0.71 * g.h + 1e-6


def test_a_tiny_loop_keeps_its_robots_near_it():
    # a loop shorter than the smoothing window must not shrink to nothing (nor to NaN)
    th = np.linspace(0, 2 * np.pi, 9)
    loop = np.column_stack([100 + 300 * np.cos(th), 200 + 300 * np.sin(th)])
    sm = smooth_polyline(loop, True, 5000.0, 100.0)
    assert np.isfinite(sm).all()
    assert np.linalg.norm(np.diff(sm, axis=0), axis=1).sum() > 1000.0
    slots, _, _ = chain_slots(sm, True, np.array([[0.0, 0.0], [500.0, 500.0]]), 0.0, math.inf)
    assert np.isfinite(slots).all() and np.linalg.norm(slots - [100, 200], axis=1).max() < 400
    point = np.array([[5.0, 5.0], [5.0, 5.0]])
    slots, _, _ = chain_slots(point, True, np.array([[0.0, 0.0]]), 0.0, math.inf)
    np.testing.assert_allclose(slots, [[5.0, 5.0]])


def test_sea_paths_start_from_a_point_on_the_edge_of_a_sea_cell():
    # a reference moved into a sea cell may sit on its edge, which rounds to the land
    # cell beside it: onto() puts it back on the sea so that its path is searched
    from scipy.sparse import coo_matrix

    from securezone.fleet.strategies.chains import SeaPaths
    from securezone.fleet.strategies.fronts import sea_graph

    g = Grid.covering((0.0, 0.0, 1000.0, 1000.0), 100.0)
    sea = np.ones(g.shape, bool)
    sea[:, 5] = False  # a wall at x in [500, 600)
    sea[0, 5] = True  # with a gap at the bottom
    rr, cc, ww, idx = sea_graph(sea, g.h)
    nn = int(sea.sum())
    G = coo_matrix((np.r_[ww, ww], (np.r_[rr, cc], np.r_[cc, rr])), shape=(nn, nn)).tocsr()
    paths = SeaPaths(g, G, idx)
    xc, yc = g.centers()
    edge = np.array([xc[4] + 0.5 * g.h, yc[7]])  # the east edge of a sea cell: rounds onto the wall
    assert paths.node(edge) < 0 and paths.path(edge, np.array([[xc[8], yc[7]]])) is None
    p = paths.onto(edge[None, :])[0]
    np.testing.assert_allclose(p, [xc[4], yc[7]])
    route = paths.path(p, np.array([[xc[8], yc[7]]]))
    assert route is not None and route[:, 1].min() <= yc[0] + 1e-9  # round the wall's end
