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

The outer approximation keeps the plain disk of radius ``d + E``: it over-estimates
what was seen, which is what an outer bound may do.

Why one module of over 600 lines: the shadow-wedge geometry, its numba kernels and
the safe-side rasterization are one derivation (the proof of the inner bound reads
them together); the kernels are short and named after the steps above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from .kernels import INF32, TILE, down32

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
                   occlusion: bool = True):
    """The observer settings (eq. 2) for a :class:`securezone.world.sea.World` on cells of
    ``cell_m``: the frame's scale factors, the mouth (when ``open_boundary``) with the
    world's margin, and line of sight (:func:`occlusion_of`) unless ``occlusion`` is off."""
    from .bound import ObserverSettings

    return ObserverSettings(
        detection_range=float(detection_range), intruder_speed=float(intruder_speed),
        position_error=float(position_error),
        scale_min=float(world.frame.scale_min), scale_max=float(world.frame.scale_max),
        open_boundary=world.mouth if open_boundary else None,
        open_boundary_margin=world.margin_m,
        occlusion=occlusion_of(world, float(detection_range), float(cell_m), occlusion),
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
    cell's distance to the nearest shadow wedge (``inf`` when none is within reach).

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
        return seen, dist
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
                w0 = sx - ax
                w1 = tx - ax
                xlo = -np.inf if min(w0, w1) < 0 else min(sx, tx)
                xhi = np.inf if max(w0, w1) > 0 else max(sx, tx)
                w0 = sy - ay
                w1 = ty - ay
                ylo = -np.inf if min(w0, w1) < 0 else min(sy, ty)
                yhi = np.inf if max(w0, w1) > 0 else max(sy, ty)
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
    return seen, dist


@nb.njit(cache=True)
def los_raise(E, R, px, py, radius, err, x0, y0, h, touched, cap_i, cap_j,
              cpx, cpy, cqx, cqy, bx0, by0, bsize, bstart, bend, items, estamp):
    """Raise ``T`` on the cells each robot sees (line of sight): ``T >= min(radius -
    farthest corner, gap)`` with the gap to the cells that touch O, meet the disk and
    are partly hidden.

    ``cap_i, cap_j``: cells of an open boundary (always unseen). ``estamp`` is int64
    scratch, one per edge plus a last entry holding the last stamp used; a caller of
    :func:`seen_cells` increments that entry and passes it.

    One numba kernel: the raise per robot reuses its shadow wedges for every cell of
    its window.
    """
    ny, nx = E.shape
    ncap = cap_i.shape[0]
    # the last entry holds the last stamp used (by any caller): start after it
    sbase = estamp[estamp.shape[0] - 1] + 1
    estamp[estamp.shape[0] - 1] = sbase + px.shape[0]
    for k in range(px.shape[0]):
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
        vis, wd = seen_cells_dist(ax, ay, radius, err, x0, y0, h, i0, j0, ni, nj, cpx, cpy, cqx,
                                  cqy, bx0, by0, bsize, bstart, bend, items, estamp, sbase + k,
                                  err == 0.0)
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
                if gj < 0 or gj >= nx or not vis[i, j]:
                    continue
                e = E[gi, gj]
                if e == INF32:
                    continue
                xl = x0 + gj * h
                dx = max(abs(xl - ax), abs(xl + h - ax))
                dy = max(abs(yb - ay), abs(yb + h - ay))
                val = min(radius - math.sqrt(dx * dx + dy * dy), math.sqrt(D[i, j]) * h)
                if exact:  # minus a hair for the rounding of the distances
                    val = min(val, wd[i, j] - TOL_M - 1e-12 * (abs(xl) + abs(yb)))
                if val <= 0.0:
                    continue
                cand = down32(R + val)
                if cand > e:
                    E[gi, gj] = cand
                    touched[gi // TILE, gj // TILE] = True
    return None
