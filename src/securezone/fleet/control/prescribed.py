"""Trajectories decided a priori (the paper's section 2, first paragraph).

Each robot tracks its own prescribed ``w_i(t)`` with the feedback-linearizing law of
equation (1). The trajectory is given either

* as functions ``w(t)``, ``w'(t)``, ``w''(t)`` (:class:`FunctionTrajectory`), or
* as a table of points ``w_i(t_k)`` (:class:`SplineTrajectory`): a cubic spline in time
  per robot and coordinate (``scipy.interpolate.CubicSpline``), differentiated
  analytically for ``w'`` and ``w''``.

Both are callables ``t -> Reference``, so they plug into
:func:`securezone.fleet.control.tracking.track` and the runners of :mod:`securezone.fleet.simulate`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .tracking import Reference, TrackingGains, feedback_linearization

__all__ = ["FunctionTrajectory", "SplineTrajectory", "prescribed_control"]

Array = np.ndarray


@dataclass(frozen=True)
class FunctionTrajectory:
    """A prescribed trajectory given by ``w(t)`` and its two derivatives.

    Attributes
    ----------
    w, dw, ddw
        Callables ``t -> (n, 2)`` array. ``ddw`` may be ``None`` (zero acceleration
        feed-forward).
    """

    w: Callable[[float], Array]
    dw: Callable[[float], Array]
    ddw: Callable[[float], Array] | None = None

    def __call__(self, t: float) -> Reference:
        w = np.atleast_2d(np.asarray(self.w(t), float))
        dw = np.atleast_2d(np.asarray(self.dw(t), float))
        ddw = np.zeros_like(w) if self.ddw is None else np.atleast_2d(self.ddw(t))
        return Reference(w, dw, ddw)


@dataclass(frozen=True, eq=False)
class SplineTrajectory:
    """A prescribed trajectory from a table of points, by cubic splines in time.

    Parameters
    ----------
    times
        ``(K,)`` strictly increasing sample times.
    points
        ``(K, n, 2)`` positions of the ``n`` robots at those times (``(K, 2)`` for one).
    bc_type
        Boundary condition of :class:`scipy.interpolate.CubicSpline`
        (``"not-a-knot"``, ``"natural"``, ``"clamped"`` or ``"periodic"``).
    extrapolate
        Outside ``[times[0], times[-1]]``: ``"hold"`` keeps the end point at rest
        (zero derivatives); ``"spline"`` extends the end polynomials.
    """

    times: Array
    points: Array
    bc_type: str = "not-a-knot"
    extrapolate: str = "hold"
    _spline: object = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        times = np.asarray(self.times, float)
        pts = np.asarray(self.points, float)
        if pts.ndim == 2:
            pts = pts[:, None, :]
        if times.ndim != 1 or times.size < 2:
            raise ValueError("times must be a 1-D array of at least 2 samples")
        if pts.ndim != 3 or pts.shape[0] != times.size or pts.shape[2] != 2:
            raise ValueError(f"points must have shape (K, n, 2) with K = {times.size}")
        if not np.all(np.diff(times) > 0):
            raise ValueError("times must be strictly increasing")
        if not np.all(np.isfinite(pts)):
            raise ValueError("points must be finite")
        if self.extrapolate not in ("hold", "spline"):
            raise ValueError("extrapolate must be 'hold' or 'spline'")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "points", pts)
        from scipy.interpolate import CubicSpline  # imported here: scipy is slow to import

        object.__setattr__(self, "_spline", CubicSpline(times, pts, axis=0, bc_type=self.bc_type))

    @property
    def n(self) -> int:
        """Number of robots."""
        return self.points.shape[1]

    def __call__(self, t: float) -> Reference:
        t0, t1 = self.times[0], self.times[-1]
        if self.extrapolate == "hold" and not (t0 <= t <= t1):
            w = self._spline(min(max(t, t0), t1))
            z = np.zeros_like(w)
            return Reference(w, z, z)
        sp = self._spline
        return Reference(sp(t), sp(t, 1), sp(t, 2))


def prescribed_control(
    t: float,
    x: Array,
    trajectory: Callable[[float], Reference],
    gains: TrackingGains | None = None,
) -> Array:
    """Equation (1) toward a prescribed trajectory: robot ``i`` tracks ``w_i(t)``.

    Parameters
    ----------
    t
        Time.
    x
        Fleet states ``(n, 4)``.
    trajectory
        ``t -> Reference`` (:class:`FunctionTrajectory`, :class:`SplineTrajectory`, or any
        strategy's references).
    gains
        Equation (1)'s by default.
    """
    ref = trajectory(t)
    return feedback_linearization(x, ref.w, ref.dw, ref.ddw, gains)
