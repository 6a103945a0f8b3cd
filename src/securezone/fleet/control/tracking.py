"""Feedback-linearizing tracking of the 4-state unicycle: the paper's equation (1).

With the output ``y = (x1, x2)`` of the unicycle ``x1' = x4 cos x3, x2' = x4 sin x3,
x3' = u1, x4' = u2``, the second derivative of ``y`` is ``A(x) u`` with

    A(x) = [[-x4 sin x3, cos x3],
            [ x4 cos x3, sin x3]],      det A = -x4,

so equation (1) of the paper,

    u = A(x)^-1 ( (w - y) + 2 (w' - y') + w'' ),   y' = x4 (cos x3, sin x3),

places both poles of the error ``e = w - y`` at -1 (``e'' + 2 e' + e = 0``). The gains
1 and 2 are :class:`TrackingGains`' defaults. Because ``det A = -x4``, the speed is
guarded away from 0 (:attr:`TrackingGains.v_eps`).

The same law with ``kd = 1`` and no ``w''`` is the paper's convoy controller
(section 2.3). The function :func:`feedback_linearization` is vectorized over robots.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["Reference", "ReferenceFn", "TrackingGains", "feedback_linearization", "track"]

Array = np.ndarray


@dataclass(frozen=True, eq=False)
class Reference:
    """Reference points of a fleet at one time, with two time derivatives.

    Attributes
    ----------
    w, dw, ddw
        Positions ``w_i(t)``, velocities ``w_i'(t)`` and accelerations ``w_i''(t)``,
        each of shape ``(n, 2)``.
    """

    w: Array
    dw: Array
    ddw: Array

    def __post_init__(self) -> None:
        for name in ("w", "dw", "ddw"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim != 2 or a.shape[1] != 2:
                raise ValueError(f"Reference.{name} must have shape (n, 2), got {a.shape}")
            object.__setattr__(self, name, a)
        if not (self.w.shape == self.dw.shape == self.ddw.shape):
            raise ValueError("Reference.w, dw and ddw must have the same shape")

    @property
    def n(self) -> int:
        """Number of reference points."""
        return self.w.shape[0]

    def extrapolate(self, tau: float) -> Reference:
        """Second-order Taylor extrapolation ``tau`` seconds ahead (``w''`` held).

        Useful when a strategy gives references only at sample times: holding the
        acceleration over a step keeps the controller's feed-forward consistent.
        """
        return Reference(
            self.w + tau * self.dw + 0.5 * tau * tau * self.ddw,
            self.dw + tau * self.ddw,
            self.ddw,
        )


#: A time-varying reference: ``t -> Reference``.
ReferenceFn = Callable[[float], Reference]


@dataclass(frozen=True)
class TrackingGains:
    """Gains of the feedback-linearizing controller, equation (1).

    Attributes
    ----------
    kp
        Position gain (1 in equation (1)).
    kd
        Velocity gain (2 in equation (1); 1 in the convoy's controller of section 2.3).
    feedforward
        Whether ``w''`` is added (equation (1): yes; the convoy's leader: no).
    v_eps
        Speed guard: in ``A(x)^-1`` the speed ``x4`` is replaced by
        ``sign(x4) max(|x4|, v_eps)``, because ``det A = -x4``.
    heading_gain
        Largest turn rate per radian between the heading and the commanded
        acceleration (rad/s per rad), or ``None`` for equation (1) as it is. Equation
        (1)'s turn rate is ``|a| sin(phi) / x4``: at low speed its gain about
        ``phi = 0`` is huge, and a turn-rate limit makes it bang-bang. In continuous
        time that is a sliding mode; integrated with steps ``dt`` it chatters by
        ``turn_rate_max dt`` and a slow robot can circle for hours instead of turning
        to a reference ahead of it (measured: 10 s RK4 steps, 0.1 rad/s, a robot 27 km
        behind its point on the Seto Inland Sea). Capping the gain (``heading_gain dt``
        below 1) keeps the heading loop stable at the integration step. The cap
        binds only where the commanded acceleration exceeds ``heading_gain x4``
        (0.075 m/s² at 1.5 m/s for 0.05: more than the missions' robots can give).
    """

    kp: float = 1.0
    kd: float = 2.0
    feedforward: bool = True
    v_eps: float = 0.05
    heading_gain: float | None = None

    def __post_init__(self) -> None:
        if self.v_eps <= 0:
            raise ValueError("v_eps must be positive: det A = -x4 vanishes at zero speed")
        if self.heading_gain is not None and self.heading_gain <= 0:
            raise ValueError("heading_gain must be positive (rad/s per rad) or None")


_DEFAULT = TrackingGains()


def feedback_linearization(
    x: Array,
    w: Array,
    dw: Array,
    ddw: Array | None = None,
    gains: TrackingGains | None = None,
    trig: tuple[Array, Array] | None = None,
) -> Array:
    """Equation (1): inputs ``(u1, u2)`` that make robot i track ``w_i(t)``.

    ``u = A(x)^-1 (kp (w - y) + kd (w' - y') + w'')`` with ``y = (x1, x2)``,
    ``y' = x4 (cos x3, sin x3)`` and ``A(x)^-1 = [[-sin x3 / x4, cos x3 / x4],
    [cos x3, sin x3]]`` (``x4`` guarded by ``gains.v_eps``).

    Parameters
    ----------
    x
        Fleet states ``(n, 4)``: ``x, y, theta, v``.
    w, dw, ddw
        Reference positions, velocities and accelerations, ``(n, 2)`` each
        (``ddw`` ignored when ``gains.feedforward`` is false; ``None`` means zero).
    gains
        :class:`TrackingGains`; ``None`` means equation (1)'s (1 and 2).
    trig
        Optional precomputed ``(cos x3, sin x3)`` (saves two transcendentals per robot
        when the caller needs them too).

    Returns
    -------
    numpy.ndarray
        ``(n, 2)`` inputs: turn rate ``u1`` and acceleration ``u2``.
    """
    gains = _DEFAULT if gains is None else gains
    x = np.asarray(x, dtype=float)
    th, v = x[:, 2], x[:, 3]
    c, s = (np.cos(th), np.sin(th)) if trig is None else trig
    ax = gains.kp * (w[:, 0] - x[:, 0]) + gains.kd * (dw[:, 0] - v * c)
    ay = gains.kp * (w[:, 1] - x[:, 1]) + gains.kd * (dw[:, 1] - v * s)
    if gains.feedforward and ddw is not None:
        ax = ax + ddw[:, 0]
        ay = ay + ddw[:, 1]
    v_safe = np.where(np.abs(v) < gains.v_eps, np.copysign(gains.v_eps, v), v)
    u = np.empty((x.shape[0], 2))
    across = c * ay - s * ax  # the commanded acceleration across and along the heading
    along = c * ax + s * ay
    u[:, 0] = across / v_safe
    u[:, 1] = along
    if gains.heading_gain is not None:
        lim = gains.heading_gain * np.abs(np.arctan2(across, along))
        np.clip(u[:, 0], -lim, lim, out=u[:, 0])
    return u


def track(
    t: float,
    x: Array,
    reference: Reference | ReferenceFn,
    gains: TrackingGains | None = None,
) -> Array:
    """Track a reference (a :class:`Reference` or a function ``t -> Reference``).

    A pure function of the fleet state and time: ``u = k(t, x)`` by equation (1).
    """
    ref = reference(t) if callable(reference) else reference
    if ref.n != np.shape(x)[0]:
        raise ValueError(f"{ref.n} reference points for {np.shape(x)[0]} robots")
    return feedback_linearization(x, ref.w, ref.dw, ref.ddw, gains)
