"""The re-tightening kernel against exact distances (shapely), on random possible sets.

The re-tightening reads where X lies inside each possible cell from the bounds of its
neighbours (``kernels._part_dist``). Whatever valid bounds it is given (any lower
bounds of the true distances, cells meeting X at 0, cells outside O at +inf), what it
writes must still be a lower bound of the true distance from each cell to X: checked
here cell by cell against ``shapely.distance`` for random X and random slack.
"""

import numpy as np
import pytest
import shapely

from securezone.observer import kernels as K
from securezone.world.grid import CoastCells

H = 2.0
N = 24


def _random_x(rng):
    """A union of random disks and thin slanted bars (fronts at every angle)."""
    parts = []
    for _ in range(rng.integers(1, 4)):
        c = rng.uniform(0, N * H, 2)
        parts.append(shapely.Point(c).buffer(rng.uniform(0.3, 6.0) * H, quad_segs=16))
    for _ in range(rng.integers(0, 3)):
        c = rng.uniform(0, N * H, 2)
        a = rng.uniform(0, np.pi)
        u = np.array([np.cos(a), np.sin(a)]) * rng.uniform(2, 12) * H
        parts.append(shapely.LineString([c - u, c + u]).buffer(rng.uniform(0.05, 1.5) * H))
    # X lies in O, and O in the grid
    return shapely.intersection(shapely.union_all(parts), shapely.box(0, 0, N * H, N * H))


def _exact(x):
    jj, ii = np.meshgrid(np.arange(N), np.arange(N))
    boxes = shapely.box(jj * H, ii * H, (jj + 1) * H, (ii + 1) * H)
    return shapely.distance(boxes, x)


