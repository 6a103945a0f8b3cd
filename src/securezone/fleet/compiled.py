"""The closed loop of equation (1) on the 4-state unicycle, compiled: one robot at a time.

:func:`securezone.fleet.simulate.step_tracking` integrates ``x' = f(t, x, k(t, x))`` with
numpy over the whole fleet, a dozen small array operations per RK4 stage. On a mission
(100 robots, 30 s control steps in 10 s sub-steps, five days: 170,000 stages) that is
about 90 us a stage and 15 s a mission, all of it interpreter and allocation overhead.
With a :class:`~securezone.fleet.control.tracking.Reference` snapshot (the strategies'
case) each robot's loop is independent of the others, so this kernel runs every
robot's sub-steps in scalars, in the same order of operations as the numpy path:
:class:`~securezone.fleet.dynamics.Unicycle` with its limits (saturation inside ``f``,
the speed clipped after each sub-step), :func:`feedback_linearization` with its gains
and heading cap, and the second-order extrapolation of the reference
(:meth:`Reference.extrapolate`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["tracking_rk4"]

Array = np.ndarray


@nb.njit(cache=True, inline="always")
def _clip(a: float, lo: float, hi: float) -> float:
    return min(max(a, lo), hi)  # np.clip's order: maximum first


@nb.njit(cache=True, inline="always")
def _stage(tau, x, y, th, v, w0, dw0, ddw0, i, gains, limits):
    """``dx/dt`` of robot ``i`` at ``tau`` after the reference's time (eq. (1) into the model)."""
    kp, kd, ff, v_eps, heading_gain = gains[0], gains[1], gains[2], gains[3], gains[4]
    smin, smax, tmax, amax, limited = limits[0], limits[1], limits[2], limits[3], limits[4]
    c, s = math.cos(th), math.sin(th)
    # Reference.extrapolate(tau): w + tau w' + 0.5 tau^2 w'', w' + tau w''
    q = 0.5 * tau * tau
    wx = w0[i, 0] + tau * dw0[i, 0] + q * ddw0[i, 0]
    wy = w0[i, 1] + tau * dw0[i, 1] + q * ddw0[i, 1]
    dwx = dw0[i, 0] + tau * ddw0[i, 0]
    dwy = dw0[i, 1] + tau * ddw0[i, 1]
    ax = kp * (wx - x) + kd * (dwx - v * c)
    ay = kp * (wy - y) + kd * (dwy - v * s)
    if ff != 0.0:
        ax = ax + ddw0[i, 0]
        ay = ay + ddw0[i, 1]
    v_safe = math.copysign(v_eps, v) if abs(v) < v_eps else v
    across = c * ay - s * ax
    along = c * ax + s * ay
    u1 = across / v_safe
    u2 = along
    if not math.isnan(heading_gain):
        lim = heading_gain * abs(math.atan2(across, along))
        u1 = _clip(u1, -lim, lim)
    if limited != 0.0:  # Unicycle._saturate
        u1 = _clip(u1, -tmax, tmax)
        u2 = _clip(u2, -amax, amax)
        if v >= smax:
            u2 = min(u2, 0.0)
        if v <= smin:
            u2 = max(u2, 0.0)
    vv = v
    if not (math.isinf(smin) and math.isinf(smax)):
        vv = _clip(v, smin, smax)
    return vv * c, vv * s, u1, u2


@nb.njit(cache=True)
def _tracking_rk4(x0, ref, t, h, substeps, gains, limits):
    w0, dw0, ddw0 = ref
    n = x0.shape[0]
    out = np.empty((n, 4))
    clip_speed = not (math.isinf(limits[0]) and math.isinf(limits[1]))
    for i in range(n):
        x, y, th, v = x0[i, 0], x0[i, 1], x0[i, 2], x0[i, 3]
        for k in range(substeps):
            ts = t + k * h
            half = 0.5 * h
            a1, b1, c1, d1 = _stage(ts - t, x, y, th, v, w0, dw0, ddw0, i, gains, limits)
            a2, b2, c2, d2 = _stage((ts + half) - t, x + half * a1, y + half * b1, th + half * c1,
                                    v + half * d1, w0, dw0, ddw0, i, gains, limits)
            a3, b3, c3, d3 = _stage((ts + half) - t, x + half * a2, y + half * b2, th + half * c2,
                                    v + half * d2, w0, dw0, ddw0, i, gains, limits)
            a4, b4, c4, d4 = _stage((ts + h) - t, x + h * a3, y + h * b3, th + h * c3, v + h * d3,
                                    w0, dw0, ddw0, i, gains, limits)
            g = h / 6.0
            x = x + g * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            y = y + g * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            th = th + g * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
            v = v + g * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
            if clip_speed:  # Unicycle._project after each sub-step
                v = _clip(v, limits[0], limits[1])
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = x, y, th, v
    return out


def tracking_rk4(x: Array, t: float, dt: float, reference, params, gains, substeps: int) -> Array:
    """``step_tracking`` for :class:`~securezone.fleet.dynamics.Unicycle` and a
    :class:`~securezone.fleet.control.tracking.Reference` snapshot, compiled.

    Parameters
    ----------
    x
        ``(n, 4)`` states ``x, y, theta, v`` at ``t``.
    t, dt
        Start time and step (``substeps`` RK4 sub-steps of ``dt / substeps``).
    reference
        The references at ``t``, extrapolated to second order over the step.
    params
        :class:`~securezone.fleet.dynamics.UnicycleParams` (limits; infinite: none).
    gains
        :class:`~securezone.fleet.control.tracking.TrackingGains` of equation (1).

    Returns
    -------
    numpy.ndarray
        ``(n, 4)`` states at ``t + dt``; the same as the numpy path to rounding (the
        libm's ``cos`` and ``sin`` may differ from numpy's in the last bit).
    """
    x = np.ascontiguousarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 4:
        raise ValueError(f"fleet states must have shape (n, 4), got {x.shape}")
    if reference.n != x.shape[0]:
        raise ValueError(f"{reference.n} reference points for {x.shape[0]} robots")
    hg = gains.heading_gain
    g = np.array([gains.kp, gains.kd, 1.0 if gains.feedforward else 0.0, gains.v_eps,
                  math.nan if hg is None else hg])
    lim = np.array([params.speed_min, params.speed_max, params.turn_rate_max, params.accel_max,
                    1.0 if params.limited else 0.0])
    ref = (np.ascontiguousarray(reference.w), np.ascontiguousarray(reference.dw),
           np.ascontiguousarray(reference.ddw))
    return _tracking_rk4(x, ref, float(t), float(dt) / substeps, int(substeps), g, lim)
