"""Interval analysis with codac: separators, pavings and guaranteed rasterization.

The paper computes its sets with contractor and separator algebra (section 4). This
module speaks that language with `codac <https://codac.io>`_ (optional extra:
``pip install 'securezone[interval]'``); the rest of securezone imports and runs
without it, and codac is only imported when a function here needs it.

Sets and equations
------------------
- The world O, a polygon with holes (islands): :func:`sep_world`.
- The visibility set of robot ``i``, ``g_{a_i}^{-1}([0, d])``: with the distance
  ``g_a(x) = ||x - a||`` of equation (11) it is the detection disk
  (:class:`Disk`); :class:`LineOfSight` (the disk cut by land, codac's
  ``SepVisible``); :class:`Sector` (range, heading, half-angle),
  :class:`RangeField` (a range that depends on the observed position) and
  :class:`InverseFootprint` (any expression ``g`` of the robot pose) are the first
  non-disk sensors. :func:`sep_visibility`, :func:`sep_fleet`.
- The static set of equation (12), where an undetected intruder may be,
  ``X = O ∩ ⋂_i complement(g_{a_i}^{-1}([0, d]))``: :func:`sep_intruder`; the
  static secure zone is its complement in O, ``O ∩ ⋃_i g_{a_i}^{-1}([0, d])``:
  :func:`sep_secure`, paved by :func:`pave_static` (figure 5a).

Separator convention (codac 2): ``sep.separate(x)`` returns ``BoxPair(inner,
outer)`` where ``inner`` holds every point of ``x`` that may lie *outside* the set
and ``outer`` every point that may lie *inside*; so ``x \\ inner`` is proved inside
and ``x \\ outer`` proved outside.

A note on codac 2.1.2's ``SepPolygon``: for a box that touches an edge only along
one of its faces, ``SepCtcBoundary`` tests a point *on* that face, which the
polygon reports as inside, and the whole box outside the polygon is then claimed
inside (e.g. the square ``[0, 10]²`` and the box ``[10, 10.05] x [5, 5.05]``); a
paving of a square with a square hole, given to ``SepPolygon`` as one list of edges,
reports the hole as inside. :func:`sep_world`
therefore keeps codac's segment contractors (``CtcSegment``) for the boundary but
decides each remaining piece by its centre, which lies strictly inside the piece
and so strictly off the boundary, with GEOS's exact point-in-polygon predicate.

A note on rounding: importing codac 2.1.2, and many of its calls (constructing a
``SepInverse`` or an ``IntervalVector``, ``Interval.diam``, ``==``, ``pave``), switch
the whole process to rounding upward, which its interval arithmetic needs (under
round-to-nearest ``Interval(1) / Interval(3)`` is one float that misses 1/3), and
which changes every later numpy, shapely or numba result (hypothesis even refuses to
import). :func:`_codac` restores round-to-nearest after the import, and every codac
computation here runs inside :class:`codac_rounding`, which restores the caller's
mode on exit. Code that calls codac itself should import it with
:func:`import_codac` and call it inside ``with codac_rounding():``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from ..world.grid import Grid
    from ..world.sea import Frame

#: The install command named in every "codac is missing" message.
INSTALL_HINT = "pip install 'securezone[interval]'"

Bounds = tuple[float, float, float, float]


class CodacMissingError(InputError, ImportError):
    """codac is not installed: ``securezone.interval`` needs the ``interval`` extra.

    It is both an :class:`~securezone.errors.InputError` (the CLI prints it on one
    line and exits 2) and an :class:`ImportError`.
    """

    def __init__(self, message: str):
        InputError.__init__(self, message)


# --- floating-point rounding ----------------------------------------------------------
# codac 2.1.2 switches the FPU to rounding upward when it is imported (and on many
# calls), for the whole process (the mode is per thread), and its interval operations
# rely on that mode (under round-to-nearest, Interval(1)/Interval(3) is a single float
# that misses 1/3). Everything else (numpy, shapely's robust predicates, numba,
# hypothesis) expects round-to-nearest. So the import is followed by a return to
# round-to-nearest, every codac computation runs inside `codac_rounding()`, and
# Python callbacks from codac switch back to round-to-nearest around shapely calls.
# Without a C library exposing fesetround the mode is left as codac sets it.
_FE_UPWARD_BY_MACHINE = {
    "x86_64": 0x800,
    "amd64": 0x800,
    "i686": 0x800,
    "aarch64": 0x400000,
    "arm64": 0x400000,
}


class _Rounding:
    def __init__(self) -> None:
        self.libm: Any = None
        try:
            import ctypes
            import ctypes.util

            name = ctypes.util.find_library("m") or ctypes.util.find_library("c")
            lib = ctypes.CDLL(name) if name else None
            if lib is not None and hasattr(lib, "fegetround") and hasattr(lib, "fesetround"):
                self.libm = lib
        except OSError:  # pragma: no cover - exotic platforms
            self.libm = None
        import platform

        self.nearest = 0  # FE_TONEAREST on x86-64 and aarch64 (glibc, musl, macOS)
        self.codac = _FE_UPWARD_BY_MACHINE.get(platform.machine().lower())

    def get(self) -> int:
        return int(self.libm.fegetround()) if self.libm is not None else 0

    def set(self, mode: int | None) -> None:
        if self.libm is not None and mode is not None:
            self.libm.fesetround(int(mode))


_ROUNDING = _Rounding()
_CODAC: Any = None


class codac_rounding:  # noqa: N801 - used as a context manager, like a function
    """Context manager: run codac computations in the rounding mode codac needs.

    The caller's mode (normally round-to-nearest) is restored on exit.
    """

    def __enter__(self) -> None:
        self.prev = _ROUNDING.get()
        _ROUNDING.set(_ROUNDING.codac)

    def __exit__(self, *exc: object) -> None:
        _ROUNDING.set(self.prev)


class _nearest:  # noqa: N801
    """Context manager: round-to-nearest inside a callback from codac (shapely, numpy)."""

    def __enter__(self) -> None:
        self.prev = _ROUNDING.get()
        _ROUNDING.set(_ROUNDING.nearest)

    def __exit__(self, *exc: object) -> None:
        _ROUNDING.set(self.prev)


def _codac() -> Any:
    """Import codac (once) or raise :class:`CodacMissingError` naming the install command.

    The import switches the FPU to rounding upward; the mode codac set is recorded
    for :class:`codac_rounding` and the caller's mode is restored.
    """
    global _CODAC
    if _CODAC is not None:
        return _CODAC
    import sys

    fresh = "codac" not in sys.modules
    before = _ROUNDING.get()
    try:
        import codac
    except ImportError as e:  # depends on the environment
        raise CodacMissingError(
            f"interval analysis needs codac, which is not installed ({e}); install it with: "
            f"{INSTALL_HINT}"
        ) from None
    after = _ROUNDING.get()
    if fresh and after != before:
        _ROUNDING.codac = after
    elif not fresh and after != _ROUNDING.nearest:
        _ROUNDING.codac = after  # imported earlier by someone else, mode still codac's
    if _ROUNDING.codac is None:  # pragma: no cover - unknown machine, mode unchanged
        _ROUNDING.codac = after
    _ROUNDING.set(_ROUNDING.nearest if not fresh else before)
    _CODAC = codac
    return codac


def _in_codac_mode(fn: Callable) -> Callable:
    """Decorator: import codac, then run ``fn`` inside :class:`codac_rounding`."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        _codac()
        with codac_rounding():
            return fn(*args, **kwargs)

    return wrapper


