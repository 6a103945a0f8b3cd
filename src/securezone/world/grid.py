"""Regular grids over a metric world, and exact (safe-side) rasterization.

Border rule, used everywhere in securezone: cell ``(i, j)`` is the closed square
``[x0 + j h, x0 + (j+1) h] x [y0 + i h, y0 + (i+1) h]``; row ``i`` grows with
``y`` (draw with ``origin="lower"``). Everything outside the grid is outside the
world O, so no intruder can be there; grids made by :meth:`Grid.covering` keep a
margin of at least one cell that does not touch O.

Why one module of over 600 lines: the grid, the exact safe-side rasters of O and the
coastal-cell tables share one border rule and one set of exact cell/polygon predicates;
splitting them would put the rule in two places.
"""

from __future__ import annotations

import math
import mmap
import os
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..errors import InputError


def _njit(**kw):
    import numba

    return numba.njit(**kw)


#: Bytes of memory one cell costs in the observer (two float32 bounds, masks and
#: temporaries); used to refuse grids that would not fit.
BYTES_PER_CELL = 24


@dataclass(frozen=True)
class Grid:
    """A regular grid of square cells.

    Parameters
    ----------
    x0, y0
        Lower-left corner of cell ``(0, 0)`` (metres).
    h
        Cell side (metres).
    ny, nx
        Number of rows (along y) and columns (along x).
    """

    x0: float
    y0: float
    h: float
    ny: int
    nx: int

    @property
    def shape(self) -> tuple[int, int]:
        return (self.ny, self.nx)

    @property
    def cell_area(self) -> float:
        return self.h * self.h

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return (self.x0, self.y0, self.x0 + self.nx * self.h, self.y0 + self.ny * self.h)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(left, right, bottom, top)`` for ``matplotlib.imshow(origin="lower")``."""
        x0, y0, x1, y1 = self.bounds
        return (x0, x1, y0, y1)

    @classmethod
    def covering(
        cls,
        bounds: tuple[float, float, float, float],
        h: float,
        pad: int = 2,
        *,
        max_cells: int | None = None,
        what: str = "world",
    ) -> Grid:
        """The grid of cell side ``h`` aligned on multiples of ``h`` covering ``bounds``.

        ``pad`` cells are added on each side so that the border cells do not touch
        the world. Raises :class:`InputError` when the grid would not fit in memory.
        """
        if not (h > 0 and math.isfinite(h)):
            raise InputError(f"cell size must be a positive number of metres, got {h!r}")
        xmin, ymin, xmax, ymax = bounds
        if not all(math.isfinite(v) for v in bounds) or xmax < xmin or ymax < ymin:
            raise InputError(f"{what} bounds {bounds!r} are not a valid box")
        i0 = math.floor(xmin / h) - pad
        j0 = math.floor(ymin / h) - pad
        nx = math.ceil(xmax / h) + pad - i0
        ny = math.ceil(ymax / h) + pad - j0
        grid = cls(x0=i0 * h, y0=j0 * h, h=float(h), ny=int(ny), nx=int(nx))
        grid.check_memory(max_cells=max_cells)
        return grid

    def check_memory(self, *, max_cells: int | None = None, bytes_per_cell: int = BYTES_PER_CELL):
        """Refuse a grid that would need more memory than this machine has."""
        n = self.ny * self.nx
        need = n * bytes_per_cell
        avail = available_memory()
        if (max_cells is not None and n > max_cells) or need > 0.8 * avail:
            raise InputError(
                f"a {self.ny} x {self.nx} grid of {self.h:g} m cells needs about "
                f"{need / 2**30:.1f} GiB but {avail / 2**30:.1f} GiB is available; "
                f"use a larger --cell (at least {self.h * math.sqrt(need / (0.5 * avail)):.0f} m)"
            )

    # --- coordinates -------------------------------------------------------------
    def centers(self) -> tuple[np.ndarray, np.ndarray]:
        """1-D arrays of cell-centre coordinates ``(xc[nx], yc[ny])``."""
        xc = self.x0 + (np.arange(self.nx) + 0.5) * self.h
        yc = self.y0 + (np.arange(self.ny) + 0.5) * self.h
        return xc, yc

    def cell_of(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Row and column of the cell holding each point (may be out of range)."""
        j = np.floor((np.asarray(x, float) - self.x0) / self.h).astype(np.int64)
        i = np.floor((np.asarray(y, float) - self.y0) / self.h).astype(np.int64)
        return i, j



