r"""Chains on moving fronts: smoothed slots, paths through the sea, shared needs.

Helpers of :mod:`securezone.fleet.strategies.fronts` (the geodesic-fronts sweep):

- :func:`smooth_slots`: ``m`` slots at equal arc length along a front smoothed over a
  window of a few kilometres. On a raster, a level set of the distance through the sea
  has a tongue in every cove it passes; equal arc length along the raw contour shifts
  the whole chain by the tongue's length each time one appears or vanishes, which no
  robot can follow at ``reference_speed`` (the fronts then wait). The smoothed front
  cuts across the coves, which the neighbouring disks see (a cove narrower than the
  window and shallower than the sure radius ``d_eff``).
- :class:`SeaSnap`: moves points off land to the nearest planning-sea cell centre
  (within 0.71 cell of O), so that a smoothed front never puts a robot over land.
- :class:`SeaPaths`: shortest paths through the planning sea (Dijkstra with
  predecessors), for robots recycled from a vanished front to another front.
- :func:`simultaneous_peaks`: the robots a front's descendants need at the same time
  (the need of a lineage when robots freed by vanished pockets rejoin it), instead of
  the sum of each descendant's own peak.
- :class:`LinearPath`: piecewise-linear reference points in time: the speed between two
  knots is exactly the planned one (at most ``reference_speed``), with no overshoot; the
  velocity jumps at the knots, which the acceleration limit absorbs in tens of metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import distance_transform_edt, uniform_filter1d
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ...world.grid import Grid

__all__ = ["LinearPath", "SeaPaths", "SeaSnap", "advance_along", "simultaneous_peaks", "smooth_polyline",
           "smooth_slots"]

Array = np.ndarray


def _resample(pts: Array, step: float) -> tuple[Array, float]:
    """The polyline resampled at (about) equal arc length ``step``; its length."""
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    L = float(cum[-1])
    k = max(2, int(math.ceil(L / max(step, 1e-9))) + 1)
    s = np.linspace(0.0, L, k)
    return np.column_stack([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])]), L


def smooth_polyline(pts: Array, closed: bool, window: float, step: float) -> Array:
    """A moving average of the polyline over ``window`` metres of arc length.

    The curve is resampled every ``step`` metres first; an open curve keeps its end
    points (the average near an end uses the end point repeated), a closed one wraps.
    """
    if len(pts) < 2:
        return np.asarray(pts, float)
    res, L = _resample(np.asarray(pts, float), step)
    w = int(round(window / max(step, 1e-9)))
    if w < 3 or L <= 2 * step:
        return res
    if closed:
        if window >= 0.5 * L:  # a loop no longer than the window would shrink to a point
            return res
        core = res[:-1]
        sm = uniform_filter1d(core, size=min(w, len(core)), axis=0, mode="wrap")
        return np.vstack([sm, sm[:1]])
    sm = uniform_filter1d(res, size=min(w, len(res)), axis=0, mode="nearest")
    sm[0], sm[-1] = res[0], res[-1]
    return sm


def smooth_slots(pts: Array, closed: bool, m: int, end_ext: float, window: float, step: float) -> Array:
    """``m`` slots at equal arc length along the front smoothed over ``window`` (m).

    On an open front the spacing is ``(L_s + 2 end_ext) / m`` (``L_s``: the smoothed
    length) and the end slots are half a spacing from the extended ends, as in
    :func:`securezone.fleet.strategies.fronts.arc_slots`.
    """
    from .fronts import arc_slots

    if m <= 0:
        return np.zeros((0, 2))
    return arc_slots(smooth_polyline(pts, closed, window, step), closed, m, end_ext)


def robot_sea(grid: Grid, inner: Array, outer: Array, geometry, margin: float) -> Array:
    """Cells whose centre lies in O at least ``margin`` from its boundary.

    A reference point on such a centre keeps a robot that tracks it well at sea: the
    planning sea (cells that touch O) has centres up to 0.71 cell over land, which a
    robot's tracking error then carries farther (issue 12: "never more than one cell
    outside O").

    Parameters
    ----------
    grid
        The planning raster.
    inner, outer
        Cells wholly inside O and cells that touch it (:class:`~securezone.world.grid.WorldRaster`).
    geometry
        O in the metric frame (shapely).
    margin
        Least distance (m) from a centre to the coast, at most half a cell (a wholly
        inner cell's centre is half a cell from it).
    """
    import shapely

    deep = inner.copy()
    ii, jj = np.nonzero(outer & ~inner)
    if len(ii):
        xc, yc = grid.centers()
        pts = shapely.points(xc[jj], yc[ii])
        shapely.prepare(geometry)
        ok = shapely.contains(geometry, pts)
        ok[ok] = shapely.distance(geometry.boundary, pts[ok]) >= margin
        deep[ii[ok], jj[ok]] = True
    return deep


@dataclass
class SeaSnap:
    """Moves points over land to the nearest centre of a planning-sea cell.

    Parameters
    ----------
    grid
        The planning raster.
    sea
        ``(ny, nx)`` cells a robot may be over (cells that touch O: a centre is within
        0.71 cell of O).
    into_cell
        Move a point only into the nearest sea cell's square (the point of it nearest
        to the point), not onto its centre: a point sliding along the coast then moves
        continuously instead of hopping from centre to centre.
    """

    grid: Grid
    sea: Array
    into_cell: bool = False
    _near: tuple[Array, Array] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        _, ind = distance_transform_edt(~self.sea, return_indices=True)
        self._near = (ind[0], ind[1])

    def __call__(self, pts: Array) -> Array:
        pts = np.asarray(pts, float).reshape(-1, 2)
        g = self.grid
        i, j = g.cell_of(pts[:, 0], pts[:, 1])
        i = np.clip(i, 0, g.ny - 1)
        j = np.clip(j, 0, g.nx - 1)
        bad = ~self.sea[i, j]
        if not bad.any():
            return pts
        out = pts.copy()
        ni, nj = self._near[0][i[bad], j[bad]], self._near[1][i[bad], j[bad]]
        xc, yc = g.centers()
        if self.into_cell:
            half = 0.5 * g.h
            out[bad, 0] = np.clip(pts[bad, 0], xc[nj] - half, xc[nj] + half)
            out[bad, 1] = np.clip(pts[bad, 1], yc[ni] - half, yc[ni] + half)
        else:
            out[bad, 0] = xc[nj]
            out[bad, 1] = yc[ni]
        return out


@dataclass
class SeaPaths:
    """Shortest paths through the planning sea (the graph of :func:`~.fronts.sea_distance`).

    Parameters
    ----------
    grid
        The planning raster.
    graph
        ``(nn, nn)`` CSR matrix of step lengths between sea cells.
    index
        ``(ny, nx)`` node of each sea cell, ``-1`` elsewhere.
    """

    grid: Grid
    graph: csr_matrix
    index: Array
    _rows: Array = field(init=False, repr=False)
    _cols: Array = field(init=False, repr=False)

    def __post_init__(self) -> None:
        ii, jj = np.nonzero(self.index >= 0)
        order = self.index[ii, jj]
        self._rows = np.empty(len(order), np.int64)
        self._cols = np.empty(len(order), np.int64)
        self._rows[order], self._cols[order] = ii, jj

    def node(self, p: Array) -> int:
        """Graph node of the cell holding point ``p`` (``-1``: not on the sea)."""
        return int(self.nodes(np.asarray(p, float).reshape(1, 2))[0])

    def tree(self, start: Array, limit: float = np.inf) -> tuple[int, Array, Array] | None:
        """Shortest paths from ``start``: its node, distances (m) and predecessors of
        every node (``None`` when ``start`` is not on the sea)."""
        s = self.node(start)
        if s < 0:
            return None
        # the graph holds both directions of every step: as a directed graph scipy
        # uses it as it is (undirected, it converts it to CSC at every call: 38 s of
        # the bay plan's 297 s)
        dist, pred = dijkstra(self.graph, directed=True, indices=s, return_predecessors=True,
                              limit=limit)
        return s, dist, pred

    def walk(self, s: int, pred: Array, q: int) -> Array:
        """Polyline (cell centres) from node ``s`` to node ``q`` along ``pred``."""
        xc, yc = self.grid.centers()
        chain = [q]
        while chain[-1] != s and pred[chain[-1]] >= 0:
            chain.append(int(pred[chain[-1]]))
        chain.reverse()
        c = np.asarray(chain)
        return np.column_stack([xc[self._cols[c]], yc[self._rows[c]]])

    def nodes(self, pts: Array) -> Array:
        """Graph nodes of the cells holding ``pts`` (``-1`` where not on the sea)."""
        g = self.grid
        pts = np.asarray(pts, float).reshape(-1, 2)
        gi, gj = g.cell_of(pts[:, 0], pts[:, 1])
        out = -np.ones(len(pts), np.int64)
        ok = (gi >= 0) & (gi < g.ny) & (gj >= 0) & (gj < g.nx)
        out[ok] = self.index[gi[ok], gj[ok]]
        return out

    def onto(self, pts: Array) -> Array:
        """``pts``, each one whose cell is off the sea moved to the centre of the nearest
        of the 8 cells around it that is on it (a point moved into a sea cell may lie on
        its edge, which rounds to the next cell; a path from there is not searched)."""
        g = self.grid
        pts = np.array(pts, float).reshape(-1, 2)
        miss = np.flatnonzero(self.nodes(pts) < 0)
        if not len(miss):
            return pts
        xc, yc = g.centers()
        gi, gj = g.cell_of(pts[miss, 0], pts[miss, 1])
        best = np.full(len(miss), np.inf)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                i, j = gi + di, gj + dj
                inside = (i >= 0) & (i < g.ny) & (j >= 0) & (j < g.nx)
                ic, jc = np.clip(i, 0, g.ny - 1), np.clip(j, 0, g.nx - 1)
                d = np.hypot(xc[jc] - pts[miss, 0], yc[ic] - pts[miss, 1])
                better = inside & (self.index[ic, jc] >= 0) & (d < best)
                pts[miss[better]] = np.column_stack([xc[jc], yc[ic]])[better]
                best[better] = d[better]
        return pts

    def path(self, start: Array, goals: Array, limit: float = np.inf) -> Array | None:
        """Polyline (cell centres) from ``start`` to the nearest of ``goals`` through the sea.

        ``None`` when no goal is reachable within ``limit`` metres.
        """
        nodes = self.nodes(goals)
        nodes = nodes[nodes >= 0]
        tr = self.tree(start, limit) if len(nodes) else None
        if tr is None:
            return None
        s, dist, pred = tr
        d = dist[nodes]
        if not np.isfinite(d).any():
            return None
        return self.walk(s, pred, int(nodes[int(np.argmin(d))]))


def advance_along(path: Array, dist: float) -> tuple[Array, Array]:
    """The point ``dist`` metres along ``path`` and the rest of the path from it."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if dist >= cum[-1]:
        return path[-1].copy(), path[-1:].copy()
    k = int(np.searchsorted(cum, dist, side="right"))
    a = (dist - cum[k - 1]) / max(seg[k - 1], 1e-12)
    p = path[k - 1] + a * (path[k] - path[k - 1])
    return p, np.vstack([p, path[k:]])


