"""Closed loop: a plan-based strategy that reads the secure zone and survives losses.

The paper's conclusion asks for "a law which motivates each robot to follow a leader
(chain building law), and another law to follow the boundary of the computed secure
zone (boundary following law)". :class:`ClosedLoop` wraps a strategy whose robots keep
*slots* of a formation that moves with a plan time ``tau`` (the barrier's flat ellipse
of section 4.3; any strategy with a :class:`Formation` adapter), and adds both laws:

Loss detection and re-spacing (chain building)
    A robot that has not reported for ``lost_after`` samples is presumed lost. The
    formation is re-spread over the ``m`` survivors: ``m`` slots evenly spaced by arc
    length along the front (the convoy's spacing, section 2.3) with the phase shift
    that moves the robots least, the robots assigned to them by
    :func:`scipy.optimize.linear_sum_assignment` on squared distances from their
    reported positions. The robots glide from their old slots to the new ones (a
    smoothstep blend of length ``1.5 move / ((1 - respace_rate) V_ref)``) while the
    plan time runs at ``respace_rate`` (it never stops: eq. (1) divides by the speed),
    so that no reference point moves faster than the reference speed ``V_ref``. A
    presumed-lost robot that reports again is counted back in (re-spread over ``m + 1``).
Plan-time warp (boundary following)
    The plan time advances at rate 1 while the zone behind the front is secure. At each
    observer sample the strategy compares the guaranteed secure zone ``S`` (eq. 3) with
    the plan's arrival raster (when the front passes each cell, :meth:`Formation.arrival`):
    cells of ``X = O \\ S`` that the plan says were swept more than ``margin`` ago have
    *leaked* (X flowed back through a gap). When a connected leak holds more than
    ``leak_cells`` cells, ``tau`` runs backwards (rate -1: the front retreats at the
    plan's own speeds, never faster than the reference speed) until the front stands
    ``margin`` before the earliest leaked cell (at most ``max_retreat_s`` back, at most
    ``max_retreats`` times), then advances again and re-sweeps what leaked. Small leaks
    (the raster's coastal stragglers) are ignored. The rate slews (``rate_slew_s``) and,
    while it is slow or turns round, the slots circle on small loops, so that the
    accel-limited robots turn round with their references.

What a robot must know
    Its own state (its tracking law, eq. 1), the shared secure zone ``S`` at the last
    sample (a ``grid.shape`` bit raster) and the reported positions of the fleet at the
    last sample (who reported, for loss detection; where, for the assignment). ``tau``,
    the layout and the assignment are deterministic functions of these shared inputs, so
    every robot computes the same ones (see docs/mission.md, "Closed loop").
"""

from __future__ import annotations

import math
import zlib
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

import numpy as np
from scipy import ndimage
from scipy.optimize import linear_sum_assignment

from ...world.sea import World
from ..control.tracking import Reference
from .barrier import BarrierStrategy, ellipse_perimeter_points
from .base import MissionContext, SecureZoneView, Strategy

__all__ = ["BarrierFormation", "ClosedLoop", "ClosedLoopParams", "Formation", "formation_of"]

Array = np.ndarray


