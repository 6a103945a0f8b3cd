r"""The barrier strategy of the paper's section 4.3 (figure 6): a flat ellipse that sweeps.

Each robot follows a reference point; the reference points form a flat ellipse (a
chain with two sides, section 2.2) whose two ends stay on the coasts and which moves
from the mouth of the bay inward, turning and stretching as the bay narrows, so that
everything behind it is proven free of intruders (the observer of eq. (2) certifies it).

The plan
--------
Fronts
    A family of straight lines ``n(s) . x = n(s) . m0 + s``, ``0 <= s <= S``, where
    ``m0`` is the middle of the start line (the mouth), ``n(s)`` its inward normal
    turned by ``turn_deg * s / S`` (a mild turn lets the front meet the inner coasts
    at a better angle). ``S`` is where the last line has all of O behind it. Every
    point of a chord must move forward, which bounds the turn (checked).
Ends on the coasts
    The chord of front ``s`` is the *hull* of ``line ∩ O`` along the line: from the
    first to the last crossing of the coast (the outer ring of O; islands are crossed).
    Covering the hull, not only the segment through the middle of the bay, is what
    keeps the sweep sound where the coast is jagged: a ria or a bay behind a headland
    that the line cuts is swept with the rest (a chord that stopped at the headland
    would let an intruder in the ria out behind the barrier). Where the hull jumps (the
    line meets a new ria beyond its end), the ends cannot jump: they take the largest
    crossing over the next ``lookahead`` metres of advance, averaged over the last
    ``smooth_fraction * lookahead`` metres (never shorter than the hull), raised to the
    least envelope whose slope along the front is at most ``end_slope`` per metre of
    advance (the ends reach out before a big jump and come back after it). Optionally
    the ends reach ``overhang`` metres past the coast. They never leave the world's
    bounding box (there is no sea beyond it).
Perimeter spacing (the convoy's idea, section 2.3)
    The ellipse has semi-major axis ``a = L / 2`` along the chord and semi-minor axis
    ``b`` (``minor_axis``). Reference point ``i`` sits at arc length
    ``(i + phase) P / n`` of the perimeter ``P``, not at the angle ``2 i π / n`` of
    section 2.2, which crowds a flat ellipse's ends. With ``phase = 1/4`` the two
    sides interleave: the chain behaves as one row of spacing ``P / (2 n) ≈ L / n``.
Time law
    The front advances as fast as the robots allow: ``ds/dt`` is the largest value for
    which no reference point moves faster than ``reference_speed`` (the ends slide
    along the coast faster than the front advances where the front meets the coast at
    a grazing angle), capped at ``max_advance_speed``, then smoothed (a running
    minimum and a moving average, so it never exceeds the limit). The points are
    sampled every ``knot_dt`` seconds and joined by a cubic spline, which gives
    ``w, w', w''`` for equation (1).
Hold
    At the end of the sweep (the last front, or when the chain would be denser than
    ``min_spacing``, or when only ``stop_fraction`` of the sea is left ahead) the chain
    may close in on the last chord (``close_in``), and then the robots circle slowly on
    small loiter circles around their last points.

Arithmetic for a closed barrier (what :func:`securezone.mission.runner.run_mission` checks):
with detection range ``d`` and cells of side ``h`` the observer is sure to see a cell
when its farthest corner is within ``d``, so a disk is worth ``d_eff = d - sqrt(2) h``;
two disks ``c`` apart overlap on a waist ``2 sqrt(d_eff^2 - c^2 / 4)``, which must be a
few cells thick (the raster is pessimistic at thin waists); and between two samples
``dt`` apart the front and an intruder close in by ``(ds/dt + vbar) dt``, which must be
less than the waist.

Why one module of over 600 lines: the flat-ellipse plan (start line, swept region,
ends on the coasts, turn, time law) and its sentinels are one geometric construction of
section 4.3, read together with its arithmetic (``barrier_arithmetic``) at the end.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import shapely
from scipy.interpolate import CubicSpline
from shapely.geometry.base import BaseGeometry

from ...errors import InputError
from ...world.sea import World
from ..control.tracking import Reference
from .base import SecureZoneView, Strategy, parse_params, parse_points

__all__ = [
    "BarrierParams",
    "BarrierPlan",
    "BarrierStrategy",
    "Sentinel",
    "ellipse_perimeter_points",
    "sea_path",
]

Array = np.ndarray


@dataclass(frozen=True)
class BarrierParams:
    """Parameters of the barrier sweep (section 4.3).

    Attributes
    ----------
    reference_speed
        Largest speed of any reference point (m/s). Keep it below the robots' top
        speed: the controller needs a margin to correct errors.
    max_advance_speed
        Cap on the front's advance ``ds/dt`` (m/s); the mission sets it from the
        sampling condition ``(ds/dt + vbar) dt < waist``.
    minor_axis
        Semi-minor axis ``b`` of the flat ellipse (m): the two sides are ``2 b`` apart.
    overhang
        How far the ends reach past the coast (m).
    lookahead
        Advance (m) over which the ends anticipate the coast ahead (a running maximum of
        the coast crossings over the next ``lookahead`` metres, then a moving average over
        the last ``smooth_fraction * lookahead`` metres: never shorter than the hull).
    smooth_fraction
        Length of that moving average as a fraction of ``lookahead`` (at most 1, or the
        average could fall short of the hull): longer is smoother (faster robots' work,
        a faster sweep) but reaches farther over land where the coast is at a grazing
        angle to the front.
    end_slope
        How fast the ends may move along the front per metre of advance (a slope): the
        smoothed ends are raised to their least envelope with that slope, so they reach
        out ahead of a large ria the front is about to cut, and come back after it.
    phase
        Arc-length offset of point 0, as a fraction of the spacing (1/4 interleaves the
        two sides).
    turn_deg
        Total turn of the front from the start line to the end (degrees,
        counter-clockwise positive).
    start
        Start line ``((x0, y0), (x1, y1))`` in the world's input frame (lon/lat for a
        geographic world); default: the world's mouth.
    min_spacing
        The sweep stops when the chain would be denser than this (m of chord per robot).
    stop_fraction
        The sweep also stops when less than this fraction of the swept sea is left ahead
        of the front (the last corner), which the chain then guards.
    close_in
        After the sweep, bring the chain's ends in along the last front to its chord in
        the sea (at most ``min_spacing`` per robot) before loitering. At the end of a
        sweep the front only touches the last corner, so most of the chain is over land;
        closing in puts the robots back in the water, but takes hours (the ends are tens
        of kilometres out).
    max_spacing
        Refuse a plan whose chain is ever sparser than this (m of chord per robot);
        ``None``: no check.
    loiter_radius, loiter_speed
        Circles the robots fly around their last points once the sweep is over, and
        around their stations for sentinels (m, m/s).
    sentinels
        Stations ``(x, y)`` (input frame) of robots that leave the start line at once,
        sail through the sea to the narrow mouth of an inlet (an estuary, a lagoon) and
        circle there for the rest of the mission, so that the barrier need not sweep
        the inlet: what lies behind a sentinel's disk of radius ``seal_radius`` is
        sealed (it stays unsecured, but no intruder can leave it unseen). The last
        ``len(sentinels)`` robots are the sentinels.
    seal_radius
        Radius (m) a sentinel is sure to cover: the effective detection radius minus
        the loiter radius (the mission sets it).
    path_cell
        Cell (m) of the raster on which sentinels find their way through the sea.
    plan_step
        Step of the front parameter ``s`` in the plan (m).
    knot_dt
        Time between spline knots of the reference points (s).
    """

    reference_speed: float = 1.7
    max_advance_speed: float = math.inf
    minor_axis: float = 1000.0
    overhang: float = 0.0
    lookahead: float = 12000.0
    smooth_fraction: float = 1.0
    end_slope: float = 2.0
    phase: float = 0.25
    turn_deg: float = 0.0
    start: tuple[tuple[float, float], tuple[float, float]] | None = None
    min_spacing: float = 250.0
    stop_fraction: float = 0.0
    close_in: bool = False
    max_spacing: float | None = None
    loiter_radius: float = 300.0
    loiter_speed: float = 0.5
    sentinels: tuple[tuple[float, float], ...] = ()
    seal_radius: float | None = None
    path_cell: float = 2000.0
    plan_step: float = 250.0
    knot_dt: float = 60.0

    def __post_init__(self) -> None:
        checks = {
            "reference_speed": self.reference_speed > 0,
            "max_advance_speed": self.max_advance_speed > 0,
            "minor_axis": self.minor_axis > 0,
            "overhang": self.overhang >= 0,
            "end_slope": self.end_slope > 0,
            "lookahead": self.lookahead >= 0,
            "smooth_fraction": 0 <= self.smooth_fraction <= 1,
            "phase": 0 <= self.phase < 1,
            "min_spacing": self.min_spacing >= 0,
            "stop_fraction": 0 <= self.stop_fraction < 1,
            "loiter_radius": self.loiter_radius > 0,
            "loiter_speed": self.loiter_speed > 0,
            "plan_step": self.plan_step > 0,
            "knot_dt": self.knot_dt > 0,
            "path_cell": self.path_cell > 0,
            "seal_radius": self.seal_radius is None or self.seal_radius > 0,
        }
        for key, ok in checks.items():
            if not ok:
                raise InputError(f"barrier parameter {key} = {getattr(self, key)!r} is out of range")


def ellipse_perimeter_points(a: Array, b: Array, n: int, phase: float = 0.25,
                             samples: int = 1024) -> tuple[Array, Array]:
    """Points evenly spaced by arc length on ellipses ``(a cos φ, b sin φ)``.

    The convoy's idea (section 2.3) applied to the ellipse of section 2.2: point ``i``
    is at arc length ``(i + phase) P / n`` from the end ``φ = 0`` of the major axis,
    counter-clockwise, instead of at the angle ``2 i π / n`` which crowds a flat
    ellipse's ends.

    Parameters
    ----------
    a, b
        ``(J,)`` semi-axes (``a`` along the first axis).
    n
        Number of points.
    phase
        Offset of point 0 as a fraction of the spacing ``P / n``.
    samples
        Angles of the arc-length table.

    Returns
    -------
    xi, eta : numpy.ndarray
        ``(J, n)`` coordinates along the two axes.
    """
    a = np.atleast_1d(np.asarray(a, float))
    b = np.atleast_1d(np.asarray(b, float))
    phi = np.linspace(0.0, 2.0 * np.pi, samples + 1)
    mid = 0.5 * (phi[1:] + phi[:-1])
    dphi = phi[1] - phi[0]
    speed = np.sqrt((a[:, None] * np.sin(mid)) ** 2 + (b[:, None] * np.cos(mid)) ** 2)
    arc = np.zeros((len(a), samples + 1))
    np.cumsum(speed * dphi, axis=1, out=arc[:, 1:])
    frac = (np.arange(n) + phase) / n
    ang = np.empty((len(a), n))
    for j in range(len(a)):
        ang[j] = np.interp(frac * arc[j, -1], arc[j], phi)
    return a[:, None] * np.cos(ang), b[:, None] * np.sin(ang)


def _ring_segments(geom: BaseGeometry) -> Array:
    """``(K, 4)`` segments ``x0, y0, x1, y1`` of the outer rings of ``geom``."""
    segs = []
    for poly in getattr(geom, "geoms", [geom]):
        if poly.geom_type != "Polygon" or poly.is_empty:
            continue
        c = np.asarray(poly.exterior.coords)[:, :2]
        segs.append(np.column_stack([c[:-1], c[1:]]))
    if not segs:
        raise InputError("the world has no polygon to sweep")
    return np.concatenate(segs)


def _chord_hulls(nrm: Array, off: Array, segs: Array, chunk: int = 128) -> tuple[Array, Array]:
    """First and last crossings of lines ``nrm . x = off`` with segments, along ``u = J nrm``.

    Returns ``(lo, hi)``, NaN where a line crosses nothing.
    """
    P = len(off)
    lo = np.full(P, np.nan)
    hi = np.full(P, np.nan)
    x0, y0, x1, y1 = segs.T
    for k in range(0, P, chunk):
        nx = nrm[k : k + chunk, 0:1]
        ny = nrm[k : k + chunk, 1:2]
        q = off[k : k + chunk, None]
        f0 = nx * x0 + ny * y0 - q
        f1 = nx * x1 + ny * y1 - q
        cross = (f0 * f1 <= 0) & (f0 != f1)
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(cross, f0 / (f0 - f1), 0.0)
        px = x0 + w * (x1 - x0)
        py = y0 + w * (y1 - y0)
        sig = -ny * px + nx * py  # position along u = (-ny, nx)
        sig_lo = np.where(cross, sig, np.inf).min(axis=1)
        sig_hi = np.where(cross, sig, -np.inf).max(axis=1)
        ok = np.isfinite(sig_lo)
        lo[k : k + chunk] = np.where(ok, sig_lo, np.nan)
        hi[k : k + chunk] = np.where(ok, sig_hi, np.nan)
    return lo, hi


def _window(a: Array, before: int, after: int, how: str) -> Array:
    """Running max/min/mean of ``a`` over ``[i - before, i + after]`` (edges clamped)."""
    n = len(a)
    pad = np.concatenate([np.full(before, a[0]), a, np.full(after, a[-1])])
    win = np.lib.stride_tricks.sliding_window_view(pad, before + after + 1)[:n]
    return {"max": win.max, "min": win.min, "mean": win.mean}[how](axis=1)


@dataclass
class BarrierPlan:
    """The planned sweep: fronts, chord ends, time law and spline of reference points.

    Attributes
    ----------
    s
        ``(P,)`` front parameter (m of advance).
    normal, offset
        ``(P, 2)`` unit normals and ``(P,)`` offsets of the front lines ``n . x = q``.
    lo, hi
        ``(P,)`` planned chord ends along ``u = (-n_y, n_x)``, overhang included.
    hull_lo, hull_hi
        ``(P,)`` the raw coast crossings (hull of ``line ∩ O``).
    t_of_s
        ``(P,)`` time at which front ``s`` is reached (from ``t0``).
    speed
        ``(P,)`` advance ``ds/dt`` (m/s).
    s_end
        The last front of the sweep.
    sweep_time
        Seconds from ``t0`` to the end of the sweep.
    knots, spline
        Knot times and the cubic spline of the barrier robots' reference points.
    close
        ``(duration, lo0, lo1, hi0, hi1)`` of the chain closing in on the last chord after
        the sweep, or ``None``.
    """

    s: Array
    normal: Array
    offset: Array
    lo: Array
    hi: Array
    hull_lo: Array
    hull_hi: Array
    t_of_s: Array
    speed: Array
    s_end: float
    sweep_time: float
    t0: float
    knots: Array
    spline: CubicSpline
    robots: int
    minor_axis: float
    phase: float
    info: dict[str, Any] = field(default_factory=dict)
    close: tuple[float, float, float, float, float] | None = None

    def front_at(self, t: float) -> float:
        """Front parameter ``s`` reached at time ``t``."""
        return float(np.interp(t - self.t0, self.t_of_s, self.s))

    def geometry_at(self, t: float) -> tuple[Array, Array, Array, float, float]:
        """``(centre, u, n, a, b)`` of the ellipse at time ``t``."""
        s = self.front_at(t)
        k = np.clip(np.searchsorted(self.s, s), 1, len(self.s) - 1)
        w = (s - self.s[k - 1]) / (self.s[k] - self.s[k - 1])
        nrm = (1 - w) * self.normal[k - 1] + w * self.normal[k]
        nrm = nrm / np.linalg.norm(nrm)
        q = (1 - w) * self.offset[k - 1] + w * self.offset[k]
        lo = (1 - w) * self.lo[k - 1] + w * self.lo[k]
        hi = (1 - w) * self.hi[k - 1] + w * self.hi[k]
        tc = t - self.t0 - self.sweep_time
        if self.close is not None and tc > 0:  # the chain closes in on the last chord
            dur, lo0, lo1, hi0, hi1 = self.close
            f = float(_ramp(np.array([min(tc, dur)]), dur, 900.0)[0])
            lo, hi = lo0 + f * (lo1 - lo0), hi0 + f * (hi1 - hi0)
        u = np.array([-nrm[1], nrm[0]])
        a = 0.5 * (hi - lo)
        c = q * nrm + 0.5 * (hi + lo) * u
        return c, u, nrm, a, _minor(a, self.minor_axis)


def _minor(a, b0):
    return np.minimum(b0, 0.5 * np.asarray(a))


@dataclass
class Sentinel:
    """A robot that guards the mouth of an inlet (see :attr:`BarrierParams.sentinels`).

    Attributes
    ----------
    station
        Centre of its loiter circle (metric).
    path
        ``(K, 2)`` route through the sea from its start point to the circle.
    arrive
        Time it reaches the circle (s).
    passes
        Time the front reaches the station (s); ``arrive <= passes``.
    sealed_area
        Area (m²) of the inlet it seals.
    """

    station: Array
    path: Array
    arrive: float
    passes: float
    sealed_area: float
    cum: Array = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        seg = np.linalg.norm(np.diff(self.path, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])


class BarrierStrategy(Strategy):
    """The flat-ellipse barrier sweep of section 4.3 (see the module docstring).

    Parameters
    ----------
    params
        :class:`BarrierParams`.
    """

    name = "barrier"

    def __init__(self, params: BarrierParams | None = None):
        self.params = params or BarrierParams()
        self.plan: BarrierPlan | None = None

        self.world: World | None = None
        self.sentinels: list[Sentinel] = []
        self.swept_region: BaseGeometry | None = None
        self._n = 0
        self._final: Array | None = None

    @classmethod
    def from_params(cls, params: dict[str, Any]) -> BarrierStrategy:
        """From a scenario's ``strategy:`` mapping: ``start`` is two ``[x, y]`` points (the
        start line), ``sentinels`` a list of points; the rest are :class:`BarrierParams`."""
        params = dict(params)
        if params.get("start") is not None:
            params["start"] = parse_points("start", params["start"], 2)
        if "sentinels" in params:
            params["sentinels"] = parse_points("sentinels", params["sentinels"] or [])
        return cls(parse_params(BarrierParams, params, cls.name))

    # ------------------------------------------------------------------ planning
    def _start_line(self, world: World) -> tuple[Array, Array]:
        p = self.params
        if p.start is not None:
            (x0, y0), (x1, y1) = p.start
            mx, my = world.frame.to_metric(np.array([x0, x1], float), np.array([y0, y1], float))
            return np.array([mx[0], my[0]], float), np.array([mx[1], my[1]], float)
        if world.mouth is None:
            raise InputError(
                f"world {world.name!r} has no mouth line: give the barrier a start line "
                "(strategy.start: [[x0, y0], [x1, y1]], in the world's coordinates)"
            )
        c = shapely.get_coordinates(world.mouth)
        return c[0].astype(float), c[-1].astype(float)

    def reset(self, world: World, robots: int, *, t0: float = 0.0) -> Array:
        """Plan the sweep of ``world`` with ``robots`` robots.

        The first ``robots - len(sentinels)`` robots form the barrier, the others are
        the sentinels. Returns the initial states: every robot on its reference point,
        heading along the reference velocity, at the reference speed (the fleet is
        deployed on the start line when the mission begins).
        """
        p = self.params
        nb = int(robots) - len(p.sentinels)
        if nb < 2:
            raise InputError(
                f"the barrier needs at least 2 robots besides its {len(p.sentinels)} sentinels, "
                f"got {robots} robots in all"
            )
        self.world = world
        self._n = int(robots)
        self._final = None
        self.plan = self._plan(world, nb, float(t0))
        ref = self.references(t0, np.zeros((robots, 4)))
        v = np.linalg.norm(ref.dw, axis=1)
        theta = np.arctan2(ref.dw[:, 1], ref.dw[:, 0])
        return np.column_stack([ref.w, theta, np.maximum(v, 0.05)])

    def _swept_polygon(self, world: World, mid: Array) -> tuple[BaseGeometry, float, list[float]]:
        """The part of O the barrier sweeps: O minus what the sentinels seal."""
        p = self.params
        geom = world.geometry
        parts = list(getattr(geom, "geoms", [geom]))
        pt = shapely.Point(mid)
        main = min(parts, key=lambda g: g.distance(pt))
        if not p.sentinels:
            return main, 0.0, []
        if p.seal_radius is None:
            raise InputError("barrier sentinels need a seal_radius (the mission sets it from d and the cell)")
        sx, sy = world.frame.to_metric(np.array([q[0] for q in p.sentinels], float),
                                       np.array([q[1] for q in p.sentinels], float))
        stations = np.column_stack([sx, sy])
        disks = shapely.buffer(shapely.points(stations), p.seal_radius, quad_segs=32)
        rest = main.difference(shapely.union_all(disks))
        comps = list(getattr(rest, "geoms", [rest]))
        swept = min(comps, key=lambda g: g.distance(pt))
        sealed_each = []
        for d in disks:
            a = sum(c.area for c in comps if c is not swept and c.distance(d) < 1.0)
            sealed_each.append(float(a))
        sealed = float(sum(c.area for c in comps if c is not swept))
        return swept, sealed, sealed_each

    def _plan(self, world: World, n: int, t0: float) -> BarrierPlan:
        """The flat ellipse's plan (section 4.3) for ``n`` robots from ``t0``.

        Long because the plan is one construction (start line, swept region, ends on the
        coasts, turn, time law) whose steps share the same geometry arrays.
        """
        p = self.params
        a0, a1 = self._start_line(world)
        mid = 0.5 * (a0 + a1)
        main, sealed, sealed_each = self._swept_polygon(world, mid)
        self.swept_region = main
        segs = _ring_segments(main)
        u0 = (a1 - a0) / np.linalg.norm(a1 - a0)
        n0 = np.array([u0[1], -u0[0]])
        cen = np.asarray(main.representative_point().coords[0])
        if n0 @ (cen - mid) < 0:
            n0 = -n0
        turn = math.radians(p.turn_deg)

        def rot(v, ang):
            c, s_ = np.cos(ang), np.sin(ang)
            return np.stack([c * v[0] - s_ * v[1], s_ * v[0] + c * v[1]], axis=-1)

        pts = np.concatenate([segs[:, :2], segs[-1:, 2:]])
        n_end = rot(n0, turn)
        S = float(np.max((pts - mid) @ n_end))
        if not S > 0:
            raise InputError("the start line has no sea on its inner side")
        P = max(int(math.ceil(S / p.plan_step)), 8) + 1
        s = np.linspace(0.0, S, P)
        ang = turn * s / S
        nrm = rot(n0, ang)
        off = nrm @ mid + s
        hull_lo, hull_hi = _chord_hulls(nrm, off, segs)
        # the start line itself lies on the coast ring: its hull is the line
        sig0 = np.array([-n0[1], n0[0]])
        e0 = sorted([float(sig0 @ a0), float(sig0 @ a1)])
        hull_lo[0], hull_hi[0] = e0
        valid = np.isfinite(hull_lo)
        last = int(np.flatnonzero(valid)[-1])
        hull_lo[~valid] = hull_lo[last]
        hull_hi[~valid] = hull_hi[last]
        hull_lo = _fill_nan(hull_lo)
        hull_hi = _fill_nan(hull_hi)
        if turn != 0:
            # every chord point must move forward: d/ds (n(s).x - q(s)) = θ' u.(x - m0) - 1
            dth = turn / S
            pivot = -nrm[:, 1] * mid[0] + nrm[:, 0] * mid[1]
            worst = np.max(dth * np.stack([hull_lo - pivot, hull_hi - pivot]))
            if worst >= 0.9:
                raise InputError(
                    f"barrier turn_deg = {p.turn_deg} turns the front faster than it advances "
                    "at its ends: use a smaller turn"
                )
        # ends: the least end_slope-Lipschitz envelope of the hull (never shorter than the
        # hull; ramps out ahead of a ria the front is about to cut, and back slowly after)
        step = S / (P - 1)
        ahead = int(math.ceil(p.lookahead / step))
        back = int(round(p.smooth_fraction * ahead))
        lo = _window(_window(hull_lo, 0, ahead, "min"), back, 0, "mean") - p.overhang
        hi = _window(_window(hull_hi, 0, ahead, "max"), back, 0, "mean") + p.overhang
        # there is no sea outside the world's bounding box: the chain need not go there
        blo, bhi = _box_interval(nrm, off, main.bounds, margin=1000.0)
        lo = np.minimum(np.maximum(lo, blo), hull_lo)
        hi = np.maximum(np.minimum(hi, bhi), hull_hi)
        lo = -_lipschitz_envelope(-lo, p.end_slope * step, p.end_slope * step)
        hi = _lipschitz_envelope(hi, p.end_slope * step, p.end_slope * step)
        # robots stay inside the box (an extreme point of O within 200 m of its edge is
        # still seen from 200 m)
        blo, bhi = _box_interval(nrm, off, world.geometry.bounds, margin=200.0)
        lo = np.maximum(lo, blo)
        hi = np.minimum(hi, bhi)
        # the sweep ends when the chain would get denser than min_spacing, or when less
        # than stop_fraction of the sea is left ahead (the last corner: the chain, then
        # mostly over land, closes in on its chord and guards it)
        L = hi - lo
        chord = np.maximum(hull_hi - hull_lo, 0.0)
        seg = 0.5 * (chord[1:] + chord[:-1]) * np.diff(s)
        ahead_area = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
        done = (L / n < max(p.min_spacing, 1e-9)) | (ahead_area < p.stop_fraction * main.area)
        k_end = max(int(np.flatnonzero(done)[0]) if done.any() else P - 1, 2)
        s_end = float(s[k_end])
        Lmax = float(np.max(L[: k_end + 1]))
        if p.max_spacing is not None and Lmax / n > p.max_spacing:
            need = int(math.ceil(Lmax / p.max_spacing)) + len(p.sentinels)
            raise InputError(
                f"the barrier is up to {Lmax / 1e3:.0f} km long: {n} robots would be "
                f"{Lmax / n / 1e3:.2f} km apart, more than the {p.max_spacing / 1e3:.2f} km that "
                f"keeps the chain closed; use at least {need} robots, a longer range or smaller cells"
            )
        # time law: fastest advance with every reference point under reference_speed
        W = self._points(s, nrm, off, lo, hi, n)  # (P, n, 2)
        ds = np.diff(s)
        dW = np.linalg.norm(np.diff(W, axis=0), axis=2).max(axis=1) / ds  # (P-1,)
        sigma = np.maximum(np.concatenate([dW, dW[-1:]]), 1e-6)
        v = np.minimum(p.reference_speed / sigma, p.max_advance_speed)
        k2 = max(1, int(math.ceil(5000.0 / (S / (P - 1)))))
        v = _window(_window(v, k2, k2, "min"), k2 // 2, k2 // 2, "mean")
        dt_seg = ds / (0.5 * (v[1:] + v[:-1]))
        t_of_s = np.concatenate([[0.0], np.cumsum(dt_seg)])
        sweep_time = float(t_of_s[k_end])
        # spline knots in time
        J = max(int(math.ceil(sweep_time / p.knot_dt)), 3) + 1
        knots = np.linspace(0.0, sweep_time, J)
        sk = np.interp(knots, t_of_s[: k_end + 1], s[: k_end + 1])
        nk = np.column_stack([np.interp(sk, s, nrm[:, 0]), np.interp(sk, s, nrm[:, 1])])
        nk /= np.linalg.norm(nk, axis=1, keepdims=True)
        ok, lk, hk = np.interp(sk, s, off), np.interp(sk, s, lo), np.interp(sk, s, hi)
        # at the end the chain closes in on the last chord (its ends may be over land
        # after the last ria): nothing is ahead of it any more, so nothing is lost
        mid_h = 0.5 * (hull_lo[k_end] + hull_hi[k_end])
        half = 0.5 * max(hull_hi[k_end] - hull_lo[k_end], n * p.min_spacing)
        lo_t = max(mid_h - half, lo[k_end])
        hi_t = min(mid_h + half, hi[k_end])
        move = max(lo_t - lo[k_end], hi[k_end] - hi_t)
        close_time = 0.0
        if p.close_in and move > 1.0:
            close_time = move / (0.9 * p.reference_speed) + 1800.0
            Jc = max(int(math.ceil(close_time / p.knot_dt)), 3)
            tc = np.linspace(0.0, close_time, Jc + 1)[1:]
            w = _ramp(tc, close_time, 900.0)
            ones = np.ones_like(w)
            Wc = self._points(ones * s[k_end], np.tile(nrm[k_end], (Jc, 1)), ones * off[k_end],
                              lo[k_end] + w * (lo_t - lo[k_end]), hi[k_end] + w * (hi_t - hi[k_end]), n)
            knots = np.concatenate([knots, sweep_time + tc])
            Wk = self._points(sk, nk, ok, lk, hk, n)
            Wk = np.concatenate([Wk, Wc])
        else:
            Wk = self._points(sk, nk, ok, lk, hk, n)
        spline = CubicSpline(t0 + knots, Wk.reshape(len(knots), -1), bc_type="natural")
        chord = chord[: k_end + 1]
        info = {
            "left_ahead_km2": float(ahead_area[k_end]) / 1e6,
            "close_time_s": close_time,
            "barrier_robots": n,
            "sentinel_robots": len(p.sentinels),
            "sweep_time_s": sweep_time,
            "sweep_depth_m": s_end,
            "start_chord_m": float(hull_hi[0] - hull_lo[0]),
            "longest_chain_m": Lmax,
            "chain_spacing_max_m": Lmax / n,
            "advance_speed_mean_mps": s_end / max(sweep_time, 1e-9),
            "advance_speed_min_mps": float(np.min(v[: k_end + 1])),
            "advance_speed_max_mps": float(np.max(v[: k_end + 1])),
            "chord_max_m": float(np.max(chord)),
            "sealed_area_km2": sealed / 1e6,
        }
        plan = BarrierPlan(
            s=s, normal=nrm, offset=off, lo=lo, hi=hi, hull_lo=hull_lo, hull_hi=hull_hi,
            t_of_s=t_of_s, speed=v, s_end=s_end, sweep_time=sweep_time, t0=t0, knots=t0 + knots,
            spline=spline, robots=n, minor_axis=p.minor_axis, phase=p.phase, info=info,
            close=(close_time, lo[k_end], lo_t, hi[k_end], hi_t) if close_time > 0 else None,
        )
        self.sentinels = self._plan_sentinels(world, plan, a0, a1, sealed_each)
        if self.sentinels:
            info["sentinels"] = [
                {"station_m": [float(x) for x in q.station], "arrive_s": q.arrive,
                 "front_passes_s": q.passes, "sealed_km2": q.sealed_area / 1e6}
                for q in self.sentinels
            ]
        return plan

    def _plan_sentinels(self, world, plan, a0, a1, sealed_each) -> list[Sentinel]:
        p = self.params
        if not p.sentinels:
            return []
        sx, sy = world.frame.to_metric(np.array([q[0] for q in p.sentinels], float),
                                       np.array([q[1] for q in p.sentinels], float))
        out = []
        line = shapely.LineString([a0, a1])
        sea = world.geometry.buffer(-min(500.0, p.path_cell / 4))
        corridor = sea.buffer(p.path_cell / 2)  # (once: see sea_path)
        for k, st in enumerate(np.column_stack([sx, sy])):
            if shapely.distance(world.geometry, shapely.Point(st)) > 1.0:
                raise InputError(
                    f"strategy.sentinels[{k}] ({p.sentinels[k][0]}, {p.sentinels[k][1]}) is not in the sea"
                )
            a = np.asarray(line.interpolate(line.project(shapely.Point(st))).coords[0])
            a = a + 1e-3 * (st - a)  # just inside
            path = sea_path(sea, a, st, p.path_cell, corridor=corridor)
            seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
            arrive = plan.t0 + float(seg.sum()) / p.reference_speed
            # the front passes the station when its line is a seal radius short of it
            dist = (plan.normal @ st) - plan.offset
            k_pass = np.flatnonzero(dist <= (p.seal_radius or 0.0))
            passes = plan.t0 + (float(np.interp(plan.s[k_pass[0]], plan.s, plan.t_of_s))
                                if len(k_pass) else plan.sweep_time)
            if arrive > passes:
                raise InputError(
                    f"strategy.sentinels[{k}] arrives at its station after {(arrive - plan.t0) / 3600:.1f} h "
                    f"but the front passes it after {(passes - plan.t0) / 3600:.1f} h: move it, or slow "
                    "the front (reference_speed)"
                )
            out.append(Sentinel(station=st, path=path, arrive=arrive, passes=passes,
                                sealed_area=sealed_each[k]))
        return out

    def _points(self, s, nrm, off, lo, hi, n) -> Array:
        """Reference points ``(len(s), n, 2)`` on the flat ellipses of fronts ``s``."""
        p = self.params
        a = 0.5 * (hi - lo)
        b = _minor(a, p.minor_axis)
        xi, eta = ellipse_perimeter_points(a, b, n, p.phase)
        u = np.column_stack([-nrm[:, 1], nrm[:, 0]])
        c = off[:, None] * nrm + (0.5 * (hi + lo))[:, None] * u
        # eta along -n first: point 0 starts on the side facing the mouth
        return (c[:, None, :] + xi[:, :, None] * u[:, None, :]
                - eta[:, :, None] * nrm[:, None, :])

    # ------------------------------------------------------------------ running
    @property
    def duration(self) -> float | None:
        """The sweep and the closing of the chain on the last chord (s)."""
        return None if self.plan is None else float(self.plan.knots[-1] - self.plan.t0)

    def references(
        self, t: float, fleet_state: Array, secure_zone: SecureZoneView | None = None
    ) -> Reference:
        """Reference points at ``t``: the barrier's spline (then loiter), and the sentinels'."""
        plan = self._need()
        n = plan.robots
        t_end = float(plan.knots[-1])
        p = self.params
        if t <= t_end:
            tt = max(float(t), float(plan.knots[0]))
            w = plan.spline(tt).reshape(n, 2)
            dw = plan.spline(tt, 1).reshape(n, 2)
            ddw = plan.spline(tt, 2).reshape(n, 2)
        else:  # hold: loiter circles around the last points, entered along the last velocity
            if self._final is None:
                w_end = plan.spline(t_end).reshape(n, 2)
                v_end = plan.spline(t_end, 1).reshape(n, 2)
                head = np.arctan2(v_end[:, 1], v_end[:, 0])
                ctr = w_end + p.loiter_radius * np.column_stack([-np.sin(head), np.cos(head)])
                self._final = np.column_stack([ctr, head - np.pi / 2])
            w, dw, ddw = _loiter(self._final[:, :2], self._final[:, 2], t - t_end,
                                 p.loiter_radius, p.loiter_speed)
        if self.sentinels:
            ws, dws, ddws = zip(*(self._sentinel_ref(q, t) for q in self.sentinels), strict=True)
            w = np.vstack([w, np.array(ws)])
            dw = np.vstack([dw, np.array(dws)])
            ddw = np.vstack([ddw, np.array(ddws)])
        return Reference(w, dw, ddw)

    def _sentinel_ref(self, q: Sentinel, t: float) -> tuple[Array, Array, Array]:
        p = self.params
        plan = self._need()
        v = p.reference_speed
        d = max(0.0, (t - plan.t0)) * v
        if d < q.cum[-1]:
            k = int(np.clip(np.searchsorted(q.cum, d, side="right") - 1, 0, len(q.cum) - 2))
            a, b = q.path[k], q.path[k + 1]
            L = q.cum[k + 1] - q.cum[k]
            e = (b - a) / L
            return a + (d - q.cum[k]) * e, v * e, np.zeros(2)
        # on station: circle, entered along the last leg
        e = q.path[-1] - q.path[-2]
        head = math.atan2(e[1], e[0])
        ctr = q.path[-1] + p.loiter_radius * np.array([-math.sin(head), math.cos(head)])
        w, dw, ddw = _loiter(ctr[None, :], np.array([head - np.pi / 2]), t - q.arrive,
                             p.loiter_radius, p.loiter_speed)
        return w[0], dw[0], ddw[0]

    def _need(self) -> BarrierPlan:
        if self.plan is None:
            raise RuntimeError("call reset() first")
        return self.plan

    def info(self) -> dict[str, Any]:
        d = {"name": self.name,
             **{k: v for k, v in asdict(self.params).items() if k not in ("start", "sentinels")}}
        d["sentinel_stations"] = [list(q) for q in self.params.sentinels]
        if self.plan is not None:
            d.update(self.plan.info)
        return _jsonable(d)

    def curve(self, t: float) -> Array | None:
        """The ellipse at ``t`` as a closed ``(201, 2)`` polyline (for drawing)."""
        if self.plan is None:
            return None
        c, u, nrm, a, b = self.plan.geometry_at(min(t, float(self.plan.knots[-1])))
        if t > float(self.plan.knots[-1]):
            return None  # loitering: no formation
        phi = np.linspace(0, 2 * np.pi, 201)
        return c + np.outer(a * np.cos(phi), u) - np.outer(b * np.sin(phi), nrm)


def _loiter(ctr: Array, ph0: Array, tau: float, r: float, v: float) -> tuple[Array, Array, Array]:
    """Points on circles of radius ``r`` about ``ctr`` at speed ``v``, ``tau`` s after phase ``ph0``."""
    om = v / r
    ph = ph0 + om * tau
    cs, sn = np.cos(ph)[:, None], np.sin(ph)[:, None]
    w = ctr + r * np.hstack([cs, sn])
    dw = r * om * np.hstack([-sn, cs])
    ddw = -r * om * om * np.hstack([cs, sn])
    return w, dw, ddw


def sea_path(sea: BaseGeometry, a: Array, b: Array, cell: float, *,
             corridor: BaseGeometry | None = None) -> Array:
    """A short route from ``a`` to ``b`` through ``sea`` (polyline ``(K, 2)``).

    The straight line when it stays within ``cell / 2`` of the sea (``corridor``: that
    grown sea, when the caller routes several robots through one sea: growing the Bay of
    Biscay took 1.2 s); otherwise the shortest 8-connected path between cells of side
    ``cell`` whose centres are in the sea (Dijkstra), simplified.
    """
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    direct = shapely.LineString([a, b])
    if (sea.buffer(cell / 2) if corridor is None else corridor).covers(direct):
        return np.array([a, b])
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    x0, y0, x1, y1 = sea.bounds
    nx = int(math.ceil((x1 - x0) / cell)) + 1
    ny = int(math.ceil((y1 - y0) / cell)) + 1
    xc = x0 + cell * np.arange(nx)
    yc = y0 + cell * np.arange(ny)
    ok = shapely.contains_xy(sea, xc[None, :], yc[:, None])
    idx = -np.ones((ny, nx), np.int64)
    idx[ok] = np.arange(int(ok.sum()))
    rows, cols, wts = [], [], []
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        src = idx[max(0, -di): ny - max(0, di), max(0, -dj): nx - max(0, dj)]
        dst = idx[max(0, di): ny + min(0, di), max(0, dj): nx + min(0, dj)]
        m = (src >= 0) & (dst >= 0)
        rows.append(src[m])
        cols.append(dst[m])
        wts.append(np.full(int(m.sum()), cell * math.hypot(di, dj)))
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    wt = np.concatenate(wts)
    nn = int(ok.sum())
    G = coo_matrix((np.concatenate([wt, wt]), (np.concatenate([r, c]), np.concatenate([c, r]))),
                   shape=(nn, nn)).tocsr()
    XX, YY = np.meshgrid(xc, yc)
    pts = np.column_stack([XX[ok], YY[ok]])
    ia = int(np.argmin(np.hypot(pts[:, 0] - a[0], pts[:, 1] - a[1])))
    ib = int(np.argmin(np.hypot(pts[:, 0] - b[0], pts[:, 1] - b[1])))
    dist, pred = dijkstra(G, indices=ia, return_predecessors=True)
    if not np.isfinite(dist[ib]):
        raise InputError("no route through the sea to a sentinel's station")
    chain = [ib]
    while chain[-1] != ia:
        chain.append(int(pred[chain[-1]]))
    route = np.vstack([a, pts[chain[::-1]], b])
    simple = shapely.LineString(route).simplify(cell, preserve_topology=False)
    if sea.buffer(cell / 2).covers(simple):
        return np.asarray(simple.coords)
    return route


def _ramp(t: Array, T: float, tau: float) -> Array:
    """0 to 1 over ``[0, T]`` at constant rate, with ``tau``-second quadratic blends at both ends."""
    t = np.clip(np.asarray(t, float), 0.0, T)
    tau = min(tau, T / 2)
    v = 1.0 / (T - tau)  # plateau rate: the blends lose tau/2 each
    f = np.where(t < tau, 0.5 * v * t * t / tau, v * (t - tau / 2))
    return np.where(t > T - tau, 1.0 - 0.5 * v * (T - t) ** 2 / tau, f)


def _lipschitz_envelope(e: Array, up: float, down: float) -> Array:
    """The least ``f >= e`` rising at most ``up`` and falling at most ``down`` a step."""
    f = np.asarray(e, float).copy()
    for i in range(1, len(f)):  # forward pass: the decrease is at most `down` a step
        f[i] = max(f[i], f[i - 1] - down)
    for i in range(len(f) - 2, -1, -1):  # backward pass: the increase is at most `up` a step
        f[i] = max(f[i], f[i + 1] - up)
    return f


def _box_interval(nrm: Array, off: Array, bounds, margin: float) -> tuple[Array, Array]:
    """Interval of ``σ`` (along ``u``) where lines ``n . x = q`` lie in a box shrunk by ``margin``."""
    x0, y0, x1, y1 = bounds
    x0, y0, x1, y1 = x0 + margin, y0 + margin, x1 - margin, y1 - margin
    nx, ny = nrm[:, 0], nrm[:, 1]
    # points q n + σ u with u = (-ny, nx): x = q nx - σ ny, y = q ny + σ nx
    lo = np.full(len(off), -np.inf)
    hi = np.full(len(off), np.inf)
    for c0, c1, base, slope in ((x0, x1, off * nx, -ny), (y0, y1, off * ny, nx)):
        with np.errstate(divide="ignore", invalid="ignore"):
            a = (c0 - base) / slope
            b = (c1 - base) / slope
        small = np.abs(slope) < 1e-12
        lo = np.where(small, lo, np.maximum(lo, np.minimum(a, b)))
        hi = np.where(small, hi, np.minimum(hi, np.maximum(a, b)))
    return lo, hi


def _fill_nan(a: Array) -> Array:
    ok = np.isfinite(a)
    if ok.all():
        return a
    idx = np.arange(len(a))
    return np.interp(idx, idx[ok], a[ok])


def _jsonable(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, float) and not math.isfinite(v):
            out[k] = None
        elif isinstance(v, np.floating):
            out[k] = float(v)
        else:
            out[k] = v
    return out


def barrier_arithmetic(range_m: float, cell_m: float, waist_cells: float, dt_s: float,
                       intruder_speed: float, position_error_m: float = 0.0,
                       scale_min: float = 1.0) -> dict[str, float]:
    """What a closed chain needs on the raster (see :mod:`securezone.fleet.strategies.barrier`).

    Returns
    -------
    dict
        ``d_eff`` (m): the radius the inner observer is sure to clear around a robot,
        ``(d - E) scale_min - sqrt(2) h``; ``waist`` (m): the overlap thickness required,
        ``waist_cells * h``; ``max_spacing`` (m): the largest gap between neighbours of the
        chain, ``2 sqrt(d_eff² - waist² / 4)``; ``max_advance_speed`` (m/s): the fastest
        the front may advance so that between two samples it and an intruder close in by
        less than the waist minus two cells, ``(waist - 2 h) / dt - vbar``.
    """
    d_eff = (range_m - position_error_m) * scale_min - math.sqrt(2.0) * cell_m
    waist = waist_cells * cell_m
    if d_eff <= 0.5 * waist:
        raise InputError(
            f"with cells of {cell_m:g} m a detection range of {range_m:g} m leaves an effective "
            f"radius of {d_eff:.0f} m, too small for a {waist_cells:g}-cell waist: use smaller "
            "cells (cell_m) or fewer waist_cells"
        )
    max_spacing = 2.0 * math.sqrt(d_eff**2 - 0.25 * waist**2)
    adv = (waist - 2.0 * cell_m) / dt_s - intruder_speed
    return {"d_eff": d_eff, "waist": waist, "max_spacing": max_spacing,
            "max_advance_speed": adv}
