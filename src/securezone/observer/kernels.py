"""Numba kernels of the guaranteed observer (see :mod:`securezone.observer.bound`).

Two float32 fields are stored "lazily" against the cumulative reach
``R_k = sum_j vbar * (t_j - t_{j-1})`` (float64):

- ``E``: ``T = E - R`` is a lower bound of the distance from a cell (closed square)
  to the possible set X; ``T <= 0`` means the cell may hold an intruder. The
  dilation ``T <- T - vbar dt`` of eq. (2) is then free: ``E`` does not change.
- ``F``: ``U = max(F - R, -Kp)`` is an upper bound of the signed distance from the
  cell centre to X (negative inside X), clamped at ``-Kp``. It is stored as
  ``G = F + Kp``, so that the initial ``F = -Kp`` is 0: a grid allocated as zeros
  already holds X(t0) = O where the world is sea, and untouched memory stays untouched.
- ``left``: per cell, 0 while the cell's sea part is known wholly inside X (the
  initial state), 1 once a disk has touched it (see :func:`outer_cut`).

Values written to ``E`` are rounded down and values written to ``F`` rounded up,
so that float32 storage stays on the safe side.

Why one module of over 600 lines: the numba kernels of the observer share the field
encoding (``E = T + R`` in float32 rounded down, the clamp levels, tiles and blocks) and
the part-of-cell distance they all call; each kernel is one step of eq. (2) named above.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from ..world.grid import COAST_SUB

TILE = 64
BLOCK = 4  # cells per side of the blocks that the re-tightening search skips whole
INF32 = np.float32(np.inf)
#: Cells per side of the blocks whose "deep" flags :func:`outer_relax` keeps (8 x 8 blocks
#: of a tile: one uint64 per tile, bit ``8 * bi + bj``).
DEEP_BLOCK = 8
_U0 = np.uint64(0)
_U1 = np.uint64(1)
_BYTE = np.uint64(0xFF)


@nb.njit(cache=True, inline="always")
def down32(v):
    f = np.float32(v)
    if f > v:
        f = np.nextafter(f, np.float32(-np.inf))
    return f


@nb.njit(cache=True, inline="always")
def up32(v):
    f = np.float32(v)
    if f < v:
        f = np.nextafter(f, np.float32(np.inf))
    return f


@nb.njit(cache=True, inline="always")
def _f(G, Kp, i, j, h):
    """``F`` of cell (i, j) from its stored ``G = F + Kp`` (``+inf`` stays ``+inf``)."""
    g = G[i, j]
    if g == INF32:
        return np.inf
    return np.float64(g) - kp_of(Kp[i, j], h)


@nb.njit(cache=True, inline="always")
def kp_of(level, h):
    """The clamp ``Kp`` (metres) of a level of :func:`clamp_field`: 0, h/2, 3h/2, 5h/2."""
    return (np.float64(level) - 0.5) * h if level > 0 else 0.0


def gap_offsets(max_cells: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Offsets ``(di, dj)`` sorted by the gap between two cells at that offset.

    The gap (in cells) between squares at offset ``(di, dj)`` is
    ``sqrt(max(|di|-1, 0)^2 + max(|dj|-1, 0)^2)``. The table holds every offset
    whose gap is at most the returned ``complete`` value, so a search that finds
    nothing in it proves the gap exceeds ``complete``.
    """
    m = int(max_cells)
    di, dj = np.mgrid[-m : m + 1, -m : m + 1]
    di = di.ravel()
    dj = dj.ravel()
    g = np.sqrt(np.maximum(np.abs(di) - 1, 0) ** 2 + np.maximum(np.abs(dj) - 1, 0) ** 2)
    complete = float(m - 1)
    keep = g <= complete
    order = np.argsort(g[keep], kind="stable")
    return (
        di[keep][order].astype(np.int32),
        dj[keep][order].astype(np.int32),
        g[keep][order].astype(np.float64),
        complete,
    )


# --- inner bound -------------------------------------------------------------------
@nb.njit(cache=True, inline="always")
def _window(ax, ay, reach, x0, y0, h, ny, nx):
    """Rows and columns (inclusive) of the cells within ``reach`` of ``(ax, ay)``'s box."""
    j0 = max(int(math.floor((ax - reach - x0) / h)), 0)
    j1 = min(int(math.floor((ax + reach - x0) / h)), nx - 1)
    i0 = max(int(math.floor((ay - reach - y0) / h)), 0)
    i1 = min(int(math.floor((ay + reach - y0) / h)), ny - 1)
    return i0, i1, j0, j1


@nb.njit(cache=True, inline="always")
def _far(xl, yb, h, ax, ay):
    dx = max(abs(xl - ax), abs(xl + h - ax))
    dy = max(abs(yb - ay), abs(yb + h - ay))
    return math.sqrt(dx * dx + dy * dy)


@nb.njit(cache=True, inline="always")
def _near(xl, yb, h, ax, ay):
    dx = max(xl - ax, 0.0, ax - xl - h)
    dy = max(yb - ay, 0.0, ay - yb - h)
    return math.sqrt(dx * dx + dy * dy)


SUB = 4  # sub-squares per side for the union-of-disks test
CSUB = COAST_SUB  # sub-squares per side of a coastal cell (grid.CoastCells.sub)
FAR = 8  # cells: beyond, the lazy re-tightening reuses the row's previous bound



@nb.njit(cache=True, inline="always")
def _far_box(xa, xb, ya, yb, ax, ay):
    dx = max(abs(xa - ax), abs(xb - ax))
    dy = max(abs(ya - ay), abs(yb - ay))
    return math.sqrt(dx * dx + dy * dy)


@nb.njit(cache=True, inline="always")
def _near_box(xa, xb, ya, yb, ax, ay):
    dx = max(xa - ax, 0.0, ax - xb)
    dy = max(ya - ay, 0.0, ay - yb)
    return math.sqrt(dx * dx + dy * dy)


@nb.njit(cache=True, inline="always")
def _disk_bound_box(xa, xb, ya, yb, radius, px, py, order, bstart, bend, qa, qb, ra, rb):
    """For the box ``[xa, xb] x [ya, yb]`` and the robots in buckets ``qa..qb x ra..rb``:
    the best single-disk bound ``max_i (radius - farthest corner)`` and the number of
    disks touching the box."""
    b = -np.inf
    ntouch = 0
    for q in range(qa, qb + 1):
        for rr in range(ra, rb + 1):
            for m in range(bstart[q, rr], bend[q, rr]):
                o = order[m]
                bb = radius - _far_box(xa, xb, ya, yb, px[o], py[o])
                if bb > b:
                    b = bb
                if _near_box(xa, xb, ya, yb, px[o], py[o]) <= radius:
                    ntouch += 1
    return b, ntouch


@nb.njit(cache=True, inline="always")
def _disk_bound(xl, yb, size, radius, px, py, order, bstart, bend, qa, qb, ra, rb):
    """:func:`_disk_bound_box` for the square ``[xl, xl+size] x [yb, yb+size]``."""
    return _disk_bound_box(xl, xl + size, yb, yb + size, radius, px, py, order, bstart, bend,
                           qa, qb, ra, rb)


@nb.njit(cache=True, inline="always")
def _hull_bound(hull, nh, x0, y0, radius, px, py, order, bstart, bend, qa, qb, ra, rb):
    """Best single-disk bound ``max_i (radius - farthest point of the hull)`` for a
    coastal cell's sea part (the farthest point of a convex polygon is a vertex)."""
    b = -np.inf
    for q in range(qa, qb + 1):
        for rr in range(ra, rb + 1):
            for m in range(bstart[q, rr], bend[q, rr]):
                o = order[m]
                ax = px[o] - x0
                ay = py[o] - y0
                far = 0.0
                for v in range(nh):
                    dx = hull[v, 0] - ax
                    dy = hull[v, 1] - ay
                    dd = dx * dx + dy * dy
                    if dd > far:
                        far = dd
                bb = radius - math.sqrt(far)
                if bb > b:
                    b = bb
    return b


