"""Irregular per-robot fixes merged onto the observer's sample times, on the safe side.

Real logs sample each robot at its own, irregular times. Eq. (2) needs, at each sample
time ``t_k`` of the observer, disks ``D(a_i(t_k), d)`` known to hold no undetected
intruder. Two merges are sound, and securezone offers both:

``sample_period=None`` (default): each fix at its own time
    The observer's sample times are the distinct fix times of the whole fleet; at each,
    only the robots with a fix then see a disk (the others see nothing). Nothing is
    moved in time, so no bound is lost; the cost is one observer step per distinct time.

``sample_period=P``: fixes delayed to the next sample, disks shrunk by vbar x delay
    The observer samples at ``t_0 + k P``; a fix at ``t_f`` is used at the first sample
    ``t_k >= t_f`` with its disk shrunk by ``vbar (t_k - t_f)``: an intruder inside
    ``D(a, d - vbar (t_k - t_f))`` at ``t_k`` was inside ``D(a, d)`` at ``t_f``, where it
    would have been seen. The shrink is applied to every disk of the run as the largest
    delay met (it is added to the position error of the observer, whose inner range is
    ``(d - position_error) scale_min``), so ``vbar P`` must stay well below ``d``.
    The outer approximation grows the disk by the same bound (``d + position_error``),
    which keeps it outer: a point outside ``D(a, d + vbar delta)`` at ``t_k`` is reached
    from a point outside ``D(a, d)`` at ``t_f``.

Neither merge assumes anything about where a robot is between its fixes (no
interpolation, no robot speed): the sensor is only trusted at the logged times. A
merge that interpolated positions between fixes would also have to assume that the
sensor watched continuously, and shrink the disk by the robot's speed times the gap;
securezone does not do that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["Samples", "merge_samples"]


@dataclass(frozen=True)
class Samples:
    """Fixes grouped by observer sample time.

    Attributes
    ----------
    times
        ``(K,)`` increasing observer sample times.
    positions
        For each sample, the ``(n_k, 2)`` positions used then (``n_k`` may be 0).
    t, robot, x, y
        Every fix with the sample time it is used at (``t``), sorted by time then robot.
    delay_max_s
        Largest delay of a fix to its sample time (0 for ``sample_period=None``).
    range_loss_m
        ``vbar * delay_max_s``: by how much every disk is shrunk.
    sample_period_s
        The period, or ``None`` (fixes at their own times).
    """

    times: np.ndarray
    positions: list[np.ndarray]
    t: np.ndarray
    robot: np.ndarray
    x: np.ndarray
    y: np.ndarray
    delay_max_s: float
    range_loss_m: float
    sample_period_s: float | None


def merge_samples(t, robot, x, y, *, intruder_speed: float, detection_range: float,
                  sample_period: float | None = None) -> Samples:
    """Group fixes onto observer sample times (see the module docstring).

    Parameters
    ----------
    t, robot, x, y
        Fix times (s), robot names and metric positions, any order.
    intruder_speed
        ``vbar`` (m/s), for the shrink of delayed fixes.
    detection_range
        ``d`` (m): ``vbar * sample_period`` must be below it.
    sample_period
        ``None``: every distinct fix time is a sample; else the period ``P`` (s).
    """
    t = np.asarray(t, float)
    robot = np.asarray(robot).astype(str)
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if sample_period is None:
        ts = t
        delay = 0.0
    else:
        if not (math.isfinite(sample_period) and sample_period > 0):
            raise InputError(f"--sample-period must be a positive number of seconds, got {sample_period!r}")
        if intruder_speed * sample_period >= detection_range:
            raise InputError(
                f"--sample-period {sample_period:g} s: an intruder at {intruder_speed:g} m/s crosses the "
                f"whole {detection_range:g} m detection range in one period; use a period below "
                f"{detection_range / max(intruder_speed, 1e-300):g} s"
            )
        t0 = float(t.min())
        k = np.ceil((t - t0) / sample_period - 1e-12).astype(np.int64)
        ts = t0 + k * sample_period
        ts = np.where(ts < t, ts + sample_period, ts)  # rounding must never move a fix earlier
        delay = float(np.max(ts - t)) if len(t) else 0.0
    order = np.lexsort((robot, ts))
    ts, robot, x, y = ts[order], robot[order], x[order], y[order]
    times, inv = np.unique(ts, return_inverse=True)
    counts = np.bincount(inv, minlength=len(times))
    pts = np.column_stack([x, y])
    positions = np.split(pts, np.cumsum(counts)[:-1])
    return Samples(
        times=times, positions=positions, t=ts, robot=robot, x=x, y=y, delay_max_s=delay,
        range_loss_m=intruder_speed * delay, sample_period_s=sample_period,
    )