def import_codac() -> Any:
    """The codac module, imported without leaving the process rounding upward.

    Run codac computations of your own inside ``with codac_rounding():``.
    """
    return _codac()


def have_codac() -> bool:
    """True when codac can be imported."""
    try:
        _codac()
    except CodacMissingError:
        return False
    return True


# --- small helpers ------------------------------------------------------------------
def _outward(lo: float, hi: float, rel: float = 1e-12) -> tuple[float, float]:
    """``[lo, hi]`` widened by a few ulps and ``rel`` of its scale (safe side)."""
    pad = rel * (abs(lo) + abs(hi) + (hi - lo)) + 4 * math.ulp(max(abs(lo), abs(hi), 1e-300))
    return lo - pad, hi + pad


def _ivbox(c: Any, b: Sequence[float]) -> Any:
    """codac ``IntervalVector`` for ``(xmin, ymin, xmax, ymax)``."""
    return c.IntervalVector([[float(b[0]), float(b[2])], [float(b[1]), float(b[3])]])


def _box_bounds(x: Any) -> tuple[float, float, float, float]:
    return (x[0].lb(), x[1].lb(), x[0].ub(), x[1].ub())


def _check_range(d: float, what: str = "range") -> float:
    d = float(d)
    if not (math.isfinite(d) and d > 0):
        raise InputError(f"{what} must be a positive number of metres, got {d!r}")
    return d