@nb.njit(cache=True)
def _coastal_seen(coast, c, x0, y0, h, radius, px, py, order, bstart, bend, qa, qb, ra, rb):
    """Lower bound of the distance from a coastal cell's sea part (row ``c`` of the
    coast tables) to the complement of the union of the disks (0 or less: unknown).

    One disk holding the whole hull gives ``radius - farthest hull vertex``; else the
    cell's sub-squares that may meet O, each clipped to the sea part's bounding box,
    must each lie in one disk (sub-squares on land need nothing)."""
    bbox = coast[1]
    hull = coast[2]
    nhull = coast[3]
    sub = coast[4]
    bx0 = bbox[c, 0]
    by0 = bbox[c, 1]
    bx1 = bbox[c, 2]
    by1 = bbox[c, 3]
    b = _hull_bound(hull[c], nhull[c], x0, y0, radius, px, py, order, bstart, bend, qa, qb, ra, rb)
    if b > 0.0:
        return b
    _, ntouch = _disk_bound_box(x0 + bx0, x0 + bx1, y0 + by0, y0 + by1, radius, px, py, order,
                                bstart, bend, qa, qb, ra, rb)
    if ntouch < 2:
        return b
    mask = sub[c]
    s = h / CSUB
    # the cell's own origin, from its bbox (the bbox lies inside the cell)
    cx = math.floor(bx0 / h + 1e-9) * h
    cy = math.floor(by0 / h + 1e-9) * h
    b = np.inf
    one = np.uint64(1)
    for a in range(CSUB):
        for q in range(CSUB):
            if not (mask >> np.uint64(a * CSUB + q)) & one:
                continue
            xa = max(cx + q * s, bx0)
            xb = min(cx + (q + 1) * s, bx1)
            ya = max(cy + a * s, by0)
            yb = min(cy + (a + 1) * s, by1)
            if xa > xb or ya > yb:
                continue
            bs, _ = _disk_bound_box(x0 + xa, x0 + xb, y0 + ya, y0 + yb, radius, px, py, order,
                                    bstart, bend, qa, qb, ra, rb)
            if bs < b:
                b = bs
            if b <= 0.0:
                return b
    return b


