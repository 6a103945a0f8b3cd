r"""Line-of-sight detection footprints: land blocks detection (issue 17).

The paper's footprint of a robot at ``a`` is the disk ``g_a^{-1}([0, d])`` (eq. 11): a
hydrophone or a sonar does not hear through a headland or an island, so here the
footprint is the part of the disk that is *visible* from ``a``:

.. math:: V(a) = \{x : |x - a| \le d,\ [a, x] \subset O\}

(land, islands included, and the world's outer boundary where it is coast are the
obstacles). The observer's inner bound (:mod:`securezone.observer.bound`) uses it in
place of the plain disk raise of eq. (12) for every robot with land within ``d``.

Which cells count as seen (safe side)
-------------------------------------
A cell ``Q`` counts as seen only if every point of ``Q ∩ O`` is within ``d`` and
visible from ``a``. With the boundary of O cut into edges oriented with O on their
left, a point ``x`` of O is hidden from ``a`` exactly when the segment ``[a, x]``
*re-enters* O before ``x``: its last crossing of the boundary goes from outside O
to inside O, through an edge ``e`` that faces away from ``a`` (``a`` lies on the
outer side of ``e``'s line; a *back-facing* edge), and ``x`` lies in ``e``'s shadow

.. math:: W_a(e) = \{a + t\,(w - a) : w \in e,\ t \ge 1\}.

Conversely every point of O in such a shadow is hidden. So the hidden part of O is
``O ∩ ⋃ W_a(e)`` over the back-facing edges, and a cell is seen when its farthest
corner is within ``d`` and the closed square misses every such shadow (exact
separating-axis test between a square and the convex wedge; the square is tested
whole, not only its part in O, which can only call fewer cells seen). Each edge is
lengthened by a hair at both ends so that a ray through a vertex is always caught.
A robot over land sees nothing: the first crossing of each ray re-enters O.

With a position error ``E > 0`` the robot may be anywhere in ``D(a, E)``; a cell then
counts as seen only if the convex hull of the square ``a + [-E, E]^2`` and the cell
(which holds every segment from a possible position to a point of the cell) meets no
edge that faces away from some point of that square (by the argument above, only such
an edge can hide a point of O from that point).

The raise
---------
After this detection X lies outside the disk or in a shadow (or on an open boundary),
so for a seen cell ``c`` (eq. 2 and 12, the bound ``T <= dist(c, X)`` of
:mod:`securezone.observer.bound`)

.. math:: T(c) \ge \min\big(d - \max_{p \in c} |p - a|,\ \min_e \operatorname{dist}(c, W_a(e))\big),

with the exact square-to-wedge distance (the wedges are convex: nearest between a
vertex of one and an edge of the other), and the gap to the cells of an open
boundary. With a position error the wedges are not used: the second term is the gap
to the cells that meet the disk and are not seen (an exact Euclidean distance
transform, squares to squares).

Partly hidden cells
-------------------
Without position error or open boundary, a cell of X that meets a disk but that no
robot sees whole is judged on its ``CSUB x CSUB`` sub-squares (:func:`_union_bound`):
after the sample, X lies in ``X(t_{k-1}) + r D`` and outside every robot's ``V(a)``,
so a sub-square may hold X only if no robot sees it whole and it lies within
``r = vbar dt`` of a sub-square that may have held X at the last sample
(:class:`SubcellState` keeps those of each such cell for one sample). A cell left with
none is raised; X behind a sliding shadow edge then moves ``r`` a step at the
resolution ``h / CSUB``, not a whole cell.

The outer approximation keeps the plain disk of radius ``d + E``: it over-estimates
what was seen, which is what an outer bound may do.

Why one module of over 1,000 lines: the shadow-wedge geometry, its numba kernels,
the safe-side rasterization and the sub-square union over the same wedges are one
derivation (the proof of the inner bound reads them together); the kernels are short
and named after the steps above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from .kernels import CSUB, INF32, TILE, down32

#: how much each edge is lengthened at both ends (metres, plus a relative part)
EXTEND_M = 1e-3
#: margin (metres) of the separating-axis tests: a near touch counts as a hit
TOL_M = 1e-6


@dataclass(frozen=True, eq=False)
class Coast:
    """The boundary of the world O as oriented edges (O on the left), bucketed.

    Attributes
    ----------
    px, py, qx, qy
        Edge ends (metric frame), ``(m,)`` float64 each.
    bx0, by0, bsize
        Origin and side of the square buckets of the spatial index.
    bstart, bend, items
        CSR index: the edges whose bounding box meets bucket ``(r, c)`` are
        ``items[bstart[r, c]:bend[r, c]]``.
    """

    px: np.ndarray
    py: np.ndarray
    qx: np.ndarray
    qy: np.ndarray
    bx0: float
    by0: float
    bsize: float
    bstart: np.ndarray
    bend: np.ndarray
    items: np.ndarray
    estamp: np.ndarray  # int64 scratch of the kernels: one stamp per edge, then the last
    # stamp used (a stale match would skip an edge: stamps are never reused)

    @property
    def n_edges(self) -> int:
        return int(self.px.shape[0])

    @classmethod
    def from_geometry(cls, world: BaseGeometry, bucket_m: float) -> Coast:
        """Edges of every ring of ``world`` (Polygon or MultiPolygon), bucketed by ``bucket_m``.

        Every ring counts, mouths included: treating an open mouth as an obstacle
        can only call fewer cells seen.
        """
        if not (math.isfinite(bucket_m) and bucket_m > 0):
            raise InputError(f"coast bucket size must be positive, got {bucket_m!r}")
        geom = shapely.orient_polygons(world) if hasattr(shapely, "orient_polygons") else None
        if geom is None:
            from shapely.geometry.polygon import orient

            polys = getattr(world, "geoms", [world])
            geom = shapely.MultiPolygon([orient(p, 1.0) for p in polys if not p.is_empty])
        ends = []
        for p in getattr(geom, "geoms", [geom]):
            if p.is_empty:
                continue
            for ring in [p.exterior, *p.interiors]:
                c = shapely.get_coordinates(ring)
                if len(c) >= 2:
                    ends.append(np.hstack([c[:-1], c[1:]]))
        e = np.vstack(ends) if ends else np.zeros((0, 4))
        keep = (e[:, 0] != e[:, 2]) | (e[:, 1] != e[:, 3])
        e = e[keep]
        m = len(e)
        if m == 0:
            z = np.zeros((1, 1), np.int64)
            return cls(*(np.zeros(0) for _ in range(4)), 0.0, 0.0, float(bucket_m), z, z,
                       np.zeros(0, np.int64), np.zeros(1, np.int64))
        xmin = np.minimum(e[:, 0], e[:, 2])
        xmax = np.maximum(e[:, 0], e[:, 2])
        ymin = np.minimum(e[:, 1], e[:, 3])
        ymax = np.maximum(e[:, 1], e[:, 3])
        bs = float(bucket_m)
        bx0 = float(xmin.min()) - bs
        by0 = float(ymin.min()) - bs
        c0 = np.floor((xmin - bx0) / bs).astype(np.int64)
        c1 = np.floor((xmax - bx0) / bs).astype(np.int64)
        r0 = np.floor((ymin - by0) / bs).astype(np.int64)
        r1 = np.floor((ymax - by0) / bs).astype(np.int64)
        nbx = int(c1.max()) + 2
        nby = int(r1.max()) + 2
        keys, ids = [], []
        for dr in range(int((r1 - r0).max()) + 1):
            for dc in range(int((c1 - c0).max()) + 1):
                ok = (r0 + dr <= r1) & (c0 + dc <= c1)
                keys.append((r0[ok] + dr) * nbx + c0[ok] + dc)
                ids.append(np.nonzero(ok)[0])
        key = np.concatenate(keys)
        idx = np.concatenate(ids)
        order = np.argsort(key, kind="stable")
        counts = np.bincount(key, minlength=nbx * nby)
        end = np.cumsum(counts)
        return cls(
            px=np.ascontiguousarray(e[:, 0]),
            py=np.ascontiguousarray(e[:, 1]),
            qx=np.ascontiguousarray(e[:, 2]),
            qy=np.ascontiguousarray(e[:, 3]),
            bx0=bx0,
            by0=by0,
            bsize=bs,
            bstart=(end - counts).reshape(nby, nbx).astype(np.int64),
            bend=end.reshape(nby, nbx).astype(np.int64),
            items=idx[order].astype(np.int64),
            estamp=np.concatenate([np.full(m, -1, np.int64), np.zeros(1, np.int64)]),
        )

    def args(self) -> tuple:
        """The index as the kernels take it."""
        return (self.px, self.py, self.qx, self.qy, self.bx0, self.by0, self.bsize,
                self.bstart, self.bend, self.items)

    def near(self, px: np.ndarray, py: np.ndarray, reach: float) -> np.ndarray:
        """Per robot: is a coast edge within ``reach`` metres?"""
        if self.n_edges == 0:
            return np.zeros(px.shape[0], bool)
        return near_land(px, py, float(reach), *self.args())


@dataclass(frozen=True)
class Occlusion:
    """Settings of the line-of-sight footprints.

    Parameters
    ----------
    coast
        The world's boundary edges (:meth:`Coast.from_geometry`).
    """

    coast: Coast

    @classmethod
    def for_world(cls, world: BaseGeometry, range_m: float, cell_m: float) -> Occlusion:
        """Occlusion by the land of ``world``, indexed for a detection range ``range_m``."""
        return cls(Coast.from_geometry(world, max(float(range_m), 16.0 * float(cell_m))))


def occlusion_for(world: BaseGeometry, range_m: float, cell_m: float,
                  enabled: bool = True) -> Occlusion | None:
    """The :class:`Occlusion` of ``world`` (metric frame), or ``None`` when nothing can
    block a line of sight: occlusion turned off, or a convex world without holes (no
    edge of a convex set faces away from a point inside it).
    """
    if not enabled or world.is_empty:
        return None
    parts = list(getattr(world, "geoms", [world]))
    if len(parts) == 1 and not list(parts[0].interiors):
        hull = world.convex_hull.area
        if hull - world.area <= 1e-9 * hull:
            return None
    return Occlusion.for_world(world, range_m, cell_m)


def world_settings(world, cell_m: float, *, detection_range: float, intruder_speed: float,
                   position_error: float = 0.0, open_boundary: bool = False,
                   occlusion: bool = True, union: bool = False):
    """The observer settings (eq. 2) for a :class:`securezone.world.sea.World` on cells of
    ``cell_m``: the frame's scale factors, the mouth (when ``open_boundary``) with the
    world's margin, and line of sight (:func:`occlusion_of`) unless ``occlusion`` is off
    (``union``: :attr:`~securezone.observer.bound.ObserverSettings.union_geometry`)."""
    from .bound import ObserverSettings

    return ObserverSettings(
        detection_range=float(detection_range), intruder_speed=float(intruder_speed),
        position_error=float(position_error),
        scale_min=float(world.frame.scale_min), scale_max=float(world.frame.scale_max),
        open_boundary=world.mouth if open_boundary else None,
        open_boundary_margin=world.margin_m,
        occlusion=occlusion_of(world, float(detection_range), float(cell_m), occlusion),
        union_geometry=bool(union),
    )


def occlusion_of(world, range_m: float, cell_m: float, enabled: bool = True) -> Occlusion | None:
    """:func:`occlusion_for` a :class:`securezone.world.sea.World`, with land on the safe side.

    Obstacles must be over-approximated (a thinner headland hides less). A world whose
    metric sea was grown to hold the true sea (``margin_m > 0``: lon/lat edges and
    their projection's chord error) is therefore not used as is: the edges come from
    its densified projection shrunk by twice the chord error (and 1 %, 1 mm more for
    GEOS's chords), so that the sea used here lies inside the true sea.
    """
    geom = world.geometry
    margin = float(getattr(world, "margin_m", 0.0) or 0.0)
    src = getattr(world, "source", None)
    bounded = getattr(world.frame, "geometry_to_metric_bounded", None)
    if enabled and margin > 0 and src is not None and bounded is not None:
        metric, err = bounded(src)
        geom = shapely.buffer(metric, -(2.0 * err * 1.01 + 2e-3))
    return occlusion_for(geom, range_m, cell_m, enabled)


# --- kernels ------------------------------------------------------------------------
@nb.njit(cache=True, inline="always")
def _wedge_box(ax, ay, sx, sy, tx, ty):
    """Bounding box of the shadow wedge of edge ``s -> t`` seen from ``a`` (unbounded
    on the sides the wedge opens toward)."""
    w0 = sx - ax
    w1 = tx - ax
    xlo = -np.inf if min(w0, w1) < 0 else min(sx, tx)
    xhi = np.inf if max(w0, w1) > 0 else max(sx, tx)
    w0 = sy - ay
    w1 = ty - ay
    ylo = -np.inf if min(w0, w1) < 0 else min(sy, ty)
    yhi = np.inf if max(w0, w1) > 0 else max(sy, ty)
    return xlo, xhi, ylo, yhi


@nb.njit(cache=True, inline="always")
def _seg_dist(ax, ay, px, py, qx, qy):
    """Distance from ``a`` to the segment ``[p, q]``."""
    ux = qx - px
    uy = qy - py
    L2 = ux * ux + uy * uy
    t = ((ax - px) * ux + (ay - py) * uy) / L2 if L2 > 0 else 0.0
    t = min(max(t, 0.0), 1.0)
    dx = px + t * ux - ax
    dy = py + t * uy - ay
    return math.sqrt(dx * dx + dy * dy)


@nb.njit(cache=True)
def near_land(px, py, reach, cpx, cpy, cqx, cqy, bx0, by0, bsize, bstart, bend, items):
    """Per robot: is a coast edge within ``reach`` (metres)?"""
    n = px.shape[0]
    out = np.zeros(n, np.bool_)
    nby, nbx = bstart.shape
    for k in range(n):
        ax = px[k]
        ay = py[k]
        r0 = max(int(math.floor((ay - reach - by0) / bsize)), 0)
        r1 = min(int(math.floor((ay + reach - by0) / bsize)), nby - 1)
        c0 = max(int(math.floor((ax - reach - bx0) / bsize)), 0)
        c1 = min(int(math.floor((ax + reach - bx0) / bsize)), nbx - 1)
        found = False
        for r in range(r0, r1 + 1):
            for c in range(c0, c1 + 1):
                for m in range(bstart[r, c], bend[r, c]):
                    e = items[m]
                    if _seg_dist(ax, ay, cpx[e], cpy[e], cqx[e], cqy[e]) <= reach:
                        found = True
                        break
                if found:
                    break
            if found:
                break
        out[k] = found
    return out


@nb.njit(cache=True, inline="always")
def _side(ux, uy, ox, oy, xl, yb, h, tol):
    """-1 if the square is strictly right of the line (o, o + u) by > tol, +1 if strictly
    left, 0 otherwise (``u`` need not be unit; ``tol`` is in metres)."""
    n = math.sqrt(ux * ux + uy * uy)
    lo = np.inf
    hi = -np.inf
    for cx in (xl, xl + h):
        for cy in (yb, yb + h):
            s = (ux * (cy - oy) - uy * (cx - ox)) / n
            lo = min(lo, s)
            hi = max(hi, s)
    if hi < -tol:
        return -1
    if lo > tol:
        return 1
    return 0


@nb.njit(cache=True, inline="always")
def _in_wedge(ax, ay, px, py, qx, qy, xl, yb, h, tol):
    """Does the closed square meet the shadow ``{a + t (w - a): w in [p, q], t >= 1}``?

    ``q`` must be counter-clockwise of ``p`` seen from ``a``. Separating axes: the
    wedge's three sides and the two grid axes (exact for convex sets).
    """
    # beyond the edge: the side of line p -> q away from a (a is on its left)
    if _side(qx - px, qy - py, px, py, xl, yb, h, tol) == 1:
        return False
    # inside the rays: left of a -> p and right of a -> q
    if _side(px - ax, py - ay, ax, ay, xl, yb, h, tol) == -1:
        return False
    if _side(qx - ax, qy - ay, ax, ay, xl, yb, h, tol) == 1:
        return False
    # x and y extents of the wedge
    w0 = px - ax
    w1 = qx - ax
    lo = -np.inf if min(w0, w1) < 0 else min(px, qx)
    hi = np.inf if max(w0, w1) > 0 else max(px, qx)
    if xl + h < lo - tol or xl > hi + tol:
        return False
    w0 = py - ay
    w1 = qy - ay
    lo = -np.inf if min(w0, w1) < 0 else min(py, qy)
    hi = np.inf if max(w0, w1) > 0 else max(py, qy)
    if yb + h < lo - tol or yb > hi + tol:
        return False
    return True


@nb.njit(cache=True, inline="always")
def _hull_hits(ax, ay, err, xl, yb, h, px, py, qx, qy, tol):
    """Does ``[p, q]`` meet the convex hull of the square ``a + [-err, err]^2`` and the cell?

    Separating axes: the grid axes, the segment's normal and the normals of every
    corner-to-corner bridge (the hull's edges are among them).
    """
    cx = np.empty(8)
    cy = np.empty(8)
    m = 0
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            cx[m] = ax + sx * err
            cy[m] = ay + sy * err
            m += 1
    for ox in (0.0, h):
        for oy in (0.0, h):
            cx[m] = xl + ox
            cy[m] = yb + oy
            m += 1
    for a in range(19):
        if a == 0:
            nx_, ny_ = 1.0, 0.0
        elif a == 1:
            nx_, ny_ = 0.0, 1.0
        elif a == 2:
            nx_, ny_ = -(qy - py), qx - px
        else:
            b = (a - 3) // 4
            c = 4 + (a - 3) % 4
            nx_, ny_ = -(cy[c] - cy[b]), cx[c] - cx[b]
        nn = math.sqrt(nx_ * nx_ + ny_ * ny_)
        if nn == 0.0:
            continue
        nx_ /= nn
        ny_ /= nn
        lo = np.inf
        hi = -np.inf
        for k in range(8):
            v = nx_ * cx[k] + ny_ * cy[k]
            lo = min(lo, v)
            hi = max(hi, v)
        s0 = nx_ * px + ny_ * py
        s1 = nx_ * qx + ny_ * qy
        if max(s0, s1) < lo - tol or min(s0, s1) > hi + tol:
            return False
    return True


@nb.njit(cache=True)
def _edt1(f, n, out, v, z):
    """1-D squared distance transform of ``f[:n]`` (Felzenszwalb & Huttenlocher 2012)."""
    k = 0
    v[0] = 0
    z[0] = -np.inf
    z[1] = np.inf
    for q in range(1, n):
        while True:
            s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * q - 2.0 * v[k])
            if s <= z[k] and k > 0:
                k -= 1
            else:
                break
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = np.inf
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        d = q - v[k]
        out[q] = d * d + f[v[k]]


@nb.njit(cache=True)
def _edt(block):
    """Squared Euclidean distance (cells) from each cell to the nearest ``True`` of ``block``."""
    ni, nj = block.shape
    big = 1e20
    D = np.empty((ni, nj))
    m = max(ni, nj)
    f = np.empty(m)
    o = np.empty(m)
    v = np.empty(m, np.int64)
    z = np.empty(m + 1)
    for j in range(nj):
        for i in range(ni):
            f[i] = 0.0 if block[i, j] else big
        _edt1(f, ni, o, v, z)
        for i in range(ni):
            D[i, j] = o[i]
    for i in range(ni):
        for j in range(nj):
            f[j] = D[i, j]
        _edt1(f, nj, o, v, z)
        for j in range(nj):
            D[i, j] = o[j]
    return D


@nb.njit(cache=True, inline="always")
def _pt_seg(x, y, px, py, qx, qy, ray):
    """Distance from ``(x, y)`` to the segment ``[p, q]`` (or the ray from ``p`` through ``q``)."""
    ux = qx - px
    uy = qy - py
    L2 = ux * ux + uy * uy
    t = ((x - px) * ux + (y - py) * uy) / L2 if L2 > 0 else 0.0
    t = max(t, 0.0) if ray else min(max(t, 0.0), 1.0)
    dx = px + t * ux - x
    dy = py + t * uy - y
    return math.sqrt(dx * dx + dy * dy)


@nb.njit(cache=True, inline="always")
def _square_wedge_dist(ax, ay, sx, sy, tx, ty, xl, yb, h):
    """Distance between a square and the wedge of :func:`_in_wedge`, when they are disjoint.

    Two disjoint convex sets are nearest between a vertex of one and an edge of the
    other: the square's corners against the wedge's edge and two rays, the wedge's
    two vertices against the square.
    """
    best = np.inf
    for cx in (xl, xl + h):
        for cy in (yb, yb + h):
            best = min(best, _pt_seg(cx, cy, sx, sy, tx, ty, False))
            best = min(best, _pt_seg(cx, cy, sx, sy, 2.0 * sx - ax, 2.0 * sy - ay, True))
            best = min(best, _pt_seg(cx, cy, tx, ty, 2.0 * tx - ax, 2.0 * ty - ay, True))
    for vx, vy in ((sx, sy), (tx, ty)):
        dx = max(xl - vx, 0.0, vx - xl - h)
        dy = max(yb - vy, 0.0, vy - yb - h)
        best = min(best, math.sqrt(dx * dx + dy * dy))
    return best


@nb.njit(cache=True)
def seen_cells(ax, ay, radius, err, x0, y0, h, i0, j0, ni, nj,
               cpx, cpy, cqx, cqy, bx0, by0, bsize, bstart, bend, items, estamp, sval):
    return seen_cells_dist(ax, ay, radius, err, x0, y0, h, i0, j0, ni, nj, cpx, cpy, cqx, cqy,
                           bx0, by0, bsize, bstart, bend, items, estamp, sval, False)[0]


@nb.njit(cache=True)
def seen_cells_dist(ax, ay, radius, err, x0, y0, h, i0, j0, ni, nj,
                    cpx, cpy, cqx, cqy, bx0, by0, bsize, bstart, bend, items, estamp, sval, want):
    """The cells of the window ``[i0, i0 + ni) x [j0, j0 + nj)`` that meet the disk
    ``D(a, radius)`` and that no coast edge hides any part of (see the module docstring).

    A cell whose farthest corner is also within ``radius`` is *seen*; ``err`` is the
    position error. ``estamp`` (one int64 per edge) is scratch that dedupes edges
    across buckets; ``sval`` must differ from every earlier call's.

    :func:`seen_cells_dist` also returns (``want``, no position error) each visible
    cell's distance to the nearest shadow wedge (``inf`` when none is within reach), and
    the wedges themselves (``(m, 4)``: the lengthened edge's ends ``s, t``, ``t``
    counter-clockwise of ``s`` seen from ``a``).

    One numba kernel: the per-cell shadow tests share the robot's edge list in
    registers.
    """
    seen = np.zeros((ni, nj), np.bool_)
    dist = np.full((ni, nj) if want else (1, 1), np.inf)
    any_seen = False
    for i in range(ni):
        yb = y0 + (i0 + i) * h
        for j in range(nj):
            xl = x0 + (j0 + j) * h
            dx = max(xl - ax, 0.0, ax - xl - h)
            dy = max(yb - ay, 0.0, ay - yb - h)
            if dx * dx + dy * dy <= radius * radius:
                seen[i, j] = True
                any_seen = True
    if not any_seen:
        return seen, dist, np.empty((0, 4))
    reach = radius + 2.0 * err + 1e-6
    nw = 0
    ws = np.empty((64, 4))  # the wedges (s, t ends), for the distances
    nby, nbx = bstart.shape
    r0 = max(int(math.floor((ay - reach - by0) / bsize)), 0)
    r1 = min(int(math.floor((ay + reach - by0) / bsize)), nby - 1)
    c0 = max(int(math.floor((ax - reach - bx0) / bsize)), 0)
    c1 = min(int(math.floor((ax + reach - bx0) / bsize)), nbx - 1)
    wx0 = x0 + j0 * h
    wy0 = y0 + i0 * h
    for r in range(r0, r1 + 1):
        for c in range(c0, c1 + 1):
            for m in range(bstart[r, c], bend[r, c]):
                e = items[m]
                if estamp[e] == sval:
                    continue
                estamp[e] = sval
                px = cpx[e]
                py = cpy[e]
                qx = cqx[e]
                qy = cqy[e]
                if _seg_dist(ax, ay, px, py, qx, qy) > reach:
                    continue
                ux = qx - px
                uy = qy - py
                L = math.sqrt(ux * ux + uy * uy)
                tol = TOL_M + 1e-12 * (abs(ax) + abs(ay) + L)
                if err > 0.0:
                    # only an edge that faces away from some possible position can hide
                    # a point of O (a ray's last crossing re-enters O): skip the edges
                    # with the whole square a + [-err, err]^2 strictly on their sea side
                    lo_side = np.inf
                    for sx_ in (-err, err):
                        for sy_ in (-err, err):
                            lo_side = min(lo_side, (ux * (ay + sy_ - py) - uy * (ax + sx_ - px)) / L)
                    if lo_side > tol:
                        continue
                    for i in range(ni):
                        yb = wy0 + i * h
                        for j in range(nj):
                            if seen[i, j] and _hull_hits(ax, ay, err, wx0 + j * h, yb, h,
                                                          px, py, qx, qy, tol):
                                seen[i, j] = False
                    continue
                # back-facing: a strictly on the outer (right) side of p -> q
                cr = ux * (ay - py) - uy * (ax - px)
                if not cr < 0.0:
                    continue
                ext = EXTEND_M + 1e-9 * (abs(px) + abs(py))
                ex = ux / L * ext
                ey = uy / L * ext
                sx, sy, tx, ty = px - ex, py - ey, qx + ex, qy + ey
                # order the ends counter-clockwise seen from a
                if (sx - ax) * (ty - ay) - (sy - ay) * (tx - ax) < 0.0:
                    sx, sy, tx, ty = tx, ty, sx, sy
                # the wedge's bounding box, clipped to the window
                xlo, xhi, ylo, yhi = _wedge_box(ax, ay, sx, sy, tx, ty)
                ja = max(int(math.floor((max(xlo, wx0 - h) - wx0) / h)) - 1, 0)
                jb = min(int(math.floor((min(xhi, wx0 + (nj + 1) * h) - wx0) / h)) + 1, nj - 1)
                ia = max(int(math.floor((max(ylo, wy0 - h) - wy0) / h)) - 1, 0)
                ib = min(int(math.floor((min(yhi, wy0 + (ni + 1) * h) - wy0) / h)) + 1, ni - 1)
                for i in range(ia, ib + 1):
                    yb = wy0 + i * h
                    for j in range(ja, jb + 1):
                        if seen[i, j] and _in_wedge(ax, ay, sx, sy, tx, ty, wx0 + j * h, yb, h, tol):
                            seen[i, j] = False
                if want:
                    if nw == ws.shape[0]:
                        grown = np.empty((2 * nw, 4))
                        grown[:nw] = ws
                        ws = grown
                    ws[nw, 0] = sx
                    ws[nw, 1] = sy
                    ws[nw, 2] = tx
                    ws[nw, 3] = ty
                    nw += 1
    if want and err == 0.0:
        for i in range(ni):
            yb = wy0 + i * h
            for j in range(nj):
                if not seen[i, j]:
                    continue
                best = np.inf
                for w in range(nw):
                    dd = _square_wedge_dist(ax, ay, ws[w, 0], ws[w, 1], ws[w, 2], ws[w, 3],
                                            wx0 + j * h, yb, h)
                    if dd < best:
                        best = dd
                dist[i, j] = best
    return seen, dist, ws[:nw].copy()


class SubcellState(NamedTuple):
    """What :func:`los_raise` keeps of the partly hidden cells of X between samples.

    Attributes
    ----------
    mask
        ``uint64`` grid: for a cell of X that meets a disk but no robot sees whole, the
        bits (``a * CSUB + b``, as :attr:`securezone.world.grid.CoastCells.sub`) of the
        sub-squares that may hold X.
    sample
        ``int32`` grid: the sample index at which ``mask`` was written, plus one (0:
        never). A mask is read only at the next sample, and only for a cell still in X.
    k
        The index of the sample being observed.
    step_reach
        ``vbar dt`` of this step (metres); ``inf`` at the first sample (X(t0) = O);
        negative when the bounds were already raised at this sample (no carrying).
    """

    mask: np.ndarray
    sample: np.ndarray
    k: np.int32
    step_reach: float


@nb.njit(cache=True)
def los_raise(E, R, px, py, radius, err, x0, y0, h, touched, cap_i, cap_j,
              cpx, cpy, cqx, cqy, bx0, by0, bsize, bstart, bend, items, estamp, coast, sub):
    """Raise ``T`` on the cells each robot sees (line of sight): ``T >= min(radius -
    farthest corner, gap)`` with the gap to the cells that touch O, meet the disk and
    are partly hidden.

    ``cap_i, cap_j``: cells of an open boundary (always unseen). ``estamp`` is int64
    scratch, one per edge plus a last entry holding the last stamp used; a caller of
    :func:`seen_cells` increments that entry and passes it. ``coast``: the coastal-cell
    tables (:attr:`securezone.world.grid.CoastCells.tables`); ``sub``: a
    :class:`SubcellState`.

    Without position error or open boundary, a cell of X that no robot sees whole but
    that meets a disk is then tried sub-square by sub-square (:func:`_union_bound`): a
    sub-square may hold X only if no robot sees it whole and it lies within ``vbar dt``
    of a sub-square that may have held X at the last sample; the cell is raised when
    none may, else its mask is kept for the next sample. All raises of the call are
    written at its end: the reach reads the bounds of the last sample.

    Returns ``(wedges, first, kept)``: every robot's shadow wedges (robot ``k``'s in
    ``wedges[first[k]:first[k + 1]]``, rows ``s, t`` as :func:`seen_cells_dist`; empty
    without the union), and the cells (``i * nx + j``) whose sub-square mask this call
    kept (partly hidden cells of X, for :func:`union_raise`).

    One numba kernel: the raise per robot reuses its shadow wedges for every cell of
    its window.
    """
    ny, nx = E.shape
    ncap = cap_i.shape[0]
    nrob = px.shape[0]
    # the last entry holds the last stamp used (by any caller): start after it
    sbase = estamp[estamp.shape[0] - 1] + 1
    estamp[estamp.shape[0] - 1] = sbase + nrob
    union = err == 0.0 and ncap == 0
    up_idx = np.empty(256, np.int64)  # the raises, written at the end
    up_val = np.empty(256, np.float32)
    nup = 0
    wall = np.empty((64, 4))  # every robot's wedges, robot k's in wstart[k]:wstart[k + 1]
    nwall = 0
    wstart = np.zeros(nrob + 1, np.int64)
    win_i0 = np.zeros(nrob, np.int64)  # each robot's window (first cell)
    win_j0 = np.zeros(nrob, np.int64)
    cand = np.empty(256, np.int64)  # cells (i * nx + j) that meet a disk and were not raised
    ncand = 0
    for k in range(nrob):
        wstart[k + 1] = nwall
        ax = px[k]
        ay = py[k]
        m = int(math.ceil(radius / h)) + 2
        ci = int(math.floor((ay - y0) / h))
        cj = int(math.floor((ax - x0) / h))
        i0 = ci - m
        j0 = cj - m
        ni = nj = 2 * m + 1
        if i0 + ni <= 0 or j0 + nj <= 0 or i0 >= ny or j0 >= nx:
            continue
        vis, wd, ws = seen_cells_dist(ax, ay, radius, err, x0, y0, h, i0, j0, ni, nj, cpx, cpy,
                                      cqx, cqy, bx0, by0, bsize, bstart, bend, items, estamp,
                                      sbase + k, err == 0.0)
        if union:  # keep this robot's wedges for the union pass
            while nwall + ws.shape[0] > wall.shape[0]:
                grown = np.empty((2 * wall.shape[0], 4))
                grown[:nwall] = wall[:nwall]
                wall = grown
            wall[nwall:nwall + ws.shape[0]] = ws
            nwall += ws.shape[0]
            wstart[k + 1] = nwall
            win_i0[k] = i0
            win_j0[k] = j0
        exact = err == 0.0  # distances to the wedges themselves, else to the hidden cells
        # X after this detection lies outside the disk or in the cells that meet it
        # and are hidden (or on an open boundary): T >= min(radius - farthest corner,
        # gap to those cells). Blockers are dilated by one cell so that centre
        # distances are square-to-square gaps.
        blk = np.zeros((ni, nj), np.bool_)
        nblk = 0
        for i in range(ni):
            gi = i0 + i
            yb = y0 + gi * h
            for j in range(nj):
                gj = j0 + j
                if exact or vis[i, j] or gi < 0 or gj < 0 or gi >= ny or gj >= nx or E[gi, gj] == INF32:
                    continue
                xl = x0 + gj * h
                dx = max(xl - ax, 0.0, ax - xl - h)
                dy = max(yb - ay, 0.0, ay - yb - h)
                if dx * dx + dy * dy <= radius * radius:
                    blk[i, j] = True
                    nblk += 1
        for c in range(ncap):
            li = cap_i[c] - i0
            lj = cap_j[c] - j0
            if 0 <= li < ni and 0 <= lj < nj:
                blk[li, lj] = True
                nblk += 1
        dil = np.zeros((ni, nj), np.bool_)
        for i in range(ni):
            for j in range(nj):
                if blk[i, j]:
                    for di in range(-1, 2):
                        for dj in range(-1, 2):
                            a = i + di
                            b = j + dj
                            if 0 <= a < ni and 0 <= b < nj:
                                dil[a, b] = True
        D = _edt(dil) if nblk > 0 else np.full((ni, nj), 1e40)
        for i in range(ni):
            gi = i0 + i
            if gi < 0 or gi >= ny:
                continue
            yb = y0 + gi * h
            for j in range(nj):
                gj = j0 + j
                if gj < 0 or gj >= nx:
                    continue
                e = E[gi, gj]
                if e == INF32:
                    continue
                xl = x0 + gj * h
                val = -1.0
                if vis[i, j]:
                    dx = max(abs(xl - ax), abs(xl + h - ax))
                    dy = max(abs(yb - ay), abs(yb + h - ay))
                    val = min(radius - math.sqrt(dx * dx + dy * dy), math.sqrt(D[i, j]) * h)
                    if exact:  # minus a hair for the rounding of the distances
                        val = min(val, wd[i, j] - TOL_M - 1e-12 * (abs(xl) + abs(yb)))
                if val <= 0.0:
                    if union and e <= R:  # X, meets the disk (nearest point), not raised
                        dx = max(xl - ax, 0.0, ax - xl - h)
                        dy = max(yb - ay, 0.0, ay - yb - h)
                        if dx * dx + dy * dy <= radius * radius:
                            if ncand == cand.shape[0]:
                                grown_c = np.empty(2 * ncand, np.int64)
                                grown_c[:ncand] = cand
                                cand = grown_c
                            cand[ncand] = gi * nx + gj
                            ncand += 1
                    continue
                cv = down32(R + val)
                if cv > e:
                    if nup == up_idx.shape[0]:
                        up_idx, up_val = _grow(up_idx, up_val, nup)
                    up_idx[nup] = gi * nx + gj
                    up_val[nup] = cv
                    nup += 1
    nmask = 0
    m_idx = np.empty(0, np.int64)
    if union and ncand > 0:
        m = int(math.ceil(radius / h)) + 2
        wedges = _wedge_blocks(px, py, x0, y0, h, 2 * m + 1, wall, wstart, win_i0, win_j0)
        # a cell raised whole by one robot needs no union
        done = np.zeros(0, np.int64) if nup == 0 else np.unique(up_idx[:nup])
        cells = np.unique(cand[:ncand])
        m_idx = np.empty(cells.shape[0], np.int64)
        m_bits = np.empty(cells.shape[0], np.uint64)
        for c in cells:
            p = np.searchsorted(done, c)
            if p < done.shape[0] and done[p] == c:
                continue
            gi = c // nx
            gj = c - gi * nx
            e = E[gi, gj]
            if e > R or e == INF32:  # live already (the eager pass re-tightens it)
                continue
            val, bits = _union_bound(gi, gj, px, py, radius, x0, y0, h, wedges, coast, E, R, sub)
            if bits != np.uint64(0):
                m_idx[nmask] = c
                m_bits[nmask] = bits
                nmask += 1
                continue
            if val <= 0.0:
                continue
            cv = down32(R + val)
            if cv > e:
                if nup == up_idx.shape[0]:
                    up_idx, up_val = _grow(up_idx, up_val, nup)
                up_idx[nup] = c
                up_val[nup] = cv
                nup += 1
        stamp = sub.k + np.int32(1)
        for q in range(nmask):
            gi = m_idx[q] // nx
            gj = m_idx[q] - gi * nx
            sub.mask[gi, gj] = m_bits[q]
            sub.sample[gi, gj] = stamp
    for q in range(nup):
        gi = up_idx[q] // nx
        gj = up_idx[q] - gi * nx
        if up_val[q] > E[gi, gj]:
            E[gi, gj] = up_val[q]
            touched[gi // TILE, gj // TILE] = True
    return wall[:nwall], wstart, m_idx[:nmask]


@nb.njit(cache=True)
def _grow(a, b, n):
    """Two parallel buffers of ``n`` used entries, doubled (same dtypes)."""
    a2 = np.empty(2 * n, a.dtype)
    b2 = np.empty(2 * n, b.dtype)
    a2[:n] = a[:n]
    b2[:n] = b[:n]
    return a2, b2


#: cells per side of the blocks that index each robot's wedges for the union pass
WEDGE_BLOCK = 4


@nb.njit(cache=True)
def _wedge_blocks(px, py, x0, y0, h, ni, wall, wstart, win_i0, win_j0):
    """Each robot's wedges by block of its window: ``(wall, first, items, win_i0, win_j0,
    nb)``, where the wedges of robot ``k`` that meet block ``b`` (``WEDGE_BLOCK`` cells a
    side, grown by ``h``: so every wedge within ``h`` of a cell of the block) are
    ``items[first[k * nb * nb + b]:first[k * nb * nb + b + 1]]``."""
    nb = -(-ni // WEDGE_BLOCK)
    nrob = px.shape[0]
    side = WEDGE_BLOCK * h
    keys = np.empty(256, np.int64)
    vals = np.empty(256, np.int64)
    n = 0
    for k in range(nrob):
        ax = px[k]
        ay = py[k]
        wx0 = x0 + win_j0[k] * h
        wy0 = y0 + win_i0[k] * h
        for w in range(wstart[k], wstart[k + 1]):
            sx, sy, tx, ty = wall[w, 0], wall[w, 1], wall[w, 2], wall[w, 3]
            tol = TOL_M + 1e-12 * (abs(ax) + abs(ay) + math.hypot(tx - sx, ty - sy))
            # the wedge's bounding box (as in seen_cells_dist), in blocks of the window
            xlo, xhi, ylo, yhi = _wedge_box(ax, ay, sx, sy, tx, ty)
            ba = max(int(math.floor((max(ylo, wy0 - side) - h - wy0) / side)), 0)
            bb = min(int(math.floor((min(yhi, wy0 + (nb + 1) * side) + h - wy0) / side)), nb - 1)
            ca = max(int(math.floor((max(xlo, wx0 - side) - h - wx0) / side)), 0)
            cb = min(int(math.floor((min(xhi, wx0 + (nb + 1) * side) + h - wx0) / side)), nb - 1)
            for bi in range(ba, bb + 1):
                for bj in range(ca, cb + 1):
                    if not _in_wedge(ax, ay, sx, sy, tx, ty, wx0 + bj * side - h,
                                     wy0 + bi * side - h, side + 2.0 * h, tol):
                        continue
                    if n == keys.shape[0]:
                        keys, vals = _grow(keys, vals, n)
                    keys[n] = (k * nb + bi) * nb + bj
                    vals[n] = w
                    n += 1
    first = np.zeros(nrob * nb * nb + 1, np.int64)
    for q in range(n):
        first[keys[q] + 1] += 1
    for q in range(nrob * nb * nb):
        first[q + 1] += first[q]
    fill = first.copy()
    items = np.empty(n, np.int64)
    for q in range(n):
        items[fill[keys[q]]] = vals[q]
        fill[keys[q]] += 1
    return wall, first, items, win_i0, win_j0, nb




@nb.njit(cache=True, inline="always")
def _row_extents(bits, lo, hi):
    """Per row ``a`` of a sub-square mask: its first and last set column (``lo > hi``: none)."""
    one = np.uint64(1)
    for a in range(CSUB):
        lo[a] = CSUB
        hi[a] = -1
        for b in range(CSUB):
            if (bits >> np.uint64(a * CSUB + b)) & one:
                lo[a] = min(lo[a], b)
                hi[a] = b


@nb.njit(cache=True)
def _union_bound(gi, gj, px, py, radius, x0, y0, h, wedges, coast, E, R, sub):
    """The union of the footprints on the sub-squares of cell ``(gi, gj)`` of X.

    Returns ``(bound, bits)``: ``bits``, the sub-squares that may hold X after this
    sample (then ``bound`` is -1), or 0 and a lower bound of the distance from the
    cell's sea part to X.

    The cell's sea part lies in its sea sub-squares (``CSUB x CSUB``; all of them for a
    cell inside O, :class:`securezone.world.grid.CoastCells` for a coastal one). After
    this sample's detections X lies in ``X(t_{k-1}) + r D`` (eq. 2, ``r = vbar dt``) and,
    for every robot ``k``, outside its visible part ``V(a_k)``: outside its disk or in
    one of its shadow wedges (module docstring). So a sub-square ``s``

    - that misses every wedge of robot ``k`` and lies in its disk is at least
      ``b_k(s) = min(d - farthest corner of s, min_e dist(s, W_k(e)))`` from X;
    - is at least ``L(s) - r`` from X, with ``L(s)`` a lower bound of its distance to
      ``X(t_{k-1})``: the sub-squares that may have held X, i.e. the cells of the last
      sample with ``T <= 0`` within ``r + h`` of the cell, reduced to their mask
      (:class:`SubcellState`) where one was kept, else to their sea sub-squares (row by
      row extents of the bits);

    and ``s`` may hold X only if no robot sees it whole and ``L(s) <= r``. The cell is at
    least ``min_s max(b(s), L(s) - r)`` from X when no ``s`` may (as the plain disks'
    4 x 4 union test). Wedges that miss the cell's 3 x 3 neighbourhood are at least
    ``h`` from it: only the others are tested, and the bound is capped at ``h`` (the
    eager pass re-tightens the cell further). ``E`` must still hold the bounds of the
    last sample, dilated (``T = E - R``, ``R`` after this step's reach). ``wedges``: the
    robots' wedges by block (:func:`_wedge_blocks`).
    """
    wall, wfirst_blk, witems, win_i0, win_j0, nb = wedges
    ny, nx = E.shape
    cid = coast[0]
    csub = coast[4]
    c = cid[gi, gj]
    full = ~np.uint64(0)
    mask = csub[c - 1] if c > 0 else full
    xl = x0 + gj * h
    yb = y0 + gi * h
    hair = TOL_M + 1e-12 * (abs(xl) + abs(yb))
    hs = h / CSUB
    nrob = px.shape[0]
    # the robots whose disk meets the cell, and their wedges that come within h of it
    rob = np.empty(nrob, np.int64)
    wfirst = np.zeros(nrob + 1, np.int64)
    near = np.empty(16, np.int64)
    nn = 0
    nr = 0
    for k in range(nrob):
        ax = px[k]
        ay = py[k]
        dx = max(xl - ax, 0.0, ax - xl - h)
        dy = max(yb - ay, 0.0, ay - yb - h)
        if dx * dx + dy * dy > radius * radius:
            continue
        bi = (gi - win_i0[k]) // WEDGE_BLOCK
        bj = (gj - win_j0[k]) // WEDGE_BLOCK
        if bi < 0 or bj < 0 or bi >= nb or bj >= nb:
            return -1.0, full  # outside the robot's window (cannot happen: the disk is in it)
        key = (k * nb + bi) * nb + bj
        for q in range(wfirst_blk[key], wfirst_blk[key + 1]):
            w = witems[q]
            sx, sy, tx, ty = wall[w, 0], wall[w, 1], wall[w, 2], wall[w, 3]
            tol = TOL_M + 1e-12 * (abs(ax) + abs(ay) + math.hypot(tx - sx, ty - sy))
            if _in_wedge(ax, ay, sx, sy, tx, ty, xl - h, yb - h, 3.0 * h, tol):
                if nn == near.shape[0]:
                    grown = np.empty(2 * nn, np.int64)
                    grown[:nn] = near
                    near = grown
                near[nn] = w
                nn += 1
        rob[nr] = k
        nr += 1
        wfirst[nr] = nn
    # where X may have been at the last sample: row extents of the sub-squares of the
    # cells with T <= 0 around this one (their mask if kept at that sample)
    r = sub.step_reach
    carry = 0.0 <= r < np.inf
    lcap = 0.0
    nsrc = 0
    if carry:
        m = int(math.ceil(r / h)) + 1
        lcap = m * h  # every point of another cell is at least this far
        rprev = R - r
        side = 2 * m + 1
        src_x = np.empty((side * side, CSUB))  # x ends of each row's run, per source cell
        src_x1 = np.empty((side * side, CSUB))
        src_y = np.empty(side * side)
        lo = np.empty(CSUB, np.int64)
        hi = np.empty(CSUB, np.int64)
        for q in range(side * side):
            # the cell itself first, then its neighbours: a scan within reach stops early
            i = gi + (q // side + m) % side - m
            j = gj + (q % side + m) % side - m
            if i < 0 or j < 0 or i >= ny or j >= nx:
                continue
            e = E[i, j]
            # not in O, or no X there at the last sample (T > 0; a hair of rounding
            # of R - r counts as X)
            if e == INF32 or e > rprev + 1e-9 * abs(rprev) + 1e-6:
                continue
            cc = cid[i, j]
            bits = csub[cc - 1] if cc > 0 else full
            if sub.sample[i, j] == sub.k:  # kept at the last sample (k - 1, plus one)
                bits &= sub.mask[i, j]
            _row_extents(bits, lo, hi)
            for a in range(CSUB):
                if lo[a] > hi[a]:
                    src_x[nsrc, a] = np.inf
                    src_x1[nsrc, a] = -np.inf
                else:
                    src_x[nsrc, a] = x0 + j * h + lo[a] * hs
                    src_x1[nsrc, a] = x0 + j * h + (hi[a] + 1) * hs
            src_y[nsrc] = y0 + i * h
            nsrc += 1
    one = np.uint64(1)
    val = h - hair
    bits_x = np.uint64(0)
    for a in range(CSUB):
        y0s = yb + a * hs
        for b in range(CSUB):
            bit = one << np.uint64(a * CSUB + b)
            if not mask & bit:
                continue
            x0s = xl + b * hs
            best = -1.0
            for q in range(nr):
                k = rob[q]
                ax = px[k]
                ay = py[k]
                dx = max(abs(x0s - ax), abs(x0s + hs - ax))
                dy = max(abs(y0s - ay), abs(y0s + hs - ay))
                bnd = min(radius - math.sqrt(dx * dx + dy * dy), val)
                if bnd <= max(best, 0.0):  # not in this disk, or no better than found
                    continue
                hit = False
                for t in range(wfirst[q], wfirst[q + 1]):
                    w = near[t]
                    sx, sy, tx, ty = wall[w, 0], wall[w, 1], wall[w, 2], wall[w, 3]
                    tol = TOL_M + 1e-12 * (abs(ax) + abs(ay) + math.hypot(tx - sx, ty - sy))
                    if _in_wedge(ax, ay, sx, sy, tx, ty, x0s, y0s, hs, tol):
                        hit = True
                        break
                if hit:
                    continue
                if bits_x != np.uint64(0):  # the cell stays in X: only the mask matters
                    best = 1.0
                    break
                for t in range(wfirst[q], wfirst[q + 1]):
                    w = near[t]
                    sx, sy, tx, ty = wall[w, 0], wall[w, 1], wall[w, 2], wall[w, 3]
                    bnd = min(bnd, _square_wedge_dist(ax, ay, sx, sy, tx, ty, x0s, y0s, hs) - hair)
                if bnd > best:
                    best = bnd
            if best <= 0.0 and carry:
                # hidden from every robot: L(s), the gap to the last sample's possible
                # sub-squares (capped at lcap; the scan stops at the first within reach)
                L2 = lcap * lcap
                for t in range(nsrc):
                    ys = src_y[t]
                    for a2 in range(CSUB):
                        xa = src_x[t, a2]
                        if xa > src_x1[t, a2]:
                            continue
                        ya = ys + a2 * hs
                        gx = max(xa - (x0s + hs), x0s - src_x1[t, a2], 0.0)
                        gy = max(ya - (y0s + hs), y0s - (ya + hs), 0.0)
                        g2 = gx * gx + gy * gy
                        if g2 < L2:
                            L2 = g2
                    if math.sqrt(L2) * (1.0 - 1e-12) - hair - r <= 0.0:
                        break  # within reach: may hold X (the nearer sources cannot change that)
                best = min(math.sqrt(L2) * (1.0 - 1e-12) - hair - r, val)
            if best <= 0.0:
                bits_x |= bit  # hidden from every robot and within reach: may hold X
                continue
            val = min(val, best)
    if bits_x != np.uint64(0):
        return -1.0, bits_x
    return val, np.uint64(0)


# --- the union of the footprints, in vector geometry ------------------------------------
@nb.njit(cache=True)
def _wedges_meeting(ax, ay, ws, xl, yb, side):
    """Rows of ``ws`` (wedges seen from ``a``) that meet the square ``[xl, xl + side] x
    [yb, yb + side]`` (the tolerance of :func:`los_raise`: never fewer)."""
    out = np.empty(ws.shape[0], np.int64)
    n = 0
    for w in range(ws.shape[0]):
        sx, sy, tx, ty = ws[w, 0], ws[w, 1], ws[w, 2], ws[w, 3]
        tol = TOL_M + 1e-12 * (abs(ax) + abs(ay) + math.hypot(tx - sx, ty - sy))
        if _in_wedge(ax, ay, sx, sy, tx, ty, xl, yb, side, tol):
            out[n] = w
            n += 1
    return out[:n]


@nb.njit(cache=True)
def _surely_hidden(ax, ay, kidx, wall, first, radius, sx0, sy0, hs):
    """Is one of the squares ``[sx0, sx0 + hs] x [sy0, sy0 + hs]`` hidden from every robot
    (wholly outside its disk or wholly inside one of its wedges)? Then the union of the
    footprints cannot clear its cell (a quick test before the vector geometry)."""
    for q in range(sx0.shape[0]):
        xl = sx0[q]
        yb = sy0[q]
        hidden = True
        for r in range(ax.shape[0]):
            a_x = ax[r]
            a_y = ay[r]
            dx = max(xl - a_x, 0.0, a_x - xl - hs)
            dy = max(yb - a_y, 0.0, a_y - yb - hs)
            if dx * dx + dy * dy > radius * radius:
                continue  # wholly outside this disk
            k = kidx[r]
            inside = False
            if k >= 0:
                for w in range(first[k], first[k + 1]):
                    px, py, qx, qy = wall[w, 0], wall[w, 1], wall[w, 2], wall[w, 3]
                    if (_side(qx - px, qy - py, px, py, xl, yb, hs, 0.0) == -1
                            and _side(px - a_x, py - a_y, a_x, a_y, xl, yb, hs, 0.0) == 1
                            and _side(qx - a_x, qy - a_y, a_x, a_y, xl, yb, hs, 0.0) == -1):
                        inside = True
                        break
            if not inside:
                hidden = False
                break
        if hidden:
            return True
    return False


#: vertices of the polygon inscribed in a unit disk (the disk's polygon ``a + d _CIRCLE``)
_CIRCLE = np.column_stack([np.cos(np.linspace(0.0, 2.0 * np.pi, 257)[:-1]),
                           np.sin(np.linspace(0.0, 2.0 * np.pi, 257)[:-1])])

#: chain points of a wedge's polygon: 16 chords of at most pi / 16 (a wedge spans < pi)
_CHAIN = np.linspace(0.0, 1.0, 17)


def _wedge_polygons(a: np.ndarray, ws: np.ndarray, far: float) -> np.ndarray:
    """Polygons holding each wedge ``{a + t (w - a): w in [s, t], t >= 1}`` out to ``far``
    from ``a``: the edge, its two rays and a chain of points outside that circle (chords
    of at most pi / 16 at ``far / cos(pi / 32)``), vectorized."""
    sx, sy, tx, ty = ws[:, 0], ws[:, 1], ws[:, 2], ws[:, 3]
    ts = np.arctan2(sy - a[1], sx - a[0])
    tt = np.arctan2(ty - a[1], tx - a[0])
    sweep = (tt - ts) % (2.0 * math.pi)  # t is counter-clockwise of s, sweep < pi
    rad = (np.maximum(np.maximum(far, np.hypot(sx - a[0], sy - a[1])), np.hypot(tx - a[0], ty - a[1]))
           + 1.0) / math.cos(math.pi / 32)
    ang = tt[:, None] - sweep[:, None] * _CHAIN[None, :]
    chain = np.stack([a[0] + rad[:, None] * np.cos(ang), a[1] + rad[:, None] * np.sin(ang)], axis=2)
    ends = np.stack([np.column_stack([sx, sy]), np.column_stack([tx, ty])], axis=1)
    return shapely.polygons(np.concatenate([ends, chain], axis=1))


def _areal(g):
    """The parts of ``g`` of positive area (points and lines dropped)."""
    if g.is_empty:
        return g
    parts = [p for p in shapely.get_parts(g) if p.geom_type in ("Polygon", "MultiPolygon") and p.area > 0]
    return shapely.union_all(parts) if parts else shapely.Polygon()


_SUB_SHIFTS = np.arange(CSUB * CSUB, dtype=np.uint64)
#: :func:`union_raise` tries a kept cell only when at most this many of its sub-squares
#: may hold X (a quarter of them)
UNION_MAX_SUBSQUARES = CSUB * CSUB // 4


def union_raise(E, R, px, py, radius, grid, coast_tables, sub: SubcellState, wedges, first, kept,
                touched, far_px=None, far_py=None) -> int:
    """Raise the partly hidden cells of X that the robots see *together* (vector geometry).

    :func:`los_raise` clears a sub-square only when one robot sees all of it, so a
    sub-square that holds a piece of an islet or of a thin headland, whose sea sides
    face different robots, is never cleared, although every point of it may be seen by
    one robot or another: X then survives there for as long as the robots pass, and
    flows out once they are gone (measured on the Kvarner gulf's fronts: the first leak
    at a 0.1 km² islet that eight robots around it see on all sides, by the continuous
    line-of-sight oracle). Here, for each cell :func:`los_raise` kept (``kept``), the set
    that may still hold X after this sample,

    .. math:: H = N \\cap \\bigcap_k \\big( (N \\setminus D_k) \\cup \\textstyle\\bigcup_e W_k(e) \\big),

    is computed in vector geometry over ``N``, the cell grown by a sub-square, for every
    robot ``k`` whose disk meets ``N`` (``D_k``: a polygon inscribed in its disk;
    ``W_k(e)``: its shadow wedges, the lengthened edges of :func:`los_raise`, as
    polygons that hold them within ``N``). Every point of O outside ``H`` is within
    ``d`` of a robot and in none of its wedges: seen (the module docstring), so X lies
    in ``H``. Only the parts of ``H`` of positive area are kept: the exact hidden set is
    open in O (a point hidden from every robot has a neighbourhood hidden from every
    robot), so it lies in the closure of those parts; what is dropped are the points
    and lines where closed wedges of different robots touch (a ray grazing a vertex).
    A cell whose sea sub-squares are at a distance ``g > 0`` from ``H`` is raised to
    ``T >= min(g, h / CSUB)`` less a hair (a point outside ``N`` is at least a
    sub-square away; the eager pass re-tightens it further); otherwise its kept mask
    loses the sub-squares that do not meet ``H``.

    Returns the number of cells raised. Costs a few milliseconds a cell (shapely), so
    only the cells kept are tried.
    """
    if kept.shape[0] == 0:
        return 0
    h = grid.h
    nx = grid.nx
    cid, csub = coast_tables[0], coast_tables[4]
    nfar = 0 if far_px is None else len(far_px)
    # every robot, and the row of its wedges (-1: no land in reach, a plain disk)
    P = np.column_stack([np.concatenate([px, far_px if nfar else []]),
                         np.concatenate([py, far_py if nfar else []])])
    kidx_all = np.concatenate([np.arange(len(px)), np.full(nfar, -1)]).astype(np.int64)
    hs = h / CSUB
    # a robot over land sees nothing (its wedges hide every point of O): left out
    ri = np.floor((P[:, 1] - grid.y0) / h).astype(np.int64)
    rj = np.floor((P[:, 0] - grid.x0) / h).astype(np.int64)
    inside = (ri >= 0) & (ri < grid.ny) & (rj >= 0) & (rj < nx)
    afloat = np.zeros(len(P), bool)
    afloat[inside] = E[ri[inside], rj[inside]] != INF32
    raised = 0
    disks: dict[int, object] = {}
    polys: dict[tuple[int, int], object] = {}
    reach = radius + math.sqrt(2.0) * (h + 2.0 * hs) + 1.0
    for c in kept:
        gi, gj = divmod(int(c), nx)
        e = E[gi, gj]
        # only a cell that holds land can hold a sub-square whose sea sides face
        # different robots for good (a shadow's edge crossing open sea moves on)
        if e == INF32 or e > R or cid[gi, gj] == 0:
            continue
        # a piece of land seen from several sides keeps a few sub-squares; a cell with
        # many is in a shadow (or a nook) that no robot sees into: not worth the geometry
        if bin(int(sub.mask[gi, gj])).count("1") > UNION_MAX_SUBSQUARES:
            continue
        xl = grid.x0 + gj * h
        yb = grid.y0 + gi * h
        if nfar:  # wholly in the disk of a robot with no land in reach: raised anyway
            fx = np.maximum(np.abs(xl - far_px), np.abs(xl + h - far_px))
            fy = np.maximum(np.abs(yb - far_py), np.abs(yb + h - far_py))
            if np.any(fx * fx + fy * fy <= radius * radius):
                continue
        nxl, nyb, side = xl - hs, yb - hs, h + 2.0 * hs
        dx = np.maximum(np.maximum(nxl - P[:, 0], 0.0), P[:, 0] - (nxl + side))
        dy = np.maximum(np.maximum(nyb - P[:, 1], 0.0), P[:, 1] - (nyb + side))
        near = np.flatnonzero((dx * dx + dy * dy <= radius * radius) & afloat)
        if len(near) < 2:
            continue  # one robot: los_raise's test is the whole story
        near = near[np.argsort(dx[near] ** 2 + dy[near] ** 2)]
        sel = ((np.uint64(csub[cid[gi, gj] - 1]) >> _SUB_SHIFTS) & np.uint64(1)).astype(bool)
        a_idx, b_idx = np.divmod(np.flatnonzero(sel), CSUB)
        # a sea sub-square that no disk holds whole stays in X (most kept cells: the rims
        # of the disks): the wedges cannot change that
        fx = np.maximum(np.abs(xl + b_idx[:, None] * hs - P[near, 0]),
                        np.abs(xl + (b_idx[:, None] + 1) * hs - P[near, 0]))
        fy = np.maximum(np.abs(yb + a_idx[:, None] * hs - P[near, 1]),
                        np.abs(yb + (a_idx[:, None] + 1) * hs - P[near, 1]))
        if not np.all(np.any(fx * fx + fy * fy <= radius * radius, axis=1)):
            continue
        if _surely_hidden(P[near, 0], P[near, 1], kidx_all[near], wedges, first, radius,
                          xl + b_idx * hs, yb + a_idx * hs, hs):
            continue
        box = shapely.box(nxl, nyb, nxl + side, nyb + side)
        H = box
        corners = np.array([[nxl, nyb], [nxl + side, nyb], [nxl, nyb + side], [nxl + side, nyb + side]])
        for q in near:
            a = P[q]
            k = kidx_all[q]
            far = float(np.max(np.hypot(corners[:, 0] - a[0], corners[:, 1] - a[1])))
            parts = []
            if far > radius:  # N is not wholly in the disk: its outside may hold X
                if q not in disks:  # a polygon inscribed in the disk (vertices on it)
                    disks[q] = shapely.Polygon(a + radius * _CIRCLE)
                parts.append(box.difference(disks[q]))
            if k >= 0:
                ws = wedges[first[k]:first[k + 1]]
                if len(ws):
                    idx = _wedges_meeting(a[0], a[1], ws, nxl, nyb, side)
                    if len(idx):
                        # one polygon per wedge and sample, out to the farthest point of
                        # any neighbourhood that meets the disk
                        todo = [w for w in idx if (k, w) not in polys]
                        if todo:
                            made = _wedge_polygons(a, ws[todo], reach)
                            polys.update({(k, w): g for w, g in zip(todo, made, strict=True)})
                        # clipped to N first: their union is then a few small polygons
                        parts += list(shapely.clip_by_rect(np.array([polys[(k, w)] for w in idx]),
                                                           nxl, nyb, nxl + side, nyb + side))
            hid = shapely.union_all(parts) if parts else shapely.Polygon()
            H = _areal(shapely.intersection(H, hid))
            if H.is_empty:
                break
        subs = shapely.box(xl + b_idx * hs, yb + a_idx * hs, xl + (b_idx + 1) * hs, yb + (a_idx + 1) * hs)
        dist = np.full(len(subs), np.inf) if H.is_empty else shapely.distance(subs, H)
        gap = float(dist.min()) if len(dist) else math.inf
        hair = TOL_M + 1e-12 * (abs(xl) + abs(yb))
        val = min(gap, hs) - hair
        if val > 0.0:
            cv = down32(R + val)
            if cv > E[gi, gj]:
                E[gi, gj] = cv
                touched[gi // TILE, gj // TILE] = True
                raised += 1
            continue
        # still X: only the sub-squares that meet H may hold it
        if sub.sample[gi, gj] == sub.k + 1:
            keep = np.uint64(0)
            for q, ok in zip(np.flatnonzero(sel), dist <= 0.0, strict=True):
                if ok:
                    keep |= np.uint64(1) << np.uint64(q)
            sub.mask[gi, gj] = np.uint64(sub.mask[gi, gj]) & keep
    return raised