def simultaneous_peaks(needs: list[Array], parents: list[list[list[int]]]) -> list[Array]:
    """The largest simultaneous need of each front's descendants.

    Parameters
    ----------
    needs
        ``needs[k][i]``: robots front ``i`` of knot ``k`` needs itself.
    parents
        ``parents[k][i]``: fronts of knot ``k - 1`` that front ``i`` of knot ``k`` comes from.

    Returns
    -------
    list of numpy.ndarray
        ``peaks[k][i] = max_{k' >= k} sum`` over the descendants at knot ``k'`` of their
        needs, a merged front's need shared among its parents in proportion to theirs.
        Robots freed where a descendant vanishes rejoin the others (recycling), so the
        lineage needs this many, not the sum of its descendants' peaks.
    """
    K = len(needs)
    peaks: list[Array] = [np.zeros(0)] * K
    nxt: Array | None = None  # (n_{k+1}, K - k - 1) simultaneous needs of knot k+1's fronts
    for k in range(K - 1, -1, -1):
        n_k = len(needs[k])
        cur = np.zeros((n_k, K - k))
        cur[:, 0] = needs[k]
        if nxt is not None and k + 1 < K:
            for j, par in enumerate(parents[k + 1]):
                if not par:
                    continue
                w = np.array([needs[k][q] for q in par], float)
                w = w / w.sum() if w.sum() > 0 else np.full(len(par), 1.0 / len(par))
                for q, wq in zip(par, w, strict=True):
                    cur[q, 1:] += wq * nxt[j]
        peaks[k] = cur.max(axis=1) if n_k else np.zeros(0)
        nxt = cur
    return peaks