@dataclass(frozen=True)
class ClosedLoopParams:
    """Settings of the closed loop (scenario ``strategy.closed_loop: {...}``).

    Attributes
    ----------
    lost_after
        Samples without a report after which a robot is presumed lost.
    leak_cells
        A connected leak (cells of X the plan says were swept) must hold more cells than
        this to make the front retreat.
    margin_m
        How far (m) behind the front a cell of X counts as leaked, and how far before the
        earliest leaked cell the front retreats; default ``2 b + d + 2 h`` (the ellipse's
        width, a detection range and two cells).
    duration_factor
        The mission's ``auto`` duration is the plan times this factor, plus ``hold_s``.
    shifts
        Phase shifts tried for the re-spread slots (fractions of a spacing).
    respace_rate
        Plan-time rate while the chain re-spaces (the front slows down but never stops:
        the feedback linearization of eq. (1) divides by the speed); the re-spacing
        motion gets the rest of the reference speed, ``(1 - respace_rate) V_ref``.
    rate_slew_s
        Seconds the plan-time rate takes to change by 1 (from advancing to holding, say):
        the reference velocities change gently, so the robots (accel-limited unicycles
        under eq. (1)) never face a sudden reversal.
    max_retreats
        Retreats allowed in a mission (0: the warp only slows the front down).
    turn_radius_m
        While the plan time turns round (``|rate| < 0.5``) the slots circle on loops of
        this radius at 0.5 m/s, faded in and out with the rate: eq. (1) gives no turn
        when the error is straight behind, so a robot whose reference reverses at low
        speed would keep going forward (it did, in a first version); on a circle its
        heading turns round with the reference.
    max_retreat_s
        Longest retreat (plan time, s): a pocket of X that grows at ``vbar`` behind the
        front cannot be chased further by a front that retreats no faster; after a
        retreat the front re-advances to where it turned back before it may retreat
        again.
    """

    lost_after: int = 2
    leak_cells: int = 12
    margin_m: float | None = None
    duration_factor: float = 1.5
    shifts: int = 8
    respace_rate: float = 0.3
    max_retreat_s: float = 3 * 3600.0
    rate_slew_s: float = 3600.0
    max_retreats: int = 3
    turn_radius_m: float = 200.0

    def __post_init__(self) -> None:
        from ...errors import InputError

        if self.lost_after < 1:
            raise InputError("closed_loop.lost_after must be at least 1 (samples)")
        if self.leak_cells < 0:
            raise InputError("closed_loop.leak_cells must be >= 0")
        if self.margin_m is not None and not self.margin_m > 0:
            raise InputError("closed_loop.margin_m must be positive (m)")
        if not self.duration_factor >= 1:
            raise InputError("closed_loop.duration_factor must be >= 1")
        if self.shifts < 1:
            raise InputError("closed_loop.shifts must be >= 1")
        if self.max_retreats < 0 or not self.turn_radius_m > 0:
            raise InputError("closed_loop.max_retreats must be >= 0 and turn_radius_m positive")
        if not self.rate_slew_s > 0:
            raise InputError("closed_loop.rate_slew_s must be positive (s)")
        if not self.max_retreat_s > 0:
            raise InputError("closed_loop.max_retreat_s must be positive (s)")
        if not 0 < self.respace_rate < 1:
            raise InputError("closed_loop.respace_rate must be between 0 and 1 (exclusive)")


class Formation(Protocol):
    """What :class:`ClosedLoop` needs of a plan-based strategy."""

    #: robots that keep slots (the first ``robots`` rows); the others follow the plan
    robots: int
    #: plan times of the start and the end of the formation's motion (s)
    t_start: float
    t_end: float
    #: how far the formation reaches on either side of its front line (m)
    half_width_m: float

    def slots(self, tau: float, m: int, shift: float) -> Array:
        """``(m, 2)`` slots of ``m`` robots at plan time ``tau``, phase ``shift`` (0-1)."""

    def arrival(self, points: Array, lag_m: float) -> Array:
        """``(N,)`` plan times when the front is ``lag_m`` past each point (``inf``: never)."""

    def curve(self, tau: float) -> Array | None:
        """A polyline of the formation at ``tau`` (for drawing)."""


class BarrierFormation:
    """The barrier's flat ellipse (:class:`securezone.fleet.strategies.barrier.BarrierPlan`)."""

    def __init__(self, strategy: BarrierStrategy):
        self.strategy = strategy
        plan = strategy._need()
        self.plan = plan
        self.robots = plan.robots
        self.t_start = float(plan.t0)
        self.t_end = float(plan.knots[-1])
        self.half_width_m = float(plan.minor_axis)
        self._k_end = int(np.searchsorted(plan.s, plan.s_end))

    def slots(self, tau: float, m: int, shift: float) -> Array:
        c, u, nrm, a, b = self.plan.geometry_at(float(tau))
        xi, eta = ellipse_perimeter_points(np.array([a]), np.array([b]), int(m), self.plan.phase + shift)
        return c + xi[0][:, None] * u - eta[0][:, None] * nrm

    def arrival(self, points: Array, lag_m: float) -> Array:
        """First front ``s`` with ``n(s) . x <= offset(s) - lag`` (binary search: every point
        of a chord moves forward, so ``n(s) . x - offset(s)`` decreases along the plan)."""
        p = self.plan
        pts = np.asarray(points, float).reshape(-1, 2)
        ke = self._k_end
        nrm, off = p.normal[: ke + 1], p.offset[: ke + 1]

        def ahead(sel, k):  # points sel are still ahead of fronts k (by more than -lag)
            return np.einsum("ij,ij->i", pts[sel], nrm[k]) - off[k] + lag_m > 0

        lo = np.zeros(len(pts), np.int64)
        hi = np.full(len(pts), ke + 1, np.int64)  # ke + 1: never
        for _ in range(int(math.ceil(math.log2(ke + 2))) + 1):
            mid = (lo + hi) // 2
            ok = mid <= ke
            a = np.ones(len(pts), bool)
            a[ok] = ahead(ok, mid[ok])
            lo = np.where(ok & a, mid + 1, lo)
            hi = np.where(ok & ~a, mid, hi)
            if (lo >= hi).all():
                break
        out = np.full(len(pts), np.inf)
        got = hi <= ke
        out[got] = p.t0 + p.t_of_s[hi[got]]
        region = self.strategy.swept_region
        if region is not None and got.any():  # what the sentinels seal is never swept
            import shapely

            inside = shapely.contains_xy(region.buffer(1.0), pts[got, 0], pts[got, 1])
            idx = np.flatnonzero(got)
            out[idx[~inside]] = np.inf
        return out

    def curve(self, tau: float) -> Array | None:
        c, u, nrm, a, b = self.plan.geometry_at(float(tau))
        phi = np.linspace(0, 2 * np.pi, 201)
        return c + np.outer(a * np.cos(phi), u) - np.outer(b * np.sin(phi), nrm)