@nb.njit(cache=True)
def seen_raise(
    E,
    R,
    px,
    py,
    radius,
    x0,
    y0,
    h,
    touched,
    cap_src_i,
    cap_src_j,
    order,
    bstart,
    bend,
    bsize,
    bx0,
    by0,
    stamp,
    sval,
    coast,
):
    """Raise ``T`` in every cell wholly inside the union of the disks.

    The bound is a lower bound of the distance from the cell to the complement of
    the union: ``max_i (radius - farthest corner to a_i)`` when one disk holds the
    cell; otherwise the cell is split into ``SUB x SUB`` squares, each of which must
    lie in one disk, and the bound is the smallest of their own bounds (a barrier
    of overlapping disks is thicker between two robots than either disk says).
    Robots are bucketed (``order``, ``bstart``, ``bend`` over a grid of buckets of
    side ``bsize`` with origin ``bx0, by0``) so each cell looks at its neighbours
    only; ``stamp`` marks the cells already done at this step.

    ``cap_src_*`` list cells holding points that are in X whatever is seen (an
    open boundary): the raise is capped by the gap to them. A coastal cell is judged
    on its part in O (``coast``, see :class:`securezone.world.grid.CoastCells`).

    One numba kernel: the disks' raise per cell keeps its per-cell state in
    registers.
    """
    cid = coast[0]
    ny, nx = E.shape
    ncap = cap_src_i.shape[0]
    nby, nbx = bstart.shape
    sub = h / SUB
    for k in range(px.shape[0]):
        ax = px[k]
        ay = py[k]
        i0, i1, j0, j1 = _window(ax, ay, radius, x0, y0, h, ny, nx)
        for i in range(i0, i1 + 1):
            yb = y0 + i * h
            for j in range(j0, j1 + 1):
                if stamp[i, j] == sval:
                    continue
                xl = x0 + j * h
                if _near(xl, yb, h, ax, ay) > radius:
                    continue
                stamp[i, j] = sval
                e = E[i, j]
                if e == INF32:
                    continue
                # neighbouring robots
                qa = max(int(math.floor((yb - radius - by0) / bsize)), 0)
                qb = min(int(math.floor((yb + h + radius - by0) / bsize)), nby - 1)
                ra = max(int(math.floor((xl - radius - bx0) / bsize)), 0)
                rb = min(int(math.floor((xl + h + radius - bx0) / bsize)), nbx - 1)
                c = cid[i, j]
                if c > 0:
                    b = _coastal_seen(coast, c - 1, x0, y0, h, radius, px, py, order, bstart, bend,
                                      qa, qb, ra, rb)
                    if b <= 0.0:
                        continue
                    ntouch = 0
                else:
                    b, ntouch = _disk_bound(xl, yb, h, radius, px, py, order, bstart, bend, qa, qb,
                                            ra, rb)
                if b <= 0.0:
                    if ntouch < 2:
                        continue
                    b = np.inf
                    for si in range(SUB):
                        for sj in range(SUB):
                            bs, _ = _disk_bound(
                                xl + sj * sub,
                                yb + si * sub,
                                sub,
                                radius,
                                px,
                                py,
                                order,
                                bstart,
                                bend,
                                qa,
                                qb,
                                ra,
                                rb,
                            )
                            if bs < b:
                                b = bs
                            if b <= 0.0:
                                break
                        if b <= 0.0:
                            break
                    if b <= 0.0:
                        continue
                if ncap > 0:
                    for c in range(ncap):
                        gi = max(abs(cap_src_i[c] - i) - 1, 0)
                        gj = max(abs(cap_src_j[c] - j) - 1, 0)
                        g = h * math.sqrt(gi * gi + gj * gj)
                        if g < b:
                            b = g
                    if b <= 0.0:
                        continue
                v = down32(R + b)
                if v > e:
                    E[i, j] = v
                    touched[i // TILE, j // TILE] = True


@nb.njit(cache=True)
def apply_sources(E, R, src_i, src_j, touched, bmin):
    """Cells that surely hold possible intruders (open boundary): ``T <- 0`` (the one
    place ``E`` goes down, so the block minima follow at once)."""
    for c in range(src_i.shape[0]):
        i = src_i[c]
        j = src_j[c]
        if E[i, j] != INF32 and E[i, j] > R:
            E[i, j] = down32(R)
            touched[i // TILE, j // TILE] = True
            b = bmin[i // BLOCK, j // BLOCK]
            if E[i, j] < b:
                bmin[i // BLOCK, j // BLOCK] = E[i, j]


@nb.njit(cache=True, inline="always")
def _strip(E, R, ii, jj, h):
    """Width of the strip of a neighbouring cell's square known free of X: the
    cell's own bound ``T`` clamped to ``[0, h]`` (0 outside the grid or O: a cell
    that holds no point of O says nothing about how near X comes to it). For a
    coastal neighbour ``T`` bounds the distance from its sea part only, so the strip
    holds where the shared edge is sea (:func:`_coastal_part_dist`)."""
    ny, nx = E.shape
    if ii < 0 or jj < 0 or ii >= ny or jj >= nx:
        return 0.0
    return _strip_of(E[ii, jj], R, h)


@nb.njit(cache=True, inline="always")
def _strip_of(e, R, h):
    """The strip of a cell whose field value is ``e``: its bound ``e - R`` clamped to
    ``[0, h]``, 0 for a cell outside O (``INF32``)."""
    if e == INF32:
        return 0.0
    t = e - R
    if t <= 0.0:
        return 0.0
    return min(t, h)


@nb.njit(cache=True, inline="always")
def _part_dist(E, R, i, j, ii, jj, h, cap, floor, coast):
    """Lower bound of the distance from square (i, j) to the part of square (ii, jj)
    that may hold X.

    Each neighbour m of (ii, jj) has ``dist(m, X) >= T(m)``: an edge neighbour
    frees the strip of width ``T(m)`` along the shared edge, a corner neighbour the
    quarter disk of radius ``T(m)`` around the shared corner. X within (ii, jj)
    lies in the box left by the four strips (empty box: no X at all), minus the
    quarter disks (applied on ``SUB x SUB`` sub-boxes). This keeps the sub-cell
    position of the front that whole-cell gaps lose at every generation behind a
    barrier. Stops early at ``cap`` (no nearer than a part already found) and at
    ``floor`` (a distance the caller's bound already reaches). Coastal cells, both
    the one holding X and the one measured, are reduced to the bounding box of their
    part in O (intruders stay in O).
    """
    cx0, cy0, cx1, cy1 = _sea_box(i, j, h, coast[0], coast[1])
    aw = _strip(E, R, ii, jj - 1, h)
    ae = _strip(E, R, ii, jj + 1, h)
    as_ = _strip(E, R, ii - 1, jj, h)
    an = _strip(E, R, ii + 1, jj, h)
    c = coast[0][ii, jj]
    if c > 0:
        return _coastal_part_dist(E, R, ii, jj, h, coast, c - 1, aw, ae, as_, an,
                                  cx0, cy0, cx1, cy1, cap)
    d0 = _box_dist(ii, jj, h, aw, ae, as_, an, cx0, cy0, cx1, cy1)
    if d0 >= cap:
        return d0  # no nearer than the best already found: refining cannot matter
    return _corner_dist(ii, jj, h, aw, ae, as_, an, _strip(E, R, ii - 1, jj - 1, h),
                        _strip(E, R, ii - 1, jj + 1, h), _strip(E, R, ii + 1, jj - 1, h),
                        _strip(E, R, ii + 1, jj + 1, h), cx0, cy0, cx1, cy1, d0, floor)


@nb.njit(cache=True)
def _sea_box(i, j, h, cid, cbox):
    """The box ``(x0, y0, x1, y1)`` that holds square (i, j)'s part in O (the square
    itself, or a coastal cell's bounding box; ``cid, cbox``: the first two coast
    tables, :class:`securezone.world.grid.CoastCells`)."""
    c = cid[i, j]
    if c > 0:
        return cbox[c - 1, 0], cbox[c - 1, 1], cbox[c - 1, 2], cbox[c - 1, 3]
    return j * h, i * h, j * h + h, i * h + h


@nb.njit(cache=True)
def _box_dist(ii, jj, h, aw, ae, as_, an, cx0, cy0, cx1, cy1):
    """Distance from the box ``[cx0, cx1] x [cy0, cy1]`` to the box that the four edge
    strips leave of square (ii, jj) (``inf``: they cover it)."""
    bx0 = jj * h + aw
    bx1 = (jj + 1) * h - ae
    by0 = ii * h + as_
    by1 = (ii + 1) * h - an
    if bx0 > bx1 or by0 > by1:
        return np.inf
    dx = max(bx0 - cx1, cx0 - bx1, 0.0)
    dy = max(by0 - cy1, cy0 - by1, 0.0)
    return math.sqrt(dx * dx + dy * dy)


@nb.njit(cache=True)
def _corner_dist(ii, jj, h, aw, ae, as_, an, rsw, rse, rnw, rne, cx0, cy0, cx1, cy1, d0, floor):
    """:func:`_box_dist` (``d0``) refined by the corner neighbours' quarter disks (radii
    ``rsw, rse, rnw, rne``) on ``SUB x SUB`` sub-boxes of the strips' box."""
    if rsw == 0.0 and rse == 0.0 and rnw == 0.0 and rne == 0.0:
        return d0
    bx0 = jj * h + aw
    bx1 = (jj + 1) * h - ae
    by0 = ii * h + as_
    by1 = (ii + 1) * h - an
    rsw *= rsw
    rse *= rse
    rnw *= rnw
    rne *= rne
    xw = jj * h
    xe = xw + h
    ys = ii * h
    yn = ys + h
    sx = (bx1 - bx0) / SUB
    sy = (by1 - by0) / SUB
    floor2 = floor * floor if floor > 0.0 else 0.0
    best = np.inf
    for a in range(SUB):
        y0 = by0 + a * sy
        y1 = y0 + sy
        ey = max(y0 - cy1, cy0 - y1, 0.0)
        fs = (y1 - ys) * (y1 - ys)
        fn = (yn - y0) * (yn - y0)
        for b in range(SUB):
            x0 = bx0 + b * sx
            x1 = x0 + sx
            ex = max(x0 - cx1, cx0 - x1, 0.0)
            dd = ex * ex + ey * ey
            if dd >= best:
                continue
            # a sub-box wholly within a corner neighbour's quarter disk holds no X
            fw = (x1 - xw) * (x1 - xw)
            fe = (xe - x0) * (xe - x0)
            if fw + fs < rsw or fe + fs < rse or fw + fn < rnw or fe + fn < rne:
                continue
            best = dd
            if dd <= floor2:
                return math.sqrt(dd)
    return math.sqrt(best)


@nb.njit(cache=True)
def _coastal_part_dist(E, R, ii, jj, h, coast, c, aw, ae, as_, an, cx0, cy0, cx1, cy1, cap):
    """:func:`_part_dist` for a coastal cell (row ``c`` of the coast tables) that may
    hold X, from the box ``[cx0, cx1] x [cy0, cy1]``.

    X lies in the sub-squares that meet O, within the sea part's bounding box. A
    neighbour's strip (width ``aw`` ...) frees a piece only where its projection on the
    shared edge is sea, and a corner neighbour's quarter disk only when the corner is
    sea: a freed point is then within the neighbour's bound of a point of the
    neighbour's sea part (the edge belongs to both cells). A piece whose extent along
    the edge passes the sea interval by at most ``tol`` is freed by a strip ``tol``
    narrower (its points are within ``tol`` more of that interval's end).
    """
    _, cbox, _, _, sub, edges, corners = coast
    mask = sub[c]
    kb = corners[c]
    tol = 4e-7 * h
    wv0 = edges[c, 0, 0] - tol
    wv1 = edges[c, 0, 1] + tol
    ev0 = edges[c, 1, 0] - tol
    ev1 = edges[c, 1, 1] + tol
    sv0 = edges[c, 2, 0] - tol
    sv1 = edges[c, 2, 1] + tol
    nv0 = edges[c, 3, 0] - tol
    nv1 = edges[c, 3, 1] + tol
    aw = max(aw - tol, 0.0)
    ae = max(ae - tol, 0.0)
    as_ = max(as_ - tol, 0.0)
    an = max(an - tol, 0.0)
    qx0 = cbox[c, 0]
    qy0 = cbox[c, 1]
    qx1 = cbox[c, 2]
    qy1 = cbox[c, 3]
    ex = max(qx0 - cx1, cx0 - qx1, 0.0)
    ey = max(qy0 - cy1, cy0 - qy1, 0.0)
    d0 = math.sqrt(ex * ex + ey * ey)
    if d0 >= cap:
        return d0  # no nearer than the best already found: refining cannot matter
    xw = jj * h
    xe = xw + h
    ys = ii * h
    yn = ys + h
    rsw = max(_strip(E, R, ii - 1, jj - 1, h) - tol, 0.0) if kb & 1 else 0.0
    rse = max(_strip(E, R, ii - 1, jj + 1, h) - tol, 0.0) if kb & 2 else 0.0
    rnw = max(_strip(E, R, ii + 1, jj - 1, h) - tol, 0.0) if kb & 4 else 0.0
    rne = max(_strip(E, R, ii + 1, jj + 1, h) - tol, 0.0) if kb & 8 else 0.0
    rsw *= rsw
    rse *= rse
    rnw *= rnw
    rne *= rne
    s = h / CSUB
    best = np.inf
    one = np.uint64(1)
    for a in range(CSUB):
        for b in range(CSUB):
            if not (mask >> np.uint64(a * CSUB + b)) & one:
                continue
            x0 = max(xw + b * s, qx0)
            x1 = min(xw + (b + 1) * s, qx1)
            y0 = max(ys + a * s, qy0)
            y1 = min(ys + (a + 1) * s, qy1)
            if x0 > x1 or y0 > y1:
                continue
            # strips, where the piece faces sea on the shared edge (y- then x-extent)
            ya = y0
            yb = y1
            if wv0 <= ya and yb <= wv1:
                x0 = max(x0, xw + aw)
            if ev0 <= ya and yb <= ev1:
                x1 = min(x1, xe - ae)
            if sv0 <= x0 and x1 <= sv1:
                y0 = max(y0, ys + as_)
            if nv0 <= x0 and x1 <= nv1:
                y1 = min(y1, yn - an)
            if x0 > x1 or y0 > y1:
                continue
            ex = max(x0 - cx1, cx0 - x1, 0.0)
            ey = max(y0 - cy1, cy0 - y1, 0.0)
            dd = ex * ex + ey * ey
            if dd >= best:
                continue
            fw = (x1 - xw) * (x1 - xw)
            fe = (xe - x0) * (xe - x0)
            fs = (y1 - ys) * (y1 - ys)
            fn = (yn - y0) * (yn - y0)
            if fw + fs < rsw or fe + fs < rse or fw + fn < rnw or fe + fn < rne:
                continue
            best = dd
    return math.sqrt(best)


def block_offsets(max_blocks: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Block offsets ``(dbi, dbj)`` in ``[-m, m]^2`` sorted by a lower bound of the gap
    (cells) between any two cells of blocks at that offset; ``complete`` (cells): a
    search that finds nothing in them proves the gap is at least that."""
    m = int(max_blocks)
    bi, bj = np.mgrid[-m : m + 1, -m : m + 1]
    bi = bi.ravel()
    bj = bj.ravel()
    lb = BLOCK * np.sqrt(np.maximum(np.abs(bi) - 1, 0) ** 2 + np.maximum(np.abs(bj) - 1, 0) ** 2)
    order = np.argsort(lb, kind="stable")
    return (
        bi[order].astype(np.int32),
        bj[order].astype(np.int32),
        lb[order].astype(np.float64),
        float(BLOCK * m),
    )


@nb.njit(cache=True, inline="always")
def _tile_block_min(E, ti, tj, bmin):
    """The smallest ``E`` of each ``BLOCK x BLOCK`` block of tile (ti, tj)."""
    ny, nx = E.shape
    nb_ = TILE // BLOCK
    for a in range(nb_):
        bi = ti * nb_ + a
        if bi * BLOCK >= ny:
            break
        for b in range(nb_):
            bj = tj * nb_ + b
            if bj * BLOCK >= nx:
                break
            bmin[bi, bj] = _block_min(E, bi, bj)


@nb.njit(cache=True, inline="always")
def _block_min(E, bi, bj):
    """The smallest ``E`` of block (bi, bj)."""
    ny, nx = E.shape
    lo = INF32
    for i in range(bi * BLOCK, min((bi + 1) * BLOCK, ny)):
        for j in range(bj * BLOCK, min((bj + 1) * BLOCK, nx)):
            if E[i, j] < lo:
                lo = E[i, j]
    return lo


class SearchTables(NamedTuple):
    """What the re-tightening search reads besides the field (one argument, not nine).

    ``di, dj, g``: cell offsets in order of gap (cells), up to ``near`` cells; ``bmin``:
    the smallest ``E`` per block of ``BLOCK x BLOCK`` cells; ``bdi, bdj, blb``: block
    offsets in order of their lower-bound gap (cells); ``complete``: the search radius
    (cells) beyond which the tile-level gap is used.
    """

    di: np.ndarray
    dj: np.ndarray
    g: np.ndarray
    near: float
    bmin: np.ndarray
    bdi: np.ndarray
    bdj: np.ndarray
    blb: np.ndarray
    complete: float


@nb.njit(cache=True, inline="always")
def _block_search(E, R, i, j, T, tg, tables, h, coast):
    """Lower bound of the distance from cell (i, j) to X: the cells with ``E <= R`` may
    hold X, each only in the part its neighbours leave (:func:`_part_dist`). Searched
    block by block in order of gap, up to ``complete`` cells; blocks whose smallest
    ``E`` exceeds ``R`` hold no such cell and are skipped whole (``bmin`` may be stale
    low, as ``E`` only grows between its updates: safe). At least ``tg`` (the
    tile-level gap); stops as soon as ``T`` holds (``tables``: :class:`SearchTables`)."""
    bmin, bdi, bdj, blb, complete = tables.bmin, tables.bdi, tables.bdj, tables.blb, tables.complete
    ny, nx = E.shape
    nby, nbx = bmin.shape
    best = tg
    if best <= T:
        best = complete * h
        bi0 = i // BLOCK
        bj0 = j // BLOCK
        for o in range(bdi.shape[0]):
            if blb[o] * h >= best:
                break
            bi = bi0 + bdi[o]
            bj = bj0 + bdj[o]
            if bi < 0 or bj < 0 or bi >= nby or bj >= nbx:
                continue
            if bmin[bi, bj] > R:
                continue
            # the gap from cell (i, j) to the block's nearest cell (blb is block to
            # block, up to 7 cells short a side): a block no nearer than ``best``
            # holds no cell that the per-cell test below would let through
            ri = max(bi * BLOCK - i, i - (bi * BLOCK + BLOCK - 1), 0)
            rj = max(bj * BLOCK - j, j - (bj * BLOCK + BLOCK - 1), 0)
            gbi = max(ri - 1, 0)
            gbj = max(rj - 1, 0)
            if h * math.sqrt(gbi * gbi + gbj * gbj) >= best:
                continue
            for ii in range(bi * BLOCK, min((bi + 1) * BLOCK, ny)):
                gi = max(abs(ii - i) - 1, 0)
                for jj in range(bj * BLOCK, min((bj + 1) * BLOCK, nx)):
                    if E[ii, jj] > R:
                        continue
                    gj = max(abs(jj - j) - 1, 0)
                    if h * math.sqrt(gi * gi + gj * gj) >= best:
                        continue
                    d = _part_dist(E, R, i, j, ii, jj, h, best, T, coast)
                    if d < best:
                        best = d
                        if best <= T:
                            return best  # the bound already holds: no raise
        if best < tg:
            best = tg
    return best


@nb.njit(cache=True, inline="always")
def _search(E, R, i, j, T, tg, tables, h, coast):
    """Lower bound of the distance from cell (i, j) to X (see :func:`_block_search`):
    cell by cell in order of gap up to ``near`` cells (the offsets ``di, dj, g`` of
    ``tables``), and block by block beyond when nothing nearer may hold X."""
    di, dj, g, near, bmin = tables.di, tables.dj, tables.g, tables.near, tables.bmin
    ny, nx = E.shape
    best = tg
    if best <= T:
        best = near * h
        # Start the cell-by-cell scan at the gap of the nearest block that may hold X
        # (bmin is never above the truth): every offset before it is a cell
        # with E > R, which the scan would only read and pass over. No such block
        # within reach of the offsets: skip the scan, the block search below gives the
        # same minimum at one bmin read per block.
        m = int(near) + 1  # the offsets reach |di|, |dj| <= near + 1 (gap_offsets)
        lbx = np.inf
        for bi in range(max(i - m, 0) // BLOCK, min(i + m, ny - 1) // BLOCK + 1):
            ri = max(bi * BLOCK - i, i - (bi * BLOCK + BLOCK - 1), 0)
            gi = max(ri - 1, 0)
            for bj in range(max(j - m, 0) // BLOCK, min(j + m, nx - 1) // BLOCK + 1):
                if bmin[bi, bj] <= R:
                    rj = max(bj * BLOCK - j, j - (bj * BLOCK + BLOCK - 1), 0)
                    gj = max(rj - 1, 0)
                    gb = math.sqrt(gi * gi + gj * gj)
                    if gb < lbx:
                        lbx = gb
        o0 = di.shape[0]
        if lbx < np.inf:
            o0 = np.searchsorted(g, lbx * (1.0 - 1e-12))  # first offset at that gap
        for o in range(o0, di.shape[0]):
            if g[o] * h >= best:
                break
            ii = i + di[o]
            jj = j + dj[o]
            if ii < 0 or jj < 0 or ii >= ny or jj >= nx:
                continue
            if E[ii, jj] <= R:
                d = _part_dist(E, R, i, j, ii, jj, h, best, T, coast)
                if d < best:
                    best = d
                    if best <= T:
                        return best  # the bound already holds: no raise
        if best >= near * h:
            best = _block_search(E, R, i, j, T, 0.0, tables, h, coast)
        if best < tg:
            best = tg
    return best


@nb.njit(cache=True, inline="always")
def eager_candidate(E, R, stamp, sval, i, j, lim):
    """The bound ``T`` of cell (i, j) if the eager pass must search it now, else -1: each
    cell once per step (stamped ``sval``), only live cells (``E > R``, in O) whose bound
    is still below ``lim`` (the search radius minus a slack)."""
    if stamp[i, j] == sval:
        return -1.0
    stamp[i, j] = sval
    e = E[i, j]
    if not (e > R) or e == INF32:
        return -1.0
    T = e - R
    if T >= lim:
        return -1.0
    return T


@nb.njit(cache=True)
def retighten_near(E, R, px, py, reach, x0, y0, h, tile_gap, tables, slack, touched, stamp, sval,
                   coast):
    """Eager step 3 around the robots: every live cell within ``reach`` of a robot is
    raised to its gap to X (the cells with ``T <= 0``).

    Raising cells while the front of X near them is still exact is what keeps the
    pessimism from piling up behind a moving barrier: a cell's bound is then the
    largest of the gaps seen at every past step, minus the reach since.
    Cells already within ``slack`` of the search radius are skipped.
    """
    ny, nx = E.shape
    lim = tables.complete * h - slack
    for k in range(px.shape[0]):
        ax = px[k]
        ay = py[k]
        i0, i1, j0, j1 = _window(ax, ay, reach, x0, y0, h, ny, nx)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                T = eager_candidate(E, R, stamp, sval, i, j, lim)
                if T < 0.0:
                    continue
                tg = tile_gap[i // TILE, j // TILE]
                best = _search(E, R, i, j, T, tg, tables, h, coast)
                if best > T:
                    E[i, j] = down32(R + best)
                    touched[i // TILE, j // TILE] = True


@nb.njit(cache=True)
def radius_blocks(complete: float) -> int:
    """Blocks (of ``BLOCK`` cells) that a re-tightening search radius of ``complete`` cells
    spans. :func:`retighten` skips a search where a block's squared gap is at least this
    squared, and ``eager.block_gaps_near`` is exact below it: one definition for both (a
    threshold above the gaps' cap would skip searches that find X)."""
    return int(math.ceil(complete / BLOCK))


@nb.njit(cache=True, parallel=True)
def retighten(E, R, r, tiles_i, tiles_j, tile_gap, block_gap, tables, h, coast, stats):
    """Raise the cells this step would bring into X (``0 < T <= r``) to their distance
    to X (see :func:`_search`; ``bmin`` must be current on the tiles around these),
    and at least the gap between their tile and the
    nearest tile holding such a cell (``tile_gap``, metres).

    The blocks whose smallest bound is above ``R + r`` hold no such cell and are passed
    over, and the pass keeps the statistics of its tiles as :func:`tile_stats_inner`
    would find them: ``bmin`` of the blocks it raised is recomputed, and ``stats =
    (fell, lo, hi)`` (per tile, written for the listed tiles) says whether a cell of the
    tile falls into X at this step's dilation (``E <= R + r``, where it was ``> R``),
    the tile's smallest ``E`` (over its blocks) and its largest raise. A tile where no
    cell fell keeps its secure area (the same cells are above ``R + r`` as were above
    ``R``), so only the tiles where one fell need counting again: far behind a sweep,
    where the whole secure zone comes due every few steps, that was most of a step's
    bookkeeping.

    ``block_gap``: the squared gap (blocks) from each block to the nearest block that
    may hold X (:func:`securezone.observer.eager.block_gaps`, or
    :func:`~securezone.observer.eager.block_gaps_near` capped at :func:`radius_blocks`);
    a cell whose block is at least the search radius from every such block takes what
    the search would find (the radius) without searching: the secure zone far behind a
    front, where nearly every search of a long mission would otherwise end empty.

    Far from X (a bound of ``FAR`` cells or more) a cell takes the bound of the cell
    before it in the row minus ``h`` (every point of a cell is within ``h`` of its
    neighbour) instead of searching: the wake of a sweep is re-tightened a row-run at a
    time, and the search near X, where a cell's value matters, is unchanged.

    Rows of tiles are searched in parallel, one colour at a time (:func:`tile_schedule`):
    no search reads a bound that another raises meanwhile, so the result does not
    depend on the threads (with tiles side by side, a raise next to X changed the part
    of a possible cell that a search in the next tile read, at random).
    """
    far = FAR * h
    reach = tables.complete * h
    # squared gap (blocks) from which no block within the search radius may hold X
    far_blocks = radius_blocks(tables.complete) ** 2
    # (a search reads offsets up to complete + 1 cells away, and their neighbours)
    order, rows, colours = tile_schedule(tiles_i, int(math.ceil(tables.complete)) + 2)
    for k in range(colours.shape[0] - 1):
        for q in nb.prange(colours[k], colours[k + 1]):
            for o in range(rows[q], rows[q + 1]):
                ti = tiles_i[order[o]]
                tj = tiles_j[order[o]]
                fell, lo, hi = _retighten_tile(E, R, r, ti, tj, tile_gap[ti, tj], block_gap, tables,
                                               h, coast, far, reach, far_blocks)
                stats[0][ti, tj] = fell
                stats[1][ti, tj] = lo
                stats[2][ti, tj] = hi


@nb.njit(cache=True)
def tile_schedule(tiles_i, reach_cells: int):
    """The order in which a kernel that reads ``reach_cells`` around the cells it writes
    runs the tiles listed by row ``tiles_i``, its result the same on any number of threads.

    The rows of tiles are coloured (row ``ti`` has colour ``ti % c``) so that two rows of
    one colour are more than ``reach_cells`` apart; the kernel runs one colour at a time,
    its rows in parallel, each row's tiles in the listed order on one thread, so nothing
    it reads is written meanwhile. Returns ``order`` (the tiles sorted by colour, then
    row, stably), ``rows`` (row ``q``'s tiles are ``order[rows[q]:rows[q + 1]]``) and
    ``colours`` (colour ``k``'s rows are ``colours[k]`` to ``colours[k + 1] - 1``).
    """
    c = 1 + (reach_cells + TILE - 1) // TILE
    n = tiles_i.shape[0]
    top = tiles_i.max() + 1 if n else 1
    order = np.argsort((tiles_i % c) * top + tiles_i, kind="mergesort")
    rows = np.empty(n + 1, np.int64)
    colours = np.zeros(c + 1, np.int64)
    m = 0
    for o in range(n):
        ti = tiles_i[order[o]]
        if o == 0 or ti != tiles_i[order[o - 1]]:
            rows[m] = o
            m += 1
            colours[ti % c + 1] = m  # (rows up to this one hold colours up to its own)
    rows[m] = n
    for k in range(1, c + 1):  # colours without rows end where the one before does
        colours[k] = max(colours[k], colours[k - 1])
    return order, rows[:m + 1], colours


@nb.njit(cache=True)
def _retighten_tile(E, R, r, ti, tj, tg, block_gap, tables, h, coast, far, reach, far_blocks):
    """:func:`retighten` on the cells of tile (ti, tj), in rows (the order matters: a
    raise changes what the next searches read); returns whether a cell fell into X, the
    tile's smallest ``E`` and its largest raise (``-inf``: none)."""
    ny, nx = E.shape
    cid = coast[0]
    bmin = tables.bmin
    top = R + r  # (as the caller adds the reach after this pass)
    nb_ = TILE // BLOCK
    bi0 = ti * nb_
    bj0 = tj * nb_
    nbi = min(nb_, bmin.shape[0] - bi0)
    nbj = min(nb_, bmin.shape[1] - bj0)
    raised = np.zeros(nb_, np.int64)  # per row of blocks, a bit per raised block
    fell = False
    hi = -np.inf
    for a in range(nbi):
        due = False  # a block of this row of blocks may hold a cell due now
        for b in range(nbj):
            if bmin[bi0 + a, bj0 + b] <= top:
                due = True
                break
        if not due:
            continue
        for i in range((bi0 + a) * BLOCK, min((bi0 + a + 1) * BLOCK, ny)):
            prev_j = -2
            prev_b = 0.0
            for b in range(nbj):
                if bmin[bi0 + a, bj0 + b] > top:
                    continue  # no cell of the block is due: none would pass the test below
                for j in range((bj0 + b) * BLOCK, min((bj0 + b + 1) * BLOCK, nx)):
                    e = E[i, j]
                    if not (e > R and e <= top):
                        continue
                    T = e - R
                    if prev_j == j - 1 and prev_b - h >= far and prev_b - h > T:
                        best = max(prev_b - h, tg)
                    elif tg <= T and block_gap[i // BLOCK, j // BLOCK] >= far_blocks:
                        best = reach  # what the search finds when no block within it may hold X
                    else:
                        best = _search(E, R, i, j, T, tg, tables, h, coast)
                    if best > T:
                        E[i, j] = down32(R + best)
                        raised[a] |= np.int64(1) << b
                        if E[i, j] > hi:
                            hi = E[i, j]
                    if E[i, j] <= top:
                        fell = True
                    # a coastal cell's bound is about its sea part only: no shortcut from it
                    prev_j = j if cid[i, j] == 0 else -2
                    prev_b = max(best, T)
    lo = np.inf
    for a in range(nbi):
        for b in range(nbj):
            if (raised[a] >> b) & 1:
                bmin[bi0 + a, bj0 + b] = _block_min(E, bi0 + a, bj0 + b)
            if bmin[bi0 + a, bj0 + b] < lo:
                lo = bmin[bi0 + a, bj0 + b]
    return fell, lo, hi


@nb.njit(cache=True, parallel=True)
def tile_stats_inner(E, R, tiles_i, tiles_j, inner, bfrac, tmin, tmax, area, bmin):
    """Per tile: min and max of ``E`` over O cells, and the secure area (in cells); per
    block of ``BLOCK x BLOCK`` cells, the smallest ``E`` (the searches' block skip)."""
    ny, nx = E.shape
    for t in nb.prange(tiles_i.shape[0]):
        ti = tiles_i[t]
        tj = tiles_j[t]
        lo = np.inf
        hi = -np.inf
        a = 0.0
        for i in range(ti * TILE, min((ti + 1) * TILE, ny)):
            for j in range(tj * TILE, min((tj + 1) * TILE, nx)):
                e = E[i, j]
                if e == INF32:
                    continue
                if e < lo:
                    lo = e
                if e > hi:
                    hi = e
                if e > R:
                    a += 1.0 if inner[i, j] else bfrac[i, j]
        tmin[ti, tj] = lo
        tmax[ti, tj] = hi
        area[ti, tj] = a
        _tile_block_min(E, ti, tj, bmin)


# --- outer bound -------------------------------------------------------------------
@nb.njit(cache=True)
def outer_cut(G, Kp, left, R, px, py, radius, K, x0, y0, h, dirty, deep):
    """Remove the disks from X: centres inside get ``U = +inf`` (unknown, positive);
    centres within ``K`` outside get ``U >= -(distance to the disk)``, and a positive
    ``U`` (a point of X within ``U``) that reaches the disk is forgotten (``+inf``).
    Positive bounds are only ever stored below ``Kp <= K``, so ``K`` is reach enough.
    A cell whose square a disk touches has ``left`` set (no longer known wholly
    inside X): X(t_k) contains X(t_{k-1}) minus what is seen at t_k. A block holding a
    raised bound is no longer deep (``deep``, see :func:`outer_relax`)."""
    ny, nx = G.shape
    reach = radius + K
    for k in range(px.shape[0]):
        ax = px[k]
        ay = py[k]
        i0, i1, j0, j1 = _window(ax, ay, reach, x0, y0, h, ny, nx)
        for i in range(i0, i1 + 1):
            dy = y0 + (i + 0.5) * h - ay
            yb = y0 + i * h
            for j in range(j0, j1 + 1):
                if left[i, j] == 0 and _near(x0 + j * h, yb, h, ax, ay) <= radius:
                    left[i, j] = 1
                    dirty[i // TILE, j // TILE] = True
                if Kp[i, j] == 0 or G[i, j] == INF32:
                    continue
                kp = kp_of(Kp[i, j], h)
                dx = x0 + (j + 0.5) * h - ax
                rho = math.sqrt(dx * dx + dy * dy)
                if rho <= radius:
                    G[i, j] = INF32
                    dirty[i // TILE, j // TILE] = True
                    _not_deep(deep, i, j)
                elif rho < reach:
                    u = np.float64(G[i, j]) - kp - R
                    if u > 0.0 and u >= rho - radius:
                        # the nearest point of X within u may lie in the disk
                        G[i, j] = INF32
                        dirty[i // TILE, j // TILE] = True
                        _not_deep(deep, i, j)
                        continue
                    v = up32(R - (rho - radius) + kp)
                    if v > G[i, j]:
                        G[i, j] = v
                        dirty[i // TILE, j // TILE] = True
                        _not_deep(deep, i, j)


@nb.njit(cache=True, inline="always")
def _not_deep(deep, i, j):
    """Clear the deep flag of the block of cell (i, j) (its bound was raised)."""
    bit = ((i % TILE) // DEEP_BLOCK) * DEEP_BLOCK + (j % TILE) // DEEP_BLOCK
    deep[i // TILE, j // TILE] &= ~(_U1 << np.uint64(bit))


@nb.njit(cache=True)
def outer_sources(G, Kp, R, sx, sy, x0, y0, h, dirty):
    """Points surely in X (open boundary, not seen): ``U(p) <= |p - s|`` nearby."""
    ny, nx = G.shape
    for k in range(sx.shape[0]):
        j0 = int(math.floor((sx[k] - x0) / h))
        i0 = int(math.floor((sy[k] - y0) / h))
        for i in range(max(i0 - 2, 0), min(i0 + 3, ny)):
            for j in range(max(j0 - 2, 0), min(j0 + 3, nx)):
                if Kp[i, j] == 0:
                    continue
                kp = kp_of(Kp[i, j], h)
                dx = x0 + (j + 0.5) * h - sx[k]
                dy = y0 + (i + 0.5) * h - sy[k]
                dd = math.sqrt(dx * dx + dy * dy) + 1e-6 * h
                if dd >= kp:
                    continue  # positive bounds are kept below Kp only (see outer_relax)
                v = up32(R + dd + kp)
                if v < G[i, j]:
                    G[i, j] = v
                    dirty[i // TILE, j // TILE] = True


@nb.njit(cache=True, parallel=True)
def outer_relax(G, Kp, R, tiles_i, tiles_j, h, changed, edge, deep):
    """One Lipschitz pass on 5 x 5 neighbourhoods: ``U(p) <= U(q) + |p - q|``.

    Valid between any two points (the signed distance is 1-Lipschitz), so chains
    of hops only overestimate, on the safe side. ``edge`` flags tiles changed within
    two cells of their border, whose neighbours must be relaxed next. Rows of tiles are
    relaxed in parallel, one colour at a time (:func:`tile_schedule`: a cell reads two
    cells around it), so the result does not depend on the threads.

    ``deep`` (uint64 a tile, kept by the caller between passes and steps): bit
    ``8 * bi + bj`` set when no cell of the tile's 8 x 8 block ``(bi, bj)`` can change,
    every cell of O in it being as deep in X as the clamp allows (``U < -Kp``, skipped
    below). That lasts while the reach grows, until a bound in the block is raised
    (:func:`outer_cut` clears the block's bit; the caller clears every word at a
    rebase). A pass writes the words of the tiles it relaxes; the blocks flagged are not read
    (their cells count as sources for their neighbours, which are then searched in full,
    so the result is the same to the bit).
    """
    order, rows, colours = tile_schedule(tiles_i, 2)
    for k in range(colours.shape[0] - 1):
        for q in nb.prange(colours[k], colours[k + 1]):
            rowbits = np.empty((4, TILE + 4), np.uint64)  # sources, to relax, INF, halo
            for o in range(rows[q], rows[q + 1]):
                ti = tiles_i[order[o]]
                tj = tiles_j[order[o]]
                changed[ti, tj], edge[ti, tj] = _relax_tile(G, Kp, R, ti, tj, h, deep, rowbits)


@nb.njit(cache=True, inline="always")
def _is_source(G, Kp, i, j):
    """Whether cell (i, j) bounds its neighbours in :func:`_relax_tile` (a finite ``G`` in O)."""
    return G[i, j] != INF32 and Kp[i, j] != 0


@nb.njit(cache=True, inline="always")
def _near_sources(s, halo, w):
    """Columns (bit ``k``: the tile's column ``k`` of ``w``) within two cells of a source of
    the row: ``s`` the tile's columns, ``halo`` bits 0-1 the columns 1-2 to the left, bits
    2-3 the columns 1-2 to the right."""
    d = s | (s << _U1) | (s << np.uint64(2)) | (s >> _U1) | (s >> np.uint64(2))
    if halo & _U1:
        d |= np.uint64(3)
    if halo & np.uint64(2):
        d |= _U1
    # (columns to the right exist only beside a whole tile: w = TILE there)
    if halo & np.uint64(4):
        d |= (_U1 << np.uint64(w - 1)) | (_U1 << np.uint64(w - 2))
    if halo & np.uint64(8):
        d |= _U1 << np.uint64(w - 1)
    return d


@nb.njit(cache=True, inline="always")
def _row_bits(G, Kp, R, i, ja, w, flagged, inside, h):
    """Bit rows of :func:`_relax_tile` for row ``i`` over the tile's ``w`` columns from
    ``ja``: sources, cells to relax (a finite bound above the clamp) and cells without a
    bound, in O (the last two only ``inside`` the tile). ``flagged``: the row's deep
    blocks (bit ``bj``), not read: their cells count as sources (a superset)."""
    s = _U0
    t = _U0
    f = _U0
    for bj in range((w + DEEP_BLOCK - 1) // DEEP_BLOCK):
        if (flagged >> np.uint64(bj)) & _U1:
            s |= _BYTE << np.uint64(bj * DEEP_BLOCK)
            continue
        for k in range(bj * DEEP_BLOCK, min((bj + 1) * DEEP_BLOCK, w)):
            j = ja + k
            lv = Kp[i, j]
            if lv == 0:
                continue
            g = G[i, j]
            if g == INF32:
                if inside:
                    f |= _U1 << np.uint64(k)
                continue
            s |= _U1 << np.uint64(k)
            if inside:
                kp = kp_of(lv, h)
                if not (np.float64(g) - kp - R < -kp):  # (the test of _relax_tile)
                    t |= _U1 << np.uint64(k)
    return s, t, f


@nb.njit(cache=True, inline="always")
def _halo_bits(G, Kp, i, ja, jb, nx):
    """The sources of row ``i`` in the two columns on each side of a tile (the ``halo``
    bits of :func:`_near_sources`)."""
    hb = _U0
    for m in range(2):
        if ja - 1 - m >= 0 and _is_source(G, Kp, i, ja - 1 - m):
            hb |= np.uint64(1 << m)
        if jb + m < nx and _is_source(G, Kp, i, jb + m):
            hb |= np.uint64(4 << m)
    return hb


@nb.njit(cache=True)
def _relax_tile(G, Kp, R, ti, tj, h, deep, rowbits):
    """:func:`outer_relax` on tile (ti, tj): whether it changed, and within two cells of
    its border.

    The cells are visited in rows as before (a lowered bound is read by the cells after
    it), but only those that can change: a cell with a finite bound not yet at the clamp,
    or a cell without a bound (``INF``) with a source within two cells. Which is which is
    read once into bit rows (``rowbits``, the tile's rows and two of halo above and below).
    """
    ny, nx = G.shape
    ch = False
    ed = False
    ia = ti * TILE
    ib = min((ti + 1) * TILE, ny)
    ja = tj * TILE
    jb = min((tj + 1) * TILE, nx)
    w = jb - ja
    nblk = (w + DEEP_BLOCK - 1) // DEEP_BLOCK
    src, todo, inf, halo = rowbits[0], rowbits[1], rowbits[2], rowbits[3]
    dm = deep[ti, tj]
    n = ib - ia
    src[:n + 4] = 0
    todo[:n + 4] = 0
    inf[:n + 4] = 0
    halo[:n + 4] = 0
    for r in range(2, n + 2):
        flagged = (dm >> np.uint64(((r - 2) // DEEP_BLOCK) * DEEP_BLOCK)) & _BYTE
        src[r], todo[r], inf[r] = _row_bits(G, Kp, R, ia - 2 + r, ja, w, flagged, True, h)
    # The halo is read only where a cell without a bound may see it: the two rows above
    # and below the tile, the two columns beside it (whole rows of other tiles, read at
    # random, would cost as much as the tile's own cells when its blocks are flagged).
    left = np.uint64(3) if ja > 0 else _U0
    right = np.uint64(3) << np.uint64(TILE - 2) if jb < nx else _U0  # (then w = TILE)
    for r in (0, 1, n + 2, n + 3):
        i = ia - 2 + r
        near_row = inf[2] | inf[3] if r < 2 else inf[n] | inf[n + 1]
        if 0 <= i < ny and near_row != _U0:
            src[r], _, _ = _row_bits(G, Kp, R, i, ja, w, _U0, False, h)
            halo[r] = _halo_bits(G, Kp, i, ja, jb, nx)
    for r in range(2, n + 2):
        seen = _U0
        for q in range(max(r - 2, 2), min(r + 3, n + 2)):
            seen |= inf[q]
        if seen & (left | right):
            halo[r] = _halo_bits(G, Kp, ia - 2 + r, ja, jb, nx)
    # blocks with nothing to relax stay so until a bound in them is raised (see outer_relax)
    busy = _U0
    for r in range(ib - ia):
        x = todo[r + 2] | inf[r + 2]
        for bj in range(nblk):
            if (x >> np.uint64(bj * DEEP_BLOCK)) & _BYTE:
                busy |= _U1 << np.uint64((r // DEEP_BLOCK) * DEEP_BLOCK + bj)
    deep[ti, tj] = ~busy
    for r in range(ib - ia):
        near = _U0
        for q in range(r, r + 5):
            near |= _near_sources(src[q], halo[q], w)
        cand = todo[r + 2] | (inf[r + 2] & near)
        if cand == _U0:
            continue
        i = ia + r
        for k in range(w):
            if not (cand >> np.uint64(k)) & _U1:
                continue
            j = ja + k
            kp = kp_of(Kp[i, j], h)
            u = _f(G, Kp, i, j, h) - R
            if u < -kp:
                continue  # already as deep as the clamp allows
            best = u
            for a in range(-2, 3):
                ii = i + a
                if ii < 0 or ii >= ny:
                    continue
                for b in range(-2, 3):
                    jj = j + b
                    if jj < 0 or jj >= nx or (a == 0 and b == 0):
                        continue
                    if G[ii, jj] == INF32 or Kp[ii, jj] == 0:
                        continue
                    kq = kp_of(Kp[ii, jj], h)
                    uq = max(np.float64(G[ii, jj]) - kq - R, -kq) + h * math.sqrt(a * a + b * b)
                    if uq < best:
                        best = uq
            # A positive bound u (a point of X within u) may only be carried to
            # later steps (decayed by the reach) while the ball of radius u lies
            # in O, which Kp guarantees; larger ones are not stored.
            if best < u and (best < 0.0 or best < kp):
                v = up32(R + best + kp)
                if v < G[i, j]:
                    if G[i, j] == INF32:  # a new source: the next two cells of the row see it
                        for m in range(k + 1, min(k + 3, w)):
                            cand |= inf[r + 2] & (_U1 << np.uint64(m))
                        src[r + 2] |= _U1 << np.uint64(k)
                    G[i, j] = v
                    ch = True
                    if i < ia + 2 or i >= ib - 2 or j < ja + 2 or j >= jb - 2:
                        ed = True
    return ch, ed


@nb.njit(cache=True, parallel=True)
def tile_stats_outer(
    G, Kp, left, R, thr, extra, tiles_i, tiles_j, inner, bfrac, outer_mask, fmin, area, nxin, h
):
    """Per tile: min ``F`` over cells not in Xin, and the area of the outer secure zone.

    A cell of O is in Xin (wholly inside X) when ``max(F - R, -Kp - extra) < -thr``
    with ``thr = h / sqrt(2)`` and ``extra`` the last step's reach: the ball of radius
    ``thr`` around its centre is then inside the dilated set of eq. (2), and no disk
    touches the cell (see :func:`securezone.observer.bound.step`); such a cell has
    ``left`` cleared, and stays in Xin until a disk touches it.
    """
    ny, nx = G.shape
    for t in nb.prange(tiles_i.shape[0]):
        ti = tiles_i[t]
        tj = tiles_j[t]
        lo = np.inf
        a = 0.0
        cnt = 0
        for i in range(ti * TILE, min((ti + 1) * TILE, ny)):
            for j in range(tj * TILE, min((tj + 1) * TILE, nx)):
                if not outer_mask[i, j]:
                    continue
                if left[i, j] == 0:
                    cnt += 1
                    continue  # known wholly in X, untouched since
                f = _f(G, Kp, i, j, h)
                kp = kp_of(Kp[i, j], h)
                if kp > 0.0 and max(f - R, -kp - extra) < -thr:
                    left[i, j] = 0
                    cnt += 1
                    continue  # in Xin
                a += 1.0 if inner[i, j] else bfrac[i, j]
                if kp > 0.0 and f < lo:
                    lo = f
        fmin[ti, tj] = lo
        area[ti, tj] = a
        nxin[ti, tj] = cnt


@nb.njit(cache=True, parallel=True)
def masks(E, G, Kp, left, R, Ro, thr, extra, outer_mask, inner_out, outer_out, h, tmax, nxin, n_outer):
    """Full-grid masks: guaranteed secure cells, and cells not wholly inside X.

    Tiles whose statistics settle them (``tmax <= R``: no secure cell; ``nxin ==
    n_outer``: every cell in Xin) are not read; the outputs must come zeroed and only
    True values are written, so memory no cell needs stays untouched.
    """
    ny, nx = E.shape
    nti, ntj = tmax.shape
    for t in nb.prange(nti * ntj):
        ti = t // ntj
        tj = t % ntj
        ia = ti * TILE
        ib = min(ia + TILE, ny)
        ja = tj * TILE
        jb = min(ja + TILE, nx)
        none_in = n_outer[ti, tj] == 0 or tmax[ti, tj] <= R
        all_x = nxin[ti, tj] == n_outer[ti, tj]
        for i in range(ia, ib):
            if not none_in:
                for j in range(ja, jb):
                    if outer_mask[i, j] and E[i, j] > R:
                        inner_out[i, j] = True
            if not all_x:
                for j in range(ja, jb):
                    if outer_mask[i, j] and left[i, j] != 0:
                        kp = kp_of(Kp[i, j], h)
                        in_x = kp > 0.0 and max(_f(G, Kp, i, j, h) - Ro, -kp - extra) < -thr
                        if not in_x:
                            outer_out[i, j] = True


@nb.njit(cache=True, parallel=True)
def possible_bits(E, R, outer_mask, outer_bits, tmin, tmax, n_outer, out):
    """The possible set ``O minus`` the inner output of :func:`masks`, packed as
    ``np.packbits(..., axis=1)`` does (8 cells a byte, the first cell in the high bit).

    The same test cell by cell as :func:`masks` (a cell of O is guaranteed secure when
    ``E > R``, and none is in a tile whose statistics settle it), written straight into
    ``out`` ``(ny, ceil(nx / 8))`` without the full-grid bool masks: ``TILE`` is a multiple
    of 8, so a byte lies in one tile. A tile that its statistics settle is copied whole:
    none secure (``tmax <= R``): its bytes of ``outer_bits`` (``np.packbits(outer_mask,
    axis=1)``); all secure (``tmin > R``, ``tmin`` never above the tile's least ``E``): zeros.
    Only the tiles the front crosses are tested cell by cell. Tile rows in parallel
    (disjoint rows of ``out``).
    """
    ny, nx = E.shape
    nti, ntj = tmax.shape
    nbytes = out.shape[1]
    tb = TILE // 8
    for ti in nb.prange(nti):
        i0 = ti * TILE
        i1 = min(i0 + TILE, ny)
        kind = np.empty(ntj + 1, np.uint8)  # 0: no cell secure, 1: all secure, 2: cell by cell
        for tj in range(ntj):
            if n_outer[ti, tj] == 0 or tmax[ti, tj] <= R:
                kind[tj] = 0
            elif tmin[ti, tj] > R:  # INF32 > R too
                kind[tj] = 1
            else:
                kind[tj] = 2
        kind[ntj] = 3  # sentinel: ends the last run
        for i in range(i0, i1):
            tj = 0
            while tj < ntj:  # runs of tiles of one kind: long contiguous copies
                k = kind[tj]
                t1 = tj + 1
                while kind[t1] == k:
                    t1 += 1
                b0 = tj * tb
                b1 = min(t1 * tb, nbytes)
                if k == 0:
                    for byte in range(b0, b1):
                        out[i, byte] = outer_bits[i, byte]
                elif k == 1:
                    for byte in range(b0, b1):
                        out[i, byte] = 0
                else:
                    for byte in range(b0, b1):
                        j0 = byte * 8
                        v = 0
                        for b in range(8):
                            j = j0 + b
                            if j < nx and outer_mask[i, j] and not E[i, j] > R:
                                v |= 128 >> b
                        out[i, byte] = v
                tj = t1


# --- set-up -----------------------------------------------------------------------
@nb.njit(cache=True, parallel=True)
def _row_runs(inner, runs):
    """Bit 0: the cell and its row neighbours at +-1 are wholly in O; bit 1: at +-2 too."""
    ny, nx = inner.shape
    for i in nb.prange(ny):
        for j in range(nx):
            a3 = inner[i, j]
            a5 = a3
            for b in (-2, -1, 1, 2):
                jj = j + b
                ok = 0 <= jj < nx and inner[i, jj]
                if not ok:
                    a5 = False
                    if b == -1 or b == 1:
                        a3 = False
            runs[i, j] = (1 if a3 else 0) | (2 if a5 else 0)


@nb.njit(cache=True, parallel=True)
def _clamp_cols(inner, runs, h, thr, Kp, n_inner, n_outer, outer, coastal):
    ny, nx = inner.shape
    nti, ntj = n_inner.shape
    for ti in nb.prange(nti):  # one band of tile rows per task: no shared writes
        for tj in range(ntj):
            n_inner[ti, tj] = 0
            n_outer[ti, tj] = 0
            coastal[ti, tj] = False
        for i in range(ti * TILE, min((ti + 1) * TILE, ny)):
            for j in range(nx):
                if outer[i, j]:
                    n_outer[ti, j // TILE] += 1
                if not inner[i, j]:
                    Kp[i, j] = 0
                    continue
                a3 = (runs[i, j] & 1) != 0
                a5 = (runs[i, j] & 2) != 0
                for a in (-2, -1, 1, 2):
                    ii = i + a
                    if ii < 0 or ii >= ny:
                        a5 = False
                        if a == -1 or a == 1:
                            a3 = False
                        continue
                    if not (runs[ii, j] & 2):
                        a5 = False
                    if (a == -1 or a == 1) and not (runs[ii, j] & 1):
                        a3 = False
                level = 1 + (1 if a3 else 0) + (1 if a5 else 0)
                Kp[i, j] = level
                n_inner[ti, j // TILE] += 1
                if kp_of(level, h) < thr:
                    coastal[ti, j // TILE] = True


def clamp_field(inner, outer, h, Kp, n_inner, n_outer, coastal):
    """``Kp``: a lower bound of the distance from each centre of O to the outside of O,
    stored as a level (uint8, see :func:`kp_of`).

    0.5 h (level 1) for a cell wholly in O, 1.5 h (2) when its 3 x 3 neighbourhood
    is, 2.5 h (3) when its 5 x 5 neighbourhood is (outside the grid counts as outside
    O), 0 elsewhere. Separable: runs along rows, then along columns. Also fills, per
    tile, the number of cells wholly in O (``n_inner``), touching O (``n_outer``),
    and whether any has ``Kp < h / sqrt(2)`` (``coastal``).
    """
    runs = np.empty(inner.shape, np.uint8)
    _row_runs(inner, runs)
    _clamp_cols(inner, runs, h, h / math.sqrt(2.0), Kp, n_inner, n_outer, outer, coastal)


@nb.njit(cache=True, parallel=True)
def initial_fields(outer, Kp, E, G, tiles_i, tiles_j):
    """``X(t0) = O`` before detections, on the given tiles of zeroed fields: ``T = 0``
    on cells touching O and ``+inf`` elsewhere; ``U = -Kp`` (``G = 0``) at centres of
    cells wholly in O and ``+inf`` elsewhere. Tiles wholly in O need no call: zeros
    are their initial state."""
    ny, nx = outer.shape
    for t in nb.prange(tiles_i.shape[0]):
        ti = tiles_i[t]
        tj = tiles_j[t]
        for i in range(ti * TILE, min((ti + 1) * TILE, ny)):
            for j in range(tj * TILE, min((tj + 1) * TILE, nx)):
                if not outer[i, j]:
                    E[i, j] = INF32
                if Kp[i, j] == 0:
                    G[i, j] = INF32


@nb.njit(cache=True, parallel=True)
def rebase(E, G, R, Ro, tiles_i, tiles_j):
    """Subtract the cumulative reaches from both stored fields (``R, Ro -> 0``).

    float32 keeps about 7 digits, so bounds stored against a growing reach lose their
    sub-cell part on long missions; re-basing keeps them exact for any mission length.
    ``T = E - R`` and ``U = max(F - Ro, -Kp)`` are unchanged (values at or below the
    clamp collapse onto it), rounded on the safe side; cells already at 0 are not
    written (untouched memory stays untouched).
    """
    ny, nx = E.shape
    for t in nb.prange(tiles_i.shape[0]):
        ti = tiles_i[t]
        tj = tiles_j[t]
        for i in range(ti * TILE, min((ti + 1) * TILE, ny)):
            for j in range(tj * TILE, min((tj + 1) * TILE, nx)):
                e = E[i, j]
                if e != INF32 and e != 0:
                    v = np.float64(e) - R
                    E[i, j] = down32(v) if v > 0.0 else np.float32(0.0)
                g = G[i, j]
                if g != INF32 and g != 0:
                    v = np.float64(g) - Ro
                    G[i, j] = up32(v) if v > 0.0 else np.float32(0.0)
