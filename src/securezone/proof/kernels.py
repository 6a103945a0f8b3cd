"""numba kernels of the witness search (:mod:`.search`): robot buckets, moves, steps.

Each step moves every anchor toward its cell's home by at most ``vbar dt`` and pulls it
back out of the detection disks of the next sample (see :mod:`.search`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from .problem import (
    SPEED_MARGIN,
    segment_clear,
)


# =====================================================================================
# numba kernels: robots, moves, steps
# =====================================================================================
class Robots(NamedTuple):
    """The robots of every step in buckets, as the kernels take them.

    ``x, y``: positions of all steps; ``order``/``bstart`` (K, nb + 1): the robots of
    step ``k`` in bucket ``b`` are ``order[bstart[k, b]:bstart[k, b + 1]]``; buckets of
    side ``side`` from ``(x0, y0)``, ``nbx`` x ``nby``; ``reach2``: the squared radius
    (range plus margin) within which a point counts as detected.
    """

    x: np.ndarray
    y: np.ndarray
    order: np.ndarray
    bstart: np.ndarray
    x0: float
    y0: float
    side: float
    nbx: int
    nby: int
    reach2: float


class Anchors(NamedTuple):
    """Per cell: the realized point ``(x, y)`` and whether it exists (``valid``)."""

    x: np.ndarray
    y: np.ndarray
    valid: np.ndarray


class Changes(NamedTuple):
    """What one step changes: per changed cell its new point, validity and source cell."""

    cell: np.ndarray
    x: np.ndarray
    y: np.ndarray
    valid: np.ndarray
    parent: np.ndarray


class Seeds(NamedTuple):
    """Entry points through an open boundary: per point its cell (sorted) and position."""

    cell: np.ndarray
    x: np.ndarray
    y: np.ndarray


@nb.njit(cache=True)
def in_any_disk(x, y, k, rob):
    """Index of a robot of step ``k`` within ``sqrt(rob.reach2)`` of (x, y), or -1."""
    rx, ry, order, bstart, bx0, by0, bs, nbx, nby, dm2 = rob
    if bstart[k, nbx * nby] == bstart[k, 0]:
        return -1
    bx = int(math.floor((x - bx0) / bs))
    by = int(math.floor((y - by0) / bs))
    for b2 in range(max(by - 1, 0), min(by + 2, nby)):
        for b1 in range(max(bx - 1, 0), min(bx + 2, nbx)):
            b = b2 * nbx + b1
            for q in range(bstart[k, b], bstart[k, b + 1]):
                r = order[q]
                ex = x - rx[r]
                ey = y - ry[r]
                if ex * ex + ey * ey <= dm2:
                    return r
    return -1


@nb.njit(cache=True)
def _advance(Ax, Ay, Hx, Hy, r, k, rob, geo, delta):
    """Move the realized point A toward H by at most ``r``, to a point outside the disks
    of step ``k`` along a segment that stays in O; return ``(ok, x, y)``."""
    rx, ry, dm2, h = rob.x, rob.y, rob.reach2, geo.h
    dx = Hx - Ax
    dy = Hy - Ay
    L = math.sqrt(dx * dx + dy * dy)
    rr = r * (1.0 - SPEED_MARGIN)
    if L <= rr:
        s = L
    else:
        s = rr
    ux = 0.0
    uy = 0.0
    if L > 0.0:
        ux = dx / L
        uy = dy / L
    for _ in range(64):
        if s == L:
            yx, yy = Hx, Hy
        else:
            yx = Ax + s * ux
            yy = Ay + s * uy
        hit = in_any_disk(yx, yy, k, rob)
        if hit >= 0:
            if L == 0.0:
                return False, Ax, Ay
            fx = Ax - rx[hit]
            fy = Ay - ry[hit]
            b = fx * ux + fy * uy
            c = fx * fx + fy * fy - dm2
            if c <= 0.0:
                return False, Ax, Ay
            disc = b * b - c
            if disc < 0.0:
                disc = 0.0
            s1 = -b - math.sqrt(disc)
            s_new = min(s1 - delta, s - delta)
            if s_new < 0.0:
                return False, Ax, Ay
            s = s_new
            continue
        if s > 0.0:
            if not segment_clear(Ax, Ay, yx, yy, geo):
                # the coast is in the way: go less far (in the end, stay where it is)
                s = 0.5 * s if s > 1e-3 * h else 0.0
                continue
        return True, yx, yy
    return False, Ax, Ay


@nb.njit(cache=True)
def search_step(proc, nproc, anchors, hx, hy, m, r, cap, k, rob, geo, delta, seeds, max_eval,
                out):
    """One step of the realized front over the cells ``proc[:nproc]``; write the cells that
    change into ``out`` (:class:`Changes`); return how many.

    ``anchors``: :class:`Anchors`; ``hx, hy``: the cells' homes; ``m``: neighbours
    searched; ``r``: ``vbar dt``; ``cap``: farthest an anchor may lie from its home;
    ``rob``: :class:`Robots`; ``geo``: :class:`~.problem.EdgeGrid`; ``delta``: pull-back
    step; ``seeds``: :class:`Seeds`. At most ``max_eval`` neighbour candidates are fully
    evaluated per cell, best first by their distance to the home ignoring disks and coast.

    One numba kernel because the candidate search, the moves and the entries through the
    mouth share per-cell state in registers (a split costs calls per cell).
    """
    ax, ay, valid = anchors
    ny, nx = geo.ny, geo.nx
    seed_cell, seed_x, seed_y = seeds
    out_c, out_x, out_y, out_v, out_p = out
    w = 2 * m + 1
    cand_c = np.empty(w * w, np.int64)
    cand_s = np.empty(w * w)
    nout = 0
    for q in range(nproc):
        c = proc[q]
        Hx = hx[c]
        Hy = hy[c]
        if Hx != Hx:
            continue
        best = np.inf
        bxp = 0.0
        byp = 0.0
        bsrc = -1
        if valid[c]:
            ok, yx, yy = _advance(ax[c], ay[c], Hx, Hy, r, k, rob, geo, delta)
            if ok:
                sc = math.sqrt((yx - Hx) ** 2 + (yy - Hy) ** 2)
                if sc <= cap:
                    best = sc
                    bxp = yx
                    byp = yy
                    bsrc = c
        if best > 0.0:
            ci = c // nx
            cj = c - ci * nx
            n = 0
            for i in range(max(ci - m, 0), min(ci + m + 1, ny)):
                for j in range(max(cj - m, 0), min(cj + m + 1, nx)):
                    c2 = i * nx + j
                    if c2 == c or not valid[c2]:
                        continue
                    raw = math.sqrt((ax[c2] - Hx) ** 2 + (ay[c2] - Hy) ** 2) - r
                    if raw < 0.0:
                        raw = 0.0
                    if raw < best and raw <= cap:
                        cand_c[n] = c2
                        cand_s[n] = raw
                        n += 1
            ne = 0
            while n > 0 and ne < max_eval:
                ne += 1
                ib = 0
                for t in range(1, n):
                    if cand_s[t] < cand_s[ib]:
                        ib = t
                if cand_s[ib] >= best:
                    break
                c2 = cand_c[ib]
                n -= 1
                cand_c[ib] = cand_c[n]
                cand_s[ib] = cand_s[n]
                ok, yx, yy = _advance(ax[c2], ay[c2], Hx, Hy, r, k, rob, geo, delta)
                if ok:
                    sc = math.sqrt((yx - Hx) ** 2 + (yy - Hy) ** 2)
                    if sc < best and sc <= cap:
                        best = sc
                        bxp = yx
                        byp = yy
                        bsrc = c2
        # entry through the open boundary: the seed points of this cell
        if best > 0.0 and seed_cell.shape[0] > 0:
            lo = np.searchsorted(seed_cell, c)
            for t in range(lo, seed_cell.shape[0]):
                if seed_cell[t] != c:
                    break
                sx = seed_x[t]
                sy = seed_y[t]
                if in_any_disk(sx, sy, k, rob) >= 0:
                    continue
                sc = math.sqrt((sx - Hx) ** 2 + (sy - Hy) ** 2)
                if sc < best:
                    best = sc
                    bxp = sx
                    byp = sy
                    bsrc = -2 - t
        newv = bsrc != -1
        if newv:
            if valid[c] and bsrc == c and bxp == ax[c] and byp == ay[c]:
                continue  # unchanged
        elif not valid[c]:
            continue
        out_c[nout] = c
        out_x[nout] = bxp
        out_y[nout] = byp
        out_v[nout] = newv
        out_p[nout] = bsrc
        nout += 1
    return nout


@nb.njit(cache=True)
def apply_moves(nout, out, anchors, hx, ny, nx, m_next, stamp, mark, nxt, nnext, rec_c, rec_p):
    """Apply the changes of one step (``out``: :class:`Changes`) to ``anchors``; mark what
    the next step must visit; return ``(nnext, nrec)`` (records of cells that took another
    cell's anchor or entered)."""
    out_c, out_x, out_y, out_v, out_p = out
    ax, ay, valid = anchors
    nrec = 0
    for q in range(nout):
        c = out_c[q]
        moved = out_v[q]
        ax[c] = out_x[q]
        ay[c] = out_y[q]
        valid[c] = moved
        if moved and out_p[q] != c:
            rec_c[nrec] = c
            rec_p[nrec] = out_p[q]
            nrec += 1
        if moved:
            ci = c // nx
            cj = c - ci * nx
            for i in range(max(ci - m_next, 0), min(ci + m_next + 1, ny)):
                for j in range(max(cj - m_next, 0), min(cj + m_next + 1, nx)):
                    c2 = i * nx + j
                    if stamp[c2] != mark and hx[c2] == hx[c2]:
                        stamp[c2] = mark
                        nxt[nnext] = c2
                        nnext += 1
    return nnext, nrec


@nb.njit(cache=True)
def mark_near_robots(k, off, rx, ry, radius, x0, y0, h, ny, nx, hx, stamp, mark, nxt, nnext):
    """Mark the cells whose centre is within ``radius`` of a robot of step ``k``."""
    rc = int(math.ceil(radius / h)) + 1
    for q in range(off[k], off[k + 1]):
        cj = int(math.floor((rx[q] - x0) / h))
        ci = int(math.floor((ry[q] - y0) / h))
        for i in range(max(ci - rc, 0), min(ci + rc + 1, ny)):
            yc = y0 + (i + 0.5) * h - ry[q]
            for j in range(max(cj - rc, 0), min(cj + rc + 1, nx)):
                xc = x0 + (j + 0.5) * h - rx[q]
                if xc * xc + yc * yc > radius * radius:
                    continue
                c2 = i * nx + j
                if stamp[c2] != mark and hx[c2] == hx[c2]:
                    stamp[c2] = mark
                    nxt[nnext] = c2
                    nnext += 1
    return nnext


@nb.njit(cache=True)
def mark_cells(cells, hx, stamp, mark, nxt, nnext):
    for q in range(cells.shape[0]):
        c2 = cells[q]
        if stamp[c2] != mark and hx[c2] == hx[c2]:
            stamp[c2] = mark
            nxt[nnext] = c2
            nnext += 1
    return nnext


@nb.njit(cache=True)
def init_anchors(hx, hy, anchors, k, rob):
    """Every cell's anchor at its home, valid where the home is undetected at step ``k``."""
    ax, ay, valid = anchors
    n = hx.shape[0]
    for c in range(n):
        if hx[c] != hx[c]:
            valid[c] = False
            continue
        ax[c] = hx[c]
        ay[c] = hy[c]
        valid[c] = in_any_disk(hx[c], hy[c], k, rob) < 0


@nb.njit(cache=True)
def query_targets(px, py, kq, J, states_x, states_y, states_v, reach, rob, geo, out_cell, out_j):
    """For each target: a cell whose anchor at ``kq - j`` reaches it by a straight,
    constant-speed approach (``reach[j]`` = sum of vbar dt over the last j steps)."""
    ny, nx, h, x0, y0 = geo.ny, geo.nx, geo.h, geo.x0, geo.y0
    nt = px.shape[0]
    for t in range(nt):
        out_cell[t] = -1
        out_j[t] = 0
        x = px[t]
        y = py[t]
        if in_any_disk(x, y, kq, rob) >= 0:
            continue
        ci = int(math.floor((y - y0) / h))
        cj = int(math.floor((x - x0) / h))
        found = False
        for j in range(1, J + 1):
            if kq - j < 0:
                break
            R = reach[j] * (1.0 - 1e-8)
            s = j - 1  # states_* rows: row s holds step kq - 1 - s
            m = int(math.ceil(R / h)) + 1
            best = np.inf
            bc = -1
            for i in range(max(ci - m, 0), min(ci + m + 1, ny)):
                for jj in range(max(cj - m, 0), min(cj + m + 1, nx)):
                    c2 = i * nx + jj
                    if not states_v[s, c2]:
                        continue
                    Ax = states_x[s, c2]
                    Ay = states_y[s, c2]
                    dd = math.sqrt((x - Ax) ** 2 + (y - Ay) ** 2)
                    if dd > R or dd >= best:
                        continue
                    ok = True
                    for g in range(1, j):
                        f = reach[j - g] / reach[j] if reach[j] > 0 else 1.0
                        # vertex at step kq - j + g: after (j - g) remaining steps
                        f = 1.0 - f
                        qx = Ax + (x - Ax) * f
                        qy = Ay + (y - Ay) * f
                        if in_any_disk(qx, qy, kq - j + g, rob) >= 0:
                            ok = False
                            break
                    if not ok:
                        continue
                    if dd > 0.0 and not segment_clear(Ax, Ay, x, y, geo):
                        continue
                    best = dd
                    bc = c2
            if bc >= 0:
                out_cell[t] = bc
                out_j[t] = j
                found = True
                break
        if not found:
            out_cell[t] = -1


@nb.njit(cache=True)
def replay_chains(chains, starts_k, x_start, y_start, hx, hy, reach1, rob, geo, delta,
                  out_x, out_y, ok_out):
    """Recompute the vertices of traced chains forward (the search's own arithmetic).

    ``chains[t, k]`` is the cell at step k of target t (``-1`` before its start);
    ``starts_k[t]`` the first step; ``x_start, y_start`` the first vertex.
    """
    nt, K = chains.shape
    for t in range(nt):
        k0 = starts_k[t]
        out_x[t, k0] = x_start[t]
        out_y[t, k0] = y_start[t]
        ok_out[t] = True
        for k in range(k0 + 1, K):
            c = chains[t, k]
            if c < 0:
                break
            ok, yx, yy = _advance(out_x[t, k - 1], out_y[t, k - 1], hx[c], hy[c], reach1[k - 1],
                                  k, rob, geo, delta)
            if not ok:
                ok_out[t] = False
                break
            out_x[t, k] = yx
            out_y[t, k] = yy


