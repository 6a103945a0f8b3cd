"""The eager re-tightening around the robots (step 3 of :mod:`securezone.observer.bound`),
searched from an exact lower bound of each cell's gap to X.

The re-tightening of eq. (2)'s raster writes, for a live cell ``c`` (``T(c) > 0``),

    S(c) = min over the possible cells c' (T(c') <= 0) of dist(c, P(c')),

where ``P(c')`` is the part of ``c'`` its neighbours leave free
(:func:`securezone.observer.kernels._part_dist`); ``dist(c, P(c')) >= h * gap(c, c')``
with ``gap = sqrt(max(|di| - 1, 0)^2 + max(|dj| - 1, 0)^2)`` (cells). The search of
:func:`securezone.observer.kernels._search` finds ``S`` by reading every offset (or every
4 x 4 block) in order of gap from 0 up to ``S``: on a mission, where the disks clear
whole windows and ``S`` reaches tens of cells, that is ``(S/h)^2`` reads a cell, for
every cell of every disk (the ``h^-4`` term of docs/observer.md).

Here the possible cells do not change during the pass (only live cells are raised, and
a raise never makes a cell possible), so the smallest gap ``Dg(c)`` from each cell of a
robot's window to a possible cell is one exact Euclidean distance transform of that
window (the gap to a set is the centre distance to its 3 x 3 dilation; separable:
column distances, then the lower envelope of parabolas along rows, Felzenszwalb and
Huttenlocher 2012). The search then reads only the offsets with gap in ``[Dg(c), S(c))``,
a ring about a cell wide, instead of the whole disk of radius ``S``. It considers
every possible cell that the old search considered (all of those with gap below the
best distance found), in the same order of cells, so :func:`retighten_near` writes the
same bounds, to the bit (``tests/observer/test_eager.py`` compares both on random
possible sets; on the whole 1 km Biscay mission both passes give the same possible
sets at every sample).

:func:`retighten_near_parallel` (``ObserverSettings.eager_parallel``) splits the pass:
the cells whose raise another search can read (a bound below ``h`` next to a possible cell: the
strips of ``_part_dist``) are raised first, in that order; the others' searches read
nothing any of them writes and run in parallel (numba ``prange``), with every strip
already raised: the same or larger bounds, up to the sub-box discretization of a
possible cell's part (a few hundredths of a cell on a few cells in a thousand), and
valid in every case (every input of a search is a valid bound at the same time).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numba as nb
import numpy as np

from .kernels import (
    BLOCK,
    INF32,
    TILE,
    _box_dist,
    _corner_dist,
    _part_dist,
    _sea_box,
    _strip_of,
    _window,
    down32,
    eager_candidate,
    gap_offsets,
)


def edt_margin(reach_cells: float, complete_cells: float) -> int:
    """The most cells around a robot's window over which :func:`retighten_near`
    transforms the possible set (each window takes its largest bound plus 3, up to this):
    twice the window's half-width (a raised cell's distance to X is of the order of the
    disk's diameter), and no more than the search radius."""
    return int(min(math.ceil(complete_cells) + 1, 2 * math.ceil(reach_cells) + 4))

_BIG = 1 << 28  # "no feature" in the integer column distances
_NO_LOC = np.zeros((1, 1), np.float32)  # the parallel pass reads strips from E itself
_NO_MASK = np.zeros((1, 1), np.uint8)  # ... and which cells are possible