class LinearPath:
    """Piecewise-linear reference points in time (the interface of a scipy spline).

    Parameters
    ----------
    x
        ``(K,)`` increasing knot times (s).
    y
        ``(K, q)`` values at the knots.
    """

    def __init__(self, x: Array, y: Array):
        self.x = np.asarray(x, float)
        self.y = np.asarray(y, float).reshape(len(self.x), -1)

    def __call__(self, t: float, nu: int = 0) -> Array:
        x, y = self.x, self.y
        k = int(np.clip(np.searchsorted(x, t, side="right") - 1, 0, len(x) - 2))
        if nu >= 2:
            return np.zeros(y.shape[1])
        dt = x[k + 1] - x[k]
        slope = (y[k + 1] - y[k]) / dt if dt > 0 else np.zeros(y.shape[1])
        if nu == 1:
            return slope
        return y[k] + (float(t) - x[k]) * slope


def open_sea(sea: Array, h: float, radius: float) -> Array:
    """The sea where a disk of ``radius`` fits (a morphological opening, Euclidean).

    Coves, narrow inlets and narrow straits (narrower than ``2 radius``) are left out:
    the fronts are planned on what remains, so that their level sets do not run up
    every inlet (a tongue as long as the inlet on each bank) but cut across it.
    """
    r = radius / h
    if r < 1.0:
        return sea.copy()
    core = distance_transform_edt(sea) > r
    if not core.any():
        return sea.copy()
    return (distance_transform_edt(~core) <= r) & sea