def _as_poses(robots: Any) -> np.ndarray:
    """``(n, 2)`` positions or ``(n, 3)`` poses ``(x, y, heading)`` as a float array."""
    p = np.asarray(robots, dtype=float)
    if p.ndim == 1 and p.size in (2, 3):
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise InputError(
            f"robots must be an (n, 2) array of positions or (n, 3) of poses (x, y, heading), "
            f"got shape {p.shape}"
        )
    if not np.isfinite(p).all():
        raise InputError("robot positions must be finite numbers")
    return p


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
        c = _codac()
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
        c = _codac()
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
        c = _codac()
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
        for ring in _rings(self.world):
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
        c = _codac()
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
        c = _codac()
        x = c.VectorVar(2)
        r2 = (c.Interval(float(self.reach)) * c.Interval(float(self.reach))).ub()
        f = c.AnalyticFunction([x], c.vec(self.g(x[0], x[1], pose), self._dist2(c, x, pose, d)))
        y = c.IntervalVector([[0.0, float(d)], [-c.oo, r2]])
        return c.SepInverse(f, y, self.with_centered_form)

    def bounds(self, pose: np.ndarray, d: float) -> Bounds:
        return self._disk_bounds(pose, float(d) * float(self.reach))


# --- separators of O, of the fleet, and eq. (12) --------------------------------------
def _rings(geom: BaseGeometry) -> list[np.ndarray]:
    out = []
    for poly in getattr(geom, "geoms", [geom]):
        if poly.is_empty:
            continue
        if poly.geom_type != "Polygon":
            out.extend(_rings(poly))
            continue
        out.append(np.asarray(poly.exterior.coords)[:, :2])
        out.extend(np.asarray(r.coords)[:, :2] for r in poly.interiors)
    return out


def _make_world_sep_class(c: Any) -> type:
    class WorldSeparator(c.Sep):
        """Separator of the closed polygon O (all rings, even-odd), see :func:`sep_world`."""

        def __init__(self, geom: BaseGeometry):
            c.Sep.__init__(self, 2)
            self.geom = geom
            shapely.prepare(geom)
            segs = []
            for ring in _rings(geom):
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
        c = _codac()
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


# --- pavings ------------------------------------------------------------------------
def _boxes_array(boxes: list[Any]) -> np.ndarray:
    if not boxes:
        return np.zeros((0, 4))
    return np.array([_box_bounds(b) for b in boxes], dtype=float)


def _shapely_boxes(arr: np.ndarray) -> np.ndarray:
    return shapely.box(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3])


