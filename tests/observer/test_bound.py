"""Unit tests of the guaranteed observer with analytic answers.

The oracle here is closed-form geometry: one robot seen once at t0, then none,
leaves the secure zone S(t) = disk(a, d - vbar (t - t0)) (eq. 2 with F = D(0, vbar)),
whatever the grid; with position error E it is disk(a, d - E - vbar t).
"""

import copy
import functools
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from securezone.errors import InputError
from securezone.observer import Observer, ObserverSettings, init, step
from securezone.observer.bound import ObserverModel
from securezone.world.grid import Grid, mask_to_geometry, rasterize

H = 10.0
WORLD = shapely.box(0, 0, 800, 800)


def _observer(**kw):
    grid = Grid.covering(WORLD.bounds, H)
    return Observer(rasterize(grid, WORLD), ObserverSettings(**kw))


def _band_cells(reported, truth):
    """(violation area, missed band in cells) of a reported secure set vs the truth."""
    viol = reported.difference(truth).area
    miss = truth.difference(reported).area
    return viol, miss / max(truth.length, 1e-9) / H


@pytest.mark.parametrize("cells", [0.1, 0.4, 1.0, 3.7])
def test_shrinking_disk_front_moves_at_exactly_vbar(cells):
    d, v = 300.0, 1.0
    dt = cells * H / v
    obs = _observer(detection_range=d, intruder_speed=v)
    a = (403.0, 397.0)
    obs.start(0.0, np.array([a]))
    steps = int(0.8 * d / (v * dt))
    bands = []
    for k in range(1, steps + 1):
        obs.update(k * dt, np.zeros((0, 2)))
        if k in (steps // 8, steps // 2, steps):
            rad = d - v * k * dt
            truth = shapely.Point(a).buffer(rad, quad_segs=256)
            inner = mask_to_geometry(obs.grid, obs.secure_inner())
            outer = mask_to_geometry(obs.grid, obs.secure_outer())
            viol, band = _band_cells(inner, truth)
            assert viol < 1e-3 * truth.area, (k, viol)  # inscribed arcs only
            assert band <= 1.5, (k, band)
            assert truth.difference(outer).area < 1e-3 * truth.area
            bands.append(band)
    # no pile-up: the band does not grow with the number of steps
    assert bands[-1] <= bands[0] + 0.25


def test_irregular_sample_intervals():
    d, v = 250.0, 2.0
    rng = np.random.default_rng(4)
    times = np.cumsum(rng.uniform(0.3, 12.0, 60))
    obs = _observer(detection_range=d, intruder_speed=v)
    a = (400.0, 400.0)
    obs.start(0.0, np.array([a]))
    for t in times:
        obs.update(float(t), np.zeros((0, 2)))
        rad = d - v * t
        if rad <= 0:
            break
    truth = shapely.Point(a).buffer(max(rad, 0), quad_segs=256)
    inner = mask_to_geometry(obs.grid, obs.secure_inner())
    viol, band = _band_cells(inner, truth) if rad > 0 else (inner.area, 0)
    assert viol < 1e-3 * max(truth.area, 1)
    assert band <= 1.5


def test_position_error_shrinks_what_was_seen():
    d, e = 200.0, 40.0
    obs = _observer(detection_range=d, intruder_speed=1.0, position_error=e)
    a = (400.0, 400.0)
    obs.start(0.0, np.array([a]))
    inner = mask_to_geometry(obs.grid, obs.secure_inner())
    assert inner.difference(shapely.Point(a).buffer(d - e, quad_segs=256)).area < 1.0
    assert inner.area > 0.9 * math.pi * (d - e - 1.5 * H) ** 2
    outer = mask_to_geometry(obs.grid, obs.secure_outer())
    assert shapely.Point(a).buffer(d + e - 1e-6).difference(outer).area < 1.0


def test_overlapping_disks_make_a_thick_barrier():
    # two robots whose disks overlap: cells of the union that no single disk holds
    # are still seen (the barrier is thicker between them than either margin says)
    d = 100.0
    obs = _observer(detection_range=d, intruder_speed=1.0)
    p = np.array([[330.0, 400.0], [470.0, 400.0]])
    obs.start(0.0, p)
    inner = obs.secure_inner()
    i, j = obs.grid.cell_of(400.0, 400.0)
    assert inner[int(i), int(j)]
    union = shapely.union_all([shapely.Point(q).buffer(d, quad_segs=256) for q in p])
    geom = mask_to_geometry(obs.grid, inner)
    assert geom.difference(union).area < 1.0


def test_step_is_pure_unless_in_place():
    grid = Grid.covering(WORLD.bounds, H)
    model = ObserverModel.build(
        rasterize(grid, WORLD), ObserverSettings(detection_range=150, intruder_speed=1)
    )
    s0 = init(model, 0.0, np.array([[400.0, 400.0]]))
    E0 = s0.inner_field.copy()
    s1 = step(model, s0, 5.0, np.array([[420.0, 400.0]]))
    np.testing.assert_array_equal(s0.inner_field, E0)
    assert s1.t == 5.0 and s0.t == 0.0
    with pytest.raises(InputError, match="increase"):
        step(model, s1, 5.0, np.zeros((0, 2)))


def test_step_leaves_its_inputs_and_the_model_untouched():
    """A robot standing still: two steps from the same state agree, and neither the state
    nor the frozen model changes (the visit stamps are the state's, per sample)."""
    import dataclasses

    grid = Grid.covering(WORLD.bounds, H)
    model = ObserverModel.build(rasterize(grid, WORLD),
                                ObserverSettings(detection_range=150, intruder_speed=1))
    still = np.array([[400.0, 400.0]])
    s0 = init(model, 0.0, still)
    snap = {f.name: np.copy(v) for f in dataclasses.fields(s0)
            if isinstance(v := getattr(s0, f.name), np.ndarray)}
    msnap = {f.name: np.copy(v) for f in dataclasses.fields(model)
             if isinstance(v := getattr(model, f.name), np.ndarray)}
    a = step(model, s0, 5.0, still)
    b = step(model, s0, 5.0, still)
    for name, v in snap.items():
        np.testing.assert_array_equal(getattr(s0, name), v, err_msg=name)
    for name, v in msnap.items():
        np.testing.assert_array_equal(getattr(model, name), v, err_msg=name)
    np.testing.assert_array_equal(a.inner_field, b.inner_field)
    np.testing.assert_array_equal(a.outer_field, b.outer_field)
    assert (a.k, s0.k) == (1, 0)
    # the first step stamps with its own values, not init's: the cells init visited are
    # visited again (a robot standing still keeps its disk proven)
    assert 4 in np.unique(a.stamp) and not (set(np.unique(s0.stamp)) - {0, 1, 2})


@pytest.mark.parametrize(
    "kw, what",
    [
        ({"detection_range": -1, "intruder_speed": 1}, "range"),
        ({"detection_range": 10, "intruder_speed": -2}, "speed"),
        ({"detection_range": 10, "intruder_speed": 1, "position_error": float("nan")}, "position error"),
    ],
)
def test_bad_settings(kw, what):
    with pytest.raises(InputError, match=what):
        ObserverSettings(**kw)


def test_nothing_is_secure_outside_what_was_seen_and_areas_agree():
    obs = _observer(detection_range=120.0, intruder_speed=0.5)
    rng = np.random.default_rng(0)
    pts = rng.uniform(100, 700, (5, 2))
    obs.start(0.0, pts)
    for k in range(1, 30):
        pts = pts + rng.normal(0, 8, pts.shape)
        obs.update(k * 4.0, pts)
    inner = obs.secure_inner()
    outer = obs.secure_outer()
    assert not (inner & ~outer).any()
    assert obs.secure_area() == pytest.approx(inner.sum() * H * H)
    assert obs.secure_area_outer() >= obs.secure_area()


def test_open_boundary_feeds_intruders_back():
    # a robot whose disk spans a strait sweeps away from its open mouth: behind it the
    # closed strait stays secure, the open one refills from the mouth at vbar
    strait = shapely.box(0, 0, 800, 200)
    mouth = shapely.LineString([(0, 0), (0, 200)])
    grid = Grid.covering(strait.bounds, H)
    wr = rasterize(grid, strait)
    runs = {}
    for name, ob in (("open", mouth), ("closed", None)):
        obs = Observer(wr, ObserverSettings(detection_range=150, intruder_speed=1, open_boundary=ob))
        obs.start(0.0, np.array([[60.0, 100.0]]))
        for k in range(1, 40):
            obs.update(k * 5.0, np.array([[60.0 + 10 * k, 100.0]]))
        runs[name] = obs
    xc, _ = grid.centers()
    rows = wr.inner.any(axis=1)
    assert runs["closed"].secure_inner()[rows][:, (xc > 0) & (xc < 300)].all()
    # the mouth is uncovered from t = 45 s on; intruders entering then reach x = 150 m
    # by t = 195 s (the raster keeps the mouth as a source: a little more is lost)
    open_inner = runs["open"].secure_inner()[rows]
    assert not open_inner[:, (xc > 0) & (xc < 150)].any()
    assert open_inner[:, (xc > 215) & (xc < 300)].all()


def _sweep_calls(kernel_name):
    """Every call of ``kernels.<kernel_name>`` (arguments copied) during a barrier of
    robots sweeping a 4 x 4-tile world, where the fronts cross tile borders."""
    import copy

    from securezone.observer import kernels as K

    world = shapely.box(0, 0, 2560, 2560)
    grid = Grid.covering(world.bounds, H)
    model = ObserverModel.build(rasterize(grid, world),
                                ObserverSettings(detection_range=120, intruder_speed=1.0))
    calls = []
    orig = getattr(K, kernel_name)

    def spy(*args):
        calls.append(copy.deepcopy(args))
        return orig(*args)

    ys = np.linspace(60, 2500, 14)
    s = init(model, 0.0, np.column_stack([np.full(14, 60.0), ys]))
    mp = pytest.MonkeyPatch()
    mp.setattr(K, kernel_name, spy)
    try:
        for k in range(1, 40):
            # a wavy barrier: the front is not aligned with the tiles
            x = 60.0 + 55.0 * k + 40.0 * np.sin(ys / 300.0 + k)
            s = step(model, s, 20.0 * k, np.column_stack([x, ys]), inplace=True)
    finally:
        mp.undo()
    return orig, calls


def test_the_lazy_pass_keeps_the_statistics_of_its_tiles(monkeypatch):
    """Tiles at risk where no cell falls into X are not counted again after a step: the
    lazy pass keeps their block minima, smallest and largest bound, and their secure
    area does not change. After every step of a barrier sweeping a sea with an island
    (coastal cells, land blocks), every tile's statistics are those of its cells,
    counted here with numpy."""
    from securezone.observer import kernels as K

    world = shapely.box(0, 0, 640 * H, 256 * H).difference(
        shapely.Point(4300.0, 1270.0).buffer(380.0))
    wr = rasterize(Grid.covering(world.bounds, H), world)
    model = ObserverModel.build(wr, ObserverSettings(detection_range=120, intruder_speed=1.0))
    kept = []
    orig = K.retighten

    def spy(E, R, r, ti, tj, *rest):
        orig(E, R, r, ti, tj, *rest)
        kept.append(int((~rest[-1][0][ti, tj]).sum()))

    monkeypatch.setattr(K, "retighten", spy)
    ys = np.linspace(60, 256 * H - 60, 40)
    s = init(model, 0.0, np.column_stack([np.full(len(ys), 60.0), ys]))
    T, B = K.TILE, K.BLOCK
    ny, nx = model.grid.shape
    weight = np.where(wr.inner, 1.0, wr.boundary_fraction)
    for k in range(1, 90):
        x = min(60.0 + 55.0 * k, 0.6 * 640 * H)
        step(model, s, 20.0 * k, np.column_stack([np.full(len(ys), x), ys]), inplace=True)
        E = np.asarray(s.inner_field)
        pad = np.full((-(-ny // T) * T, -(-nx // T) * T), np.inf, np.float32)
        pad[:ny, :nx] = E
        bmin = pad.reshape(pad.shape[0] // B, B, pad.shape[1] // B, B).min(axis=(1, 3))
        tiles = pad.reshape(pad.shape[0] // T, T, pad.shape[1] // T, T)
        sea = np.isfinite(tiles)
        tmin = np.where(sea, tiles, np.inf).min(axis=(1, 3))
        tmax = np.where(sea, tiles, -np.inf).max(axis=(1, 3))
        wpad = np.zeros(pad.shape)
        wpad[:ny, :nx] = np.where(E.astype(np.float64) > s.inner_reach, weight, 0.0)
        area = wpad.reshape(tiles.shape).sum(axis=(1, 3))
        has = model.n_outer > 0
        np.testing.assert_array_equal(s.tile_inner_min[has], tmin[has])
        np.testing.assert_array_equal(s.tile_inner_max[has], tmax[has])
        np.testing.assert_allclose(s.tile_area_inner[has], area[has], rtol=1e-12, atol=1e-9)
        nb_i, nb_j = s.block_min.shape
        np.testing.assert_array_equal(s.block_min, bmin[:nb_i, :nb_j])
    # the far sea behind the barrier came due and was kept, not counted again
    assert sum(kept) > 50


@pytest.mark.parametrize("kernel", ["retighten", "outer_relax"])
def test_tile_kernels_do_not_depend_on_the_order_of_tiles(kernel):
    """The lazy re-tightening and the outer relaxation run rows of tiles in parallel one
    colour at a time (``kernels.tile_schedule``): the order in which tiles are listed (as
    the order threads reach them) changes no bit, here on every call of a sweep, run
    on one thread with the rows listed forwards and backwards."""
    import numba

    field, ti_at = 0, 3  # (E or G, ..., tiles_i, tiles_j, ...) in both kernels
    orig, calls = _sweep_calls(kernel)
    assert len(calls) > 10
    n_threads = numba.get_num_threads()
    numba.set_num_threads(1)
    moved = 0
    try:
        for args in calls:
            ti, tj = args[ti_at], args[ti_at + 1]
            # each run on its own copies of the arrays (the field, the outer flags, the
            # block minima and per-tile outputs of the lazy pass inside tuples)
            a, b = (list(copy.deepcopy(args)) for _ in range(2))
            rev = np.lexsort((tj, -ti))  # rows backwards, each row in order
            b[ti_at], b[ti_at + 1] = ti[rev], tj[rev]
            orig(*a)
            orig(*b)
            np.testing.assert_array_equal(a[field], b[field])
            moved += int(np.any(a[field] != args[field]))
    finally:
        numba.set_num_threads(n_threads)
    assert moved > 0  # the kernel raised or relaxed something


@given(rows=st.lists(st.integers(0, 40), max_size=60), reach=st.integers(0, 200))
@settings(max_examples=60, deadline=None)
def test_tile_schedule_runs_rows_of_one_colour_far_apart(rows, reach):
    """Every listed tile is scheduled once, rows of one colour are more than ``reach``
    cells apart, and a row's tiles keep their listed order."""
    from securezone.observer.kernels import TILE, tile_schedule

    ti = np.array(rows, np.int64)
    order, starts, colours = tile_schedule(ti, reach)
    assert sorted(order.tolist()) == list(range(len(ti)))
    assert colours[0] == 0 and colours[-1] == len(starts) - 1
    for k in range(len(colours) - 1):
        row_ids = [int(ti[order[starts[q]]]) for q in range(colours[k], colours[k + 1])]
        assert len(set(row_ids)) == len(row_ids)  # a row is never split between threads
        for q in range(colours[k], colours[k + 1]):
            members = order[starts[q]:starts[q + 1]]
            assert len(set(ti[members].tolist())) == 1  # one row of tiles
            assert list(members) == sorted(members)  # in the listed order
        for a in row_ids:
            for b in row_ids:
                if a != b:  # the nearest cells of two such rows of tiles
                    assert (abs(a - b) - 1) * TILE + 1 > reach


@functools.cache
def _plain_relax_pass():
    """The outer relaxation as first written (every cell of every listed tile, in the
    order of ``tile_schedule`` on one thread): the oracle of ``kernels.outer_relax``."""
    import numba

    from securezone.observer.kernels import INF32, TILE, kp_of, tile_schedule, up32

    @numba.njit(cache=False)
    def run(G, Kp, R, tiles_i, tiles_j, h):
        ny, nx = G.shape
        order, _, _ = tile_schedule(tiles_i, 2)
        for o in range(order.shape[0]):
            ti, tj = tiles_i[order[o]], tiles_j[order[o]]
            for i in range(ti * TILE, min((ti + 1) * TILE, ny)):
                for j in range(tj * TILE, min((tj + 1) * TILE, nx)):
                    if Kp[i, j] == 0:
                        continue
                    kp = kp_of(Kp[i, j], h)
                    g = G[i, j]
                    u = (np.inf if g == INF32 else np.float64(g) - kp) - R
                    if u < -kp:
                        continue
                    best = u
                    for a in range(-2, 3):
                        for b in range(-2, 3):
                            ii, jj = i + a, j + b
                            if (a == 0 and b == 0) or ii < 0 or jj < 0 or ii >= ny or jj >= nx:
                                continue
                            if G[ii, jj] == INF32 or Kp[ii, jj] == 0:
                                continue
                            kq = kp_of(Kp[ii, jj], h)
                            uq = max(np.float64(G[ii, jj]) - kq - R, -kq) + h * math.sqrt(a * a + b * b)
                            best = min(best, uq)
                    if best < u and best < kp:
                        v = up32(R + best + kp)
                        if v < G[i, j]:
                            G[i, j] = v

    return run


def _relax_scene(seed: int):
    """A field of blobs (deep in X, bounds near the front, no bound) on a grid whose edges
    cut tiles, clamp levels 0-3 with some land."""
    rng = np.random.default_rng(seed)
    ny, nx = int(rng.integers(70, 200)), int(rng.integers(70, 200))
    h, R = 10.0, float(rng.uniform(0.0, 500.0))
    # blobs of 12 x 12 cells: 0 deep in X, 1 near the front, 2 no bound
    coarse = rng.choice(3, (ny // 12 + 2, nx // 12 + 2), p=[0.5, 0.3, 0.2])
    kind = np.kron(coarse, np.ones((12, 12), int))[:ny, :nx]
    G = np.where(kind == 0, R - rng.uniform(3 * h, 9 * h, (ny, nx)),
                 R + rng.uniform(-3 * h, 4 * h, (ny, nx))).astype(np.float32)
    G[kind == 2] = np.inf
    Kp = rng.choice(np.array([0, 1, 2, 3], np.uint8), (ny, nx), p=[0.03, 0.1, 0.17, 0.7])
    nti, ntj = -(-ny // 64), -(-nx // 64)
    ti, tj = np.nonzero(rng.random((nti, ntj)) < 0.8)
    return G, Kp, R, h, ti.astype(np.int64), tj.astype(np.int64), (nti, ntj)


@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=25, deadline=None)
def test_outer_relax_is_the_plain_pass_and_its_deep_blocks_hold(seed):
    """``kernels.outer_relax`` visits only the cells that can change (bit rows of sources,
    blocks flagged deep): the same bits as the pass over every cell, flags or none; a
    flagged block holds only cells of O at the clamp (``U < -Kp``), and flags left at a
    smaller reach give the same bits at a larger one."""
    import numba

    from securezone.observer import kernels as K

    plain = _plain_relax_pass()
    G, Kp, R, h, ti, tj, shape = _relax_scene(seed)
    n_threads = numba.get_num_threads()
    numba.set_num_threads(1)  # (the plain pass's order: one thread)
    try:
        want = G.copy()
        plain(want, Kp, R, ti, tj, h)
        got, deep, changed = G.copy(), np.zeros(shape, np.uint64), np.zeros(shape, bool)
        K.outer_relax(got, Kp, R, ti, tj, h, changed, np.zeros(shape, bool), deep)
        np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))
        moved = np.zeros((shape[0] * 64, shape[1] * 64), bool)
        moved[: G.shape[0], : G.shape[1]] = got.view(np.uint32) != G.view(np.uint32)
        np.testing.assert_array_equal(changed, moved.reshape(shape[0], 64, shape[1], 64).any(axis=(1, 3)))
        # every flagged block: its cells of O as deep as the clamp allows
        lev = Kp.astype(np.float64)
        kp = np.where(Kp > 0, (lev - 0.5) * h, 0.0)
        at_clamp = (Kp == 0) | ((got.astype(np.float64) - kp) - R < -kp)
        flagged = 0
        for a, b in zip(ti, tj, strict=True):
            for bit in range(64):
                if int(deep[a, b]) >> bit & 1:
                    i0, j0 = a * 64 + (bit // 8) * 8, b * 64 + (bit % 8) * 8
                    assert at_clamp[i0 : i0 + 8, j0 : j0 + 8].all()
                    flagged += int(i0 < G.shape[0] and j0 < G.shape[1])
        # the flags at this reach, reused further on (the field relaxed again, deeper),
        # with bounds outside the flagged blocks dropped (the kernel reads flags as no
        # more than "these blocks are deep": their cells still bound their neighbours)
        R2 = R + 25.0
        rng = np.random.default_rng(seed + 1)
        in_flagged = np.zeros(G.shape, bool)
        for a, b in zip(ti, tj, strict=True):
            for bit in range(64):
                if int(deep[a, b]) >> bit & 1:
                    i0, j0 = a * 64 + (bit // 8) * 8, b * 64 + (bit % 8) * 8
                    in_flagged[i0 : i0 + 8, j0 : j0 + 8] = True
        drop = np.kron(rng.random((G.shape[0] // 8 + 1, G.shape[1] // 8 + 1)) < 0.3,
                       np.ones((8, 8), bool))[: G.shape[0], : G.shape[1]]
        got[~in_flagged & drop] = np.inf  # (whole blocks: their edges see only their neighbours)
        want2 = got.copy()
        plain(want2, Kp, R2, ti, tj, h)
        K.outer_relax(got, Kp, R2, ti, tj, h, np.zeros(shape, bool), np.zeros(shape, bool), deep)
        np.testing.assert_array_equal(got.view(np.uint32), want2.view(np.uint32))
    finally:
        numba.set_num_threads(n_threads)
    assert flagged > 0  # (half the blobs are deep: some blocks are flagged and skipped)