#: the default cell keeps the grid under this many cells
DEFAULT_GRID_CELLS = 4e6


def default_cell(range_m: float, area_m2: float) -> float:
    """The one default cell rule of every command: ``d / 5``, or coarser to keep the grid
    under 4 M cells (rounded to 2 digits)."""
    return float(f"{max(range_m / 5.0, math.sqrt(area_m2 / DEFAULT_GRID_CELLS)):.2g}")


def available_memory() -> int:
    """Bytes of memory available now (``MemAvailable``), or 8 GiB if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 8 * 2**30


# --- exact rasterization -----------------------------------------------------------
def polygon_rings(geom: BaseGeometry) -> list[np.ndarray]:
    """Every ring (exteriors and holes) of a (multi)polygon, as ``(k, 2)`` coordinates."""
    rings = []
    for poly in getattr(geom, "geoms", [geom]):
        if poly.is_empty:
            continue
        if poly.geom_type != "Polygon":
            rings.extend(polygon_rings(poly))
            continue
        rings.append(np.asarray(poly.exterior.coords)[:, :2])
        rings.extend(np.asarray(r.coords)[:, :2] for r in poly.interiors)
    return rings


def boundary_cells(grid: Grid, geom: BaseGeometry) -> np.ndarray:
    """Boolean mask of the cells whose interior may meet the boundary of ``geom``.

    A segment meets the cells holding its end points and the two cells on either
    side of each grid line it crosses; coordinates within 1e-9 cell of a grid line
    count on both sides, so the mask can only be too large (safe), except that a
    segment lying along a grid line (within 1e-9 cell) marks nothing: it meets no
    cell's interior, and the centre test decides the cells on both sides.
    """
    mask = np.zeros(grid.shape, dtype=bool)
    h = grid.h
    eps = 1e-9
    for ring in polygon_rings(geom):
        u = (ring[:, 0] - grid.x0) / h  # column coordinate
        v = (ring[:, 1] - grid.y0) / h  # row coordinate
        pu, pv = u[:-1], v[:-1]
        qu, qv = u[1:], v[1:]
        # A segment lying along a grid line meets no cell's interior: the cells on
        # either side are decided by their centres (their closed squares are inside
        # or outside the closed set on each side).
        along = ((np.abs(pu - qu) < eps) & (np.abs(pu - np.round(pu)) < eps)) | (
            (np.abs(pv - qv) < eps) & (np.abs(pv - np.round(pv)) < eps)
        )
        pu, pv, qu, qv = pu[~along], pv[~along], qu[~along], qv[~along]
        pts_i: list[np.ndarray] = []
        pts_j: list[np.ndarray] = []
        for a, b in (
            (np.floor(pv - eps), np.floor(pu - eps)),
            (np.floor(pv + eps), np.floor(pu + eps)),
        ):
            pts_i.append(a)
            pts_j.append(b)
        for s0, s1, t0, t1, vertical in (
            (pu, qu, pv, qv, True),
            (pv, qv, pu, qu, False),
        ):
            lo = np.minimum(s0, s1)
            hi = np.maximum(s0, s1)
            k0 = np.ceil(lo - eps).astype(np.int64)
            k1 = np.floor(hi + eps).astype(np.int64)
            cnt = np.maximum(k1 - k0 + 1, 0)
            if cnt.sum() == 0:
                continue
            seg = np.repeat(np.arange(len(s0)), cnt)
            off = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            k = k0[seg] + off
            ds = s1[seg] - s0[seg]
            with np.errstate(divide="ignore", invalid="ignore"):
                w = np.where(ds != 0, (k - s0[seg]) / ds, 0.0)
            w = np.clip(w, 0.0, 1.0)
            t = t0[seg] + w * (t1[seg] - t0[seg])
            for line_side in (k - 1, k):
                for tt in (np.floor(t - eps), np.floor(t + eps)):
                    if vertical:
                        pts_i.append(tt)
                        pts_j.append(line_side.astype(float))
                    else:
                        pts_i.append(line_side.astype(float))
                        pts_j.append(tt)
        ii = np.concatenate(pts_i).astype(np.int64)
        jj = np.concatenate(pts_j).astype(np.int64)
        ok = (ii >= 0) & (ii < grid.ny) & (jj >= 0) & (jj < grid.nx)
        mask[ii[ok], jj[ok]] = True
    return mask


def _center_fill(grid: Grid, geom: BaseGeometry) -> np.ndarray:
    """Cells whose centre lies inside ``geom`` (even-odd rule over all rings)."""
    rings = polygon_rings(geom)
    if not rings:
        return np.zeros(grid.shape, dtype=bool)
    segs = np.concatenate([np.column_stack([r[:-1], r[1:]]) for r in rings])
    # segment end points in cell units, rows along y
    u0 = (segs[:, 0] - grid.x0) / grid.h
    v0 = (segs[:, 1] - grid.y0) / grid.h
    u1 = (segs[:, 2] - grid.x0) / grid.h
    v1 = (segs[:, 3] - grid.y0) / grid.h
    return _scanline_fill(u0, v0, u1, v1, grid.ny, grid.nx)


@_njit(cache=True)
def _scanline_fill(u0, v0, u1, v1, ny, nx):
    """Even-odd scanline fill at cell centres (half-open rule on vertices)."""
    out = np.zeros((ny, nx), dtype=np.bool_)
    n = u0.shape[0]
    lo = np.minimum(v0, v1)
    hi = np.maximum(v0, v1)
    order = np.argsort(lo)
    xs = np.empty(n, dtype=np.float64)
    for i in range(ny):
        yc = i + 0.5
        m = 0
        for k in range(n):
            s = order[k]
            if lo[s] > yc:
                break
            if hi[s] <= yc or v0[s] == v1[s]:
                continue
            if (v0[s] <= yc) != (v1[s] <= yc):
                w = (yc - v0[s]) / (v1[s] - v0[s])
                xs[m] = u0[s] + w * (u1[s] - u0[s])
                m += 1
        if m < 2:
            continue
        xx = np.sort(xs[:m])
        for q in range(0, m - 1, 2):
            a = int(math.ceil(xx[q] - 0.5))
            b = int(math.floor(xx[q + 1] - 0.5))
            a = max(a, 0)
            b = min(b, nx - 1)
            for j in range(a, b + 1):
                out[i, j] = not out[i, j]
    return out


def lazy_zeros(shape, dtype) -> np.ndarray:
    """A zeroed array whose memory the OS provides on first write.

    An anonymous mapping without huge pages: the pages of a large grid that no
    computation writes (open sea far from every robot) are never touched, which on
    a virtual machine is most of the cost of a large array.
    """
    n = int(np.prod(shape)) * np.dtype(dtype).itemsize
    if n < 1 << 22:
        return np.zeros(shape, dtype)
    return np.frombuffer(mmap.mmap(-1, n), dtype=dtype).reshape(shape)


#: Vertices kept of the convex hull of a coastal cell's sea part; a hull with more
#: is replaced by its bounding box's corners (farther from any point: safe).
HULL_MAX = 8
#: Sub-squares per side of a coastal cell in :attr:`CoastCells.sub` (a 64-bit mask):
#: where in a coastal cell X may lie, to an eighth of a cell (a coast at 45° cuts the
#: cells' bounding boxes to nothing, so this is what keeps X off the land there).
COAST_SUB = 8


@dataclass(frozen=True)
class CoastCells:
    """What the sea holds of each coastal cell (cells met by the boundary of O).

    Intruders stay in O, so a coastal cell only needs judging on ``cell ∩ O``: its
    part on land holds nobody (issue 10). Each description *contains* ``cell ∩ O``
    (widened by ``1e-7 h`` against rounding), so bounds computed from it are safe.

    Attributes
    ----------
    index
        ``int32`` grid: 0 for a cell that is not coastal, else ``1 +`` its row in
        the tables below.
    bbox
        ``(m, 4)``: ``x0, y0, x1, y1`` of the bounding box of ``cell ∩ O``, in metres
        relative to the grid's origin (the kernels' frame).
    hull
        ``(m, HULL_MAX, 2)``: vertices (same frame) of a convex polygon containing
        ``cell ∩ O``: its convex hull, or the bounding box when the hull has more than
        ``HULL_MAX`` vertices; ``nhull`` says how many rows are used.
    sub
        ``uint64``: bit ``a * COAST_SUB + b`` is set when sub-square ``(a, b)`` (row
        ``a`` along y, column ``b`` along x) may meet O.
    edges
        ``(m, 4, 2)``: the part of each edge (west, east, south, north) in O, as an
        interval ``[v0, v1]`` of its coordinate along the edge (y for west and east, x
        for south and north; metres from the grid's origin), empty (``v0 > v1``) when
        it is not one segment. A neighbour's bound frees a strip of this cell only
        where the edge between them is sea (the strip's points are then within that
        bound of a point of the neighbour's sea part).
    corners
        ``uint8``: which corners lie in O (1 south-west, 2 south-east, 4 north-west,
        8 north-east), for the quarter disks of the corner neighbours.
    """

    index: np.ndarray
    bbox: np.ndarray
    hull: np.ndarray
    nhull: np.ndarray
    sub: np.ndarray
    edges: np.ndarray
    corners: np.ndarray

    @property
    def tables(self) -> tuple:
        """The arguments the observer's kernels take (one tuple)."""
        return (self.index, self.bbox, self.hull, self.nhull, self.sub, self.edges, self.corners)

    @classmethod
    def empty(cls, shape: tuple[int, int]) -> CoastCells:
        return cls(
            index=lazy_zeros(shape, np.int32),
            bbox=np.zeros((1, 4)),
            hull=np.zeros((1, HULL_MAX, 2)),
            nhull=np.zeros(1, np.int64),
            sub=np.zeros(1, np.uint64),
            edges=np.zeros((1, 4, 2)),
            corners=np.zeros(1, np.uint8),
        )


def _coast_cells(grid: Grid, ii, jj, pieces, cells) -> CoastCells:
    """Describe ``cell ∩ O`` for each coastal cell (``pieces``: those intersections)."""
    h = grid.h
    m = len(ii)
    coast = CoastCells.empty(grid.shape)
    if m == 0:
        return coast
    pad = 1e-7 * h
    xl = grid.x0 + jj * h
    yb = grid.y0 + ii * h
    polygonal = np.array([g.geom_type in ("Polygon", "MultiPolygon") and not g.is_empty for g in pieces])
    # a piece of zero area (O only touches the cell) or an odd result: the whole cell
    real = polygonal & (shapely.area(pieces) > 0)
    pieces = np.where(real, pieces, cells)
    b = shapely.bounds(pieces)
    bbox = np.column_stack([b[:, 0] - pad, b[:, 1] - pad, b[:, 2] + pad, b[:, 3] + pad])
    bbox[:, 0] = np.maximum(bbox[:, 0], xl) - grid.x0
    bbox[:, 1] = np.maximum(bbox[:, 1], yb) - grid.y0
    bbox[:, 2] = np.minimum(bbox[:, 2], xl + h) - grid.x0
    bbox[:, 3] = np.minimum(bbox[:, 3], yb + h) - grid.y0
    hull = np.zeros((m, HULL_MAX, 2))
    nhull = np.zeros(m, np.int64)
    hulls = shapely.convex_hull(pieces)
    # widen the hull (mitre joins: the result contains the round buffer) against rounding
    hulls = shapely.buffer(hulls, pad, join_style="mitre", mitre_limit=10.0)
    for k, g in enumerate(hulls):
        v = shapely.get_coordinates(g.exterior if g.geom_type == "Polygon" else g)
        if len(v) > 1 and np.array_equal(v[0], v[-1]):
            v = v[:-1]
        if g.geom_type != "Polygon" or len(v) > HULL_MAX or len(v) < 3:
            x0, y0, x1, y1 = bbox[k]
            v = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]) + (grid.x0, grid.y0)
        hull[k, : len(v)] = v - (grid.x0, grid.y0)
        nhull[k] = len(v)
    # sub-squares that may meet O (a sliver wider than the rounding counts)
    s = h / COAST_SUB
    a, bb = np.divmod(np.arange(COAST_SUB * COAST_SUB), COAST_SUB)
    sx0 = xl[:, None] + bb[None, :] * s - pad
    sy0 = yb[:, None] + a[None, :] * s - pad
    subs = shapely.box(sx0, sy0, sx0 + s + 2 * pad, sy0 + s + 2 * pad)
    hit = shapely.intersects(subs, np.asarray(pieces)[:, None])
    sub = (hit.astype(np.uint64) << np.arange(COAST_SUB * COAST_SUB, dtype=np.uint64)).sum(
        axis=1, dtype=np.uint64
    )
    # the sea part of each edge, as one interval along it (exact GEOS intersections)
    x_r, y_t = xl + h, yb + h
    ends = [
        (xl, yb, xl, y_t, 1), (x_r, yb, x_r, y_t, 1),  # west, east: along y
        (xl, yb, x_r, yb, 0), (xl, y_t, x_r, y_t, 0),  # south, north: along x
    ]
    edges = np.empty((m, 4, 2))
    edges[:, :, 0] = np.inf
    edges[:, :, 1] = -np.inf
    for side, (ax, ay, bx, by, along) in enumerate(ends):
        lines = shapely.linestrings(np.stack([np.column_stack([ax, ay]), np.column_stack([bx, by])], 1))
        part = shapely.intersection(lines, np.asarray(pieces))
        ok = (shapely.get_type_id(part) == 1) & ~shapely.is_empty(part)  # one LineString
        bnd = shapely.bounds(part)
        lo = (bnd[:, 1] - grid.y0) if along else (bnd[:, 0] - grid.x0)
        hi = (bnd[:, 3] - grid.y0) if along else (bnd[:, 2] - grid.x0)
        edges[ok, side, 0] = lo[ok]
        edges[ok, side, 1] = hi[ok]
    cx = np.column_stack([xl, xl + h, xl, xl + h])
    cy = np.column_stack([yb, yb, yb + h, yb + h])
    cin = shapely.intersects_xy(np.asarray(pieces)[:, None], cx, cy)
    corners = (cin.astype(np.uint32) << np.arange(4, dtype=np.uint32)).sum(axis=1)
    # a cell O only touches was described by its whole square: claim nothing for it
    edges[~real, :, 0] = np.inf
    edges[~real, :, 1] = -np.inf
    corners[~real] = 0
    index = coast.index
    index[ii, jj] = np.arange(1, m + 1, dtype=np.int32)
    return CoastCells(index=index, bbox=bbox, hull=hull, nhull=nhull, sub=sub,
                      edges=edges, corners=corners.astype(np.uint8))