@dataclass
class Paving:
    """An inner and an outer approximation of a set by boxes (a codac ``PavingInOut``).

    Attributes
    ----------
    box
        The initial box ``(xmin, ymin, xmax, ymax)``.
    eps
        The precision: undecided boxes are at most ``eps`` wide.
    inner
        ``(k, 4)`` boxes ``(xmin, ymin, xmax, ymax)`` proved inside the set.
    boundary
        ``(m, 4)`` undecided boxes; the set lies in ``inner ∪ boundary``.
    elapsed_s
        Wall time of ``codac.pave``.
    within
        A closed set known to hold the paved set (the world O for
        :func:`pave_static`): outer areas are measured inside it.
    what
        What was paved, for labels.
    """

    box: Bounds
    eps: float
    inner: np.ndarray
    boundary: np.ndarray
    elapsed_s: float = 0.0
    within: BaseGeometry | None = None
    what: str = "set"
    robots: np.ndarray | None = field(default=None, repr=False)

    @property
    def n_inner(self) -> int:
        return int(len(self.inner))

    @property
    def n_boundary(self) -> int:
        return int(len(self.boundary))

    @property
    def inner_area(self) -> float:
        """Area of the inner boxes: a guaranteed lower bound of the set's area."""
        b = self.inner
        return float(np.sum((b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1]))) if len(b) else 0.0

    @property
    def boundary_area(self) -> float:
        """Area of the undecided boxes (inside ``within`` when given)."""
        b = self.boundary
        if not len(b):
            return 0.0
        if self.within is None:
            return float(np.sum((b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])))
        shapely.prepare(self.within)
        return float(np.sum(shapely.area(shapely.intersection(_shapely_boxes(b), self.within))))

    @property
    def outer_area(self) -> float:
        """Area of ``inner ∪ boundary`` (inside ``within``): an upper bound of the set's area."""
        return self.inner_area + self.boundary_area

    def inner_geometry(self) -> BaseGeometry:
        """The union of the inner boxes as a shapely geometry."""
        if not len(self.inner):
            return shapely.MultiPolygon()
        return shapely.union_all(_shapely_boxes(self.inner))

    def outer_geometry(self) -> BaseGeometry:
        """The union of the inner and boundary boxes (the outer approximation)."""
        allb = np.vstack([self.inner, self.boundary])
        if not len(allb):
            return shapely.MultiPolygon()
        return shapely.union_all(_shapely_boxes(allb))

    def inner_geojson(self, frame: Frame | None = None) -> dict:
        """GeoJSON FeatureCollection (RFC 7946) of the union of the inner boxes.

        With a geographic ``frame`` the coordinates go back to lon/lat.
        """
        from ..io import feature_collection

        g = self.inner_geometry()
        if frame is not None:
            g = frame.geometry_to_input(g)
        props = {
            "what": f"inner paving of the {self.what}",
            "eps": self.eps,
            "inner_area_m2": self.inner_area,
            "outer_area_m2": self.outer_area,
            "inner_boxes": self.n_inner,
            "boundary_boxes": self.n_boundary,
        }
        return feature_collection([(g, props)])

    def to_png(self, path: str, *, title: str | None = None, dpi: int = 150) -> None:
        """Draw the paving (figure 5a's colours): O blue, inner magenta, boundary yellow.

        Written atomically (matplotlib, Agg backend).
        """
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from ..io import atomic_path

        fig = Figure(figsize=(7, 7))
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        draw_paving(ax, self)
        ax.set_title(
            title
            or f"{self.what}: eps={self.eps:g}, inner {self.inner_area:.4g} m², "
            f"outer {self.outer_area:.4g} m²",
            fontsize=9,
        )
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format="png")


def draw_paving(ax: Any, paving: Paving) -> None:
    """Draw ``paving`` on a matplotlib axis: O blue, inner magenta, boundary yellow, robots."""
    from matplotlib.collections import PolyCollection

    def polys(b: np.ndarray) -> np.ndarray:
        return np.stack(
            [
                np.column_stack([b[:, 0], b[:, 1]]),
                np.column_stack([b[:, 2], b[:, 1]]),
                np.column_stack([b[:, 2], b[:, 3]]),
                np.column_stack([b[:, 0], b[:, 3]]),
            ],
            axis=1,
        )

    if paving.within is not None:
        for poly in getattr(paving.within, "geoms", [paving.within]):
            ext = np.asarray(poly.exterior.coords)
            ax.fill(ext[:, 0], ext[:, 1], color="#8fb8e8", lw=0)
            for r in poly.interiors:
                hole = np.asarray(r.coords)
                ax.fill(hole[:, 0], hole[:, 1], color="white", lw=0)
    if len(paving.inner):
        ax.add_collection(
            PolyCollection(polys(paving.inner), facecolor="#e040e0", edgecolor="#a000a0", lw=0.1)
        )
    if len(paving.boundary):
        ax.add_collection(
            PolyCollection(polys(paving.boundary), facecolor="#ffe14d", edgecolor="#b09000", lw=0.1)
        )
    if paving.robots is not None and len(paving.robots):
        r = paving.robots
        ax.plot(r[:, 0], r[:, 1], "k.", ms=3)
    x0, y0, x1, y1 = paving.box
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")


def pave(
    sep: Any,
    box: Sequence[float],
    eps: float,
    *,
    within: BaseGeometry | None = None,
    what: str = "set",
) -> Paving:
    """Pave ``box`` with the separator ``sep`` to precision ``eps`` (``codac.pave``)."""
    c = _codac()
    eps = float(eps)
    if not (math.isfinite(eps) and eps > 0):
        raise InputError(f"--eps must be a positive number of metres, got {eps!r}")
    x0, y0, x1, y1 = (float(v) for v in box)
    if not (x1 > x0 and y1 > y0):
        raise InputError(f"paving box {tuple(box)!r} is empty")
    with codac_rounding():
        t = time.perf_counter()
        p = c.pave(_ivbox(c, (x0, y0, x1, y1)), sep, eps)
        dt = time.perf_counter() - t
        inner = _boxes_array(p.boxes(c.PavingInOut.inner))
        bound = _boxes_array(p.boxes(c.PavingInOut.bound))
    return Paving(
        box=(x0, y0, x1, y1),
        eps=eps,
        inner=inner,
        boundary=bound,
        elapsed_s=dt,
        within=within,
        what=what,
    )