@pytest.mark.parametrize("seed", range(60))
def test_retightened_bounds_stay_below_the_true_distance(seed):
    rng = np.random.default_rng(seed)
    x = _random_x(rng)
    true = _exact(x)
    # valid bounds: 0 where the cell meets X, else anything in [0, true]; a few cells
    # outside O (+inf) where X is not
    slack = rng.choice([0.0, 0.3, 1.0], size=true.shape, p=[0.3, 0.4, 0.3])
    near = true > 1e-3  # cells nearer than float32 resolves at R count as possible (valid)
    T = np.where(near, true * (1 - slack * rng.random(true.shape)), 0.0)
    T = np.where(near & (T < 1e-3), 0.5 * true, T)  # positive where X is not
    outside = (true > 1.5 * H) & (rng.random(true.shape) < 0.1)
    R = 123.456  # any reach: the fields are stored against it
    # stored as float32 rounded down, as the observer stores them (compare in float64:
    # numpy would compare a float32 array with a Python float in float32)
    E = (R + T).astype(np.float32)
    E = np.where(E.astype(np.float64) > R + T, np.nextafter(E, np.float32(-np.inf)), E)
    E[outside] = np.inf
    assert (E[~near].astype(np.float64) <= R).all() and (E[near].astype(np.float64) > R).all()
    coast = CoastCells.empty(E.shape).tables  # no coastal cells: the world is whole cells
    di, dj, g, reach = K.gap_offsets(6)  # a short cell-by-cell search, blocks beyond
    bdi, bdj, blb, bcomplete = K.block_offsets(-(-N // K.BLOCK))
    nt = -(-N // K.TILE)
    ti, tj = (a.ravel().astype(np.int64) for a in np.mgrid[0:nt, 0:nt])
    # the block minima, computed here independently of the kernels' own
    nb_ = -(-N // K.BLOCK)
    pad = np.full((nb_ * K.BLOCK, nb_ * K.BLOCK), np.inf, np.float32)
    pad[:N, :N] = E
    bmin = pad.reshape(nb_, K.BLOCK, nb_, K.BLOCK).min(axis=(1, 3))
    tables = K.SearchTables(di, dj, g, float(reach), bmin, bdi, bdj, blb, float(bcomplete))
    # the eager pass's search, cell by cell, on a copy (every input a valid bound)
    eager = E.copy()
    for i, j in zip(*np.nonzero(np.isfinite(E) & (E.astype(np.float64) > R)), strict=True):
        t = float(eager[i, j]) - R
        b = K._search(eager, R, i, j, t, 0.0, tables, H, coast)
        assert b <= true[i, j] + 1e-4, f"eager search: cell {i, j} bound {b:.4f} > {true[i, j]:.4f}"
    # the lazy pass: every live cell (r covers all bounds), no tile shortcut
    no_block_gap = np.zeros((nt * K.TILE // K.BLOCK,) * 2, np.int32)
    K.retighten(E, R, 1e9, ti, tj, np.zeros((nt, nt)), no_block_gap, tables, H, coast,
                _lazy_stats(nt))
    got = E.astype(np.float64) - R
    live = ~outside & near
    over = got[live] - true[live]
    assert over.max() <= 1e-4, f"bound above the true distance by {over.max():.3g} m"
    # and it does tighten: most cells near X end within a cell of the truth (farther
    # than kernels.FAR cells the lazy pass trades a cell per step along a row for speed)
    near_x = live & (true < K.FAR * H)
    assert np.mean(true[near_x] - got[near_x] < H) > 0.9


def _lazy_stats(nt):
    """The per-tile outputs of ``kernels.retighten``: (fell, smallest E, largest raise)."""
    return np.zeros((nt, nt), bool), np.full((nt, nt), np.inf), np.full((nt, nt), -np.inf)


@pytest.mark.parametrize("seed", range(20))
def test_block_gaps_against_brute_force(seed):
    """``eager.block_gaps``: the squared gap (blocks) from every block to the nearest block
    whose smallest ``E`` is at most ``R``, as the formula over all pairs gives it."""
    from securezone.observer.eager import _BIG, block_gaps

    rng = np.random.default_rng(seed)
    nbi, nbj = (int(v) for v in rng.integers(1, 40, 2))
    R = 10.0
    bmin = rng.uniform(R + 0.1, 50.0, (nbi, nbj)).astype(np.float32)
    bmin[rng.random((nbi, nbj)) < rng.choice([0.0, 0.005, 0.05])] = R - 1.0
    bmin[rng.random((nbi, nbj)) < 0.1] = np.inf  # all land
    got = block_gaps(bmin, R)
    pi, pj = np.nonzero(bmin <= R)
    if not len(pi):
        assert (got >= _BIG).all()
        return
    ai, aj = np.mgrid[0:nbi, 0:nbj]
    gi = np.maximum(np.abs(ai[..., None] - pi) - 1, 0)
    gj = np.maximum(np.abs(aj[..., None] - pj) - 1, 0)
    assert np.array_equal(got, (gi * gi + gj * gj).min(axis=-1))


@pytest.mark.parametrize("seed", range(20))
def test_block_gaps_near_tiles_are_exact_below_the_cap(seed):
    """``eager.block_gaps_near``: on the blocks of the tiles asked for, the exact squared
    gap wherever it is below ``cap**2``, and at least ``cap**2`` wherever the exact one
    is (what ``retighten`` compares); the whole transform when the windows would cover
    more than the grid."""
    from securezone.observer.eager import _BIG, _block_gaps_of_tiles, block_gaps, block_gaps_near

    rng = np.random.default_rng(200 + seed)
    per = K.TILE // K.BLOCK
    nbi, nbj = (int(v) for v in rng.integers(per, 6 * per, 2))
    R = 10.0
    bmin = rng.uniform(R + 0.1, 50.0, (nbi, nbj)).astype(np.float32)
    bmin[rng.random((nbi, nbj)) < rng.choice([0.0, 0.002, 0.005, 0.02])] = R - 1.0
    bmin[rng.random((nbi, nbj)) < 0.1] = np.inf
    full = block_gaps(bmin, R)
    nti, ntj = -(-nbi // per), -(-nbj // per)
    cap = int(rng.integers(2, per + 5))  # gaps of a few to tens of blocks straddle it
    pick = rng.random((nti, ntj)) < rng.choice([0.05, 0.2, 1.0])
    ti, tj = (a.astype(np.int64) for a in np.nonzero(pick))
    got = block_gaps_near(bmin, R, ti, tj, cap)
    # and the windows' transform itself, whichever the function chose on this grid
    windows = np.full(bmin.shape, _BIG, np.int32)
    _block_gaps_of_tiles(bmin, R, ti, tj, per, cap, windows)
    for each in (got, windows):
        _check_near(full, each, ti, tj, per, cap)


@pytest.mark.parametrize("cap", [1, 3, 16])
def test_block_gaps_near_see_a_lone_block_of_x_at_the_cap(cap):
    """A lone block of X exactly ``cap`` blocks beyond a tile's blocks, in each of the four
    directions and at a corner: its gap to the tile's edge blocks is below ``cap**2``, so
    the windows must reach it (a window one block short in any direction misses it)."""
    from securezone.observer.eager import _block_gaps_of_tiles, block_gaps

    per = K.TILE // K.BLOCK
    n = 2 * per + cap + 2
    R = 10.0
    tile = (np.array([1]), np.array([1]))
    i0, i1 = per, 2 * per - 1  # the tile's blocks, rows and columns alike
    mid = (i0 + i1) // 2
    for ai, aj in [(mid, i0 - cap), (mid, i1 + cap), (i0 - cap, mid), (i1 + cap, mid),
                   (i0 - cap, i0 - 1), (i1 + 1, i1 + cap)]:
        bmin = np.full((n, n), 50.0, np.float32)
        bmin[ai, aj] = R - 1.0
        full = block_gaps(bmin, R)
        out = np.full(bmin.shape, 2**30, np.int32)
        _block_gaps_of_tiles(bmin, R, *tile, per, cap, out)
        _check_near(full, out, *tile, per, cap)
        assert (full[i0:i1 + 1, i0:i1 + 1] < cap * cap).any()


def _check_near(full, got, ti, tj, per, cap):
    for a, b in zip(ti, tj, strict=True):
        f = full[a * per:(a + 1) * per, b * per:(b + 1) * per]
        g = got[a * per:(a + 1) * per, b * per:(b + 1) * per]
        below = f < cap * cap
        assert np.array_equal(g[below], f[below])
        assert (g[~below] >= cap * cap).all()


@pytest.mark.parametrize("seed", range(20))
def test_the_lazy_pass_skips_only_searches_that_find_nothing(seed):
    """With a search radius of 8 cells, the cells whose block is that far from every block
    that may hold X take the radius without a search: the same field, to the bit, as
    searching every cell, and many cells take the shortcut."""
    from securezone.observer.eager import block_gaps

    rng = np.random.default_rng(100 + seed)
    n = 96
    # a few possible cells (T <= 0) in a live field of random valid bounds
    E = rng.uniform(0.5, 30.0, (n, n)).astype(np.float32)
    for _ in range(int(rng.integers(1, 4))):
        i, j = rng.integers(0, n, 2)
        E[max(i - 2, 0) : i + 2, max(j - 3, 0) : j + 1] = 0.0
    E[rng.random((n, n)) < 0.02] = np.inf  # a few cells outside O
    R = 0.25
    h = 1.0
    nb_ = n // K.BLOCK
    bmin = E.reshape(nb_, K.BLOCK, nb_, K.BLOCK).min(axis=(1, 3))
    di, dj, g, near = K.gap_offsets(4)
    bdi, bdj, blb, bcomplete = K.block_offsets(2)
    tables = K.SearchTables(di, dj, g, float(near), bmin, bdi, bdj, blb, float(bcomplete))
    nt = -(-n // K.TILE)
    ti, tj = (a.ravel().astype(np.int64) for a in np.mgrid[0:nt, 0:nt])
    coast = CoastCells.empty(E.shape).tables
    r = 40.0  # every live cell is a candidate
    searched, skipped = E.copy(), E.copy()
    # (each run on its own block minima: the pass keeps those of the blocks it raises)
    K.retighten(searched, R, r, ti, tj, np.zeros((nt, nt)), np.zeros((nb_, nb_), np.int32),
                tables._replace(bmin=bmin.copy()), h, coast, _lazy_stats(nt))
    gaps = block_gaps(bmin, R)
    K.retighten(skipped, R, r, ti, tj, np.zeros((nt, nt)), gaps, tables._replace(bmin=bmin.copy()),
                h, coast, _lazy_stats(nt))
    assert np.array_equal(searched, skipped)
    # the transform near the tiles only, capped at the radius: the same field again
    from securezone.observer.eager import block_gaps_near

    near_only = E.copy()
    cap = K.radius_blocks(bcomplete)
    K.retighten(near_only, R, r, ti[::2], tj[::2], np.zeros((nt, nt)),
                block_gaps_near(bmin, R, ti[::2], tj[::2], cap), tables._replace(bmin=bmin.copy()),
                h, coast, _lazy_stats(nt))
    alone = E.copy()
    K.retighten(alone, R, r, ti[::2], tj[::2], np.zeros((nt, nt)), gaps,
                tables._replace(bmin=bmin.copy()), h, coast, _lazy_stats(nt))
    assert np.array_equal(near_only, alone)
    assert (gaps >= (bcomplete / K.BLOCK) ** 2).mean() > 0.3