def narrows(sea: Array, swept: Array, grid: Grid, reach: float, radius: float,
            max_sentinels: int) -> tuple[Array, Array, Array]:
    """What the fronts leave out of ``sea``, and sentinels that close it off.

    Parameters
    ----------
    sea
        ``(ny, nx)`` cells that touch O.
    swept
        ``(ny, nx)`` cells the fronts sweep (the opened sea reached from the start set).
    reach
        A left-out part whose every cell is within ``reach`` (m) of a swept cell is seen
        by the chain passing it (``reach`` below the sure radius ``d_eff``).
    radius
        A sentinel's disk closes what lies within ``radius`` (m) of it: the parts farther
        from the swept sea get sentinels (greedy cover of the cells where they touch it).
    max_sentinels
        At most this many sentinels (the largest parts first).

    Returns
    -------
    sentinels, guarded, seen
        ``(s, 2)`` sentinel points (cell centres of the part, next to the swept sea);
        ``(ny, nx)`` cells of the parts that sentinels close off (never swept: not
        proven secure); ``(ny, nx)`` cells of the parts the chains see in passing.
    """
    from scipy.ndimage import label

    rest = sea & ~swept
    xc, yc = grid.centers()
    guarded = np.zeros_like(sea)
    seen = np.zeros_like(sea)
    if not rest.any() or not swept.any():
        return np.zeros((0, 2)), guarded, seen
    far = distance_transform_edt(~swept) * grid.h
    lab, k = label(rest, structure=np.ones((3, 3), bool))
    sizes = np.bincount(lab.ravel(), minlength=k + 1)
    maxfar = np.zeros(k + 1)
    np.maximum.at(maxfar, lab.ravel(), far.ravel())
    pts: list[Array] = []
    for comp in np.argsort(-sizes[1:]) + 1:
        cells = lab == comp
        if maxfar[comp] <= reach:
            seen |= cells
            continue
        ii, jj = np.nonzero(cells & (far <= 1.5 * grid.h))
        if not len(ii) or len(pts) >= max_sentinels:
            continue  # not closed off: it stays unproven, and may leak
        P = np.column_stack([xc[jj], yc[ii]])
        mine = []
        left = np.ones(len(P), bool)
        while left.any() and len(pts) + len(mine) < max_sentinels:
            q = P[np.flatnonzero(left)[0]]
            # the centre of what one disk closes, so that it sits mid-channel
            near = left & (np.linalg.norm(P - q, axis=1) <= 2.0 * radius)
            c = P[near].mean(axis=0)
            c = P[int(np.argmin(np.linalg.norm(P - c, axis=1)))]
            mine.append(c)
            left &= np.linalg.norm(P - c, axis=1) > radius
        if left.any():
            continue  # too wide a junction for the sentinels left
        pts.extend(mine)
        guarded |= cells
    return np.array(pts).reshape(-1, 2), guarded, seen


