"""The eager pass searched from each cell's exact gap to X (``observer/eager.py``).

Three independent checks:

- the windowed gap transform against scipy's exact Euclidean distance transform of the
  3 x 3 dilation of the possible cells (the gap between squares, brute force below);
- the bounds it writes against the exact distance from each square to X (shapely), on
  random possible sets with random slack in every bound, as ``test_kernels.py`` does for
  the cell-by-cell search;
- the same inputs through the cell-by-cell search (``kernels.retighten_near``), which
  the oracle suites validate: the eager pass must never write less (same bounds, or
  larger where a raise it already knows about frees more of a possible cell).
"""

import numpy as np
import pytest
import shapely
from scipy import ndimage

from securezone.observer import eager as EG
from securezone.observer import kernels as K
from securezone.world.grid import CoastCells

H = 2.0
N = 40


def _brute_gap2(possible):
    """Squared gap (cells^2) from every cell to the nearest possible cell, brute force."""
    pi, pj = np.nonzero(possible)
    ii, jj = np.mgrid[0 : possible.shape[0], 0 : possible.shape[1]]
    gi = np.maximum(np.abs(ii[..., None] - pi) - 1, 0)
    gj = np.maximum(np.abs(jj[..., None] - pj) - 1, 0)
    return (gi * gi + gj * gj).min(axis=-1)


def _scratch(side):
    return (np.empty((side, side), np.uint8), np.empty((side, side), np.uint8),
            np.empty((side, side), np.int32), np.empty(side, np.int64),
            np.empty(side, np.int64), np.empty(side + 1))


