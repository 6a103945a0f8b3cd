"""Separators of O, of the fleet, and of the static set of eq. (12)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from ..world.grid import polygon_rings
from .footprints import Disk, Footprint
from .rounding import (
    _as_poses,
    _box_bounds,
    _check_range,
    _in_codac_mode,
    _nearest,
    codac_rounding,
    require_codac,
)

if TYPE_CHECKING:  # pragma: no cover
    pass



# --- separators of O, of the fleet, and eq. (12) --------------------------------------
def _make_world_sep_class(c: Any) -> type:
    class WorldSeparator(c.Sep):
        """Separator of the closed polygon O (all rings, even-odd), see :func:`sep_world`."""

        def __init__(self, geom: BaseGeometry):
            c.Sep.__init__(self, 2)
            self.geom = geom
            shapely.prepare(geom)
            segs = []
            for ring in polygon_rings(geom):
                a, b = ring[:-1], ring[1:]
                keep = np.any(a != b, axis=1)
                segs.append(np.hstack([a[keep], b[keep]]))
            e = np.vstack(segs) if segs else np.zeros((0, 4))
            self.edges = e
            self.ebox = np.column_stack(
                [
                    np.minimum(e[:, 0], e[:, 2]),
                    np.minimum(e[:, 1], e[:, 3]),
                    np.maximum(e[:, 0], e[:, 2]),
                    np.maximum(e[:, 1], e[:, 3]),
                ]
            )
            self.ctc = [
                c.CtcSegment(c.Vector([float(p), float(q)]), c.Vector([float(r), float(s)]))
                for p, q, r, s in e
            ]

        def _side(self, b: Any) -> int:
            """+1 inside O, -1 outside, 0 unknown, for a piece not meeting the boundary."""
            x0, y0, x1, y1 = _box_bounds(b)
            if not (x1 > x0 and y1 > y0):
                return 0
            mx, my = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
            if not (x0 < mx < x1 and y0 < my < y1):
                return 0
            with _nearest():  # GEOS's exact predicates assume round-to-nearest
                inside = bool(shapely.contains_xy(self.geom, mx, my))
                on = not inside and bool(shapely.intersects_xy(self.geom, mx, my))
            if inside:
                return 1
            return 0 if on else -1  # on the boundary cannot happen after a sound contraction

        def separate(self, x: Any) -> Any:
            with codac_rounding():
                return self._separate(x)

        def _separate(self, x: Any) -> Any:
            xl, yl, xu, yu = _box_bounds(x)
            eb = self.ebox
            hit = np.flatnonzero(
                (eb[:, 0] <= xu) & (eb[:, 2] >= xl) & (eb[:, 1] <= yu) & (eb[:, 3] >= yl)
            )
            xb = c.IntervalVector.empty(2)
            for k in hit.tolist():
                y = c.IntervalVector(x)
                self.ctc[k].contract(y)
                if not y.is_empty():
                    xb |= y
            if xb.is_empty():
                side = self._side(x)
                if side > 0:
                    return c.BoxPair(c.IntervalVector.empty(2), c.IntervalVector(x))
                if side < 0:
                    return c.BoxPair(c.IntervalVector(x), c.IntervalVector.empty(2))
                return c.BoxPair(c.IntervalVector(x), c.IntervalVector(x))
            x_in, x_out = c.IntervalVector(xb), c.IntervalVector(xb)
            for b in x.diff(xb, False):
                if b.is_empty():
                    continue
                side = self._side(b)
                if side >= 0:
                    x_out |= b
                if side <= 0:
                    x_in |= b
            return c.BoxPair(x_in, x_out)

    return WorldSeparator


def _make_union_sep_class(c: Any) -> type:
    class GuardedUnion(c.Sep):
        """Union of separators, each consulted only on boxes meeting its bounding box.

        A separator whose set lies in its box ``B`` returns ``(x, ∅)`` on a box ``x``
        that misses ``B``, which is neutral for a union; skipping it gives the same
        answer as ``codac.SepUnion`` at a cost that does not grow with the fleet.
        """

        def __init__(self, seps: list[Any], boxes: np.ndarray):
            c.Sep.__init__(self, 2)
            self.seps = list(seps)
            self.boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)

        def separate(self, x: Any) -> Any:
            with codac_rounding():
                return self._separate(x)

        def _separate(self, x: Any) -> Any:
            xl, yl, xu, yu = _box_bounds(x)
            bb = self.boxes
            hit = np.flatnonzero(
                (bb[:, 0] <= xu) & (bb[:, 2] >= xl) & (bb[:, 1] <= yu) & (bb[:, 3] >= yl)
            )
            inner = c.IntervalVector(x)
            outer = c.IntervalVector.empty(2)
            for k in hit.tolist():
                bp = self.seps[k].separate(x)
                inner &= bp.inner
                outer |= bp.outer
            return c.BoxPair(inner, outer)

    return GuardedUnion


_CLASSES: dict[str, type] = {}


def _cls(name: str) -> type:
    if name not in _CLASSES:
        c = require_codac()
        _CLASSES["world"] = _make_world_sep_class(c)
        _CLASSES["union"] = _make_union_sep_class(c)
    return _CLASSES[name]


@_in_codac_mode
def sep_world(geom: BaseGeometry) -> Any:
    """Separator of the world O: a (Multi)Polygon with holes, closed.

    The boundary is contracted with codac's ``CtcSegment`` (one per edge of every
    ring, consulted only near the box); the pieces of the box left by the
    contraction do not meet the boundary, so each is wholly inside or wholly
    outside O and its centre decides (GEOS exact predicate). This is
    ``SepPolygon`` over the exterior minus the holes, without codac 2.1.2's
    misclassification of boxes that touch an edge along a face (module notes).
    """
    if geom is None or geom.is_empty or geom.geom_type not in ("Polygon", "MultiPolygon"):
        raise InputError("the world must be a non-empty Polygon or MultiPolygon")
    return _cls("world")(geom)


def sep_visibility(pose: Sequence[float], d: float, footprint: Footprint | None = None) -> Any:
    """Separator of one robot's visibility set ``g_a^{-1}([0, d])`` (eq. 11 for a :class:`Disk`)."""
    fp = Disk() if footprint is None else footprint
    return fp.separator(_as_poses(pose)[0], _check_range(d))