def pave_static(
    world_geom: BaseGeometry, robots: Any, d: float, eps: float, footprint: Footprint | None = None
) -> Paving:
    """Inner and outer pavings of the static secure zone (figure 5a).

    Paves ``O ∩ ⋃_i g_{a_i}^{-1}([0, d])``, the complement in O of the set of
    equation (12), over the bounding box of O widened by ``eps``.

    Parameters
    ----------
    world_geom
        The world O (metric Polygon or MultiPolygon; holes are islands).
    robots
        ``(n, 2)`` positions or ``(n, 3)`` poses (for a heading-dependent footprint).
    d
        The scope (sensor range), metres.
    eps
        Precision: undecided boxes are at most ``eps`` wide.
    footprint
        The visibility model; :class:`Disk` (equation 11) by default.

    Returns
    -------
    Paving
        ``inner`` boxes are proved secure, ``inner ∪ boundary`` holds every secure
        point of O; ``inner_area``/``outer_area`` bound the secure area.
    """
    eps = float(eps)
    if not (math.isfinite(eps) and eps > 0):
        raise InputError(f"--eps must be a positive number of metres, got {eps!r}")
    poses = _as_poses(robots)
    sep = sep_secure(world_geom, poses, d, footprint)
    x0, y0, x1, y1 = world_geom.bounds
    box = (x0 - eps, y0 - eps, x1 + eps, y1 + eps)
    p = pave(sep, box, eps, within=world_geom, what="static secure zone")
    p.robots = poses[:, :2].copy()
    return p


