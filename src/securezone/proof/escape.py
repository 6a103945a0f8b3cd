r"""Witness paths for the escape problem (the dual of the secure zone, paper section 5).

The observer of eq. (2) claims that no intruder can be in the secure zone
``S(t) = O \ X(t)``. The dual claim, *tightness*, is that every point outside ``S``
can really be reached. A **witness** for a point ``p`` at sample ``k_T`` is a sampled
intruder trajectory ``q_0, ..., q_{k_T} = p`` (one vertex per sample time) with

- ``|q_{k+1} - q_k| <= vbar (t_{k+1} - t_k)`` (eq. 13 with ``F = D(0, vbar)``), the true
  ``vbar``, not the observer's safe-side speed;
- every segment ``[q_k, q_{k+1}]`` inside the closed world O (exact vector geometry);
- every ``q_k`` strictly farther than the full range ``d`` from every robot position
  recorded at ``t_k`` (eq. 11: ``g_a(x) = |x - a| \notin [0, d]``).

A witness proves ``p \in X(t_{k_T})`` for the continuous problem, so no correct
observer may report ``p`` secure; a point that the raster calls possible but that has
no witness lies in the **uncertainty band** between the guaranteed answer and the truth.

How witnesses are found
-----------------------
:class:`WitnessSearch` builds an inner approximation of the true ``X(t_k)`` made of
*realized* points, each with an explicit trajectory, forward in time. Every cell ``c``
of the grid keeps at most one **anchor** ``A_k(c)``: a realized point near the cell's
*home* ``h(c)`` (its centre, or a point of ``c ∩ O`` away from the coast), at most
``cap = vbar dt + 2 h`` from it. One step, for each cell that can change:

1. candidates are the anchors of the cells within ``m`` cells (its own first), each
   moved straight toward ``h(c)`` by ``vbar dt`` (or onto ``h(c)`` when nearer);
2. a candidate ending inside a detection disk at ``t_{k+1}`` is pulled back along its
   ray to just outside the disk (only sample times are observed, so jumping over a
   disk between samples is allowed, as in eq. 2); one whose segment would leave O
   (tested against the polygon's edges, not the raster) is shortened, down to staying;
3. the cell keeps the valid candidate nearest to ``h(c)`` (candidates are tried best
   first by their distance ignoring disks and coast, at most ``max_eval`` of them).

The move toward ``h(c)`` shortens ``|A - h(c)|`` by exactly ``vbar dt``, which is what the
dilation of eq. (2) does to the distance to X, so the realized front advances at the
true speed for any ``vbar dt`` (0.1 cell or 3.7 cells) and the lag does not pile up
with the number of steps; the candidates from neighbours are the Lipschitz relaxation
``|A(c') - h(c)| <= |A(c') - h(c')| + |h(c') - h(c)|``. Only cells near robots and near
anchors that moved are visited, so a step costs what the front costs.

A target ``p`` at ``k_T`` is reached from an anchor of a nearby cell at ``k_T - j``
(``j = 1, 2, ...``) by a straight, constant-speed final approach whose intermediate
vertices are checked against the disks. Parents are stored sparsely (only where a cell
took a neighbour's anchor); a path is traced back through them and its vertices are
recomputed forward with the same arithmetic. The possible sets stored by the observer
are *not* used to build witnesses: they only classify the points without one (secure
or uncertainty band), so a witness into the reported secure zone is a counterexample to
the guarantee, not an artefact. Every returned path is checked by :func:`check_witness`,
written from the definition above with shapely, independently of the search.

With the smoother (section 4.2), the complete possible set is ``X_f ∩ X_b``; a
*complete* witness also continues from ``p`` undetected to the last sample: the same
search run on reversed time gives the continuation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numba as nb
import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from ..world.grid import Grid, WorldRaster, rasterize

__all__ = [
    "Classified",
    "EdgeIndex",
    "EscapeProblem",
    "PossibleSets",
    "Witness",
    "WitnessResult",
    "WitnessSearch",
    "check_path",
    "check_witness",
    "classify_targets",
    "find_witnesses",
    "near_secure",
    "observer_settings",
    "positions_by_time",
    "sample_targets",
    "secure_mask",
    "witness_fraction",
]

# --- margins (fractions of the cell side h) ------------------------------------------
#: the search treats disks as ``d (1 + 1e-9) + DISK_MARGIN h``: points it keeps are
#: strictly outside the true disks even after rounding
DISK_MARGIN = 1e-6
#: a segment is kept only if it stays ``EDGE_MARGIN h`` away from every edge of O
EDGE_MARGIN = 1e-6
#: pull-back step outside a disk
PULL_BACK = 1e-5
#: moves use at most ``(1 - SPEED_MARGIN) vbar dt``
SPEED_MARGIN = 1e-9


# =====================================================================================
# The independent checker
# =====================================================================================
def check_witness(
    path,
    times,
    world_geom: BaseGeometry,
    positions_by_time: Sequence[np.ndarray],
    d: float,
    vbar: float,
    *,
    target=None,
) -> list[str]:
    """Check an intruder trajectory against the definition of a witness.

    Written from the definition only (no raster, no search code): shapely decides
    whether each segment lies in O, numpy computes distances.

    Parameters
    ----------
    path
        ``(n, 2)`` vertices ``q_0 .. q_{n-1}`` (metric frame), one per sample time.
    times
        ``(n,)`` sample times of the vertices, strictly increasing.
    world_geom
        The world O (closed set; Polygon or MultiPolygon, metric).
    positions_by_time
        ``n`` arrays ``(n_k, 2)``: the robot positions recorded at each vertex time.
    d
        Detection range (full, not shrunk): a vertex must be strictly farther than
        ``d`` from every robot at its time (eq. 11).
    vbar
        Intruder speed bound: ``|q_{k+1} - q_k| <= vbar (t_{k+1} - t_k)`` (eq. 13).
    target
        Optional ``(x, y)`` that the last vertex must equal.

    Returns
    -------
    list of str
        The problems found; empty when ``path`` is a witness.
    """
    problems: list[str] = []
    q = np.asarray(path, dtype=float)
    t = np.asarray(times, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2 or len(q) == 0:
        return [f"path must be an (n, 2) array of vertices, got shape {q.shape}"]
    if t.shape != (len(q),):
        return [f"{len(q)} vertices but {t.size} times"]
    if len(positions_by_time) != len(q):
        return [f"{len(q)} vertices but robot positions for {len(positions_by_time)} times"]
    if not np.isfinite(q).all():
        problems.append("non-finite vertex")
        return problems
    if len(t) > 1 and not np.all(np.diff(t) > 0):
        problems.append("times are not strictly increasing")
    if target is not None:
        tx, ty = float(target[0]), float(target[1])
        if not (q[-1, 0] == tx and q[-1, 1] == ty):
            problems.append(f"ends at ({float(q[-1, 0])!r}, {float(q[-1, 1])!r}), not at the "
                            f"target ({tx!r}, {ty!r})")
    # speed
    if len(q) > 1:
        step = np.hypot(np.diff(q[:, 0]), np.diff(q[:, 1]))
        allowed = vbar * (t[1:] - t[:-1])
        bad = np.flatnonzero(~(step <= allowed))
        for k in bad[:5]:
            problems.append(
                f"segment {k}->{k + 1}: {float(step[k])!r} m in {float(t[k + 1] - t[k])!r} s "
                f"exceeds vbar*dt = {float(allowed[k])!r} m"
            )
        if len(bad) > 5:
            problems.append(f"... and {len(bad) - 5} more segments too fast")
    # inside O: every segment (a point for a zero-length segment) covered by O
    if len(q) == 1:
        geoms = shapely.points(q)
    else:
        a, b = q[:-1], q[1:]
        same = (a[:, 0] == b[:, 0]) & (a[:, 1] == b[:, 1])
        geoms = np.empty(len(a), dtype=object)
        if (~same).any():
            geoms[~same] = shapely.linestrings(np.stack([a[~same], b[~same]], axis=1))
        if same.any():
            geoms[same] = shapely.points(a[same])
    inside = shapely.covers(world_geom, geoms)
    bad = np.flatnonzero(~inside)
    for k in bad[:5]:
        what = "vertex 0" if len(q) == 1 else f"segment {k}->{k + 1}"
        problems.append(f"{what} leaves the world O")
    if len(bad) > 5:
        problems.append(f"... and {len(bad) - 5} more segments leave O")
    # outside every detection disk at every sample time
    rows = [np.asarray(p, dtype=float).reshape(-1, 2) for p in positions_by_time]
    counts = np.array([len(r) for r in rows], np.int64)
    if counts.sum():
        rob = np.concatenate(rows)
        owner = np.repeat(np.arange(len(q)), counts)
        dist = np.hypot(rob[:, 0] - q[owner, 0], rob[:, 1] - q[owner, 1])
        seen = ~(dist > d)
        if seen.any():
            ks = np.unique(owner[seen])
            for k in ks[:5]:
                sel = np.flatnonzero(owner == k)
                i = sel[int(np.argmin(dist[sel]))]
                problems.append(
                    f"vertex {k} (t={t[k]:g}) is {float(dist[i])!r} m from robot position "
                    f"{rob[i].tolist()}: within the detection range {d!r}"
                )
            if len(ks) > 5:
                problems.append(f"... and {len(ks) - 5} more vertices seen by a robot")
    return problems


# =====================================================================================
# The problem (static data) and per-step robot buckets
# =====================================================================================
def positions_by_time(times: np.ndarray, pos_t, pos_x, pos_y) -> list[np.ndarray]:
    """Group detection rows by sample time.

    Parameters
    ----------
    times
        The run's sample times.
    pos_t, pos_x, pos_y
        One row per detection (time, metric position), in any order.

    Returns
    -------
    list of numpy.ndarray
        One ``(n_k, 2)`` array of robot positions per sample time.
    """
    pos_t = np.asarray(pos_t, float)
    order = np.argsort(pos_t, kind="stable")
    st = pos_t[order]
    xy = np.column_stack([np.asarray(pos_x, float)[order], np.asarray(pos_y, float)[order]])
    lo = np.searchsorted(st, times, side="left")
    hi = np.searchsorted(st, times, side="right")
    return [xy[a:b] for a, b in zip(lo, hi, strict=True)]


@dataclass
class EscapeProblem:
    """The data a witness search needs: O, its grid, the robots and the two bounds.

    Attributes
    ----------
    grid, geometry, raster
        The run's grid, O (metric) and O rasterized on the grid.
    times
        Sample times (increasing).
    positions
        One ``(n_k, 2)`` array of robot positions per sample time (metric frame).
    d, vbar
        Detection range and intruder speed bound (true values).
    mouth
        Open boundary (metric line) through which intruders may enter at any sample,
        or ``None`` for a closed O (the paper's default).
    """

    grid: Grid
    geometry: BaseGeometry
    raster: WorldRaster
    times: np.ndarray
    positions: list[np.ndarray]
    d: float
    vbar: float
    mouth: BaseGeometry | None = None
    _edges: EdgeIndex | None = field(default=None, repr=False)
    _homes: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, float)
        if len(self.times) != len(self.positions):
            raise InputError(f"{len(self.times)} sample times but positions for {len(self.positions)}")
        if len(self.times) > 1 and not np.all(np.diff(self.times) > 0):
            raise InputError("sample times must increase strictly")
        if not (math.isfinite(self.d) and self.d >= 0):
            raise InputError(f"detection range must be >= 0, got {self.d!r}")
        if not (math.isfinite(self.vbar) and self.vbar >= 0):
            raise InputError(f"intruder speed must be >= 0, got {self.vbar!r}")
        shapely.prepare(self.geometry)

    @classmethod
    def from_run(cls, run, *, d: float | None = None, vbar: float | None = None,
                 open_boundary: bool | None = None, raster: WorldRaster | None = None) -> EscapeProblem:
        """The problem of a stored run (:func:`securezone.proof.run.load_run`).

        ``d`` and ``vbar`` default to the run's range and intruder speed;
        ``open_boundary`` defaults to the run's ``open_boundary`` entry in run.json.
        """
        if open_boundary is None:
            open_boundary = bool(run.meta.get("open_boundary", False))
        mouth = run.world.mouth if open_boundary else None
        if open_boundary and mouth is None:
            raise InputError("the run has an open boundary but its world has no mouth line", str(run.path))
        geom = run.world.geometry
        return cls(
            grid=run.grid,
            geometry=geom,
            raster=raster if raster is not None else rasterize(run.grid, geom),
            times=np.asarray(run.times, float),
            positions=positions_by_time(run.times, run.pos_t, run.pos_x, run.pos_y),
            d=float(run.range if d is None else d),
            vbar=float(run.intruder_speed if vbar is None else vbar),
            mouth=mouth,
        )

    @property
    def edges(self) -> EdgeIndex:
        if self._edges is None:
            self._edges = EdgeIndex.build(self.grid, self.geometry)
        return self._edges

    @property
    def homes(self) -> tuple[np.ndarray, np.ndarray]:
        """``(hx, hy)`` per cell (flattened): the cell's home point, NaN outside O."""
        if self._homes is None:
            self._homes = _homes(self.grid, self.geometry, self.raster, self.edges)
        return self._homes

    def reversed(self) -> EscapeProblem:
        """The same problem on reversed time (``t -> -t``): for the anticausal search."""
        p = EscapeProblem(grid=self.grid, geometry=self.geometry, raster=self.raster,
                          times=-self.times[::-1], positions=list(self.positions[::-1]),
                          d=self.d, vbar=self.vbar, mouth=self.mouth)
        p._edges, p._homes = self._edges, self._homes
        return p


@dataclass(frozen=True)
class EdgeIndex:
    """The polygon edges of O, indexed by the cells they may pass near (CSR).

    Each edge is listed in every cell within one cell of a sample point of the edge
    (samples ``h/4`` apart), so every point of the edge lies in a cell at most one
    cell away from a cell that lists it; :func:`_clear` scans the cells of a
    segment's bounding box, which therefore meet every edge that can come near it.
    """

    edges: np.ndarray  # (E, 4) float64: ax, ay, bx, by
    start: np.ndarray  # (ny*nx + 1,) int64
    ids: np.ndarray  # int32 edge ids
    has: np.ndarray  # (ny*nx,) bool

    @classmethod
    def build(cls, grid: Grid, geom: BaseGeometry) -> EdgeIndex:
        rings = []
        for poly in getattr(geom, "geoms", [geom]):
            if poly.is_empty:
                continue
            rings.append(np.asarray(poly.exterior.coords)[:, :2])
            rings.extend(np.asarray(r.coords)[:, :2] for r in poly.interiors)
        if rings:
            segs = np.concatenate([np.column_stack([r[:-1], r[1:]]) for r in rings])
        else:
            segs = np.zeros((0, 4))
        h = grid.h
        ln = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
        ns = np.maximum(np.ceil(ln / (0.25 * h)).astype(np.int64), 1) + 1
        eid = np.repeat(np.arange(len(segs)), ns)
        off = np.arange(ns.sum()) - np.repeat(np.cumsum(ns) - ns, ns)
        w = off / (ns[eid] - 1)
        px = segs[eid, 0] + w * (segs[eid, 2] - segs[eid, 0])
        py = segs[eid, 1] + w * (segs[eid, 3] - segs[eid, 1])
        ci, cj = grid.cell_of(px, py)
        cells_e, cells_c = [], []
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                ii, jj = ci + di, cj + dj
                ok = (ii >= 0) & (ii < grid.ny) & (jj >= 0) & (jj < grid.nx)
                cells_e.append(eid[ok])
                cells_c.append(ii[ok] * grid.nx + jj[ok])
        ce = np.concatenate(cells_e)
        cc = np.concatenate(cells_c)
        key = np.unique(cc.astype(np.int64) * (len(segs) + 1) + ce)
        cc, ce = key // (len(segs) + 1), key % (len(segs) + 1)
        n = grid.ny * grid.nx
        counts = np.bincount(cc, minlength=n)
        start = np.zeros(n + 1, np.int64)
        np.cumsum(counts, out=start[1:])
        return cls(edges=np.ascontiguousarray(segs, dtype=np.float64), start=start,
                   ids=ce.astype(np.int32), has=counts > 0)


# =====================================================================================
# numba kernels: geometry
# =====================================================================================
@nb.njit(cache=True, inline="always")
def _pt_seg_d2(x, y, ax, ay, bx, by):
    dx = bx - ax
    dy = by - ay
    L2 = dx * dx + dy * dy
    if L2 > 0.0:
        w = ((x - ax) * dx + (y - ay) * dy) / L2
        if w < 0.0:
            w = 0.0
        elif w > 1.0:
            w = 1.0
    else:
        w = 0.0
    ex = ax + w * dx - x
    ey = ay + w * dy - y
    return ex * ex + ey * ey


@nb.njit(cache=True)
def _seg_near(ax, ay, bx, by, px, py, qx, qy, eps2):
    """True if segments [a, b] and [p, q] cross or come within ``sqrt(eps2)``."""
    d1 = (qx - px) * (ay - py) - (qy - py) * (ax - px)
    d2 = (qx - px) * (by - py) - (qy - py) * (bx - px)
    d3 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    d4 = (bx - ax) * (qy - ay) - (by - ay) * (qx - ax)
    if ((d1 > 0.0 and d2 < 0.0) or (d1 < 0.0 and d2 > 0.0)) and (
        (d3 > 0.0 and d4 < 0.0) or (d3 < 0.0 and d4 > 0.0)
    ):
        return True
    if _pt_seg_d2(ax, ay, px, py, qx, qy) <= eps2:
        return True
    if _pt_seg_d2(bx, by, px, py, qx, qy) <= eps2:
        return True
    if _pt_seg_d2(px, py, ax, ay, bx, by) <= eps2:
        return True
    if _pt_seg_d2(qx, qy, ax, ay, bx, by) <= eps2:
        return True
    return False


@nb.njit(cache=True)
def _clear(ax, ay, bx, by, x0, y0, h, ny, nx, has, estart, eids, E, eps):
    """True if the segment [a, b] stays at least ``eps`` away from every edge of O.

    With ``a`` inside O this proves the whole segment inside O.
    """
    j0 = int(math.floor((min(ax, bx) - eps - x0) / h))
    j1 = int(math.floor((max(ax, bx) + eps - x0) / h))
    i0 = int(math.floor((min(ay, by) - eps - y0) / h))
    i1 = int(math.floor((max(ay, by) + eps - y0) / h))
    if i0 < 0 or j0 < 0 or i1 >= ny or j1 >= nx:
        return False  # the grid covers O with a margin: leaving it means leaving O
    eps2 = eps * eps
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            c = i * nx + j
            if not has[c]:
                continue
            for q in range(estart[c], estart[c + 1]):
                e = eids[q]
                if _seg_near(ax, ay, bx, by, E[e, 0], E[e, 1], E[e, 2], E[e, 3], eps2):
                    return False
    return True


@nb.njit(cache=True)
def _edge_clearance(x, y, x0, y0, h, ny, nx, estart, eids, E):
    """Distance from (x, y) to the nearest edge listed in its cell (inf if none)."""
    j = int(math.floor((x - x0) / h))
    i = int(math.floor((y - y0) / h))
    best = np.inf
    if i < 0 or j < 0 or i >= ny or j >= nx:
        return 0.0
    c = i * nx + j
    for q in range(estart[c], estart[c + 1]):
        e = eids[q]
        d2 = _pt_seg_d2(x, y, E[e, 0], E[e, 1], E[e, 2], E[e, 3])
        if d2 < best:
            best = d2
    return math.sqrt(best)


@nb.njit(cache=True)
def _clearances(xs, ys, x0, y0, h, ny, nx, estart, eids, E):
    out = np.empty(xs.shape[0])
    for k in range(xs.shape[0]):
        out[k] = _edge_clearance(xs[k], ys[k], x0, y0, h, ny, nx, estart, eids, E)
    return out


def _homes(grid: Grid, geom: BaseGeometry, raster: WorldRaster, ei: EdgeIndex):
    """Home point of every cell of O: the centre, or a point of ``c ∩ O`` off the coast."""
    n = grid.ny * grid.nx
    hx = np.full(n, np.nan)
    hy = np.full(n, np.nan)
    xc, yc = grid.centers()
    inner = raster.inner.ravel()
    ii, jj = np.divmod(np.flatnonzero(inner), grid.nx)
    hx[inner] = xc[jj]
    hy[inner] = yc[ii]
    edge = (raster.outer & ~raster.inner).ravel()
    ci, cj = np.divmod(np.flatnonzero(edge), grid.nx)
    if len(ci):
        h = grid.h
        f = (np.arange(5) + 0.5) / 5  # 5 x 5 lattice; (2, 2) is the centre
        fu, fv = np.meshgrid(f, f)
        px = grid.x0 + (cj[:, None] + fu.ravel()[None, :]) * h
        py = grid.y0 + (ci[:, None] + fv.ravel()[None, :]) * h
        inside = shapely.contains_xy(geom, px, py)
        cl = _clearances(px.ravel(), py.ravel(), grid.x0, grid.y0, h, grid.ny, grid.nx,
                         ei.start, ei.ids, ei.edges).reshape(px.shape)
        cl = np.where(inside, cl, -1.0)
        centre_ok = cl[:, 12] >= 0.05 * h
        best = np.where(centre_ok, 12, np.argmax(cl, axis=1))
        ok = cl[np.arange(len(ci)), best] > 1e-3 * h
        cell = ci * grid.nx + cj
        hx[cell[ok]] = px[np.arange(len(ci)), best][ok]
        hy[cell[ok]] = py[np.arange(len(ci)), best][ok]
    return hx, hy


# =====================================================================================
# numba kernels: robots, moves, steps
# =====================================================================================
@nb.njit(cache=True)
def _buckets_all(rx, ry, off, bx0, by0, bs, nbx, nby):
    """Per-step robot buckets: ``order`` (global robot indices) and ``bstart`` (K, nb+1)."""
    K = off.shape[0] - 1
    nb_ = nbx * nby
    order = np.empty(rx.shape[0], np.int64)
    bstart = np.zeros((K, nb_ + 1), np.int64)
    key = np.empty(rx.shape[0], np.int64)
    for k in range(K):
        cnt = np.zeros(nb_, np.int64)
        for q in range(off[k], off[k + 1]):
            bx = int(math.floor((rx[q] - bx0) / bs))
            by = int(math.floor((ry[q] - by0) / bs))
            bx = min(max(bx, 0), nbx - 1)
            by = min(max(by, 0), nby - 1)
            key[q] = by * nbx + bx
            cnt[key[q]] += 1
        acc = 0
        for b in range(nb_):
            bstart[k, b] = off[k] + acc
            acc += cnt[b]
        bstart[k, nb_] = off[k] + acc
        fill = bstart[k, :nb_].copy()
        for q in range(off[k], off[k + 1]):
            order[fill[key[q]]] = q
            fill[key[q]] += 1
    return order, bstart


@nb.njit(cache=True)
def _in_disk(x, y, k, rx, ry, order, bstart, bx0, by0, bs, nbx, nby, dm2):
    """Index of a robot of step ``k`` within ``sqrt(dm2)`` of (x, y), or -1."""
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
def _advance(Ax, Ay, Hx, Hy, r, k, rx, ry, order, bstart, bx0, by0, bs, nbx, nby, dm2,
             x0, y0, h, ny, nx, has, estart, eids, E, eps, delta):
    """Move the realized point A toward H by at most ``r``, to a point outside the disks
    of step ``k`` along a segment that stays in O; return ``(ok, x, y)``."""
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
        hit = _in_disk(yx, yy, k, rx, ry, order, bstart, bx0, by0, bs, nbx, nby, dm2)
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
            if not _clear(Ax, Ay, yx, yy, x0, y0, h, ny, nx, has, estart, eids, E, eps):
                # the coast is in the way: go less far (in the end, stay where it is)
                s = 0.5 * s if s > 1e-3 * h else 0.0
                continue
        return True, yx, yy
    return False, Ax, Ay


@nb.njit(cache=True)
def _step(proc, nproc, ax, ay, valid, hx, hy, ny, nx, m, r, cap, k,
          rx, ry, order, bstart, bx0, by0, bs, nbx, nby, dm2,
          x0, y0, h, has, estart, eids, E, eps, delta,
          seed_cell, seed_x, seed_y, max_eval,
          out_c, out_x, out_y, out_v, out_p):
    """One step of the realized front; write the cells that change into ``out_*``.

    At most ``max_eval`` neighbour candidates are fully evaluated per cell, best
    first by their distance to the home ignoring disks and coast.
    """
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
            ok, yx, yy = _advance(ax[c], ay[c], Hx, Hy, r, k, rx, ry, order, bstart, bx0, by0,
                                  bs, nbx, nby, dm2, x0, y0, h, ny, nx, has, estart, eids, E,
                                  eps, delta)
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
                ok, yx, yy = _advance(ax[c2], ay[c2], Hx, Hy, r, k, rx, ry, order, bstart, bx0,
                                      by0, bs, nbx, nby, dm2, x0, y0, h, ny, nx, has, estart,
                                      eids, E, eps, delta)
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
                if _in_disk(sx, sy, k, rx, ry, order, bstart, bx0, by0, bs, nbx, nby, dm2) >= 0:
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
def _apply(nout, out_c, out_x, out_y, out_v, out_p, ax, ay, valid, hx, ny, nx, m_next, stamp,
           mark, nxt, nnext, rec_c, rec_p):
    """Apply the changes of one step; mark what the next step must visit; return
    ``(nnext, nrec)`` (records of cells that took another cell's anchor or entered)."""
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
def _mark_robots(k, off, rx, ry, radius, x0, y0, h, ny, nx, hx, stamp, mark, nxt, nnext):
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
def _mark_list(cells, hx, stamp, mark, nxt, nnext):
    for q in range(cells.shape[0]):
        c2 = cells[q]
        if stamp[c2] != mark and hx[c2] == hx[c2]:
            stamp[c2] = mark
            nxt[nnext] = c2
            nnext += 1
    return nnext


@nb.njit(cache=True)
def _init_anchors(hx, hy, ax, ay, valid, k, rx, ry, order, bstart, bx0, by0, bs, nbx, nby, dm2):
    n = hx.shape[0]
    for c in range(n):
        if hx[c] != hx[c]:
            valid[c] = False
            continue
        ax[c] = hx[c]
        ay[c] = hy[c]
        valid[c] = _in_disk(hx[c], hy[c], k, rx, ry, order, bstart, bx0, by0, bs, nbx, nby, dm2) < 0


@nb.njit(cache=True)
def _query(px, py, kq, J, states_x, states_y, states_v, reach, ny, nx, h, x0, y0,
           rx, ry, order, bstart, bx0, by0, bs, nbx, nby, dm2, has, estart, eids, E, eps,
           out_cell, out_j):
    """For each target: a cell whose anchor at ``kq - j`` reaches it by a straight,
    constant-speed approach (``reach[j]`` = sum of vbar dt over the last j steps)."""
    nt = px.shape[0]
    for t in range(nt):
        out_cell[t] = -1
        out_j[t] = 0
        x = px[t]
        y = py[t]
        if _in_disk(x, y, kq, rx, ry, order, bstart, bx0, by0, bs, nbx, nby, dm2) >= 0:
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
                        if _in_disk(qx, qy, kq - j + g, rx, ry, order, bstart, bx0, by0, bs,
                                    nbx, nby, dm2) >= 0:
                            ok = False
                            break
                    if not ok:
                        continue
                    if dd > 0.0 and not _clear(Ax, Ay, x, y, x0, y0, h, ny, nx, has, estart,
                                               eids, E, eps):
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
def _replay(chains, starts_k, x_start, y_start, hx, hy, reach1, rx, ry, order, bstart, bx0,
            by0, bs, nbx, nby, dm2, x0, y0, h, ny, nx, has, estart, eids, E, eps, delta,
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
                                  k, rx, ry, order, bstart, bx0, by0, bs, nbx, nby, dm2,
                                  x0, y0, h, ny, nx, has, estart, eids, E, eps, delta)
            if not ok:
                ok_out[t] = False
                break
            out_x[t, k] = yx
            out_y[t, k] = yy


# =====================================================================================
# The search
# =====================================================================================
@dataclass
class Witness:
    """An undetected intruder trajectory, one vertex per sample time.

    Attributes
    ----------
    points
        ``(n, 2)`` vertices (metric frame).
    times
        ``(n,)`` their sample times.
    start_index
        Index (in the run's times) of the first vertex: 0, or the sample at which the
        intruder entered through the open boundary.
    entry
        ``"initial"`` (in O at the first time) or ``"mouth"`` (entered through the mouth).
    """

    points: np.ndarray
    times: np.ndarray
    start_index: int = 0
    entry: str = "initial"


class WitnessSearch:
    """Forward search of realized points (see the module docstring).

    Parameters
    ----------
    problem
        :class:`EscapeProblem`.
    m
        Neighbourhood radius (cells) of the candidates; default ``ceil(vbar dt / h) + 1``.
    cap_cells
        Anchors are kept up to ``vbar dt + cap_cells h`` from their cell's home.
    max_eval
        Most neighbour candidates fully evaluated per cell and step.
    """

    def __init__(self, problem: EscapeProblem, *, m: int | None = None, cap_cells: float = 2.0,
                 max_eval: int = 4):
        self.p = problem
        self.max_eval = int(max_eval)
        self.m_fixed = m
        self.cap_cells = float(cap_cells)
        g = problem.grid
        d = problem.d
        self.dm = d * (1 + 1e-9) + DISK_MARGIN * g.h
        rows = [np.asarray(p, float).reshape(-1, 2) for p in problem.positions]
        self.off = np.zeros(len(rows) + 1, np.int64)
        np.cumsum([len(r) for r in rows], out=self.off[1:])
        allp = np.concatenate(rows) if len(rows) else np.zeros((0, 2))
        self.rx = np.ascontiguousarray(allp[:, 0])
        self.ry = np.ascontiguousarray(allp[:, 1])
        W = g.nx * g.h
        Hh = g.ny * g.h
        bs = max(self.dm, g.h, math.sqrt(W * Hh / 4096.0)) * (1 + 1e-9)
        self.bs = bs
        self.bx0 = g.x0 - bs
        self.by0 = g.y0 - bs
        self.nbx = int(math.ceil(W / bs)) + 3
        self.nby = int(math.ceil(Hh / bs)) + 3
        self.order, self.bstart = _buckets_all(self.rx, self.ry, self.off, self.bx0, self.by0,
                                               bs, self.nbx, self.nby)
        times = problem.times
        self.r = problem.vbar * (times[1:] - times[:-1])  # r[k]: reach of step k -> k+1
        # open boundary: seed points just inside O along the mouth
        self.seed_cell = np.zeros(0, np.int64)
        self.seed_x = np.zeros(0)
        self.seed_y = np.zeros(0)
        if problem.mouth is not None:
            self._seeds(problem.mouth)
        self.records: list[tuple[np.ndarray, np.ndarray]] = []
        self.x_init: np.ndarray | None = None
        self.y_init: np.ndarray | None = None
        self.stats: dict = {}

    # -- setup -------------------------------------------------------------------
    def _seeds(self, mouth: BaseGeometry) -> None:
        g = self.p.grid
        n = max(int(math.ceil(mouth.length / (g.h / 2))), 2)
        pts = shapely.get_coordinates(shapely.line_interpolate_point(mouth, np.linspace(0, mouth.length, n)))
        # nudge each point into O along the normal of the line
        nxt = shapely.get_coordinates(shapely.line_interpolate_point(
            mouth, np.clip(np.linspace(0, mouth.length, n) + 1e-3 * g.h, 0, mouth.length)))
        prv = shapely.get_coordinates(shapely.line_interpolate_point(
            mouth, np.clip(np.linspace(0, mouth.length, n) - 1e-3 * g.h, 0, mouth.length)))
        tx, ty = nxt[:, 0] - prv[:, 0], nxt[:, 1] - prv[:, 1]
        tl = np.maximum(np.hypot(tx, ty), 1e-300)
        nxv, nyv = -ty / tl, tx / tl
        eps = 1e-3 * g.h
        ei = self.p.edges
        keep_x, keep_y = [], []
        for sgn in (1.0, -1.0):
            qx = pts[:, 0] + sgn * eps * nxv
            qy = pts[:, 1] + sgn * eps * nyv
            ok = shapely.contains_xy(self.p.geometry, qx, qy)
            cl = _clearances(qx, qy, g.x0, g.y0, g.h, g.ny, g.nx, ei.start, ei.ids, ei.edges)
            ok &= cl > 2 * EDGE_MARGIN * g.h
            keep_x.append(qx[ok])
            keep_y.append(qy[ok])
        sx = np.concatenate(keep_x)
        sy = np.concatenate(keep_y)
        ci, cj = g.cell_of(sx, sy)
        cell = ci * g.nx + cj
        o = np.argsort(cell, kind="stable")
        self.seed_cell, self.seed_x, self.seed_y = cell[o].astype(np.int64), sx[o], sy[o]

    def _m(self, k: int) -> int:
        if self.m_fixed is not None:
            return int(self.m_fixed)
        r = self.r[k] if 0 <= k < len(self.r) else 0.0
        return int(math.ceil(r / self.p.grid.h)) + 1

    def _cap(self, k: int) -> float:
        r = self.r[k] if 0 <= k < len(self.r) else 0.0
        return r + self.cap_cells * self.p.grid.h

    def _geo_args(self):
        g = self.p.grid
        ei = self.p.edges
        return (g.x0, g.y0, g.h, ei.has, ei.start, ei.ids, ei.edges, EDGE_MARGIN * g.h,
                PULL_BACK * g.h)

    def _robot_args(self):
        return (self.rx, self.ry, self.order, self.bstart, self.bx0, self.by0, self.bs,
                self.nbx, self.nby, self.dm * self.dm)

    # -- the forward pass ----------------------------------------------------------
    def run(self, queries: dict[int, np.ndarray], *,
            keep: int | None = None) -> dict[int, list[Witness | None]]:
        """Run the search up to the last queried sample; answer the queries.

        Parameters
        ----------
        queries
            ``{k: (n, 2) targets}`` (metric frame), sample index to targets.
        keep
            How many past states to keep for the final approach (default: enough for
            ``2.5 h`` at the smallest recent ``vbar dt``, at most 64).

        Returns
        -------
        dict
            ``{k: [Witness or None per target]}``.
        """
        p = self.p
        g = p.grid
        K = len(p.times)
        ks = sorted(int(k) for k in queries)
        for k in ks:
            if not 0 <= k < K:
                raise InputError(f"sample index {k} out of range 0..{K - 1}")
        if not ks:
            return {}
        kmax = ks[-1]
        hx, hy = p.homes
        n = g.ny * g.nx
        ax = np.zeros(n)
        ay = np.zeros(n)
        valid = np.zeros(n, bool)
        rob = self._robot_args()
        x0, y0, h, has, estart, eids, E, eps, delta = self._geo_args()
        _init_anchors(hx, hy, ax, ay, valid, 0, *rob)
        # adopt neighbours' points inside the disks of t0 (no move: r = 0)
        stamp = np.zeros(n, np.int32)
        proc = np.empty(n, np.int64)
        nxt = np.empty(n, np.int64)
        out_c = np.empty(n, np.int64)
        out_x = np.empty(n)
        out_y = np.empty(n)
        out_v = np.empty(n, np.bool_)
        out_p = np.empty(n, np.int64)
        rec_c = np.empty(n, np.int64)
        rec_p = np.empty(n, np.int64)
        cap0 = self.cap_cells * h + (self.r[0] if len(self.r) else 0.0)
        m0 = int(math.ceil(cap0 / h)) + 1
        mark = 1
        nproc = _mark_robots(0, self.off, self.rx, self.ry, p.d + cap0 + 2 * h, x0, y0, h, g.ny, g.nx,
                             hx, stamp, mark, proc, 0)
        nout = _step(proc, nproc, ax, ay, valid, hx, hy, g.ny, g.nx, m0, 0.0, cap0, 0, *rob,
                     x0, y0, h, has, estart, eids, E, eps, delta,
                     np.zeros(0, np.int64), np.zeros(0), np.zeros(0), self.max_eval,
                     out_c, out_x, out_y, out_v, out_p)
        mark += 1
        nnext, _ = _apply(nout, out_c, out_x, out_y, out_v, out_p, ax, ay, valid, hx, g.ny, g.nx,
                          self._m(0), stamp, mark, nxt, 0, rec_c, rec_p)
        # entry cells (open boundary) are visited at every step
        seed_cells = np.unique(self.seed_cell)
        self.x_init = ax.copy()
        self.y_init = ay.copy()
        self.records = [(np.zeros(0, np.int64), np.zeros(0, np.int64))]
        # past states that the final approach of each query needs
        need: dict[int, int] = {}
        for kq in ks:
            if keep is not None:
                J = int(keep)
            else:
                rmin = float(np.min(self.r[max(kq - 64, 0):kq])) if kq > 0 else 0.0
                J = 64 if rmin <= 0 else min(int(math.ceil(2.5 * h / rmin)) + 1, 64)
            J = max(1, min(J, kq, int(1.5e9 // (17 * n))))
            need[kq] = J
        saved: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

        def _save(k: int) -> None:
            if any(kq - J <= k < kq for kq, J in need.items()):
                saved[k] = (ax.copy(), ay.copy(), valid.copy())
            later = [kq - J for kq, J in need.items() if kq > k]
            lo = min(later) if later else k + 1
            for kk in [kk for kk in saved if kk < lo]:
                del saved[kk]

        answers: dict[int, list[Witness | None]] = {}
        if 0 in queries:
            answers[0] = self._answer(0, np.asarray(queries[0], float).reshape(-1, 2), saved)
        _save(0)
        visited = 0
        for k in range(1, kmax + 1):
            # visit: the cells marked by the last step's changes (stamped ``mark``), the
            # cells near the robots of k - 1 and k, and the entry cells
            proc, nxt = nxt, proc
            nproc = nnext
            cap = self._cap(k - 1)
            rad = p.d + cap + 2 * h
            nproc = _mark_robots(k, self.off, self.rx, self.ry, rad, x0, y0, h, g.ny, g.nx, hx,
                                 stamp, mark, proc, nproc)
            nproc = _mark_robots(k - 1, self.off, self.rx, self.ry, rad, x0, y0, h, g.ny, g.nx, hx,
                                 stamp, mark, proc, nproc)
            if len(seed_cells):
                nproc = _mark_list(seed_cells, hx, stamp, mark, proc, nproc)
            visited += nproc
            nout = _step(proc, nproc, ax, ay, valid, hx, hy, g.ny, g.nx, self._m(k - 1),
                         float(self.r[k - 1]), cap, k, *rob, x0, y0, h, has, estart, eids, E, eps,
                         delta, self.seed_cell, self.seed_x, self.seed_y, self.max_eval,
                         out_c, out_x, out_y, out_v, out_p)
            mark += 1
            nnext, nrec = _apply(nout, out_c, out_x, out_y, out_v, out_p, ax, ay, valid, hx, g.ny,
                                 g.nx, self._m(k), stamp, mark, nxt, 0, rec_c, rec_p)
            o = np.argsort(rec_c[:nrec], kind="stable")
            self.records.append((rec_c[:nrec][o], rec_p[:nrec][o]))
            if k in queries:
                answers[k] = self._answer(k, np.asarray(queries[k], float).reshape(-1, 2), saved)
            _save(k)
        self.stats = {"visited_cells": int(visited), "steps": kmax,
                      "records": int(sum(len(c) for c, _ in self.records))}
        return answers

    # -- answering ----------------------------------------------------------------
    def _answer(self, kq: int, targets: np.ndarray, saved) -> list[Witness | None]:
        p = self.p
        g = p.grid
        nt = len(targets)
        res: list[Witness | None] = [None] * nt
        if nt == 0:
            return res
        inside = shapely.contains_xy(p.geometry, targets[:, 0], targets[:, 1])
        rob = self._robot_args()
        x0, y0, h, has, estart, eids, E, eps, delta = self._geo_args()
        if kq == 0:
            # any point of O outside the disks of t0 is its own witness
            for t in range(nt):
                if inside[t] and _in_disk(targets[t, 0], targets[t, 1], 0, *rob) < 0:
                    res[t] = Witness(points=targets[t:t + 1].copy(), times=p.times[:1].copy())
            return res
        J = 0
        while kq - 1 - J >= 0 and (kq - 1 - J) in saved:
            J += 1
        J = max(J, 1)
        sx = np.stack([saved[kq - 1 - s][0] for s in range(J)])
        sy = np.stack([saved[kq - 1 - s][1] for s in range(J)])
        sv = np.stack([saved[kq - 1 - s][2] for s in range(J)])
        reach = np.zeros(J + 1)
        for j in range(1, J + 1):
            reach[j] = reach[j - 1] + self.r[kq - j]
        cell = np.full(nt, -1, np.int64)
        jj = np.zeros(nt, np.int64)
        tx = np.ascontiguousarray(targets[:, 0])
        ty = np.ascontiguousarray(targets[:, 1])
        sel = np.flatnonzero(inside)
        if len(sel):
            c_sel = np.empty(len(sel), np.int64)
            j_sel = np.empty(len(sel), np.int64)
            _query(np.ascontiguousarray(tx[sel]), np.ascontiguousarray(ty[sel]), kq, J, sx, sy, sv,
                   reach, g.ny, g.nx, h, x0, y0, *rob, has, estart, eids, E, eps, c_sel, j_sel)
            cell[sel] = c_sel
            jj[sel] = j_sel
        found = np.flatnonzero(cell >= 0)
        if not len(found):
            return res
        paths = self.trace(cell[found], kq - jj[found])
        for q, t in enumerate(found):
            pts, k0, entry = paths[q]
            if pts is None:
                continue
            j = int(jj[t])
            A = pts[-1]
            tail = []
            for gidx in range(1, j):
                f = 1.0 - (reach[j - gidx] / reach[j] if reach[j] > 0 else 1.0)
                tail.append(A + (targets[t] - A) * f)
            tail.append(targets[t].copy())
            allp = np.vstack([pts, np.asarray(tail)])
            res[t] = Witness(points=allp, times=p.times[k0:kq + 1].copy(), start_index=k0, entry=entry)
        return res

    def trace(self, cells: np.ndarray, ks: np.ndarray) -> list[tuple[np.ndarray | None, int, str]]:
        """Trace anchors ``(cell, step)`` back to their start; recompute their vertices.

        Returns, per anchor, ``(points (ks - k0 + 1, 2), k0, entry)`` (points None if the
        recomputation failed).
        """
        p = self.p
        cells = np.asarray(cells, np.int64)
        ks = np.asarray(ks, np.int64)
        nt = len(cells)
        if nt == 0:
            return []
        K = int(ks.max()) + 1
        chains = np.full((nt, K), -1, np.int64)
        cur = cells.copy()
        active = np.ones(nt, bool)
        start_k = np.zeros(nt, np.int64)
        entry_seed = np.full(nt, -1, np.int64)
        for k in range(K - 1, -1, -1):
            at = active & (ks >= k)
            here = np.flatnonzero(at)
            chains[here, k] = cur[here]
            if k == 0:
                break
            rc, rp = self.records[k]
            if len(rc) and len(here):
                pos = np.searchsorted(rc, cur[here])
                pos = np.minimum(pos, len(rc) - 1)
                hit = rc[pos] == cur[here]
                par = np.where(hit, rp[pos], cur[here])
                ent = par <= -2
                if ent.any():
                    e = here[ent]
                    start_k[e] = k
                    entry_seed[e] = -2 - par[ent]
                    active[e] = False
                cur[here[~ent]] = par[~ent]
        xs = np.empty(nt)
        ys = np.empty(nt)
        for t in range(nt):
            if entry_seed[t] >= 0:
                xs[t] = self.seed_x[entry_seed[t]]
                ys[t] = self.seed_y[entry_seed[t]]
            else:
                c0 = chains[t, 0]
                xs[t] = self.x_init[c0]
                ys[t] = self.y_init[c0]
        for t in range(nt):
            chains[t, ks[t] + 1:] = -1
        hx, hy = p.homes
        rob = self._robot_args()
        x0, y0, h, has, estart, eids, E, eps, delta = self._geo_args()
        g = p.grid
        out_x = np.zeros((nt, K))
        out_y = np.zeros((nt, K))
        ok = np.zeros(nt, np.bool_)
        reach1 = np.ascontiguousarray(self.r[:max(K - 1, 1)]) if len(self.r) else np.zeros(1)
        _replay(chains, start_k, xs, ys, hx, hy, reach1, *rob, x0, y0, h, g.ny, g.nx, has, estart,
                eids, E, eps, delta, out_x, out_y, ok)
        out = []
        for t in range(nt):
            if not ok[t]:
                out.append((None, int(start_k[t]), "initial"))
                continue
            k0 = int(start_k[t])
            pts = np.column_stack([out_x[t, k0:ks[t] + 1], out_y[t, k0:ks[t] + 1]])
            out.append((pts, k0, "mouth" if entry_seed[t] >= 0 else "initial"))
        return out


# =====================================================================================
# Front ends: witnesses, classification, tightness
# =====================================================================================
@dataclass
class WitnessResult:
    """Answers of :func:`find_witnesses`.

    Attributes
    ----------
    witnesses
        ``{k: [Witness or None per target]}``.
    check_failures
        Paths the search produced that :func:`check_witness` rejected (dropped from
        ``witnesses``); non-zero means a bug of the search, never a weaker claim.
    problems
        The checker's messages for those paths.
    """

    witnesses: dict[int, list[Witness | None]]
    check_failures: int = 0
    problems: list[str] = field(default_factory=list)

    def __getitem__(self, k: int) -> list[Witness | None]:
        return self.witnesses[k]


def find_witnesses(problem: EscapeProblem, queries: dict[int, np.ndarray], *,
                   complete: bool = False, check: bool = True) -> WitnessResult:
    """Witnesses for targets at sample indices (``{k: (n, 2)}``, metric frame).

    Parameters
    ----------
    problem
        :class:`EscapeProblem`.
    queries
        Sample index to targets.
    complete
        Also require an undetected continuation from the target to the last sample
        (the smoother's sense of "possible", section 4.2); the returned path then
        runs to the last sample time (or to an exit through the open boundary).
    check
        Run :func:`check_witness` on every path; paths that fail are dropped and
        counted in :attr:`WitnessResult.check_failures`.
    """
    queries = {int(k): np.asarray(v, float).reshape(-1, 2) for k, v in queries.items()}
    ans = WitnessSearch(problem).run(queries)
    if complete:
        K = len(problem.times)
        rev = WitnessSearch(problem.reversed())
        rans = rev.run({K - 1 - k: v for k, v in queries.items()})
        for k in list(ans):
            merged: list[Witness | None] = []
            for w, b in zip(ans[k], rans[K - 1 - k], strict=True):
                if w is None or b is None:
                    merged.append(None)
                    continue
                tail = b.points[::-1]  # from the target at k onward (an exit through the
                pts = np.vstack([w.points, tail[1:]])  # mouth ends it early)
                times = np.concatenate([w.times, problem.times[k + 1:k + len(tail)]])
                merged.append(Witness(points=pts, times=times, start_index=w.start_index,
                                      entry=w.entry))
            ans[k] = merged
    res = WitnessResult(witnesses=ans)
    if check:
        for k, lst in ans.items():
            for i, w in enumerate(lst):
                if w is None:
                    continue
                probs = check_path(problem, w, target=queries[k][i])
                if probs:
                    res.check_failures += 1
                    res.problems.extend(probs[:3])
                    lst[i] = None
    return res


def check_path(problem: EscapeProblem, w: Witness, *, target=None) -> list[str]:
    """:func:`check_witness` on a :class:`Witness` of ``problem``.

    Also checks that the path passes through ``target`` (the last vertex of a forward
    witness, an inner one of a complete witness), and that a path entering through the
    open boundary starts within ``vbar dt`` of the mouth.

    Returns
    -------
    list of str
        The problems found; empty when the path is a witness.
    """
    k0 = w.start_index
    pos = problem.positions[k0:k0 + len(w.points)]
    probs = check_witness(w.points, w.times, problem.geometry, pos, problem.d, problem.vbar)
    if target is not None:
        # the target is one of the vertices (the last for forward witnesses)
        tx, ty = float(target[0]), float(target[1])
        if not np.any((w.points[:, 0] == tx) & (w.points[:, 1] == ty)):
            probs.append("the path does not pass through the target")
    if w.entry == "mouth":
        if problem.mouth is None:
            probs.append("enters through a mouth but the problem has no open boundary")
        elif k0 > 0:
            dt = problem.times[k0] - problem.times[k0 - 1]
            if not problem.mouth.distance(shapely.Point(w.points[0])) <= problem.vbar * dt:
                probs.append("the entry point is farther from the mouth than vbar*dt")
    elif k0 != 0:
        probs.append("a path that does not enter through the mouth must start at the first time")
    return probs


@dataclass
class Classified:
    """Targets sorted into witness / uncertainty band / secure at one sample."""

    k: int
    targets: np.ndarray
    status: np.ndarray  # str: "witness", "band", "secure", "outside"
    witnesses: list[Witness | None]
    in_band_zone: np.ndarray  # bool: within ``band_cells`` of the secure zone
    witness_in_secure: np.ndarray  # bool: a witness into a reported secure cell (unsound!)

    def counts(self) -> dict[str, int]:
        return {s: int(np.sum(self.status == s)) for s in ("witness", "band", "secure", "outside")}


def secure_mask(raster: WorldRaster, possible: np.ndarray) -> np.ndarray:
    """Guaranteed secure cells (eq. 3): cells of O (outer raster) not in the possible set."""
    return raster.outer & ~possible


def near_secure(secure: np.ndarray, band_cells: int) -> np.ndarray:
    """Cells within ``band_cells`` (Chebyshev) of a secure cell."""
    if band_cells <= 0 or not secure.any():
        return secure.copy()
    from scipy import ndimage

    return ndimage.binary_dilation(secure, structure=np.ones((2 * band_cells + 1,) * 2, bool))


def classify_targets(problem: EscapeProblem, k: int, targets: np.ndarray, possible: np.ndarray,
                     witnesses: list[Witness | None], *, band_cells: int = 2) -> Classified:
    """Sort targets at sample ``k`` by what is known about them.

    Parameters
    ----------
    problem
        :class:`EscapeProblem`.
    k
        Sample index.
    targets
        ``(n, 2)`` points (metric).
    possible
        The raster possible set at ``k`` (bool grid).
    witnesses
        One :class:`Witness` or None per target.
    band_cells
        Width of the band along the secure zone flagged in ``in_band_zone``.

    Returns
    -------
    Classified
        ``"witness"`` (a witness exists); without one ``"secure"`` (its cell is reported
        secure) or ``"band"`` (the uncertainty band); ``"outside"`` if not in O.
    """
    g = problem.grid
    targets = np.asarray(targets, float).reshape(-1, 2)
    ci, cj = g.cell_of(targets[:, 0], targets[:, 1])
    ok = (ci >= 0) & (ci < g.ny) & (cj >= 0) & (cj < g.nx)
    inO = ok & shapely.contains_xy(problem.geometry, targets[:, 0], targets[:, 1])
    sec = secure_mask(problem.raster, possible)
    cis, cjs = np.clip(ci, 0, g.ny - 1), np.clip(cj, 0, g.nx - 1)
    in_sec = ok & sec[cis, cjs]
    near = ok & near_secure(sec, band_cells)[cis, cjs]
    status = np.full(len(targets), "band", dtype=object)
    status[in_sec] = "secure"
    has = np.array([w is not None for w in witnesses], bool)
    status[has] = "witness"
    status[~inO] = "outside"
    return Classified(k=k, targets=targets, status=status.astype(str), witnesses=witnesses,
                      in_band_zone=near, witness_in_secure=has & in_sec)


def sample_targets(raster: WorldRaster, mask: np.ndarray, n: int, rng: np.random.Generator,
                   geometry: BaseGeometry | None = None) -> np.ndarray:
    """``n`` points uniform (by area) in ``O ∩ union(cells of mask)``.

    Cells are drawn with weights equal to their area in O, points uniformly in the
    cell, and points outside O (when ``geometry`` is given) are redrawn.
    """
    g = raster.grid
    w = np.where(mask, raster.fraction, 0).ravel().astype(np.float64)
    if n <= 0 or w.sum() <= 0:
        return np.zeros((0, 2))
    w /= w.sum()
    out = np.zeros((0, 2))
    for _ in range(50):
        need = n - len(out)
        if need <= 0:
            break
        m = max(2 * need, 16)
        c = rng.choice(len(w), size=m, p=w)
        i, j = np.divmod(c, g.nx)
        x = g.x0 + (j + rng.random(m)) * g.h
        y = g.y0 + (i + rng.random(m)) * g.h
        if geometry is not None:
            keep = shapely.contains_xy(geometry, x, y)
            x, y = x[keep], y[keep]
        out = np.vstack([out, np.column_stack([x, y])[:need]])
    return out[:n]


def witness_fraction(problem: EscapeProblem, possible: np.ndarray, k: int, n: int,
                     rng: np.random.Generator, *, band_cells: int = 2,
                     complete: bool = False) -> dict:
    """Tightness: the fraction of sampled points of X (by area) that have a witness.

    Parameters
    ----------
    problem
        :class:`EscapeProblem`.
    possible
        Raster possible set at ``k`` (the forward one, or forward ∩ backward).
    k
        Sample index.
    n
        Number of points sampled in the possible set.
    rng
        Random generator.
    band_cells
        Width (cells) of the band along the secure zone's boundary that is reported
        apart.
    complete
        Require complete witnesses (smoothed runs).

    Returns
    -------
    dict
        ``all`` (fraction over all sampled points), ``outside_band`` (over the points
        farther than ``band_cells`` cells from the secure zone), the counts, and the
        classified targets under ``"classified"``.
    """
    targets = sample_targets(problem.raster, possible, n, rng, problem.geometry)
    ans = find_witnesses(problem, {k: targets}, complete=complete)
    cl = classify_targets(problem, k, targets, possible, ans[k], band_cells=band_cells)
    has = cl.status == "witness"
    far = ~cl.in_band_zone
    return {
        "k": int(k),
        "time": float(problem.times[k]),
        "samples": int(len(targets)),
        "all": float(has.mean()) if len(has) else 1.0,
        "outside_band": float(has[far].mean()) if far.any() else 1.0,
        "samples_outside_band": int(far.sum()),
        "band_cells": int(band_cells),
        "witness": int(has.sum()),
        "witness_outside_band": int((has & far).sum()),
        "witness_in_secure": int(np.sum(cl.witness_in_secure)),
        "check_failures": int(ans.check_failures),
        "classified": cl,
    }


# =====================================================================================
# Run folders: possible sets (stored or recomputed)
# =====================================================================================
def observer_settings(run):
    """The :class:`~securezone.observer.ObserverSettings` a stored run was made with."""
    from ..observer import ObserverSettings
    from ..observer.visibility import occlusion_of

    open_b = bool(run.meta.get("open_boundary", False))
    # runs made before line-of-sight footprints (issue 17) used plain disks
    occl = bool(run.meta.get("occlusion", False))
    return ObserverSettings(
        range=float(run.range),
        intruder_speed=float(run.intruder_speed),
        position_error=float(run.position_error),
        scale_min=float(run.world.frame.scale_min),
        scale_max=float(run.world.frame.scale_max),
        open_boundary=run.world.mouth if open_b else None,
        open_boundary_margin=run.world.margin_m,
        occlusion=occlusion_of(run.world, float(run.range), float(run.grid.h), occl),
    )


class PossibleSets:
    """The possible sets of a run at every sample: stored ones, or recomputed.

    Runs too large to store their sets (``possible`` is None in run.npz) are run
    again through :func:`securezone.observer.pipeline.run_pass` (forward, and backward when
    the run was smoothed).

    Parameters
    ----------
    run
        A :class:`~securezone.proof.run.RunRecord`.
    raster
        O on the run's grid (rasterized again if not given).
    smoothed
        Use forward ∩ backward when the run has the backward sets (default: when the
        run was smoothed).
    """

    def __init__(self, run, raster: WorldRaster | None = None, *, smoothed: bool | None = None):
        self.run = run
        self.nx = run.grid.nx
        self.raster = raster if raster is not None else rasterize(run.grid, run.world.geometry)
        fwd, bwd = run.possible, run.possible_backward
        want_bwd = bool(run.meta.get("smoothed", bwd is not None)) if smoothed is None else smoothed
        if fwd is None or (want_bwd and bwd is None and run.meta.get("smoothed")):
            from ..observer.pipeline import run_pass

            s = observer_settings(run)
            pos = positions_by_time(run.times, run.pos_t, run.pos_x, run.pos_y)
            if fwd is None:
                fwd = run_pass(self.raster, s, run.times, pos, store_possible=True).possible
            if want_bwd and bwd is None:
                bwd = run_pass(self.raster, s, run.times, pos, reverse=True,
                               store_possible=True).possible
        self.forward = fwd
        self.backward = bwd if want_bwd else None
        self.smoothed = self.backward is not None

    def __len__(self) -> int:
        return len(self.forward)

    def mask(self, k: int, *, smoothed: bool | None = None) -> np.ndarray:
        """Cells that may hold an undetected intruder at sample ``k`` (bool grid)."""
        m = np.unpackbits(self.forward[k], axis=-1, count=self.nx).astype(bool)
        if (self.smoothed if smoothed is None else smoothed) and self.backward is not None:
            m &= np.unpackbits(self.backward[k], axis=-1, count=self.nx).astype(bool)
        return m

    def secure(self, k: int, *, smoothed: bool | None = None) -> np.ndarray:
        """The reported (guaranteed) secure zone at ``k``: cells of O not possible."""
        return self.raster.outer & ~self.mask(k, smoothed=smoothed)
