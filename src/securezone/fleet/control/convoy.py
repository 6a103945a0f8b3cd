"""The convoy of the paper's section 2.3: followers on the leader's path, d metres apart.

Leader
    The robot ``R_A`` (4-state unicycle) tracks ``â(t) = (L_x sin ωt, L_y cos ωt)`` with

        u_a = A(x_a)^-1 ( (â - p_a) + dâ/dt - v_a (cos θ_a, sin θ_a) )

    (equation (1) with gains 1 and 1 and no feed-forward of ``â''``, as the paper writes).
Virtual odometer
    ``s' = v_a``; each time ``s`` exceeds ``ds`` the leader's state is stored in the
    history matrix ``S`` and ``s`` restarts. Here the overshoot is carried over
    (``s ← s - ds``) and the stored state is interpolated at the exact crossing, so that
    consecutive rows of ``S`` are exactly ``ds`` metres of path apart whatever the time
    step (restarting at 0 would stretch the spacing by about ``v dt / 2`` per row).
Followers
    Follower ``i`` (``i = 1..m``) tracks the stored state from ``d i`` metres of path
    earlier, ``(x_a, y_a, θ_a)(t - δ_i)``, with the leader's *current* speed as the
    feed-forward:

        u_i = A(x_i)^-1 ( p_a(t-δ_i) - p_i + v_a(t) (cos θ_a(t-δ_i), sin θ_a(t-δ_i))
                          - v_i (cos θ_i, sin θ_i) [+ a_i] ).

    The optional ``a_i = v_a' T + v_a² κ N`` (on by default, see
    :attr:`ConvoyParams.follower_gains`) is the acceleration of the target point, which
    slides along the stored path at the leader's current speed; without it (the paper's
    law) a follower cuts the tight ends of the path and the spacing is off by up to 25%.

    The state ``d i`` metres back is interpolated between the two rows of ``S`` around it
    (the leader is ``s`` metres past the newest row).

The history is explicit state: :func:`convoy_history_init` builds it,
:func:`convoy_history_update` returns the next one, and :func:`convoy_control` is a
pure function of ``(t, x, history)``. Row 0 of the fleet state is the leader, row ``i``
the ``i``-th follower.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..dynamics import wrap_angle
from .tracking import Reference, ReferenceFn, TrackingGains, feedback_linearization

__all__ = [
    "ConvoyParams",
    "ConvoyHistory",
    "leader_reference",
    "convoy_history_init",
    "convoy_history_update",
    "convoy_targets",
    "convoy_control",
]

Array = np.ndarray


@dataclass(frozen=True)
class ConvoyParams:
    """Parameters of the convoy (section 2.3); the defaults are the paper's.

    Attributes
    ----------
    omega, Lx, Ly
        The leader's path ``(Lx sin ωt, Ly cos ωt)``.
    followers
        Number ``m`` of followers.
    spacing
        Distance ``d`` along the path between successive robots (m).
    ds
        Odometer step between stored states (m).
    leader_gains
        Gains of the leader's law (the paper's: 1 and 1, no ``â''`` feed-forward).
    follower_gains
        Gains of the followers' law: 1 and 1 as in the paper. With ``feedforward`` (the
        default) the followers also feed forward the acceleration of their target,
        ``v_a' T + v_a² κ N`` (it slides along the stored path at the leader's current
        speed; ``κ`` is the stored path's curvature). ``feedforward=False`` is the paper's
        law exactly: on its 20 x 5 m path a follower then runs through the ends of the
        ellipse (radius of curvature 1.25 m) at the leader's current speed, up to 2 m/s,
        and falls up to 1.7 m off its target, so the spacing along the path swings
        between 3.8 and 6.4 m instead of staying within 2% of ``d``.
    """

    omega: float = 0.1
    Lx: float = 20.0
    Ly: float = 5.0
    followers: int = 6
    spacing: float = 5.0
    ds: float = 0.1
    leader_gains: TrackingGains = TrackingGains(kp=1.0, kd=1.0, feedforward=False)
    follower_gains: TrackingGains = TrackingGains(kp=1.0, kd=1.0, feedforward=True)

    def __post_init__(self) -> None:
        if self.followers < 0:
            raise ValueError("followers must be >= 0")
        if not (self.spacing > 0 and self.ds > 0):
            raise ValueError("spacing d and ds must be positive")

    @property
    def capacity(self) -> int:
        """Rows of history needed: ``d m / ds`` plus a margin of two."""
        return int(math.ceil(self.spacing * self.followers / self.ds - 1e-9)) + 2


@dataclass(frozen=True, eq=False)
class ConvoyHistory:
    """The leader's stored states ``S`` (a ring buffer) and the virtual odometer ``s``.

    Attributes
    ----------
    S
        ``(capacity, 4)`` rows ``(x, y, theta, v)``; row ``(count - 1) % capacity`` is
        the newest.
    count
        Number of rows stored so far (rows older than ``capacity`` are overwritten).
    s
        Path travelled by the leader since the newest row (``0 <= s < ds``).
    ds
        Path between consecutive rows.
    """

    S: Array
    count: int
    s: float
    ds: float
    _memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def capacity(self) -> int:
        return self.S.shape[0]

    @property
    def available(self) -> int:
        """Number of rows that can be read (at most ``capacity``)."""
        return min(self.count, self.capacity)

    def row(self, lag: Array | int) -> Array:
        """Rows ``lag`` steps before the newest (lag 0 is the newest); no bounds check."""
        return self.S[(self.count - 1 - np.asarray(lag)) % self.capacity]

    def path(self) -> Array:
        """The stored rows, oldest first, ``(available, 4)``."""
        return self.row(np.arange(self.available)[::-1])


def leader_reference(t: float, params: ConvoyParams | None = None) -> Reference:
    """The leader's trajectory ``â(t) = (Lx sin ωt, Ly cos ωt)`` with two derivatives."""
    p = params or ConvoyParams()
    s, c = math.sin(p.omega * t), math.cos(p.omega * t)
    w = np.array([[p.Lx * s, p.Ly * c]])
    dw = np.array([[p.omega * p.Lx * c, -p.omega * p.Ly * s]])
    return Reference(w, dw, -(p.omega**2) * w)


