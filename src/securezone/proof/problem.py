"""The escape problem of a run: the world, the grid, the robots per sample (static data).

With the numba kernels that measure how far a point or a segment stays from the edges of O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numba as nb
import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from ..world.grid import Grid, WorldRaster, rasterize
from .run import positions_by_time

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
# The problem (static data) and per-step robot buckets
# =====================================================================================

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

    def edge_grid(self, eps: float) -> EdgeGrid:
        """The kernels' :class:`EdgeGrid` of this problem, segments kept ``eps`` off the edges."""
        g, ei = self.grid, self.edges
        return EdgeGrid(float(g.x0), float(g.y0), float(g.h), int(g.ny), int(g.nx), ei.has,
                        ei.start, ei.ids, ei.edges, float(eps))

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
        """The problem of a stored run (:meth:`securezone.proof.run.Run.load`).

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
            d=float(run.detection_range if d is None else d),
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
    cell away from a cell that lists it; :func:`segment_clear` scans the cells of a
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


class EdgeGrid(NamedTuple):
    """The edges of O on the grid, as the kernels take them (one argument, not ten).

    ``x0, y0, h, ny, nx``: the grid; ``has[c]``: cell ``c`` lists edges, which are
    ``ids[start[c]:start[c + 1]]``, rows of ``edges`` (``(m, 4)``: ``ax, ay, bx, by``);
    ``eps``: how far a kept segment stays from every edge.
    """

    x0: float
    y0: float
    h: float
    ny: int
    nx: int
    has: np.ndarray
    start: np.ndarray
    ids: np.ndarray
    edges: np.ndarray
    eps: float


@nb.njit(cache=True)
def segment_clear(ax, ay, bx, by, geo):
    """True if the segment [a, b] stays at least ``geo.eps`` away from every edge of O.

    With ``a`` inside O this proves the whole segment inside O (``geo``: :class:`EdgeGrid`).
    """
    x0, y0, h, ny, nx, has, estart, eids, E, eps = geo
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
def edge_clearance(x, y, x0, y0, h, ny, nx, estart, eids, E):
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
def edge_clearances(xs, ys, x0, y0, h, ny, nx, estart, eids, E):
    out = np.empty(xs.shape[0])
    for k in range(xs.shape[0]):
        out[k] = edge_clearance(xs[k], ys[k], x0, y0, h, ny, nx, estart, eids, E)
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
        cl = edge_clearances(px.ravel(), py.ravel(), grid.x0, grid.y0, h, grid.ny, grid.nx,
                         ei.start, ei.ids, ei.edges).reshape(px.shape)
        cl = np.where(inside, cl, -1.0)
        centre_ok = cl[:, 12] >= 0.05 * h
        best = np.where(centre_ok, 12, np.argmax(cl, axis=1))
        ok = cl[np.arange(len(ci)), best] > 1e-3 * h
        cell = ci * grid.nx + cj
        hx[cell[ok]] = px[np.arange(len(ci)), best][ok]
        hy[cell[ok]] = py[np.arange(len(ci)), best][ok]
    return hx, hy


