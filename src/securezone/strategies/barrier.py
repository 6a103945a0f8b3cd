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
    would let an intruder in the ria out behind the barrier). The ends reach
    ``lookahead`` metres of advance ahead (a running maximum, then a moving average:
    never shorter than the hull now) and ``overhang`` metres past the coast, so the
    last detection disks overlap the land.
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
    At the end of the sweep (or when the chain would be denser than ``min_spacing``)
    the robots circle slowly on small loiter circles around their last points.

Arithmetic for a closed barrier (what :func:`securezone.mission.run_mission` checks):
with detection range ``d`` and cells of side ``h`` the observer is sure to see a cell
when its farthest corner is within ``d``, so a disk is worth ``d_eff = d - sqrt(2) h``;
two disks ``c`` apart overlap on a waist ``2 sqrt(d_eff^2 - c^2 / 4)``, which must be a
few cells thick (the raster is pessimistic at thin waists); and between two samples
``dt`` apart the front and an intruder close in by ``(ds/dt + vbar) dt``, which must be
less than the waist.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import shapely
from scipy.interpolate import CubicSpline
from shapely.geometry.base import BaseGeometry

from ..control.tracking import Reference
from ..errors import InputError
from ..world import World
from .base import SecureZoneView, Strategy

__all__ = ["BarrierParams", "BarrierPlan", "BarrierStrategy", "ellipse_perimeter_points"]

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
        Advance (m) over which the ends anticipate the coast ahead.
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
    max_spacing
        Refuse a plan whose chain is ever sparser than this (m of chord per robot);
        ``None``: no check.
    loiter_radius, loiter_speed
        Circles the robots fly around their last points once the sweep is over (m, m/s).
    plan_step
        Step of the front parameter ``s`` in the plan (m).
    knot_dt
        Time between spline knots of the reference points (s).
    """

    reference_speed: float = 1.7
    max_advance_speed: float = math.inf
    minor_axis: float = 1000.0
    overhang: float = 3000.0
    lookahead: float = 12000.0
    phase: float = 0.25
    turn_deg: float = 0.0
    start: tuple[tuple[float, float], tuple[float, float]] | None = None
    min_spacing: float = 500.0
    max_spacing: float | None = None
    loiter_radius: float = 300.0
    loiter_speed: float = 0.5
    plan_step: float = 250.0
    knot_dt: float = 60.0

    def __post_init__(self) -> None:
        checks = {
            "reference_speed": self.reference_speed > 0,
            "max_advance_speed": self.max_advance_speed > 0,
            "minor_axis": self.minor_axis > 0,
            "overhang": self.overhang >= 0,
            "lookahead": self.lookahead >= 0,
            "phase": 0 <= self.phase < 1,
            "min_spacing": self.min_spacing >= 0,
            "loiter_radius": self.loiter_radius > 0,
            "loiter_speed": self.loiter_speed > 0,
            "plan_step": self.plan_step > 0,
            "knot_dt": self.knot_dt > 0,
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
        u = np.array([-nrm[1], nrm[0]])
        a = 0.5 * (hi - lo)
        c = q * nrm + 0.5 * (hi + lo) * u
        return c, u, nrm, a, _minor(a, self.minor_axis)


def _minor(a, b0):
    return np.minimum(b0, 0.5 * np.asarray(a))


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
        self._n = 0
        self._final: Array | None = None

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
        """Plan the sweep of ``world`` with ``robots`` robots (all on the barrier).

        Returns the initial states: every robot on its reference point, heading along
        the reference velocity, at the reference speed (the fleet is deployed on the
        start line when the mission begins).
        """
        if robots < 2:
            raise InputError(f"the barrier needs at least 2 robots, got {robots}")
        self.world = world
        self._n = int(robots)
        self.plan = self._plan(world, int(robots), float(t0))
        ref = self.references(t0, np.zeros((robots, 4)))
        v = np.linalg.norm(ref.dw, axis=1)
        theta = np.arctan2(ref.dw[:, 1], ref.dw[:, 0])
        return np.column_stack([ref.w, theta, np.maximum(v, 0.05)])

    def _plan(self, world: World, n: int, t0: float) -> BarrierPlan:
        p = self.params
        a0, a1 = self._start_line(world)
        geom = world.geometry
        # the polygon that holds the start line is the one swept
        parts = list(getattr(geom, "geoms", [geom]))
        mid = 0.5 * (a0 + a1)
        shapely.prepare(geom)
        main = min(parts, key=lambda g: g.distance(shapely.Point(mid)))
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
        # every chord point must move forward when the front turns: dθ/ds σ < 1
        if turn != 0:
            # d/ds (n(s).x - q(s)) = θ' u.(x - m0) - 1 for a point x of the line
            dth = turn / S
            pivot = -nrm[:, 1] * mid[0] + nrm[:, 0] * mid[1]
            worst = np.max(dth * np.stack([hull_lo - pivot, hull_hi - pivot]))
            if worst >= 0.9:
                raise InputError(
                    f"barrier turn_deg = {p.turn_deg} turns the front faster than it advances "
                    "at its ends: use a smaller turn"
                )
        # ends: anticipate the coast ahead, then smooth (never shorter than the hull)
        ahead = int(math.ceil(p.lookahead / (S / (P - 1))))
        lo = _window(_window(hull_lo, 0, ahead, "min"), ahead // 2, 0, "mean") - p.overhang
        hi = _window(_window(hull_hi, 0, ahead, "max"), ahead // 2, 0, "mean") + p.overhang
        # the chain stops getting denser than min_spacing: the sweep ends there
        L = hi - lo
        dense = np.flatnonzero(L / n < max(p.min_spacing, 1e-9))
        k_end = int(dense[0]) if len(dense) else P - 1
        k_end = max(k_end, 2)
        s_end = float(s[k_end])
        if p.max_spacing is not None:
            worst = float(np.max(L[: k_end + 1]) / n)
            if worst > p.max_spacing:
                need = int(math.ceil(np.max(L[: k_end + 1]) / p.max_spacing))
                raise InputError(
                    f"the barrier is up to {np.max(L[: k_end + 1]) / 1e3:.0f} km long: {n} robots "
                    f"would be {worst / 1e3:.2f} km apart, more than the {p.max_spacing / 1e3:.2f} km "
                    f"that keeps the chain closed; use at least {need} robots, a longer range or "
                    "smaller cells"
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
        Wk = self._points(sk, nk, np.interp(sk, s, off), np.interp(sk, s, lo), np.interp(sk, s, hi), n)
        spline = CubicSpline(t0 + knots, Wk.reshape(J, -1), bc_type="natural")
        chord = (hull_hi - hull_lo)[: k_end + 1]
        info = {
            "sweep_time_s": sweep_time,
            "sweep_depth_m": s_end,
            "start_chord_m": float(hull_hi[0] - hull_lo[0]),
            "longest_chain_m": float(np.max(L[: k_end + 1])),
            "chain_spacing_max_m": float(np.max(L[: k_end + 1]) / n),
            "advance_speed_mean_mps": s_end / max(sweep_time, 1e-9),
            "advance_speed_min_mps": float(np.min(v[: k_end + 1])),
            "advance_speed_max_mps": float(np.max(v[: k_end + 1])),
            "chord_max_m": float(np.max(chord)),
            "turn_deg": p.turn_deg,
        }
        return BarrierPlan(
            s=s, normal=nrm, offset=off, lo=lo, hi=hi, hull_lo=hull_lo, hull_hi=hull_hi,
            t_of_s=t_of_s, speed=v, s_end=s_end, sweep_time=sweep_time, t0=t0, knots=t0 + knots,
            spline=spline, robots=n, minor_axis=p.minor_axis, phase=p.phase, info=info,
        )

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
        return None if self.plan is None else self.plan.sweep_time

    def references(self, t: float, fleet_state: Array, secure_zone: SecureZoneView | None = None) -> Reference:
        """Reference points of the barrier at ``t`` (the spline of the plan), then loiter."""
        plan = self._need()
        n = plan.robots
        t_end = float(plan.knots[-1])
        if t <= t_end:
            tt = max(float(t), float(plan.knots[0]))
            w = plan.spline(tt).reshape(n, 2)
            dw = plan.spline(tt, 1).reshape(n, 2)
            ddw = plan.spline(tt, 2).reshape(n, 2)
            return Reference(w, dw, ddw)
        # hold: loiter circles around the last points, entered along the last velocity
        p = self.params
        if self._final is None:
            w_end = plan.spline(t_end).reshape(n, 2)
            v_end = plan.spline(t_end, 1).reshape(n, 2)
            head = np.arctan2(v_end[:, 1], v_end[:, 0])
            # circle centre to the left of the arriving robot, which starts on the circle
            ctr = w_end + p.loiter_radius * np.column_stack([-np.sin(head), np.cos(head)])
            self._final = np.column_stack([ctr, head - np.pi / 2])
        ctr, ph0 = self._final[:, :2], self._final[:, 2]
        om = p.loiter_speed / p.loiter_radius
        ph = ph0 + om * (t - t_end)
        cs, sn = np.cos(ph)[:, None], np.sin(ph)[:, None]
        r = p.loiter_radius
        w = ctr + r * np.hstack([cs, sn])
        dw = r * om * np.hstack([-sn, cs])
        ddw = -r * om * om * np.hstack([cs, sn])
        return Reference(w, dw, ddw)

    def _need(self) -> BarrierPlan:
        if self.plan is None:
            raise RuntimeError("call reset() first")
        return self.plan

    def info(self) -> dict[str, Any]:
        d = {"name": self.name, **{k: v for k, v in asdict(self.params).items() if k != "start"}}
        if self.plan is not None:
            d.update(self.plan.info)
        return _jsonable(d)

    def curve(self, t: float) -> Array | None:
        """The ellipse at ``t`` as a closed ``(201, 2)`` polyline (for drawing)."""
        if self.plan is None:
            return None
        c, u, nrm, a, b = self.plan.geometry_at(min(t, float(self.plan.knots[-1])))
        phi = np.linspace(0, 2 * np.pi, 201)
        return c + np.outer(a * np.cos(phi), u) - np.outer(b * np.sin(phi), nrm)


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
