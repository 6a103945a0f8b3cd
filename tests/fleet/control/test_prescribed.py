"""Trajectories decided a priori: given as functions, or as a table of points (splines)."""

from __future__ import annotations

import numpy as np
import pytest

from securezone.fleet.control.prescribed import (
    FunctionTrajectory,
    SplineTrajectory,
    prescribed_control,
)
from securezone.fleet.simulate import random_fleet, simulate_tracking


def eight(t, n=3):
    """A figure-eight per robot, shifted in phase: (10 sin(0.2t + k), 5 sin(0.4t + 2k))."""
    k = np.arange(n)[:, None]
    return np.hstack([10 * np.sin(0.2 * t + k), 5 * np.sin(0.4 * t + 2 * k)])


def eight_d(t, n=3):
    k = np.arange(n)[:, None]
    return np.hstack([2 * np.cos(0.2 * t + k), 2 * np.cos(0.4 * t + 2 * k)])


def eight_dd(t, n=3):
    k = np.arange(n)[:, None]
    return np.hstack([-0.4 * np.sin(0.2 * t + k), -0.8 * np.sin(0.4 * t + 2 * k)])


def test_spline_reference_reproduces_the_trajectory_and_its_derivatives():
    times = np.linspace(0, 40, 161)
    table = np.stack([eight(t) for t in times])
    sp = SplineTrajectory(times, table)
    assert sp.n == 3
    for t in (3.3, 17.05, 29.9):
        r = sp(t)
        np.testing.assert_allclose(r.w, eight(t), atol=2e-4)
        np.testing.assert_allclose(r.dw, eight_d(t), atol=2e-3)
        np.testing.assert_allclose(r.ddw, eight_dd(t), atol=3e-2)
    # outside the table the end point is held at rest
    r = sp(50.0)
    np.testing.assert_allclose(r.w, table[-1], atol=1e-12)
    assert not r.dw.any() and not r.ddw.any()
    # one robot may be given as (K, 2)
    assert SplineTrajectory(times, table[:, 0]).n == 1


@pytest.mark.parametrize(
    "times, points",
    [
        ([0.0, 1.0, 1.0], np.zeros((3, 1, 2))),
        ([0.0, 1.0], np.zeros((3, 1, 2))),
        ([0.0, 1.0], np.full((2, 1, 2), np.nan)),
        ([0.0], np.zeros((1, 1, 2))),
    ],
)
def test_spline_reference_rejects_bad_tables(times, points):
    with pytest.raises(ValueError):
        SplineTrajectory(np.array(times), points)


@pytest.mark.parametrize("kind", ["function", "spline"])
def test_robots_converge_to_prescribed_trajectories(kind):
    n = 3
    if kind == "function":
        traj = FunctionTrajectory(lambda t: eight(t, n), lambda t: eight_d(t, n),
                                  lambda t: eight_dd(t, n))
    else:
        times = np.linspace(0, 60, 241)
        traj = SplineTrajectory(times, np.stack([eight(t, n) for t in times]))
    x0 = random_fleet(np.random.default_rng(5), n, (-15, 15, -15, 15))
    sim = simulate_tracking(x0, traj, 40.0, 0.1, substeps=4)
    want = np.stack([eight(t, n) for t in sim.times])
    err = np.linalg.norm(sim.positions - want, axis=2)
    assert err[0].max() > 1.0
    tol = 1e-6 if kind == "function" else 1e-2
    assert err[sim.times >= 25].max() < tol
    # prescribed_control is equation (1) toward traj(t)
    u = prescribed_control(3.0, sim.states[30], traj)
    assert u.shape == (n, 2) and np.all(np.isfinite(u))