def _path_behind(ref: ReferenceFn, t0: float, lags: Array) -> Array:
    """States ``(x, y, heading, speed)`` of ``ref`` at path lengths ``lags`` before ``t0``."""
    total = float(np.max(lags)) if lags.size else 0.0
    v0 = float(np.hypot(*ref(t0).dw[0]))
    span = max(total / max(v0, 1e-3), 1.0)
    for _ in range(30):
        ts = t0 - np.linspace(0.0, span, 4096 + int(40 * total))
        w = np.array([ref(float(t)).w[0] for t in ts])
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(w, axis=0).T))])
        if arc[-1] >= total:
            break
        span *= 2.0
    else:
        raise ValueError("the reference path does not extend far enough behind t0")
    tt = np.interp(lags, arc, ts)
    out = np.empty((lags.size, 4))
    for k, t in enumerate(tt):
        r = ref(float(t))
        out[k, :2] = r.w[0]
        out[k, 2] = math.atan2(r.dw[0, 1], r.dw[0, 0])
        out[k, 3] = math.hypot(*r.dw[0])
    return out


def convoy_history_init(
    leader_state: Array,
    params: ConvoyParams | None = None,
    prefill: ReferenceFn | None = None,
    t0: float = 0.0,
) -> ConvoyHistory:
    """The history at the start: the leader's state as the first row.

    Parameters
    ----------
    leader_state
        ``(4,)`` state ``(x, y, theta, v)`` of the leader at ``t0``.
    params
        :class:`ConvoyParams`.
    prefill
        Optional ``t -> Reference`` (one point) whose path before ``t0`` fills the older
        rows, as if the leader had been on its planned path; without it the followers
        wait at the oldest row (zero feed-forward) until the leader has gone far enough.
    t0
        Start time.
    """
    p = params or ConvoyParams()
    cap = p.capacity
    S = np.zeros((cap, 4))
    leader_state = np.asarray(leader_state, float).reshape(4)
    if prefill is None:
        S[0] = leader_state
        return ConvoyHistory(S=S, count=1, s=0.0, ds=p.ds)
    back = _path_behind(prefill, t0, p.ds * np.arange(1, cap))  # lag 1..cap-1
    S[: cap - 1] = back[::-1]  # oldest first
    S[cap - 1] = leader_state
    return ConvoyHistory(S=S, count=cap, s=0.0, ds=p.ds)


def convoy_history_update(
    history: ConvoyHistory, previous: Array, current: Array, dt: float
) -> ConvoyHistory:
    """Advance the odometer ``s' = v_a`` over one step and store the crossed states.

    Parameters
    ----------
    history
        The history before the step.
    previous, current
        The leader's ``(4,)`` state before and after the step.
    dt
        Step length; the path travelled is ``dt (|v_prev| + |v_cur|) / 2``.

    Returns
    -------
    ConvoyHistory
        A new history (the input is not modified).
    """
    previous = np.asarray(previous, float).reshape(4)
    current = np.asarray(current, float).reshape(4)
    step = 0.5 * dt * (abs(previous[3]) + abs(current[3]))
    total = history.s + step
    k = int(math.floor(total / history.ds))
    if k <= 0:
        return replace(history, s=total)
    frac = np.clip((history.ds * np.arange(1, k + 1) - history.s) / step, 0.0, 1.0)
    rows = previous + frac[:, None] * (current - previous)
    rows[:, 2] = previous[2] + frac * wrap_angle(current[2] - previous[2])
    cap = history.capacity
    if k > cap:
        rows, skipped = rows[-cap:], k - cap
    else:
        skipped = 0
    S = history.S.copy()
    S[(history.count + skipped + np.arange(rows.shape[0])) % cap] = rows
    return ConvoyHistory(S=S, count=history.count + k, s=total - k * history.ds, ds=history.ds)