# --- guaranteed rasterization from separators -----------------------------------------
@_in_codac_mode
def footprint_cells(
    sep: Any, grid: Grid, bbox: Sequence[float] | None = None
) -> tuple[int, int, np.ndarray, np.ndarray]:
    """Cells of ``grid`` certainly inside, and possibly touching, the set of ``sep``.

    Cell ``(i, j)`` is the closed square of :mod:`securezone.world.grid`. The grid window
    (the cells meeting ``bbox``, or the whole grid) is split recursively along cell
    lines; a block is decided when the separator proves it wholly inside (all its
    cells inside) or wholly outside (none touch), otherwise it is shrunk to the
    cells that meet both parts of the separation and split again, down to single
    cells. A single undecided cell may touch but is not inside. Boxes are widened by
    ``1e-9 h`` so rounding in cell coordinates only makes ``inside`` smaller and
    ``touch`` larger.

    Parameters
    ----------
    sep
        A codac separator (``separate(x) -> BoxPair``).
    grid
        The observer's grid.
    bbox
        ``(xmin, ymin, xmax, ymax)`` holding the set; cells outside it are not tested.

    Returns
    -------
    i0, j0, inside, touch
        ``inside[r, s]`` and ``touch[r, s]`` describe cell ``(i0 + r, j0 + s)``;
        the window is trimmed to the cells that may touch (empty arrays if none).
        ``inside`` implies ``touch``.
    """
    c = _codac()
    h, gx0, gy0 = grid.h, grid.x0, grid.y0
    if bbox is None:
        ia, ib, ja, jb = 0, grid.ny, 0, grid.nx
    else:
        bx0, by0, bx1, by1 = (float(v) for v in bbox)
        if not (bx1 >= bx0 and by1 >= by0):
            raise InputError(f"footprint bounding box {tuple(bbox)!r} is not a box")
        ja = max(0, math.floor((bx0 - gx0) / h) - 1)
        jb = min(grid.nx, math.floor((bx1 - gx0) / h) + 2)
        ia = max(0, math.floor((by0 - gy0) / h) - 1)
        ib = min(grid.ny, math.floor((by1 - gy0) / h) + 2)
    if ia >= ib or ja >= jb:
        return 0, 0, np.zeros((0, 0), bool), np.zeros((0, 0), bool)
    inside = np.zeros((ib - ia, jb - ja), dtype=bool)
    touch = np.zeros_like(inside)
    pad = 1e-9 * h
    dlt = 1e-6  # in cells: index rounding slack (safe side)

    def rect_box(r0: int, r1: int, s0: int, s1: int) -> Any:
        xl = gx0 + (ja + s0) * h - pad
        xu = gx0 + (ja + s1) * h + pad
        yl = gy0 + (ia + r0) * h - pad
        yu = gy0 + (ia + r1) * h + pad
        return c.IntervalVector([[xl, xu], [yl, yu]])

    def cells_meeting(b: Any, r0: int, r1: int, s0: int, s1: int) -> tuple[int, int, int, int]:
        """Window-relative cell ranges (half-open) meeting box ``b``, clipped to the rect."""
        xl, yl, xu, yu = _box_bounds(b)
        q0 = math.ceil((xl - gx0) / h - 1 - dlt) - ja
        q1 = math.floor((xu - gx0) / h + dlt) - ja + 1
        p0 = math.ceil((yl - gy0) / h - 1 - dlt) - ia
        p1 = math.floor((yu - gy0) / h + dlt) - ia + 1
        return max(r0, p0), min(r1, p1), max(s0, q0), min(s1, q1)

    stack = [(0, ib - ia, 0, jb - ja)]
    while stack:
        r0, r1, s0, s1 = stack.pop()
        if r0 >= r1 or s0 >= s1:
            continue
        bp = sep.separate(rect_box(r0, r1, s0, s1))
        if bp.outer.is_empty():
            continue
        if bp.inner.is_empty():
            inside[r0:r1, s0:s1] = True
            touch[r0:r1, s0:s1] = True
            continue
        if r1 - r0 == 1 and s1 - s0 == 1:
            touch[r0, s0] = True
            continue
        o = cells_meeting(bp.outer, r0, r1, s0, s1)  # cells that may touch
        if o[0] >= o[1] or o[2] >= o[3]:
            continue
        n = cells_meeting(bp.inner, *o)  # of those, cells that may be partly outside
        inside[o[0] : o[1], o[2] : o[3]] = True  # cells of `o` missing bp.inner are inside
        touch[o[0] : o[1], o[2] : o[3]] = True
        if n[0] >= n[1] or n[2] >= n[3]:
            continue
        inside[n[0] : n[1], n[2] : n[3]] = False
        touch[n[0] : n[1], n[2] : n[3]] = False
        if n == (r0, r1, s0, s1):  # no progress: split the longer side
            if r1 - r0 >= s1 - s0:
                m = (r0 + r1) // 2
                stack += [(r0, m, s0, s1), (m, r1, s0, s1)]
            else:
                m = (s0 + s1) // 2
                stack += [(r0, r1, s0, m), (r0, r1, m, s1)]
        else:
            stack.append(n)
    rows = np.flatnonzero(touch.any(axis=1))
    cols = np.flatnonzero(touch.any(axis=0))
    if not len(rows):
        return ia, ja, np.zeros((0, 0), bool), np.zeros((0, 0), bool)
    a0, a1, b0, b1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    return (int(ia + a0), int(ja + b0), inside[a0:a1, b0:b1].copy(), touch[a0:a1, b0:b1].copy())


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
            _codac()
            with codac_rounding():
                self._sep = self.sep_factory()
        return self._sep

    def cells(self, grid: Grid) -> tuple[int, int, np.ndarray, np.ndarray]:
        """``(i0, j0, inside, touch)`` on ``grid`` (see :func:`footprint_cells`)."""
        return footprint_cells(self.separator(), grid, self.bbox)

    def __getstate__(self) -> dict:
        return {"sep_factory": self.sep_factory, "bbox": self.bbox, "_sep": None}

    def __repr__(self) -> str:
        return f"SeparatorFootprint({self.sep_factory!r}, bbox={self.bbox!r})"


def fleet_footprints(
    robots: Any, d: float, footprint: Footprint | None = None
) -> list[SeparatorFootprint]:
    """One :class:`SeparatorFootprint` per robot (``(n, 2)`` positions or ``(n, 3)`` poses)."""
    fp = Disk() if footprint is None else footprint
    d = _check_range(d)
    return [
        SeparatorFootprint(_BoundSeparator(fp, tuple(p.tolist()), d), fp.bounds(p, d))
        for p in _as_poses(robots)
    ]