def chain_slots(curve: Array, closed: bool, robots: Array, end_ext: float, budget: float
                ) -> tuple[Array, Array, float]:
    """Slots for robots already near a front, moved toward equal spacing by at most ``budget``.

    Each robot keeps its place along the front (its projection on ``curve``, in arc
    length) and moves from it toward the equal-spacing slot of its rank by at most
    ``budget`` metres of arc length: a chain whose front lengthens, shortens or gains a
    robot re-spaces gradually, at the speed the robots have to spare, instead of all
    of it jumping to new equal-arc-length slots at once.

    Parameters
    ----------
    curve
        ``(K, 2)`` the front (smoothed, resampled finely).
    closed
        Whether the front is a loop.
    robots
        ``(m, 2)`` positions of the chain's robots.
    end_ext
        How far the front may stop short of the coast (m).
    budget
        Largest move along the front (m) toward the equal spacing.

    Returns
    -------
    slots, order, gap
        ``(m, 2)`` slots (in the order of ``robots``), the robots' ranks along the front,
        and the chain's largest planned gap (m, along the front, ends included).
    """
    m = len(robots)
    seg = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    L = float(cum[-1])
    if m == 0:
        return np.zeros((0, 2)), np.zeros(0, np.int64), math.inf
    if not L > 0:  # a front shrunk to a point: every robot goes there
        return np.repeat(curve[:1], m, axis=0), np.arange(m), 0.0
    from scipy.spatial import cKDTree

    _, iv = cKDTree(curve).query(robots)
    s = cum[iv]
    order = np.argsort(s, kind="stable")
    ss = s[order]
    if closed:
        c = L / m
        # the equal spacing nearest to where the robots are (a rotation of the loop)
        off = float(np.mean(ss - np.arange(m) * c))
        goal = off + np.arange(m) * c
    else:
        c = (L + 2.0 * end_ext) / m
        goal = -end_ext + (np.arange(m) + 0.5) * c
    new = ss + np.clip(goal - ss, -budget, budget)
    if closed:
        new = np.mod(new, L)
        srt = np.sort(new)
        gap = float(max(np.max(np.diff(srt), initial=0.0), L - srt[-1] + srt[0]))
    else:
        new = np.clip(new, 0.0, L)
        new = np.maximum.accumulate(new)  # keep the ranks
        gap = float(max(np.max(np.diff(new), initial=0.0), 2.0 * (new[0] + end_ext),
                        2.0 * (L - new[-1] + end_ext)))
    pts = np.column_stack([np.interp(new, cum, curve[:, 0]), np.interp(new, cum, curve[:, 1])])
    slots = np.empty_like(pts)
    slots[order] = pts
    rank = np.empty(m, np.int64)
    rank[order] = np.arange(m)
    return slots, rank, gap


def chain_gaps(points: Array, rank: Array, ends: Array | None, end_ext: float) -> float:
    """Largest distance between neighbours of a chain (by rank), ends included.

    ``ends`` (``(2, 2)``, or ``None`` for a loop): the front's two ends; an end robot
    counts twice its distance to its end plus ``end_ext`` (it must reach the coast with
    half a spacing, like the slots of :func:`arc_slots`).
    """
    if len(points) == 0:
        return math.inf
    p = np.empty_like(points)
    p[rank] = points
    g = np.linalg.norm(np.diff(p, axis=0), axis=1)
    gap = float(np.max(g, initial=0.0))
    if ends is None:
        if len(p) > 1:
            gap = max(gap, float(np.linalg.norm(p[0] - p[-1])))
        return gap
    e0 = float(np.linalg.norm(p[0] - ends[0])) + end_ext
    e1 = float(np.linalg.norm(p[-1] - ends[1])) + end_ext
    return max(gap, 2.0 * e0, 2.0 * e1)