@lru_cache(maxsize=8)
def ring_offsets(complete_cells: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cell offsets sorted by gap, every offset with gap at most ``complete_cells``
    (see :func:`securezone.observer.kernels.gap_offsets`); cached per search radius."""
    di, dj, g, _ = gap_offsets(int(math.ceil(complete_cells)) + 1)
    return di, dj, g


@nb.njit(cache=True)
def _gap_transform(E, R, ri0, ri1, rj0, rj1, wi0, wi1, mask, col, out, v, fv, z):
    """Squared gap (cells^2) from each cell of rows ``wi0..wi1`` (within ``ri0..ri1``)
    to the nearest cell of the region ``ri0..ri1`` x ``rj0..rj1`` with ``E <= R``
    (``_BIG`` or more: none), in ``out`` (region coordinates; other rows: scratch).
    ``mask`` (left holding ``E <= R``), ``col`` (uint8), ``v``, ``fv`` (int64) and ``z``
    (float64) are scratch of at least the region's size."""
    H = ri1 - ri0 + 1
    W = rj1 - rj0 + 1
    # possible cells, dilated by one cell along the rows (row by row: contiguous reads)
    for a in range(H):
        for b in range(W):
            mask[a, b] = 1 if E[ri0 + a, rj0 + b] <= R else 0
        prev = 0
        for b in range(W):
            cur = mask[a, b]
            nxt = mask[a, b + 1] if b + 1 < W else 0
            col[a, b] = 1 if (prev | cur | nxt) else 0
            prev = cur
    # distances along the columns to that set (all columns at once, a row at a time),
    # then less one (the dilation along the columns), squared
    for b in range(W):
        out[0, b] = 0 if col[0, b] else _BIG
    for a in range(1, H):
        for b in range(W):
            if col[a, b]:
                out[a, b] = 0
            else:
                o = out[a - 1, b]
                out[a, b] = o + 1 if o < _BIG else _BIG
    for a in range(H - 2, -1, -1):
        for b in range(W):
            o = out[a + 1, b] + 1
            if o < out[a, b]:
                out[a, b] = o
    for a in range(H):
        for b in range(W):
            o = out[a, b]
            if o < _BIG:
                o = max(o - 1, 0)
                out[a, b] = o * o
    # along the rows asked for: the lower envelope of the parabolas (b - q)^2 + f(q)
    for a in range(wi0 - ri0, wi1 - ri0 + 1):
        _envelope(out[a, :W], 0, v, fv, z)


@nb.njit(cache=True)
def _envelope(f, bias, v, fv, z):
    """In place along one row: ``f[b] <- min over q of (b - q)^2 + (f[q] - bias)``, plus
    ``bias`` (values of ``_BIG`` or more, less the bias, are no feature; a row with none
    is left as it is). The lower envelope of the parabolas (Felzenszwalb and Huttenlocher
    2012); ``v``, ``fv`` (int64) and ``z`` (float64, one more) are scratch of the row's
    length."""
    w = f.shape[0]
    k = -1
    for q in range(w):
        fq = f[q] - bias
        if fq >= _BIG:
            continue
        while k >= 0:
            p = v[k]
            s = ((fq + q * q) - (fv[k] + p * p)) / (2.0 * (q - p))
            if s <= z[k]:
                k -= 1
            else:
                break
        if k < 0:
            k = 0
            z[0] = -np.inf
        else:
            k += 1
            z[k] = s
        v[k] = q
        fv[k] = fq
        z[k + 1] = np.inf
    if k < 0:
        return  # no feature on this row
    k = 0
    for q in range(w):
        while z[k + 1] < q:
            k += 1
        p = v[k]
        f[q] = (q - p) * (q - p) + fv[k] + bias


def block_gaps(bmin: np.ndarray, R: float) -> np.ndarray:
    """Squared gap (blocks) from each block of ``kernels.BLOCK`` x ``BLOCK`` cells to the
    nearest block that may hold a cell of X (``bmin <= R``; ``_BIG`` or more: none), by
    :func:`_gap_transform` over the block grid. ``bmin`` is never above a block's
    smallest ``E``, so ``BLOCK h sqrt(gap)`` bounds the distance from each cell to X."""
    nbi, nbj = bmin.shape
    out = np.empty((nbi, nbj), np.int32)
    _gap_transform(bmin, R, 0, nbi - 1, 0, nbj - 1, 0, nbi - 1, np.empty((nbi, nbj), np.uint8),
                   np.empty((nbi, nbj), np.uint8), out, np.empty(nbj, np.int64),
                   np.empty(nbj, np.int64), np.empty(nbj + 1))
    return out


@nb.njit(cache=True)
def _transform_scratch(side):
    """Scratch of :func:`_gap_transform` for regions of up to ``side`` x ``side`` cells:
    ``mask``, ``col``, ``out``, ``v``, ``fv``, ``z``."""
    return (np.empty((side, side), np.uint8), np.empty((side, side), np.uint8),
            np.empty((side, side), np.int32), np.empty(side, np.int64), np.empty(side, np.int64),
            np.empty(side + 1, np.float64))


@nb.njit(cache=True, parallel=True)
def _block_gaps_of_tiles(bmin, R, tiles_i, tiles_j, per, margin, out):
    """:func:`_gap_transform` over each tile's blocks and ``margin`` blocks around them,
    into the tile's blocks of ``out`` (in parallel: each tile writes its own blocks)."""
    nbi, nbj = bmin.shape
    side = per + 2 * margin
    for t in nb.prange(tiles_i.shape[0]):
        bi0 = tiles_i[t] * per
        bj0 = tiles_j[t] * per
        bi1 = min(bi0 + per, nbi) - 1
        bj1 = min(bj0 + per, nbj) - 1
        if bi0 > bi1 or bj0 > bj1:
            continue
        ri0, ri1 = max(bi0 - margin, 0), min(bi1 + margin, nbi - 1)
        rj0, rj1 = max(bj0 - margin, 0), min(bj1 + margin, nbj - 1)
        mask, col, o, v, fv, z = _transform_scratch(side)
        _gap_transform(bmin, R, ri0, ri1, rj0, rj1, bi0, bi1, mask, col, o, v, fv, z)
        for a in range(bi0, bi1 + 1):
            for b in range(bj0, bj1 + 1):
                out[a, b] = o[a - ri0, b - rj0]


def block_gaps_near(bmin: np.ndarray, R: float, tiles_i: np.ndarray, tiles_j: np.ndarray,
                    cap: int) -> np.ndarray:
    """:func:`block_gaps` where a comparison with ``cap**2`` is all that is read: on the
    blocks of the tiles ``(tiles_i, tiles_j)`` (``kernels.TILE`` cells), each value is
    the exact squared gap when that is below ``cap**2`` and at least ``cap**2``
    otherwise; other blocks are not computed (left at ``_BIG``).

    The gap from a block to a block of X is ``max(|di| - 1, 0)^2 + max(|dj| - 1, 0)^2``,
    so a gap below ``cap**2`` is to a block at most ``cap`` blocks away in each
    direction: the transform over each tile's blocks and ``cap`` blocks around gives it
    exactly, and never less than the true gap. The front of X is a small part of a
    large grid (0.3-1% of the tiles of an 8192^2 scene of wandering robots), and the
    whole transform cost 35 ms a step there; when the tiles' windows would cover more
    blocks than the grid has, the whole transform is cheaper and is what this returns.
    """
    per = TILE // BLOCK
    side = per + 2 * int(cap)
    if len(tiles_i) * side * side >= bmin.size:
        return block_gaps(bmin, R)
    out = np.full(bmin.shape, _BIG, np.int32)
    _block_gaps_of_tiles(bmin, R, np.asarray(tiles_i, np.int64), np.asarray(tiles_j, np.int64),
                         per, int(cap), out)
    return out


@nb.njit(cache=True, inline="always")
def _ring_search(E, R, i, j, T, lb, ring, complete, h, coast, mask, ri0, rj0, H, W, loc, lcoast,
                 local, sea):
    """:func:`securezone.observer.kernels._search`'s distance for cell (i, j), reading
    only the offsets with gap at least ``lb`` (cells; no possible cell is nearer).

    Which cells are possible is read from ``mask`` (``E <= R`` over the region of
    ``H x W`` cells from ``(ri0, rj0)``, a few tens of kB that stay in cache), and from
    ``E`` beyond it. With ``local``, the bounds of a possible cell's neighbours (its
    strips) are read from ``loc``, the region's copy of ``E`` (kept current by the
    caller), and whether it is coastal from ``lcoast``: :func:`_region_part_dist`, the
    same distance as :func:`~securezone.observer.kernels._part_dist` without reading the
    whole grid's arrays at random (a third less time a search in isolation on the Bay of
    Biscay at 250 m; within the noise on a whole pass). ``sea``: the sea box of cell (i, j)
    (:func:`~securezone.observer.kernels._sea_box`)."""
    di, dj, g = ring
    ny, nx = E.shape
    best = complete * h
    a0 = i - ri0
    b0 = j - rj0
    cx0, cy0, cx1, cy1 = sea
    o0 = np.searchsorted(g, lb * (1.0 - 1e-12))  # first offset at that gap
    for o in range(o0, di.shape[0]):
        if g[o] * h >= best:
            break
        a = a0 + di[o]
        b = b0 + dj[o]
        ii = i + di[o]
        jj = j + dj[o]
        if a < 0 or b < 0 or a >= H or b >= W:
            # beyond the region: the grid itself (the region is clipped to it)
            if ii < 0 or jj < 0 or ii >= ny or jj >= nx or not E[ii, jj] <= R:
                continue
        elif not mask[a, b]:
            continue
        if local and a > 0 and b > 0 and a < H - 1 and b < W - 1 and not lcoast[a, b]:
            d = _region_part_dist(loc, R, a, b, ii, jj, h, best, T, cx0, cy0, cx1, cy1)
        else:
            d = _part_dist(E, R, i, j, ii, jj, h, best, T, coast)
        if d < best:
            best = d
            if best <= T:
                return best  # the bound already holds: no raise
    return best


@nb.njit(cache=True)
def _region_part_dist(loc, R, a, b, ii, jj, h, cap, floor, cx0, cy0, cx1, cy1):
    """:func:`securezone.observer.kernels._part_dist` for a possible cell (ii, jj) that is
    not coastal and whose eight neighbours lie in the region (region cell (a, b)), from
    the searched cell's sea box ``[cx0, cx1] x [cy0, cy1]``: the same arithmetic on the
    same bounds, read from the region's copy ``loc``."""
    aw = _strip_of(loc[a, b - 1], R, h)
    ae = _strip_of(loc[a, b + 1], R, h)
    as_ = _strip_of(loc[a - 1, b], R, h)
    an = _strip_of(loc[a + 1, b], R, h)
    d0 = _box_dist(ii, jj, h, aw, ae, as_, an, cx0, cy0, cx1, cy1)
    if d0 >= cap:
        return d0
    return _corner_dist(ii, jj, h, aw, ae, as_, an, _strip_of(loc[a - 1, b - 1], R, h),
                        _strip_of(loc[a - 1, b + 1], R, h), _strip_of(loc[a + 1, b - 1], R, h),
                        _strip_of(loc[a + 1, b + 1], R, h), cx0, cy0, cx1, cy1, d0, floor)


@nb.njit(cache=True)
def _region_copy(E, cid, ri0, ri1, rj0, rj1, loc, lcoast):
    """``E`` and whether each cell is coastal over the region, into ``loc`` and ``lcoast``."""
    for a in range(ri1 - ri0 + 1):
        for b in range(rj1 - rj0 + 1):
            loc[a, b] = E[ri0 + a, rj0 + b]
            lcoast[a, b] = 1 if cid[ri0 + a, rj0 + b] > 0 else 0


@nb.njit(cache=True, inline="always")
def _largest_bound(E, R, i0, i1, j0, j1, lim, stamp, sval):
    """The largest ``T`` (metres) of the window's cells that the pass may search (live,
    not stamped ``sval``, below ``lim``); -1 when there is none."""
    tmax = -1.0
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            e = E[i, j]
            if stamp[i, j] != sval and e > R and e != INF32:
                t = e - R
                if t < lim and t > tmax:
                    tmax = t
    return tmax


@nb.njit(cache=True, inline="always")
def _region_margin(tmax, h, cap):
    """Cells around a window to transform: the largest bound there in cells, plus 3
    (``T <= D``: the cells' distances to X are of that order), at most ``cap``. Only the
    speed depends on it: beyond the region the lower bound is the gap to its edge."""
    return min(cap, int(tmax / h) + 3)


@nb.njit(cache=True)
def retighten_near(E, R, px, py, reach, x0, y0, h, tile_gap, ring, complete, slack, margin,
                   touched, stamp, sval, coast):
    """Eager step 3 around the robots: every live cell within ``reach`` of a robot is
    raised to its distance to X (the cells with ``T <= 0``, each reduced to the part its
    neighbours leave), as :func:`securezone.observer.kernels.retighten_near` does, in
    the same order; cells already within ``slack`` of the search radius ``complete``
    (cells) are skipped, and the tile-level gap ``tile_gap`` bounds from below.

    ``ring`` is :func:`ring_offsets`'s ``(di, dj, g)``; each window's gaps come from
    :func:`_gap_transform` over the window grown by ``margin`` cells (beyond, a cell's
    lower bound is its gap to the region's edge: valid, only less sharp).
    """
    ny, nx = E.shape
    lim = complete * h - slack
    side = 2 * (int(reach / h) + 2 + margin) + 1
    mask, col, out, v, fv, z = _transform_scratch(side)
    loc = np.empty((side, side), np.float32)
    lcoast = np.empty((side, side), np.uint8)
    ri0 = ri1 = rj0 = rj1 = 0
    cid = coast[0]  # (taken out of the tuple once: not per search)
    cbox = coast[1]
    for k in range(px.shape[0]):
        i0, i1, j0, j1 = _window(px[k], py[k], reach, x0, y0, h, ny, nx)
        if i0 > i1 or j0 > j1:
            continue
        tmax = _largest_bound(E, R, i0, i1, j0, j1, lim, stamp, sval)
        # (without one, the loop below only stamps the cells, as the cell search does)
        if tmax >= 0.0:
            m = _region_margin(tmax, h, margin)
            ri0 = max(i0 - m, 0)
            ri1 = min(i1 + m, ny - 1)
            rj0 = max(j0 - m, 0)
            rj1 = min(j1 + m, nx - 1)
            _gap_transform(E, R, ri0, ri1, rj0, rj1, i0, i1, mask, col, out, v, fv, z)
            _region_copy(E, cid, ri0, ri1, rj0, rj1, loc, lcoast)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                T = eager_candidate(E, R, stamp, sval, i, j, lim)
                if T < 0.0:
                    continue
                best = tile_gap[i // TILE, j // TILE]
                if best <= T:
                    tg = best
                    lb = _lower_gap(i, j, ri0, ri1, rj0, rj1, out, ny, nx)
                    best = _ring_search(E, R, i, j, T, lb, ring, complete, h, coast, mask, ri0,
                                        rj0, ri1 - ri0 + 1, rj1 - rj0 + 1, loc, lcoast, True,
                                        _sea_box(i, j, h, cid, cbox))
                    if best < tg:
                        best = tg
                if best > T:
                    E[i, j] = down32(R + best)
                    loc[i - ri0, j - rj0] = E[i, j]  # (window cells lie in the region)
                    touched[i // TILE, j // TILE] = True


@nb.njit(cache=True, inline="always")
def _lower_gap(i, j, ri0, ri1, rj0, rj1, out, ny, nx):
    """Lower bound (cells) of the gap from cell (i, j) to X: the transform's value within
    the region, and the gap to the region's edges (no cell beyond the grid's)."""
    lb = np.inf
    if ri0 > 0:
        lb = min(lb, i - ri0)
    if ri1 < ny - 1:
        lb = min(lb, ri1 - i)
    if rj0 > 0:
        lb = min(lb, j - rj0)
    if rj1 < nx - 1:
        lb = min(lb, rj1 - j)
    q = out[i - ri0, j - rj0]
    if q < _BIG:
        lb = min(lb, math.sqrt(q))
    return lb


@nb.njit(cache=True, parallel=True)
def _raise_listed(E, R, cells, lbs, T, ring, complete, h, coast, tile_gap, touched, n):
    """The searches of the cells listed by :func:`retighten_near_parallel`, in parallel
    (which cells are possible is read from ``E``)."""
    for c in nb.prange(n):
        i = cells[c, 0]
        j = cells[c, 1]
        best = _ring_search(E, R, i, j, T[c], lbs[c], ring, complete, h, coast, _NO_MASK, 0, 0,
                            0, 0, _NO_LOC, _NO_MASK, False, _sea_box(i, j, h, coast[0], coast[1]))
        tg = tile_gap[i // TILE, j // TILE]
        if best < tg:
            best = tg
        if best > T[c]:
            E[i, j] = down32(R + best)
            touched[i // TILE, j // TILE] = True  # (the same value from every thread)


@nb.njit(cache=True)
def _possible_next(E, R, i, j, ny, nx):
    """Whether an 8-neighbour of cell (i, j) may hold X (``E <= R``)."""
    for a in range(max(i - 1, 0), min(i + 2, ny)):
        for b in range(max(j - 1, 0), min(j + 2, nx)):
            if (a != i or b != j) and E[a, b] <= R:
                return True
    return False


def retighten_near_parallel(E, R, px, py, reach, x0, y0, h, tile_gap, ring, complete, slack,
                            margin, touched, stamp, sval, coast, scratch):
    """:func:`retighten_near` with the searches that cannot change one another in parallel.

    A raise changes what another search reads only through the strips
    (``kernels._strip``: a cell's bound clamped to ``[0, h]``) of the cells next to a
    possible cell, and only when that bound was below ``h``. Those cells (and the cells
    raised to the tile gap, which need no search) are raised first, in the order of
    :func:`retighten_near`, so their bounds are the same to the bit; the searches of
    every other cell read no bound another of them writes, and run in parallel after
    them, each seeing every strip already raised (a bound at least as large, but for
    the sub-box discretization of a possible cell's part, and valid either way: every
    input is a valid bound at the same time). The possible cells do not change during
    the pass, so the gap transform is computed first, once over the union of the
    windows' regions (:func:`_union_rows`; every cell outside the union counts as
    possible there), in parallel.

    ``scratch``: int32, the grid's shape, zero (the transform's values during the pass;
    zero again after it).
    """
    ny, nx = E.shape
    n = px.shape[0]
    lim = complete * h - slack
    wins = np.zeros((n, 4), np.int64)
    for k in range(n):
        wins[k] = _window(px[k], py[k], reach, x0, y0, h, ny, nx)
    regs = np.zeros((n, 4), np.int64)
    _window_regions(E, R, wins, lim, h, margin, stamp, regs)
    r0, r1, ptr, iv, want = _union_rows(regs, wins, ny)
    _union_columns(E, R, r0, r1, ptr, iv, nb.get_num_threads(), scratch)
    _union_row_pass(r0, r1, ptr, iv, want, scratch)
    try:
        cells, lbs, T, m = _sweep(E, R, wins, regs, lim, tile_gap, ring, complete, h, coast,
                                  scratch, touched, stamp, sval)
    finally:
        _union_clear(r0, r1, ptr, iv, scratch)
    _raise_listed(E, R, cells, lbs, T, ring, complete, h, coast, tile_gap, touched, m)


@nb.njit(cache=True)
def _sweep(E, R, wins, regs, lim, tile_gap, ring, complete, h, coast, gaps, touched, stamp, sval):
    """The serial part of :func:`retighten_near_parallel`: visits the windows in order,
    raises the cells whose raise others may read, lists the others' searches (with
    their lower gaps, read from the union's transform ``gaps``)."""
    ny, nx = E.shape
    total = 0
    for k in range(wins.shape[0]):
        total += max(wins[k, 1] - wins[k, 0] + 1, 0) * max(wins[k, 3] - wins[k, 2] + 1, 0)
    cells = np.empty((total, 2), np.int64)
    lbs = np.empty(total, np.float64)
    T = np.empty(total, np.float64)
    m = 0
    for k in range(wins.shape[0]):
        if regs[k, 0] < 0:
            continue  # no cell of the window to search (_window_regions)
        i0, i1, j0, j1 = wins[k, 0], wins[k, 1], wins[k, 2], wins[k, 3]
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                t = eager_candidate(E, R, stamp, sval, i, j, lim)
                if t < 0.0:
                    continue
                best = tile_gap[i // TILE, j // TILE]
                if best <= t:
                    lb = _union_gap(gaps, i, j)
                    if t >= h or not _possible_next(E, R, i, j, ny, nx):
                        # its strip is h before and after, or nobody reads it: later
                        cells[m, 0] = i
                        cells[m, 1] = j
                        lbs[m] = lb
                        T[m] = t
                        m += 1
                        continue
                    tg = best
                    best = _ring_search(E, R, i, j, t, lb, ring, complete, h, coast, _NO_MASK, 0,
                                        0, 0, 0, _NO_LOC, _NO_MASK, False,
                                        _sea_box(i, j, h, coast[0], coast[1]))
                    if best < tg:
                        best = tg
                if best > t:
                    E[i, j] = down32(R + best)
                    touched[i // TILE, j // TILE] = True
    return cells, lbs, T, m


# The parallel pass's gap transform over the union of the robots' regions. Robots along a
# barrier are a few cells apart and their regions (the window grown by up to the search
# radius) overlap many times over (3.4 M cells a step in 100 regions on the Bay of Biscay
# at 250 m, 0.3-0.6 M in their union), so the union is transformed once. Its cells are
# listed as intervals along each row; every cell of the grid outside it counts as a
# possible cell (as the edges of a window's region did): the result is the exact gap to
# the possible cells of the union or to its outside, a lower bound of the gap to X, and
# never below what each window's own region gave (its outside holds the union's).
# The transform's values live in a grid-sized int32 scratch, ``value + 1`` on the union's
# cells during the pass and 0 everywhere else (so "0" says "outside the union").


@nb.njit(cache=True, parallel=True)
def _window_regions(E, R, wins, lim, h, margin, stamp, regs):
    """Each window's region (``regs[k]``: rows and columns, inclusive): the window grown
    by :func:`_region_margin`; ``regs[k, 0] = -1`` where the window has no cell to search
    (read-only on ``E``: in parallel)."""
    ny, nx = E.shape
    for k in nb.prange(wins.shape[0]):
        regs[k, 0] = -1
        i0, i1, j0, j1 = wins[k, 0], wins[k, 1], wins[k, 2], wins[k, 3]
        if i0 > i1 or j0 > j1:
            continue
        # (65535 is no step's stamp: every live cell counts, as cells stamped by an
        # earlier robot this step are not known yet)
        tmax = _largest_bound(E, R, i0, i1, j0, j1, lim, stamp, np.uint16(65535))
        if tmax < 0.0:
            continue
        m = _region_margin(tmax, h, margin)
        regs[k, 0] = max(i0 - m, 0)
        regs[k, 1] = min(i1 + m, ny - 1)
        regs[k, 2] = max(j0 - m, 0)
        regs[k, 3] = min(j1 + m, nx - 1)


@nb.njit(cache=True)
def _union_rows(regs, wins, ny):
    """The union of the regions as intervals along its rows: ``(r0, r1, ptr, iv, want)``,
    row ``a`` (``r0 <= a <= r1``) holding intervals ``iv[ptr[a - r0]:ptr[a - r0 + 1]]``
    (columns, inclusive, sorted, apart by at least one cell), and ``want[a - r0]`` whether
    a window with a region has cells on that row (the rows whose gaps are read). Time in
    the regions' rows, not in rows times regions (a thousand robots on a large grid)."""
    n = regs.shape[0]
    r0 = ny
    r1 = -1
    for k in range(n):
        if regs[k, 0] >= 0:
            r0 = min(r0, regs[k, 0])
            r1 = max(r1, regs[k, 1])
    nr = max(r1 - r0 + 1, 0)
    # each region's column interval on each of its rows, bucketed by row (counting sort)
    cnt = np.zeros(nr + 1, np.int64)
    want = np.zeros(nr, np.uint8)
    for k in range(n):
        if regs[k, 0] >= 0:
            for a in range(regs[k, 0], regs[k, 1] + 1):
                cnt[a - r0 + 1] += 1
            for a in range(wins[k, 0], wins[k, 1] + 1):
                want[a - r0] = 1
    for a in range(nr):
        cnt[a + 1] += cnt[a]
    # the regions by first column (insertion: a hundred or a thousand, once a step), so
    # that filling the rows' buckets in that order leaves each bucket sorted
    order = np.empty(n, np.int64)
    nv = 0
    for k in range(n):
        if regs[k, 0] < 0:
            continue
        y = nv - 1
        while y >= 0 and regs[order[y], 2] > regs[k, 2]:
            order[y + 1] = order[y]
            y -= 1
        order[y + 1] = k
        nv += 1
    fill = cnt[:-1].copy()
    raw = np.empty((cnt[nr], 2), np.int64)
    for t in range(nv):
        k = order[t]
        for a in range(regs[k, 0], regs[k, 1] + 1):
            raw[fill[a - r0], 0] = regs[k, 2]
            raw[fill[a - r0], 1] = regs[k, 3]
            fill[a - r0] += 1
    # per row: merge the intervals that overlap or touch
    ptr = np.zeros(nr + 1, np.int64)
    iv = np.empty((cnt[nr], 2), np.int64)
    m = 0
    for a in range(nr):
        ptr[a] = m
        for x in range(cnt[a], cnt[a + 1]):
            if m > ptr[a] and raw[x, 0] <= iv[m - 1, 1] + 1:
                iv[m - 1, 1] = max(iv[m - 1, 1], raw[x, 1])
            else:
                iv[m, 0] = raw[x, 0]
                iv[m, 1] = raw[x, 1]
                m += 1
    ptr[nr] = m
    return r0, r1, ptr, iv[:m], want


@nb.njit(cache=True, inline="always")
def _feature(E, R, a, b, s0, s1, nx):
    """Whether cell (a, b) counts as possible for the union's transform: a possible cell
    of the union's interval ``[s0, s1]`` of row ``a``, or any cell of the grid outside it
    (``b`` next to the interval)."""
    if b < 0 or b >= nx:
        return False
    if b < s0 or b > s1:
        return True
    return E[a, b] <= R


@nb.njit(cache=True, parallel=True)
def _union_columns(E, R, r0, r1, ptr, iv, nc, out):
    """The transform's column distances over the union (:func:`_gap_transform`'s first
    half: the possible set dilated by one cell along the rows, distances along the
    columns, less one, squared), in parallel over ``nc`` stripes of columns."""
    ny, nx = E.shape
    for c in nb.prange(nc):
        lo = c * nx // nc
        hi = (c + 1) * nx // nc - 1
        for a in range(r0, r1 + 1):  # down the columns
            for t in range(ptr[a - r0], ptr[a - r0 + 1]):
                s0 = iv[t, 0]
                s1 = iv[t, 1]
                for b in range(max(s0, lo), min(s1, hi) + 1):
                    if (_feature(E, R, a, b, s0, s1, nx) or _feature(E, R, a, b - 1, s0, s1, nx)
                            or _feature(E, R, a, b + 1, s0, s1, nx)):
                        v = 0
                    elif a == 0:
                        v = _BIG
                    else:
                        u = out[a - 1, b]  # 0: outside the union, a possible cell
                        v = min(u, _BIG) if u > 0 else 1
                    out[a, b] = v + 1
        for a in range(r1, r0 - 1, -1):  # up the columns
            for t in range(ptr[a - r0], ptr[a - r0 + 1]):
                for b in range(max(iv[t, 0], lo), min(iv[t, 1], hi) + 1):
                    if a + 1 < ny:
                        u = out[a + 1, b]
                        v = min(u, _BIG) if u > 0 else 1
                        if v + 1 < out[a, b]:
                            out[a, b] = v + 1
        for a in range(r0, r1 + 1):
            for t in range(ptr[a - r0], ptr[a - r0 + 1]):
                for b in range(max(iv[t, 0], lo), min(iv[t, 1], hi) + 1):
                    v = out[a, b] - 1
                    if v < _BIG:
                        v = max(v - 1, 0)
                        out[a, b] = v * v + 1


@nb.njit(cache=True, parallel=True)
def _union_row_pass(r0, r1, ptr, iv, want, out):
    """The transform's second half along the rows that are read: the lower envelope of
    the parabolas ``(b - q)^2 + f(q)`` over each interval, in parallel over the rows. (A
    cell outside the union on the row is nearer than any beyond it, and the dilation
    along the rows has already made the interval's end cell next to it ``f = 0``.)"""
    for a in nb.prange(r0, r1 + 1):
        if not want[a - r0]:
            continue
        for t in range(ptr[a - r0], ptr[a - r0 + 1]):
            w = iv[t, 1] - iv[t, 0] + 1
            _envelope(out[a, iv[t, 0] : iv[t, 1] + 1], 1, np.empty(w, np.int64),
                      np.empty(w, np.int64), np.empty(w + 1, np.float64))


@nb.njit(cache=True, parallel=True)
def _union_clear(r0, r1, ptr, iv, out):
    """Zeros back on the union's cells (the scratch's state between passes)."""
    for a in nb.prange(r0, r1 + 1):
        for t in range(ptr[a - r0], ptr[a - r0 + 1]):
            for b in range(iv[t, 0], iv[t, 1] + 1):
                out[a, b] = 0


@nb.njit(cache=True, inline="always")
def _union_gap(out, i, j):
    """Lower bound (cells) of the gap from cell (i, j), a cell of the union, to X."""
    q = out[i, j] - 1
    return math.sqrt(q) if q < _BIG else np.inf
