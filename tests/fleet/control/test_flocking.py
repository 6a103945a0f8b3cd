"""Flocking (section 2.1): the direction law against the paper's formula, and the flock."""

from __future__ import annotations

import numpy as np
import pytest

from securezone.fleet.control.flocking import (
    FlockingParams,
    circular_variance,
    flocking_control,
    flocking_direction,
)
from securezone.fleet.simulate import simulate_flocking


def paper_potential(P, i, alpha, beta):
    """V_i = Σ_{j≠i} α‖p_i - p_j‖² + β/‖p_i - p_j‖."""
    r = np.linalg.norm(P[i] - np.delete(P, i, axis=0), axis=1)
    return np.sum(alpha * r**2 + beta / r)


def test_direction_is_minus_the_gradient_plus_the_headings():
    rng = np.random.default_rng(11)
    m = 9
    x = np.column_stack([rng.uniform(-5, 5, m), rng.uniform(-5, 5, m), rng.uniform(-3, 3, m)])
    p = FlockingParams(alpha=0.02, beta=0.7)
    d = flocking_direction(x, p)
    P = x[:, :2]
    h = 1e-6
    for i in range(m):
        # -dV_i/dp_i by central differences of the paper's potential
        grad = np.zeros(2)
        for k in range(2):
            Pp, Pm = P.copy(), P.copy()
            Pp[i, k] += h
            Pm[i, k] -= h
            grad[k] = (paper_potential(Pp, i, p.alpha, p.beta)
                       - paper_potential(Pm, i, p.alpha, p.beta)) / (2 * h)
        heads = sum(np.array([np.cos(x[j, 2]), np.sin(x[j, 2])]) for j in range(m) if j != i)
        np.testing.assert_allclose(d[i], -grad + heads, atol=1e-6)


def test_heading_control_is_proportional_on_the_wrapped_difference():
    # two robots heading opposite ways, far apart on the x axis: the direction of robot 0
    # is dominated by cohesion (+x) and the other heading; the turn is the wrapped angle
    x = np.array([[0.0, 0.0, 3.0], [50.0, 0.0, 0.5]])
    p = FlockingParams(alpha=0.01, beta=0.3, heading_gain=2.0)
    d = flocking_direction(x, p)
    u = flocking_control(0.0, x, p)[:, 0]
    want = np.angle(np.exp(1j * (np.arctan2(d[:, 1], d[:, 0]) - x[:, 2])))
    np.testing.assert_allclose(u, 2.0 * want)
    assert np.all(np.abs(u) <= 2.0 * np.pi)
    assert u[0] < 0  # from heading 3.0 rad the short way to ~0.2 rad is clockwise


def test_coincident_robots_do_not_produce_nan():
    x = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 1.0], [3.0, 0.0, 2.0]])
    assert np.all(np.isfinite(flocking_direction(x)))


def _pairwise(P):
    d = np.linalg.norm(P[:, :, None] - P[:, None], axis=3)
    iu = np.triu_indices(P.shape[1], 1)
    return d[:, iu[0], iu[1]]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_flock_is_cohesive_separated_and_aligned(seed):
    sim = simulate_flocking(m=20, duration=120.0, dt=0.1, seed=seed, substeps=2)
    t = sim.times
    dist = _pairwise(sim.positions)
    diam, sep = dist.max(axis=1), dist.min(axis=1)
    # cohesive: the diameter stops growing and stays near the start zone's size
    assert diam[t >= 60].max() <= 1.02 * diam[t.searchsorted(60)] + 1e-9
    assert diam.max() <= 1.5 * diam[0]
    # keeps apart
    assert sep[t >= 20].min() > 0.3
    # aligned: circular variance of the headings below 0.1
    cv = circular_variance(sim.headings)
    assert cv[0] > 0.3 and cv[t >= 50].max() < 0.1
    # and it moves as one: the centroid travels at almost the unit speed
    c = sim.positions.mean(axis=1)
    speed = np.linalg.norm(c[-1] - c[t.searchsorted(60)]) / (t[-1] - 60)
    assert speed > 0.95