def convoy_targets(
    history: ConvoyHistory, params: ConvoyParams | None = None
) -> tuple[Array, Array, Array, Array]:
    """The stored leader states ``d i`` metres of path behind the leader, ``i = 1..m``.

    Returns
    -------
    pos : numpy.ndarray
        ``(m, 2)`` target positions ``p_a(t - δ_i)``.
    heading : numpy.ndarray
        ``(m,)`` target headings ``θ_a(t - δ_i)``.
    curvature : numpy.ndarray
        ``(m,)`` curvature ``dθ_a/ds`` of the stored path there (heading change between
        the two rows around the target, over ``ds``).
    ready : numpy.ndarray
        ``(m,)`` booleans: false where the history is not yet ``d i`` metres long (the
        target is then the oldest row and the follower should not move along it).
    """
    p = params or ConvoyParams()
    hit = history._memo.get(p)
    if hit is not None:  # the targets depend on the history only: once per RK4 step
        return hit
    i = np.arange(1, p.followers + 1)
    q = np.maximum(p.spacing * i - history.s, 0.0) / history.ds  # rows behind the newest
    j = np.floor(q).astype(int)
    frac = q - j
    last = history.available - 1
    ready = j + 1 <= last
    j0 = np.minimum(j, last)
    j1 = np.minimum(j + 1, last)
    frac = np.where(ready, frac, 0.0)
    a, b = history.row(j0), history.row(j1)
    dth = wrap_angle(a[:, 2] - b[:, 2])  # a is the newer row
    pos = a[:, :2] + frac[:, None] * (b[:, :2] - a[:, :2])
    heading = a[:, 2] - frac * dth
    curvature = np.where(ready, dth / history.ds, 0.0)
    pos = np.where(ready[:, None], pos, history.row(last)[:2])
    heading = np.where(ready, heading, history.row(last)[2])
    out = (pos, heading, curvature, ready)
    history._memo[p] = out
    return out


def _leader_input(
    t: float, state: Array, p: ConvoyParams, leader: ReferenceFn | None
) -> tuple[float, float]:
    """The leader's input (equation (1) with the leader's gains), in scalar arithmetic."""
    if leader is None:
        sn, cs = math.sin(p.omega * t), math.cos(p.omega * t)
        w = (p.Lx * sn, p.Ly * cs)
        dw = (p.omega * p.Lx * cs, -p.omega * p.Ly * sn)
        ddw = (-(p.omega**2) * w[0], -(p.omega**2) * w[1])
    else:
        r = leader(t)
        w, dw, ddw = tuple(r.w[0]), tuple(r.dw[0]), tuple(r.ddw[0])
    g = p.leader_gains
    x, y, th, v = (float(c) for c in state)
    c, s = math.cos(th), math.sin(th)
    ax = g.kp * (w[0] - x) + g.kd * (dw[0] - v * c)
    ay = g.kp * (w[1] - y) + g.kd * (dw[1] - v * s)
    if g.feedforward:
        ax += ddw[0]
        ay += ddw[1]
    v_safe = v if abs(v) >= g.v_eps else math.copysign(g.v_eps, v)
    return (c * ay - s * ax) / v_safe, c * ax + s * ay


def convoy_control(
    t: float,
    x: Array,
    history: ConvoyHistory,
    params: ConvoyParams | None = None,
    leader: ReferenceFn | None = None,
) -> Array:
    """Inputs of the leader (row 0) and the followers (rows 1..m), section 2.3.

    Parameters
    ----------
    t
        Time.
    x
        Fleet states ``(m + 1, 4)``: the leader, then the followers in order.
    history
        The leader's stored states (explicit state; see :func:`convoy_history_update`).
    params
        :class:`ConvoyParams`.
    leader
        The leader's reference ``t -> Reference``; default :func:`leader_reference`.

    Returns
    -------
    numpy.ndarray
        ``(m + 1, 2)`` inputs.
    """
    p = params or ConvoyParams()
    x = np.asarray(x, float)
    if x.shape[0] != p.followers + 1:
        raise ValueError(f"{x.shape[0]} robots for a convoy of 1 leader + {p.followers}")
    u = np.empty((x.shape[0], 2))
    u[0] = _leader_input(t, x[0], p, leader)
    if p.followers:
        pos, heading, kappa, ready = convoy_targets(history, p)
        va = np.where(ready, x[0, 3], 0.0)
        tangent = np.column_stack([np.cos(heading), np.sin(heading)])
        vel = va[:, None] * tangent
        acc = None
        if p.follower_gains.feedforward:
            # the target slides along the stored path at the leader's speed v_a(t):
            # its acceleration is v_a' T + v_a^2 kappa N
            dva = np.where(ready, u[0, 1], 0.0)
            normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
            acc = dva[:, None] * tangent + (va * va * kappa)[:, None] * normal
        u[1:] = feedback_linearization(x[1:], pos, vel, acc, p.follower_gains)
    return u