#: adapters by strategy class (the fronts strategy can register its own)
FORMATIONS: dict[type, type] = {BarrierStrategy: BarrierFormation}


def formation_of(strategy: Strategy) -> Formation:
    """The :class:`Formation` adapter of a planned strategy."""
    for cls, adapter in FORMATIONS.items():
        if isinstance(strategy, cls):
            return adapter(strategy)
    from ...errors import InputError

    raise InputError(f"strategy {strategy.name!r} has no closed-loop formation: closed_loop works with "
                     f"{', '.join(c.name for c in FORMATIONS)}")


@dataclass
class _Layout:
    """``m`` slots with phase ``shift``; formation robot ``i`` keeps slot ``slot[i]``."""

    m: int
    shift: float
    slot: Array

    def at(self, form: Formation, tau: float, t: float) -> Array:
        return form.slots(tau, self.m, self.shift)[self.slot]


@dataclass
class _Blend:
    """From ``old`` to ``new`` over ``[t0, t0 + length]`` (smoothstep: each robot at most
    ``1.5 move / length`` faster than the formation, starting and ending at rest)."""

    old: Any
    new: _Layout
    t0: float
    length: float

    def weight(self, t: float) -> float:
        x = min(max((t - self.t0) / max(self.length, 1e-9), 0.0), 1.0)
        return x * x * (3.0 - 2.0 * x)

    def at(self, form: Formation, tau: float, t: float) -> Array:
        w = self.weight(t)
        a = self.old.at(form, tau, t)
        return a + w * (self.new.at(form, tau, t) - a)


@dataclass
class _Events:
    lost: list = field(default_factory=list)
    back: list = field(default_factory=list)
    respaced: list = field(default_factory=list)
    retreats: list = field(default_factory=list)