@pytest.mark.parametrize("seed", range(8))
def test_gap_transform_is_exact(seed):
    rng = np.random.default_rng(seed)
    ny, nx = rng.integers(5, 60, 2)
    E = rng.uniform(0.5, 2.0, (ny, nx)).astype(np.float32)
    possible = rng.random((ny, nx)) < rng.choice([0.002, 0.02, 0.2])
    possible[rng.integers(ny), rng.integers(nx)] = True
    E[possible] = 0.0
    E[(rng.random((ny, nx)) < 0.05) & ~possible] = np.inf  # land: never possible
    R = 0.25
    mask, col, out, v, fv, z = _scratch(max(ny, nx) + 2)
    # a sub-region, rows asked for inside it
    ri0, rj0 = rng.integers(0, ny // 2 + 1), rng.integers(0, nx // 2 + 1)
    ri1, rj1 = rng.integers(ri0, ny), rng.integers(rj0, nx)
    wi0 = rng.integers(ri0, ri1 + 1)
    wi1 = rng.integers(wi0, ri1 + 1)
    EG._gap_transform(E, R, ri0, ri1, rj0, rj1, wi0, wi1, mask, col, out, v, fv, z)
    sub = possible[ri0 : ri1 + 1, rj0 : rj1 + 1]
    got = out[wi0 - ri0 : wi1 - ri0 + 1, : rj1 - rj0 + 1]
    if not sub.any():
        assert (got >= 1 << 28).all()
        return
    want = _brute_gap2(sub)[wi0 - ri0 : wi1 - ri0 + 1]
    assert np.array_equal(got, want)
    # and the same as scipy's transform of the 3 x 3 dilation
    dil = ndimage.binary_dilation(sub, np.ones((3, 3), bool))
    edt = ndimage.distance_transform_edt(~dil) ** 2
    assert np.array_equal(np.rint(edt[wi0 - ri0 : wi1 - ri0 + 1]).astype(np.int64), got)


@pytest.mark.parametrize("seed", range(12))
def test_union_transform_is_exact(seed):
    """The parallel pass's transform over the union of the windows' regions: on every row
    a window crosses, the squared gap from each cell of the union to the nearest possible
    cell of the union or cell of the grid outside it (brute force); zero everywhere again
    once cleared."""
    rng = np.random.default_rng(100 + seed)
    ny, nx = rng.integers(5, 60, 2)
    E = rng.uniform(0.5, 2.0, (ny, nx)).astype(np.float32)
    possible = rng.random((ny, nx)) < rng.choice([0.0, 0.002, 0.02, 0.2])
    E[possible] = 0.0
    R = 0.25
    n = int(rng.integers(1, 6) if seed % 3 else rng.integers(17, 40))  # (many on a row: sorted)
    wins = np.zeros((n, 4), np.int64)
    regs = np.zeros((n, 4), np.int64)
    for k in range(n):
        i0, j0 = rng.integers(0, ny), rng.integers(0, nx)
        i1, j1 = rng.integers(i0, min(i0 + 8, ny)), rng.integers(j0, min(j0 + 8, nx))
        m = int(rng.integers(0, 12))
        wins[k] = (i0, i1, j0, j1)
        regs[k] = (max(i0 - m, 0), min(i1 + m, ny - 1), max(j0 - m, 0), min(j1 + m, nx - 1))
    regs[rng.random(n) < 0.2, 0] = -1  # windows with nothing to search
    union = np.zeros((ny, nx), bool)
    rows = np.zeros(ny, bool)
    for k in range(n):
        if regs[k, 0] >= 0:
            union[regs[k, 0] : regs[k, 1] + 1, regs[k, 2] : regs[k, 3] + 1] = True
            rows[wins[k, 0] : wins[k, 1] + 1] = True
    r0, r1, ptr, iv, want = EG._union_rows(regs, wins, ny)
    got_union = np.zeros((ny, nx), bool)
    for a in range(r0, r1 + 1):
        for c0, c1 in iv[ptr[a - r0] : ptr[a - r0 + 1]]:
            got_union[a, c0 : c1 + 1] = True
    assert np.array_equal(got_union, union)
    out = np.zeros((ny, nx), np.int32)
    EG._union_columns(E, R, r0, r1, ptr, iv, int(rng.integers(1, 4)), out)
    EG._union_row_pass(r0, r1, ptr, iv, want, out)
    assert (out[~union] == 0).all() and (out[union] > 0).all()
    feature = (possible & union) | ~union
    read = union & rows[:, None]
    if read.any():
        if feature.any():
            want_gap = _brute_gap2(feature)[read]
            assert np.array_equal(out[read] - 1, want_gap)
        else:
            assert (out[read] - 1 >= 1 << 28).all()
    EG._union_clear(r0, r1, ptr, iv, out)
    assert not out.any()


def _random_x(rng):
    """A union of random disks and thin slanted bars (fronts at every angle)."""
    parts = []
    for _ in range(rng.integers(1, 4)):
        c = rng.uniform(0, N * H, 2)
        parts.append(shapely.Point(c).buffer(rng.uniform(0.3, 8.0) * H, quad_segs=16))
    for _ in range(rng.integers(0, 3)):
        c = rng.uniform(0, N * H, 2)
        a = rng.uniform(0, np.pi)
        u = np.array([np.cos(a), np.sin(a)]) * rng.uniform(2, 16) * H
        parts.append(shapely.LineString([c - u, c + u]).buffer(rng.uniform(0.05, 1.5) * H))
    return shapely.intersection(shapely.union_all(parts), shapely.box(0, 0, N * H, N * H))


def _case(seed):
    """Random X, valid bounds with random slack (float32 against a reach), robots."""
    rng = np.random.default_rng(seed)
    x = _random_x(rng)
    jj, ii = np.meshgrid(np.arange(N), np.arange(N))
    true = shapely.distance(shapely.box(jj * H, ii * H, (jj + 1) * H, (ii + 1) * H), x)
    slack = rng.choice([0.0, 0.3, 1.0], size=true.shape, p=[0.3, 0.4, 0.3])
    near = true > 1e-3
    T = np.where(near, true * (1 - slack * rng.random(true.shape)), 0.0)
    T = np.where(near & (T < 1e-3), 0.5 * true, T)
    outside = (true > 1.5 * H) & (rng.random(true.shape) < 0.1)
    R = 123.456
    E = (R + T).astype(np.float32)
    E = np.where(E.astype(np.float64) > R + T, np.nextafter(E, np.float32(-np.inf)), E)
    E[outside] = np.inf
    robots = rng.uniform(0, N * H, (int(rng.integers(1, 5)), 2))
    reach = float(rng.uniform(2, 12)) * H
    return E, R, robots, reach, true, outside, near


def _inputs(E, complete_blocks):
    nt = -(-N // K.TILE)
    nb_ = -(-N // K.BLOCK)
    pad = np.full((nb_ * K.BLOCK, nb_ * K.BLOCK), np.inf, np.float32)
    pad[:N, :N] = E
    bmin = pad.reshape(nb_, K.BLOCK, nb_, K.BLOCK).min(axis=(1, 3))
    di, dj, g, near = K.gap_offsets(16)
    bdi, bdj, blb, bcomplete = K.block_offsets(complete_blocks)
    return nt, K.SearchTables(di, dj, g, float(near), bmin, bdi, bdj, blb, float(bcomplete)), bcomplete


@pytest.mark.parametrize("seed", range(40))
def test_eager_pass_bounds(seed):
    E, R, robots, reach, true, outside, near = _case(seed)
    nt, tables, complete = _inputs(E, 4)  # a 16-cell search: the tile bound beyond
    coast = CoastCells.empty(E.shape).tables
    tile_gap = np.zeros((nt, nt))
    slack = 2 * H
    args = (R, robots[:, 0].copy(), robots[:, 1].copy(), reach, 0.0, 0.0, H, tile_gap)
    old = E.copy()
    K.retighten_near(old, *args, tables, slack, np.zeros((nt, nt), bool),
                     np.zeros(E.shape, np.uint16), np.uint16(2), coast)
    # the transform over the whole search radius, and over 1 cell (the rest read from E)
    margin = int(complete) if seed % 2 else 1
    new = E.copy()
    touched = np.zeros((nt, nt), bool)
    EG.retighten_near(new, *args, EG.ring_offsets(complete), complete, slack,
                      margin, touched, np.zeros(E.shape, np.uint16), np.uint16(2), coast)
    got = new.astype(np.float64) - R
    live = ~outside & near
    # the guarantee: never above the exact distance from the square to X
    over = got[live] - true[live]
    assert over.max() <= 1e-4, f"bound above the true distance by {over.max():.3g} m"
    # the same bounds as the cell-by-cell search (validated by the oracle suites)
    assert np.array_equal(new, old)
    assert touched.any() == (new != E).any()
    # the parallel pass: the guarantee, the same or larger bounds but for the sub-box
    # discretization of a possible cell's part (a few hundredths of a cell)
    par = E.copy()
    EG.retighten_near_parallel(par, *args, EG.ring_offsets(complete), complete, slack, margin,
                               np.zeros((nt, nt), bool), np.zeros(E.shape, np.uint16),
                               np.uint16(2), coast, np.zeros(E.shape, np.int32))
    over = (par.astype(np.float64) - R)[live] - true[live]
    assert over.max() <= 1e-4, f"parallel: bound above the true distance by {over.max():.3g} m"
    # the transform's regions only speed the searches: other margins, the same bits
    other = E.copy()
    scratch = np.zeros(E.shape, np.int32)
    EG.retighten_near_parallel(other, *args, EG.ring_offsets(complete), complete, slack,
                               int(complete) + 1 - margin, np.zeros((nt, nt), bool),
                               np.zeros(E.shape, np.uint16), np.uint16(2), coast, scratch)
    assert np.array_equal(other, par)
    assert not scratch.any()
    fin = np.isfinite(old)
    assert (par[fin].astype(np.float64) >= old[fin] - 0.05 * H).all()
    assert np.array_equal(np.isinf(par), np.isinf(old))


def test_observer_runs_either_eager_pass():
    """``ObserverSettings.eager_parallel`` picks the pass; both stay within a few
    hundredths of a cell of each other (the same bounds but for the discretization)."""
    from securezone.observer import ObserverSettings
    from securezone.observer.bound import ObserverModel, init, step
    from securezone.world.grid import Grid, rasterize

    h = 10.0
    world = shapely.box(0, 0, 96 * h, 96 * h).difference(shapely.box(40 * h, 0, 44 * h, 50 * h))
    wr = rasterize(Grid.covering(world.bounds, h, pad=0), world)
    rng = np.random.default_rng(3)
    p0 = rng.uniform(10, 86, (6, 2)) * h
    ang = rng.uniform(0, 2 * np.pi, 6)
    states = []
    for parallel in (False, True):
        model = ObserverModel.build(
            wr, ObserverSettings(detection_range=8 * h, intruder_speed=1.0, eager_parallel=parallel)
        )
        st = init(model, 0.0, p0)
        for k in range(1, 12):
            p = np.clip(p0 + 1.5 * h * k * np.column_stack([np.cos(ang), np.sin(ang)]), 0,
                        96 * h)
            st = step(model, st, k * h, p)
        states.append(st)
    a, b = states
    fin = np.isfinite(a.inner_field)
    assert np.array_equal(fin, np.isfinite(b.inner_field))
    ta = a.inner_field[fin].astype(np.float64) - a.inner_reach
    tb = b.inner_field[fin].astype(np.float64) - b.inner_reach
    assert (tb >= ta - 0.05 * h).all()
    assert (tb > ta).sum() >= (tb < ta).sum()