@dataclass(frozen=True)
class WorldRaster:
    """The world O on a grid, rounded both ways.

    Attributes
    ----------
    inner
        Cells entirely inside O (closed squares inside the closed set O).
    outer
        Cells that touch O.
    boundary_fraction
        Area of ``cell ∩ O`` divided by the cell area (exact, from shapely) on the
        cells that touch O without being wholly inside it, 0 elsewhere.
    """

    grid: Grid
    inner: np.ndarray
    outer: np.ndarray
    boundary_fraction: np.ndarray
    coast: CoastCells | None = None

    @cached_property
    def fraction(self) -> np.ndarray:
        """Area of ``cell ∩ O`` divided by the cell area, for every cell (float32)."""
        f = self.inner.astype(np.float32)
        f += self.boundary_fraction
        return f

    @cached_property
    def area(self) -> float:
        """Area of O in m² (exact up to floating point; summed once: a pass, the summary
        and the recorder ask for it, and at 8192² cells each sum took 0.2 s)."""
        n = np.count_nonzero(self.inner)
        return float((n + self.boundary_fraction.sum(dtype=np.float64)) * self.grid.cell_area)

    def area_of(self, mask: np.ndarray) -> float:
        """Area in m² of ``O ∩ union(cells in mask)``."""
        n = np.count_nonzero(self.inner & mask)
        b = self.boundary_fraction[mask].sum(dtype=np.float64)
        return float((n + b) * self.grid.cell_area)