class ClosedLoop(Strategy):
    """A plan-based strategy in closed loop with the secure zone (module docstring).

    Parameters
    ----------
    inner
        The planned strategy (the barrier).
    params
        :class:`ClosedLoopParams`.
    """

    needs_secure_zone = True

    def __init__(self, inner: Strategy, params: ClosedLoopParams | None = None):
        self.inner = inner
        self.params = params or ClosedLoopParams()
        self.name = inner.name  # type: ignore[misc]
        self.context: MissionContext | None = None

    # ---------------------------------------------------------------- set-up
    def configure(self, context: MissionContext) -> None:
        self.context = context
        self.inner.configure(context)

    def reset(self, world: World, robots: int, *, t0: float = 0.0) -> Array:
        x = self.inner.reset(world, robots, t0=t0)
        self.world = world
        self.form = formation_of(self.inner)
        nf = self.form.robots
        self.n = int(robots)
        self.tau = float(self.form.t_start)
        self.rate = 1.0
        self.retreat_to: float | None = None
        self.turned_at: float | None = None  # plan time where the last retreat began
        self.turning: float | None = None  # when the turn aid started
        self.rate_prev = 1.0
        self.abs_rate_dot = 0.0
        self.t_prev: float | None = None
        self.layout: Any = _Layout(nf, 0.0, np.arange(nf))
        self.alive = np.ones(nf, bool)
        self.last_report = np.full(self.n, float(t0))
        self.known = np.array(x, float)
        self.view_t: float | None = None
        self.sea = None
        self.hold_since: float | None = None
        self.events = _Events()
        self.retreat_s = 0.0
        self.respace_s = 0.0
        self.tau_log: list[tuple[float, float]] = []
        self.zone_bytes: list[int] = []
        self.delta_bytes: list[int] = []
        self._last_bits = None
        return x

    @property
    def margin(self) -> float:
        p, c = self.params, self.context
        if p.margin_m is not None:
            return p.margin_m
        d = c.range_m if c is not None else 0.0
        h = c.cell_m if c is not None else 0.0
        return 2.0 * self.form.half_width_m + d + 2.0 * h

    @property
    def reference_speed(self) -> float:
        v = getattr(getattr(self.inner, "params", None), "reference_speed", None)
        if v is None and self.context is not None:
            v = 0.85 * self.context.speed_max_mps
        return float(v or 1.0)

    # ---------------------------------------------------------------- reports
    def report(self, t: float, reported: Array, fleet_state: Array) -> None:
        """Loss detection: ``lost_after`` samples without a report (robots of the formation)."""
        self.inner.report(t, reported, fleet_state)
        rep = np.asarray(reported, bool)
        self.last_report[rep] = t
        self.known = np.array(fleet_state, float)
        dt = self.context.dt_s if self.context is not None else 1.0
        nf = self.form.robots
        silent_for = t - self.last_report[:nf]
        alive = silent_for < self.params.lost_after * dt - 1e-6
        if (alive != self.alive).any() and alive.any():
            for i in np.flatnonzero(self.alive & ~alive):
                self.events.lost.append({"robot": int(i), "t_s": float(t)})
            for i in np.flatnonzero(~self.alive & alive):
                self.events.back.append({"robot": int(i), "t_s": float(t)})
            self.alive = alive
            self._respace(t)

    def _respace(self, t: float) -> None:
        """Re-spread the slots over the survivors (least squared motion) and blend to them."""
        form, nf = self.form, self.form.robots
        live = np.flatnonzero(self.alive)
        m = len(live)
        here = self.known[:nf, :2]
        now = self.layout.at(form, self.tau, t)  # where the references are now
        best = None
        for shift in np.arange(self.params.shifts) / self.params.shifts:
            P = form.slots(self.tau, m, float(shift))
            cost = ((here[live, None, :] - P[None, :, :]) ** 2).sum(-1)
            r, c = linear_sum_assignment(cost)
            total = float(cost[r, c].sum())
            if best is None or total < best[0]:
                best = (total, float(shift), P, c)
        _, shift, P, cols = best
        slot = np.empty(nf, np.int64)
        slot[live] = cols
        # a presumed-lost robot (a silent one may still listen): the slot nearest its
        # current reference, not its last report (a stopped robot is far behind)
        dead = np.flatnonzero(~self.alive)
        if len(dead):
            slot[dead] = np.argmin(((now[dead, None, :] - P[None, :, :]) ** 2).sum(-1), axis=1)
        new = _Layout(m, shift, slot)
        move = float(np.max(np.linalg.norm(P[slot] - now, axis=1), initial=0.0))
        # the formation moves at <= respace_rate V_ref meanwhile: the sum stays <= V_ref
        length = 1.5 * move / ((1.0 - self.params.respace_rate) * self.reference_speed)
        self.layout = _Blend(self.layout, new, float(t), length)
        self.events.respaced.append({"t_s": float(t), "robots": m, "move_max_m": move,
                                     "length_s": length})

    # ---------------------------------------------------------------- the warp
    def _zone(self, view: SecureZoneView) -> None:
        """Leak check at a new sample: retreat when X is where the plan says it was swept."""
        if self.sea is None:
            from ...world.grid import rasterize

            g = view.grid
            self.sea = rasterize(g, self.world.geometry).outer
            jj, ii = np.meshgrid(np.arange(g.nx), np.arange(g.ny))
            pts = np.column_stack([(g.x0 + (jj.ravel() + 0.5) * g.h), (g.y0 + (ii.ravel() + 0.5) * g.h)])
            sea = self.sea.ravel()
            self.swept_at = np.full(len(pts), np.inf)
            self.before_at = np.full(len(pts), np.inf)
            self.swept_at[sea] = self.form.arrival(pts[sea], self.margin)
            self.before_at[sea] = self.form.arrival(pts[sea], -self.margin)
            self.swept_at = self.swept_at.reshape(g.shape)
            self.before_at = self.before_at.reshape(g.shape)
        # what a robot must receive: the zone as a compressed bit raster (whole, and as
        # the change since the last sample)
        bits = np.packbits(view.secure, axis=1)
        self.zone_bytes.append(len(zlib.compress(bits.tobytes(), 6)))
        if self._last_bits is not None:
            self.delta_bytes.append(len(zlib.compress((bits ^ self._last_bits).tobytes(), 6)))
        self._last_bits = bits
        leak = self.sea & ~view.secure & (self.swept_at <= self.tau)
        if leak.sum() <= self.params.leak_cells:
            return
        lab, k = ndimage.label(leak, structure=np.ones((3, 3), bool))
        sizes = np.bincount(lab.ravel(), minlength=k + 1)
        big = np.flatnonzero(sizes > self.params.leak_cells)
        big = big[big > 0]
        if not len(big):
            return
        if self.retreat_to is not None or (self.turned_at is not None and self.tau < self.turned_at):
            return  # one retreat at a time, then re-sweep up to where it began
        if len(self.events.retreats) >= self.params.max_retreats:
            return
        cells = np.isin(lab, big)
        target = max(float(np.min(self.before_at[cells])), self.form.t_start,
                     self.tau - self.params.max_retreat_s)
        if target < self.tau:
            self.events.retreats.append({"t_s": float(view.t), "tau_s": self.tau, "to_tau_s": target,
                                         "leaked_cells": int(cells.sum())})
            self.retreat_to = target
            self.turned_at = self.tau

    def _slot_speed(self, tau: float, t: float) -> float:
        """Fastest slot (m per second of plan time) of the layouts in use at ``tau``."""
        d = 30.0
        lays, lay = [], self.layout
        while isinstance(lay, _Blend):
            lays.append(lay.new)
            lay = lay.old
        lays.append(lay)
        return max(float(np.max(np.linalg.norm(L.at(self.form, tau + d, t) - L.at(self.form, tau - d, t),
                                               axis=1))) / (2 * d) for L in lays)

    def _advance(self, t: float) -> None:
        """Move the plan time: rate 1 (forward), -1 (retreat), ``respace_rate`` while the
        chain re-spaces; slower where the slots would outrun the reference speed (the
        plan's time law was made for its own slots, not for re-spread ones)."""
        dt = 0.0 if self.t_prev is None else max(t - self.t_prev, 0.0)
        self.t_prev = t
        moving = isinstance(self.layout, _Blend) and self.layout.weight(t) < 1.0
        if isinstance(self.layout, _Blend) and not moving:
            self.layout = self.layout.new  # the blend is over
        slow = self.params.respace_rate if moving else 1.0
        if self.retreat_to is None and self.tau >= self.form.t_end:
            slow = 0.0
        v = self._slot_speed(self.tau, t) if slow > 0 else 0.0
        if v > self.reference_speed:
            slow *= self.reference_speed / v
        self.rate_prev = self.rate
        want = -slow if self.retreat_to is not None else slow
        step = dt / self.params.rate_slew_s  # the rate changes gently (never a sudden reversal)
        # ... except that it may always slow down to what the slots' speed allows
        self.rate = float(np.clip(want, self.rate - step, self.rate + step))
        if abs(self.rate) > abs(slow):
            self.rate = float(np.sign(self.rate) * slow)
        self.abs_rate_dot = (abs(self.rate) - abs(self.rate_prev)) / dt if dt > 0 else 0.0
        if self.retreat_to is not None:
            self.tau = max(self.tau + self.rate * dt, self.retreat_to)
            self.retreat_s += dt
            if self.tau <= self.retreat_to:
                self.retreat_to = None
        else:  # (a rate still slewing up from a retreat goes on back a little)
            self.tau = min(max(self.tau + self.rate * dt, self.form.t_start), self.form.t_end)
        if moving:
            self.respace_s += dt
        self.hold_since = (self.hold_since if self.hold_since is not None else t) \
            if (self.tau >= self.form.t_end and self.retreat_to is None) else None

    # ---------------------------------------------------------------- references
    def _slots(self, t: float, tau: float) -> Array:
        return self.layout.at(self.form, tau, t)

    def references(
        self, t: float, fleet_state: Array, secure_zone: SecureZoneView | None = None
    ) -> Reference:
        """Slots at the warped plan time; rows beyond the formation follow the plan."""
        if secure_zone is not None and secure_zone.t != self.view_t:
            self.view_t = secure_zone.t
            self._zone(secure_zone)
        self._advance(float(t))
        rate, tau, d = self.rate, self.tau, 30.0
        if not self.tau_log or t > self.tau_log[-1][0]:
            self.tau_log.append((float(t), tau))
        w = self._slots(t, tau)
        wp = self._slots(t + d, tau + rate * d)
        wm = self._slots(t - d, tau - rate * d)
        dw = (wp - wm) / (2 * d)
        ddw = (wp - 2 * w + wm) / (d * d)
        if self.hold_since is not None:  # at the end: small loiter circles (speed never 0)
            lw, ldw, lddw = _loiter(t - self.hold_since, len(w))
            w, dw, ddw = w + lw, dw + ldw, ddw + lddw
        elif self.turning is not None or abs(self.rate) < 0.5:  # turning round: circles
            w, dw, ddw = self._turn_aid(t, w, dw, ddw)
        nf = self.form.robots
        if self.n > nf:
            rest = self.inner.references(t, fleet_state, secure_zone)
            w = np.vstack([w, rest.w[nf:]])
            dw = np.vstack([dw, rest.dw[nf:]])
            ddw = np.vstack([ddw, rest.ddw[nf:]])
        return Reference(w, dw, ddw)

    def _turn_aid(self, t: float, w: Array, dw: Array, ddw: Array) -> tuple[Array, Array, Array]:
        """Loops of ``turn_radius_m`` at 0.5 m/s, weighted by ``g = 1 - 2 |rate|`` (the
        rate slews, so ``g`` changes slowly), while the plan time is slow or turns."""
        if self.turning is None:
            self.turning = t
        g = max(0.0, 1.0 - 2.0 * abs(self.rate))
        if g <= 0.0:
            self.turning = None
            return w, dw, ddw
        dg = -2.0 * self.abs_rate_dot  # d g / d t
        lw, ldw, lddw = _loiter(t - self.turning, len(w), r=self.params.turn_radius_m)
        return w + g * lw, dw + g * ldw + dg * lw, ddw + g * lddw + 2 * dg * ldw

    # ---------------------------------------------------------------- reporting
    @property
    def duration(self) -> float | None:
        d = self.inner.duration
        return None if d is None else d * self.params.duration_factor

    def info(self) -> dict[str, Any]:
        d = self.inner.info()
        ev = getattr(self, "events", _Events())
        d["closed_loop"] = {
            **asdict(self.params), "margin_m": self.margin if hasattr(self, "form") else None,
            "lost": ev.lost, "back": ev.back, "respaced": ev.respaced, "retreats": ev.retreats,
            "retreat_s": getattr(self, "retreat_s", 0.0), "respacing_s": getattr(self, "respace_s", 0.0),
            "plan_time_final_s": getattr(self, "tau", None),
            "zone_bytes_max": max(getattr(self, "zone_bytes", []), default=None),
            "zone_bytes_mean": (float(np.mean(self.zone_bytes)) if getattr(self, "zone_bytes", None)
                                else None),
            "zone_delta_bytes_max": max(getattr(self, "delta_bytes", []), default=None),
            "zone_delta_bytes_mean": (float(np.mean(self.delta_bytes)) if getattr(self, "delta_bytes", None)
                                      else None),
        }
        return d

    def curve(self, t: float) -> Array | None:
        """The formation at the plan time the run had reached at ``t``."""
        if not getattr(self, "tau_log", None):
            return None
        ts, taus = np.array(self.tau_log).T
        return self.form.curve(float(np.interp(t, ts, taus)))


def _loiter(tau: float, n: int, r: float = 300.0, v: float = 0.5) -> tuple[Array, Array, Array]:
    """Offsets of circles of radius ``r`` at speed ``v``, starting at 0 at ``tau = 0``."""
    om = v / r
    c, s = math.cos(om * tau), math.sin(om * tau)
    w = np.tile([r * (c - 1.0), r * s], (n, 1))
    dw = np.tile([-r * om * s, r * om * c], (n, 1))
    ddw = np.tile([-r * om * om * c, -r * om * om * s], (n, 1))
    return w, dw, ddw
