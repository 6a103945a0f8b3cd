"""Sensor footprints: the visibility set ``g_a^{-1}([0, d])`` of eq. (11) as separators.

:class:`Disk` (the paper's), :class:`LineOfSight` (land blocks detection, codac's
``SepVisible``), :class:`Sector`, :class:`RangeField`, :class:`InverseFootprint`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from ..world.grid import polygon_rings
from .rounding import (
    Bounds,
    _as_poses,
    _check_range,
    _in_codac_mode,
    _outward,
    codac_rounding,
    require_codac,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..world.grid import Grid



# --- sensor footprints: the visibility set g_a^{-1}([0, d]) ----------------------------
class Footprint(Protocol):
    """A sensor model: the visibility set ``g_a^{-1}([0, d])`` of a robot at pose ``a``."""

    def separator(self, pose: np.ndarray, d: float) -> Any:
        """A codac separator of the visibility set of a robot at ``pose``."""
        ...

    def bounds(self, pose: np.ndarray, d: float) -> Bounds:
        """A box ``(xmin, ymin, xmax, ymax)`` that holds the visibility set."""
        ...


class _FootprintBase:
    """Shared helpers of the footprint classes."""

    with_centered_form: bool = False

    def at(self, pose: Sequence[float], d: float) -> SeparatorFootprint:
        """This footprint for one robot: a :class:`SeparatorFootprint` for the raster observer."""
        pose_arr = _as_poses(pose)[0]
        d = _check_range(d)
        bbox = self.bounds(pose_arr, d)  # type: ignore[attr-defined]
        return SeparatorFootprint(_BoundSeparator(self, tuple(pose_arr.tolist()), d), bbox)

    @staticmethod
    def _dist2(c: Any, x: Any, a: np.ndarray, d: float) -> Any:
        """``(||x - a|| / d)²``: equation (11)'s ``g_a`` squared and scaled, so ``[0, d]`` becomes
        ``[0, 1]`` exactly (no rounded ``d²``); each variable occurs once, so the natural
        interval evaluation is exact, and unlike ``sqrt`` it is differentiable at ``a``
        (codac cannot prove a box holding ``a`` inside ``sqrt(...) <= d``)."""
        return c.sqr((x[0] - float(a[0])) / float(d)) + c.sqr((x[1] - float(a[1])) / float(d))

    @staticmethod
    def _disk_bounds(a: np.ndarray, r: float) -> Bounds:
        x0, x1 = _outward(float(a[0]) - r, float(a[0]) + r)
        y0, y1 = _outward(float(a[1]) - r, float(a[1]) + r)
        return (x0, y0, x1, y1)


@dataclass(frozen=True)
class _BoundSeparator:
    """A picklable ``sep_factory``: ``footprint.separator(pose, d)``."""

    footprint: Any
    pose: tuple[float, ...]
    d: float

    def __call__(self) -> Any:
        return self.footprint.separator(np.asarray(self.pose), self.d)


@dataclass(frozen=True)
class Disk(_FootprintBase):
    """The paper's range sensor: ``g_a(x) = ||x - a||``, visibility ``g_a^{-1}([0, d])`` (eq. 11).

    Parameters
    ----------
    with_centered_form
        Passed to ``codac.SepInverse``; the natural form is already exact for this
        ``g`` (each variable occurs once) and twice as fast.
    """

    with_centered_form: bool = False

    @_in_codac_mode
    def separator(self, pose: np.ndarray, d: float) -> Any:
        c = require_codac()
        x = c.VectorVar(2)
        f = c.AnalyticFunction([x], self._dist2(c, x, pose, d))
        return c.SepInverse(f, c.Interval(-c.oo, 1.0), self.with_centered_form)

    def bounds(self, pose: np.ndarray, d: float) -> Bounds:
        return self._disk_bounds(pose, float(d))


@dataclass(frozen=True)
class Sector(_FootprintBase):
    """A directional sensor: range ``d``, heading ``h``, half-angle ``alpha``.

    The visibility set ``g_a^{-1}([0, d])`` of equation (11)'s form, with the
    distance ``||x - a|| ∈ [0, d]`` and, for ``u = x - a``, the two half-planes
    ``sin(alpha - h) u_x + cos(alpha - h) u_y >= 0`` and
    ``sin(alpha + h) u_x - cos(alpha + h) u_y >= 0``: both for ``alpha <= pi/2``;
    for ``alpha > pi/2`` the disk minus the backward wedge where both are negative
    (its boundary rays count as seen only up to measure zero); ``alpha = pi`` is the
    disk. The coefficients are codac intervals, so the
    separator is sound for the exact angles; each variable occurs once in each
    linear form, so the natural interval evaluation is exact.

    Parameters
    ----------
    half_angle
        ``alpha`` in radians, ``0 < alpha <= pi``.
    heading
        ``h`` in radians (counter-clockwise from +x); ``None`` takes it from the
        third column of the pose.
    """

    half_angle: float
    heading: float | None = None
    with_centered_form: bool = False

    def __post_init__(self) -> None:
        a = float(self.half_angle)
        if not (math.isfinite(a) and 0 < a <= math.pi):
            raise InputError(
                f"sector half-angle must be in (0, pi] radians, got {self.half_angle!r}"
            )
        if self.heading is not None and not math.isfinite(float(self.heading)):
            raise InputError(f"sector heading must be a finite angle, got {self.heading!r}")

    def _heading(self, pose: np.ndarray) -> float:
        if self.heading is not None:
            return float(self.heading)
        if len(pose) < 3:
            raise InputError("a Sector without a fixed heading needs poses (x, y, heading)")
        return float(pose[2])

    @_in_codac_mode
    def separator(self, pose: np.ndarray, d: float) -> Any:
        c = require_codac()
        h = self._heading(pose)
        al, hh = c.Interval(float(self.half_angle)), c.Interval(h)
        s1, c1 = c.sin(al - hh), c.cos(al - hh)
        s2, c2 = c.sin(al + hh), c.cos(al + hh)
        x = c.VectorVar(2)
        u0, u1 = x[0] - float(pose[0]), x[1] - float(pose[1])
        dist = self._dist2(c, x, pose, d)
        h1 = s1 * u0 + c1 * u1
        h2 = s2 * u0 - c2 * u1
        cf = self.with_centered_form
        if self.half_angle <= math.pi / 2:
            f = c.AnalyticFunction([x], c.vec(dist, h1, h2))
            y = c.IntervalVector([[-c.oo, 1.0], [0.0, c.oo], [0.0, c.oo]])
            return c.SepInverse(f, y, cf)
        disk = c.SepInverse(c.AnalyticFunction([x], dist), c.Interval(-c.oo, 1.0), cf)
        if self.half_angle >= math.pi:
            return disk
        # the disk minus the backward wedge {h1 <= 0, h2 <= 0}; the redundant p <= 0
        # (the wedge lies behind the robot) decides the boxes ahead of it that straddle
        # both nearly parallel lines when alpha is close to pi
        p = c.cos(hh) * u0 + c.sin(hh) * u1
        wedge = c.SepInverse(
            c.AnalyticFunction([x], c.vec(h1, h2, p)),
            c.IntervalVector([[-c.oo, 0.0], [-c.oo, 0.0], [-c.oo, 0.0]]),
            cf,
        )
        return disk & ~wedge

    def polygon(self, pose: Sequence[float], d: float, *, segments: int = 256, outer: bool = False):
        """A shapely polygon of the sector (for drawing and tests).

        ``outer=False`` inscribes the arc (the polygon lies inside the sector);
        ``outer=True`` circumscribes it (the sector lies inside the polygon).
        """
        pose_arr = _as_poses(pose)[0]
        h = self._heading(pose_arr)
        a = float(self.half_angle)
        n = max(2, int(math.ceil(segments * a / math.pi)))
        r = d / math.cos(a / n) if outer else d
        th = np.linspace(h - a, h + a, n + 1)
        ax, ay = float(pose_arr[0]), float(pose_arr[1])
        arc = np.column_stack([ax + r * np.cos(th), ay + r * np.sin(th)])
        pts = arc if a >= math.pi else np.vstack([[ax, ay], arc])
        return shapely.Polygon(pts).buffer(0)

    def bounds(self, pose: np.ndarray, d: float) -> Bounds:
        h = self._heading(pose)
        a = float(self.half_angle)
        if a >= math.pi / 2:
            return self._disk_bounds(pose, float(d))
        ang = [h - a, h + a]
        k0, k1 = math.ceil((h - a) / (math.pi / 2)), math.floor((h + a) / (math.pi / 2))
        ang += [k * math.pi / 2 for k in range(k0, k1 + 1)]
        xs = [float(pose[0])] + [float(pose[0]) + d * math.cos(t) for t in ang]
        ys = [float(pose[1])] + [float(pose[1]) + d * math.sin(t) for t in ang]
        pad = 1e-9 * d
        x0, x1 = _outward(min(xs) - pad, max(xs) + pad)
        y0, y1 = _outward(min(ys) - pad, max(ys) + pad)
        return (x0, y0, x1, y1)


@dataclass(frozen=True)
class RangeField(_FootprintBase):
    """A range that depends on the observed position: ``||x - a|| <= d * factor(x)``.

    As a set of the form ``g_a^{-1}(Y)``: ``g_a(x) = (||x - a|| - d factor(x),
    ||x - a||)`` and ``Y = (-inf, 0] x [0, d factor_max]``; the second component
    bounds the set (and its bounding box) even where ``factor`` exceeds
    ``factor_max``.

    Parameters
    ----------
    factor
        ``factor(x0, x1) -> codac ScalarExpr`` of the observed point, e.g.
        ``lambda x, y: 1 - 0.5 * codac.exp(-y / 100.0)``.
    factor_max
        An upper bound of ``factor`` used for the bounding box (the set is cut there).
    """

    factor: Callable[[Any, Any], Any]
    factor_max: float = 1.0
    with_centered_form: bool = False

    def __post_init__(self) -> None:
        fm = float(self.factor_max)
        if not (math.isfinite(fm) and fm > 0):
            raise InputError(f"factor_max must be positive, got {self.factor_max!r}")

    @_in_codac_mode
    def separator(self, pose: np.ndarray, d: float) -> Any:
        c = require_codac()
        x = c.VectorVar(2)
        dist2 = self._dist2(c, x, pose, d)
        k = self.factor(x[0], x[1])
        fm2 = (c.Interval(float(self.factor_max)) * c.Interval(float(self.factor_max))).ub()
        f = c.AnalyticFunction([x], c.vec(dist2 - c.sqr(k), dist2, k))
        y = c.IntervalVector([[-c.oo, 0.0], [-c.oo, fm2], [0.0, c.oo]])
        return c.SepInverse(f, y, self.with_centered_form)

    def bounds(self, pose: np.ndarray, d: float) -> Bounds:
        return self._disk_bounds(pose, float(d) * float(self.factor_max))


@dataclass(frozen=True, eq=False)
class LineOfSight(_FootprintBase):
    """The detection disk cut by land (issue 17): ``D(a, d) ∩ {x : [a, x] crosses no edge}``.

    The visible part is codac's own ``SepVisible`` (codac 2.1.2) from the point ``a``
    over the edges of every ring of ``world`` within ``d`` of ``a``, intersected with
    the :class:`Disk` separator; it is computed independently of the raster's
    shadow wedges (:mod:`securezone.observer.visibility`), so that ``securezone
    static`` cross-checks them.

    Parameters
    ----------
    world
        The world O (metric Polygon or MultiPolygon; its boundary is the obstacle).
    """

    world: BaseGeometry

    def __post_init__(self) -> None:
        segs = []
        for ring in polygon_rings(self.world):
            a, b = ring[:-1], ring[1:]
            keep = np.any(a != b, axis=1)
            segs.append(np.hstack([a[keep], b[keep]]))
        object.__setattr__(self, "_edges", np.vstack(segs) if segs else np.zeros((0, 4)))

    def edges_near(self, a: np.ndarray, d: float) -> np.ndarray:
        """The edges (``(m, 4)`` ends) within ``d`` of the point ``a``."""
        e = self._edges  # type: ignore[attr-defined]
        p = e[:, :2]
        u = e[:, 2:] - p
        t = np.einsum("ij,ij->i", np.asarray(a[:2], float) - p, u) / np.maximum(
            np.einsum("ij,ij->i", u, u), 1e-300)
        q = p + np.clip(t, 0.0, 1.0)[:, None] * u
        return e[np.hypot(q[:, 0] - a[0], q[:, 1] - a[1]) <= d * (1 + 1e-9)]

    @_in_codac_mode
    def separator(self, pose: np.ndarray, d: float) -> Any:
        c = require_codac()
        if not hasattr(c, "SepVisible"):
            raise InputError("line-of-sight footprints need codac >= 2.1.2 (SepVisible): "
                             "pip install -U codac, or use --no-occlusion")
        disk = Disk().separator(pose, d)
        near = self.edges_near(np.asarray(pose, float), d)
        if not len(near):
            return disk

        def pt(x: float, y: float) -> Any:
            return c.IntervalVector([[float(x), float(x)], [float(y), float(y)]])

        segs = [c.Segment(pt(px, py), pt(qx, qy)) for px, py, qx, qy in near]
        return disk & c.SepVisible(pt(pose[0], pose[1]), segs)

    def bounds(self, pose: np.ndarray, d: float) -> Bounds:
        return self._disk_bounds(pose, float(d))


@dataclass(frozen=True)
class InverseFootprint(_FootprintBase):
    """Any visibility set ``g_a^{-1}([0, d]) ∩ D(a, reach d)`` with ``g`` an expression of the pose.

    Parameters
    ----------
    g
        ``g(x0, x1, pose) -> codac ScalarExpr``; ``pose`` is the robot's
        ``(x, y[, heading])`` as floats. ``lambda x, y, a: codac.sqrt(codac.sqr(x - a[0])
        + codac.sqr(y - a[1]))`` is equation (11)'s disk.
    reach
        The set is cut to the disk of radius ``reach * d`` around the robot, which
        also gives its bounding box.
    """

    g: Callable[[Any, Any, np.ndarray], Any]
    reach: float = 1.0
    with_centered_form: bool = True

    @_in_codac_mode
    def separator(self, pose: np.ndarray, d: float) -> Any:
        c = require_codac()
        x = c.VectorVar(2)
        r2 = (c.Interval(float(self.reach)) * c.Interval(float(self.reach))).ub()
        f = c.AnalyticFunction([x], c.vec(self.g(x[0], x[1], pose), self._dist2(c, x, pose, d)))
        y = c.IntervalVector([[0.0, float(d)], [-c.oo, r2]])
        return c.SepInverse(f, y, self.with_centered_form)

    def bounds(self, pose: np.ndarray, d: float) -> Bounds:
        return self._disk_bounds(pose, float(d) * float(self.reach))


class SeparatorFootprint:
    """A sensor footprint given by a separator, for the raster observer.

    ``cells(grid) -> (i0, j0, inside, touch)`` is :func:`footprint_cells`: the cells
    certainly inside the footprint (what the robot is known to have seen) and the
    cells that may touch it, on the window starting at row ``i0``, column ``j0``.

    Parameters
    ----------
    sep_factory
        A callable with no argument returning a codac separator of the footprint
        (codac objects do not pickle; the separator is built on first use, and
        dropped when pickling).
    bbox
        ``(xmin, ymin, xmax, ymax)`` holding the footprint; cells outside it are not
        tested (a box too small loses ``touch`` cells, never adds ``inside`` ones).
    """

    def __init__(self, sep_factory: Callable[[], Any], bbox: Sequence[float] | None = None):
        self.sep_factory = sep_factory
        self.bbox = None if bbox is None else tuple(float(v) for v in bbox)
        self._sep: Any = None

    def separator(self) -> Any:
        """The codac separator (built on first use, inside :class:`codac_rounding`)."""
        if self._sep is None:
            require_codac()
            with codac_rounding():
                self._sep = self.sep_factory()
        return self._sep

    def cells(self, grid: Grid) -> tuple[int, int, np.ndarray, np.ndarray]:
        """``(i0, j0, inside, touch)`` on ``grid`` (see :func:`footprint_cells`)."""
        from .raster import footprint_cells  # raster builds on the footprints

        return footprint_cells(self.separator(), grid, self.bbox)

    def __getstate__(self) -> dict:
        return {"sep_factory": self.sep_factory, "bbox": self.bbox, "_sep": None}

    def __repr__(self) -> str:
        return f"SeparatorFootprint({self.sep_factory!r}, bbox={self.bbox!r})"