def rasterize(grid: Grid, geom: BaseGeometry, tile: int = 64) -> WorldRaster:
    """Exact inner and outer rasters of ``geom`` on ``grid`` (no centre sampling).

    Cells not met by the boundary are wholly inside or wholly outside, so their
    centre decides; cells met by the boundary touch O (outer) and are not wholly
    inside it (inner). Partial-cell areas are computed with shapely on the boundary
    cells only, against the polygon clipped to ``tile``-cell blocks.
    """
    crossed = boundary_cells(grid, geom)
    inside = _center_fill(grid, geom)
    ii, jj = np.nonzero(crossed)
    # in place (no grid-sized temporaries): inner = inside minus crossed, outer = both
    inner = np.greater(inside, crossed, out=inside)
    outer = np.logical_or(inner, crossed, out=crossed)
    fraction = lazy_zeros(grid.shape, np.float32)  # written on boundary cells only
    all_i, all_j, all_pieces, all_cells = [], [], [], []
    if len(ii):
        shapely.prepare(geom)
        order = np.lexsort((jj // tile, ii // tile))
        ii, jj = ii[order], jj[order]
        bi, bj = ii // tile, jj // tile
        starts = np.flatnonzero(np.r_[True, (bi[1:] != bi[:-1]) | (bj[1:] != bj[:-1])])
        ends = np.r_[starts[1:], len(ii)]
        h = grid.h
        for s, e in zip(starts, ends, strict=True):
            ti, tj = bi[s], bj[s]
            piece = shapely.clip_by_rect(
                geom,
                grid.x0 + tj * tile * h,
                grid.y0 + ti * tile * h,
                grid.x0 + (tj + 1) * tile * h,
                grid.y0 + (ti + 1) * tile * h,
            )
            ci, cj = ii[s:e], jj[s:e]
            boxes = shapely.box(
                grid.x0 + cj * h, grid.y0 + ci * h, grid.x0 + (cj + 1) * h, grid.y0 + (ci + 1) * h
            )
            parts = shapely.intersection(boxes, piece)
            fraction[ci, cj] = shapely.area(parts) / (h * h)
            all_i.append(ci)
            all_j.append(cj)
            all_pieces.append(parts)
            all_cells.append(boxes)
    part = 0.0  # the crossed cells' fractions, summed
    if all_i:
        ci, cj = np.concatenate(all_i), np.concatenate(all_j)
        coast = _coast_cells(grid, ci, cj, np.concatenate(all_pieces), np.concatenate(all_cells))
        part = fraction[ci, cj].sum(dtype=np.float64)
    else:
        coast = CoastCells.empty(grid.shape)
    wr = WorldRaster(grid=grid, inner=inner, outer=outer, boundary_fraction=fraction, coast=coast)
    # the area from the crossed cells only: summing the whole fraction grid would map each
    # of its untouched pages (0.3 s at 8192² cells); stored in cached_property's own slot
    wr.__dict__["area"] = float((np.count_nonzero(inner) + part) * grid.cell_area)
    return wr


# --- from cells back to vector geometry ----------------------------------------------
@_njit(cache=True)
def _count_runs(mask):
    n = 0
    ny, nx = mask.shape
    for i in range(ny):
        prev = False
        for j in range(nx):
            v = mask[i, j]
            if v and not prev:
                n += 1
            prev = v
    return n


@_njit(cache=True)
def _fill_runs(mask, ri, rs, re_):
    n = 0
    ny, nx = mask.shape
    for i in range(ny):
        prev = False
        for j in range(nx):
            v = mask[i, j]
            if v and not prev:
                ri[n] = i
                rs[n] = j
            elif prev and not v:
                re_[n] = j
                n += 1
            prev = v
        if prev:
            re_[n] = nx
            n += 1


def _row_runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runs of True cells along each row: (row, first column, one past the last)."""
    n = _count_runs(mask)
    ri = np.empty(n, np.int64)
    rs = np.empty(n, np.int64)
    re_ = np.empty(n, np.int64)
    _fill_runs(mask, ri, rs, re_)
    return ri, rs, re_


def _cropped(grid: Grid, mask: np.ndarray) -> tuple[Grid, np.ndarray] | None:
    """The grid and the mask cut to the bounding box of the set cells (``None``: none)."""
    mask = np.asarray(mask, dtype=bool)
    rows = np.flatnonzero(mask.any(axis=1))
    if not len(rows):
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    if rows[0] == 0 and cols[0] == 0 and rows[-1] == mask.shape[0] - 1 and cols[-1] == mask.shape[1] - 1:
        return grid, mask
    sub = Grid(x0=grid.x0 + cols[0] * grid.h, y0=grid.y0 + rows[0] * grid.h, h=grid.h,
               ny=int(rows[-1] - rows[0] + 1), nx=int(cols[-1] - cols[0] + 1))
    return sub, np.ascontiguousarray(mask[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1])


def mask_to_geometry(grid: Grid, mask: np.ndarray) -> BaseGeometry:
    """The exact union of the cell squares in ``mask`` as a (Multi)Polygon.

    The cells' outlines are traced along the cell edges (GDAL's polygonize through
    ``rasterio.features.shapes``, one polygon a 4-connected region, with its holes):
    the same point set as the union of the squares, with the same corners (the cells'
    bounding box's origin plus ``j h``), 3x faster than unioning them on the 1 km Bay
    of Biscay's possible sets. Where the tracing gives an invalid polygon (a ring that
    touches itself at a corner), the squares' union is what this returns
    (:func:`union_of_cells`).
    """
    cut = _cropped(grid, mask)
    if cut is None:
        return shapely.MultiPolygon()
    sub, m = cut
    from rasterio.features import shapes
    from rasterio.transform import Affine

    # (col, row) -> (x0 + col h, y0 + row h): rows go up in y, as the grid's do
    tr = Affine(sub.h, 0.0, sub.x0, 0.0, sub.h, sub.y0)
    polys = [shapely.geometry.shape(g)
             for g, _ in shapes(m.view(np.uint8), mask=m, connectivity=4, transform=tr)]
    geom = polys[0] if len(polys) == 1 else shapely.MultiPolygon(polys)
    return geom if geom.is_valid else _union_of_runs(sub, m)


def union_of_cells(grid: Grid, mask: np.ndarray) -> BaseGeometry:
    """:func:`mask_to_geometry` by GEOS: runs of cells along each row are merged with
    identical runs of the rows above, and the rectangles are unioned."""
    cut = _cropped(grid, mask)
    return shapely.MultiPolygon() if cut is None else _union_of_runs(*cut)


def _union_of_runs(grid: Grid, mask: np.ndarray) -> BaseGeometry:
    """:func:`union_of_cells` of a mask whose set cells touch all four sides."""
    ri, rs, re_ = _row_runs(mask)
    # runs (row, start, end) sorted by row then start; merge identical runs vertically
    runs: dict[tuple[int, int], int] = {}
    rects: list[tuple[int, int, int, int]] = []  # (row0, row1, c0, c1)
    open_runs: dict[tuple[int, int], int] = {}
    row_prev = -2
    for r, a, b in zip(ri.tolist(), rs.tolist(), re_.tolist(), strict=True):
        if r != row_prev:
            if r != row_prev + 1:
                open_runs = {}
            runs, open_runs = open_runs, {}
            row_prev = r
        key = (a, b)
        if key in runs:
            idx = runs.pop(key)
            r0, _, c0, c1 = rects[idx]
            rects[idx] = (r0, r + 1, c0, c1)
        else:
            idx = len(rects)
            rects.append((r, r + 1, a, b))
        open_runs[key] = idx
    arr = np.asarray(rects, dtype=np.float64)
    h = grid.h
    boxes = shapely.box(
        grid.x0 + arr[:, 2] * h,
        grid.y0 + arr[:, 0] * h,
        grid.x0 + arr[:, 3] * h,
        grid.y0 + arr[:, 1] * h,
    )
    return shapely.union_all(boxes, grid_size=None)