def sep_fleet(robots: Any, d: float, footprint: Footprint | None = None) -> Any:
    """Separator of ``⋃_i g_{a_i}^{-1}([0, d])``: what the fleet sees at one time.

    ``robots`` is ``(n, 2)`` positions or ``(n, 3)`` poses. Each visibility set is
    consulted only on boxes meeting its bounding box (:class:`Footprint.bounds`).
    """
    poses = _as_poses(robots)
    d = _check_range(d)
    fp = Disk() if footprint is None else footprint
    boxes = np.array([fp.bounds(p, d) for p in poses], dtype=float).reshape(-1, 4)
    seps = [fp.separator(p, d) for p in poses]
    with codac_rounding():
        return _cls("union")(seps, boxes)


@_in_codac_mode
def sep_intruder(
    world_geom: BaseGeometry, robots: Any, d: float, footprint: Footprint | None = None
) -> Any:
    """Separator of equation (12): ``O ∩ ⋂_i complement(g_{a_i}^{-1}([0, d]))``.

    The static set where an undetected intruder may be (blue in figure 5a).
    """
    return sep_world(world_geom) & ~sep_fleet(robots, d, footprint)


@_in_codac_mode
def sep_secure(
    world_geom: BaseGeometry, robots: Any, d: float, footprint: Footprint | None = None
) -> Any:
    """Separator of the static secure zone in O: ``O ∩ ⋃_i g_{a_i}^{-1}([0, d])``.

    The complement in O of the set of equation (12) (magenta in figure 5a).
    """
    return sep_world(world_geom) & sep_fleet(robots, d, footprint)


