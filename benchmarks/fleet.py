"""Benchmark: the vectorized fleet step against a per-robot Python loop.

10,000 robots with the circle controller (paper section 2.2, equation (1)) for 1,000 RK4
steps of 0.01 s must take under 10 s. The baseline, measured in the same run, integrates
the same closed loop robot by robot in plain Python (``math``) on a smaller fleet; its
time is scaled by robots x steps and the ratio is printed.

Run: ``python benchmarks/fleet.py [--robots N] [--steps K]``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from securezone.fleet.control.formation import circle_control, circle_setpoints
from securezone.fleet.dynamics import Unicycle, closed_loop, rk4_step
from securezone.fleet.simulate import step_tracking


def vectorized(x0: np.ndarray, steps: int, dt: float, a: float) -> tuple[float, np.ndarray]:
    """The fleet step a mission uses: :func:`securezone.fleet.simulate.step_tracking`."""
    m = x0.shape[0]
    ref = lambda t: circle_setpoints(t, m, a)  # noqa: E731
    x = x0.copy()
    t0 = time.perf_counter()
    for j in range(steps):
        x = step_tracking(x, j * dt, dt, ref, substeps=1)
    return time.perf_counter() - t0, x


def generic(x0: np.ndarray, steps: int, dt: float, a: float) -> tuple[float, np.ndarray]:
    """The same through the generic ``closed_loop(dynamics, controller)`` + ``rk4_step``."""
    fun = closed_loop(Unicycle(), lambda t, x: circle_control(t, x, a))
    x = x0.copy()
    t0 = time.perf_counter()
    for j in range(steps):
        x = rk4_step(fun, j * dt, x, dt)
    return time.perf_counter() - t0, x


def _rhs_one(t: float, s: list[float], i: int, m: int, a: float) -> list[float]:
    phi = a * t + 2.0 * math.pi * i / m
    cx, cy = math.cos(phi), math.sin(phi)
    x, y, th, v = s
    c, sn = math.cos(th), math.sin(th)
    ax = (cx - x) + 2.0 * (-a * cy - v * c) - a * a * cx
    ay = (cy - y) + 2.0 * (a * cx - v * sn) - a * a * cy
    vs = v if abs(v) >= 0.05 else math.copysign(0.05, v)
    return [v * c, v * sn, (c * ay - sn * ax) / vs, c * ax + sn * ay]


def naive(
    x0: np.ndarray, index: np.ndarray, steps: int, dt: float, a: float, m: int
) -> tuple[float, np.ndarray]:
    """Per-robot, per-step Python loop (the baseline); robot ``index[r]`` of ``m``."""
    xs = [list(map(float, r)) for r in x0]
    t0 = time.perf_counter()
    for j in range(steps):
        t = j * dt
        for r, s in enumerate(xs):
            i = int(index[r])
            k1 = _rhs_one(t, s, i, m, a)
            k2 = _rhs_one(t + dt / 2, [s[q] + dt / 2 * k1[q] for q in range(4)], i, m, a)
            k3 = _rhs_one(t + dt / 2, [s[q] + dt / 2 * k2[q] for q in range(4)], i, m, a)
            k4 = _rhs_one(t + dt, [s[q] + dt * k3[q] for q in range(4)], i, m, a)
            xs[r] = [s[q] + dt / 6 * (k1[q] + 2 * k2[q] + 2 * k3[q] + k4[q]) for q in range(4)]
    return time.perf_counter() - t0, np.array(xs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=10_000)
    ap.add_argument("--steps", type=int, default=1_000)
    ap.add_argument("--baseline-robots", type=int, default=200)
    ap.add_argument("--baseline-steps", type=int, default=100)
    args = ap.parse_args()
    dt, a = 0.01, 0.1
    rng = np.random.default_rng(0)
    n = args.robots
    x0 = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-3, 3, n),
                          rng.uniform(-np.pi, np.pi, n), rng.uniform(0.5, 1.5, n)])

    t_vec, x = vectorized(x0, args.steps, dt, a)
    t_gen, xg = generic(x0, args.steps, dt, a)
    err = np.linalg.norm(x[:, :2] - circle_setpoints(args.steps * dt, n, a).w, axis=1)

    nb, kb = min(args.baseline_robots, n), args.baseline_steps
    # the baseline on a sub-fleet: robot i of m, same formula
    idx = np.linspace(0, n - 1, nb).astype(int)
    t_naive, xb = naive(x0[idx], idx, kb, dt, a, n)
    # check both integrate the same closed loop
    _, xv = vectorized(x0, kb, dt, a)
    same = float(np.max(np.abs(xv[idx] - np.asarray(xb))))
    t_naive_scaled = t_naive * (n / nb) * (args.steps / kb)

    print(f"vectorized: {n} robots x {args.steps} steps (circle, RK4 dt={dt}): {t_vec:.2f} s "
          f"({1e9 * t_vec / (n * args.steps):.0f} ns per robot-step)")
    print(f"generic closed_loop + rk4_step: {t_gen:.2f} s (same result within "
          f"{float(np.max(np.abs(xg - x))):.1e})")
    print(f"naive loop: {nb} robots x {kb} steps: {t_naive:.2f} s -> scaled to "
          f"{n} x {args.steps}: {t_naive_scaled:.0f} s")
    print(f"speed-up: {t_naive_scaled / t_vec:.0f}x   (max |vectorized - naive| after {kb} "
          f"steps: {same:.1e})")
    print(f"formation error at t = {args.steps * dt:g} s: max {err.max():.2e}")
    status = "OK" if t_vec < 10.0 else "TOO SLOW"
    print(f"target < 10 s: {status}")


if __name__ == "__main__":
    main()
