"""Circle and moving-ellipse formations (section 2.2), against the paper's formulas."""

from __future__ import annotations

import numpy as np
import pytest

from securezone.fleet.control.formation import (
    circle_setpoints,
    moving_ellipse_setpoints,
    rotation,
    transform_setpoints,
)
from securezone.fleet.simulate import simulate_circle, simulate_ellipse

A = 0.1


def paper_circle(t, m, a=A):
    """c_i(t) = (cos(at + 2iπ/m), sin(at + 2iπ/m)), i = 0..m-1 (section 2.2)."""
    phi = a * t + 2 * np.pi * np.arange(m) / m
    return np.stack([np.cos(phi), np.sin(phi)], axis=-1)


def paper_ellipse(t, m, a=A):
    """w = R(at) D(t) c(t) with D = diag(20 + 15 sin(at), 20) (section 2.2)."""
    th = a * t
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    D = np.diag([20 + 15 * np.sin(a * t), 20.0])
    return paper_circle(t, m, a) @ (R @ D).T


def _fd(fun, t, h=1e-4):
    return (fun(t + h) - fun(t - h)) / (2 * h), (fun(t + h) - 2 * fun(t) + fun(t - h)) / h**2


@pytest.mark.parametrize("t", [0.0, 3.7, 21.0])
def test_setpoints_and_derivatives_match_the_paper(t):
    m = 20
    c = circle_setpoints(t, m, A)
    np.testing.assert_allclose(c.w, paper_circle(t, m), atol=1e-14)
    d1, d2 = _fd(lambda s: paper_circle(s, m), t)
    np.testing.assert_allclose(c.dw, d1, atol=1e-8)
    np.testing.assert_allclose(c.ddw, d2, atol=1e-6)
    e = moving_ellipse_setpoints(t, m, A)
    np.testing.assert_allclose(e.w, paper_ellipse(t, m), atol=1e-12)
    d1, d2 = _fd(lambda s: paper_ellipse(s, m), t)
    np.testing.assert_allclose(e.dw, d1, atol=1e-6)
    np.testing.assert_allclose(e.ddw, d2, atol=1e-4)


def test_any_rotation_stretch_and_centre_by_the_product_rule():
    # R with a non-uniform angle θ(t) = 0.3 t², a full (non-diagonal) D(t), a moving centre
    m = 7

    def R(t):
        return rotation(0.3 * t * t, 0.6 * t, 0.6)

    def D(t):
        return (np.array([[3 + np.sin(t), 0.5 * t], [np.cos(2 * t), 2.0]]),
                np.array([[np.cos(t), 0.5], [-2 * np.sin(2 * t), 0.0]]),
                np.array([[-np.sin(t), 0.0], [-4 * np.cos(2 * t), 0.0]]))

    def o(t):
        return np.array([t**3, 1.0]), np.array([3 * t**2, 0.0]), np.array([6 * t, 0.0])

    def w_direct(t):
        th = 0.3 * t * t
        Rm = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        return paper_circle(t, m) @ (Rm @ D(t)[0]).T + [t**3, 1.0]

    for t in (0.4, 2.5):
        ref = moving_ellipse_setpoints(t, m, A, R, D, o)
        np.testing.assert_allclose(ref.w, w_direct(t), atol=1e-12)
        d1, d2 = _fd(w_direct, t)
        np.testing.assert_allclose(ref.dw, d1, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(ref.ddw, d2, rtol=1e-5, atol=1e-4)
    # per-robot matrices (m, 2, 2) broadcast the same way
    t = 1.1
    Rs = tuple(np.broadcast_to(M, (m, 2, 2)) for M in R(t))
    np.testing.assert_allclose(
        transform_setpoints(Rs, D(t), circle_setpoints(t, m, A)).ddw,
        transform_setpoints(R(t), D(t), circle_setpoints(t, m, A)).ddw,
        atol=1e-13,
    )


def _errors(sim, formula):
    m = sim.states.shape[1]
    want = np.array([formula(t, m) for t in sim.times])
    return np.linalg.norm(sim.positions - want, axis=2)  # (T, m)


@pytest.mark.parametrize("seed", [0, 1])
def test_circle_converges_to_the_paper_setpoints(seed):
    sim = simulate_circle(m=20, duration=40.0, dt=0.1, seed=seed, substeps=4)
    err = _errors(sim, paper_circle)
    t = sim.times
    # after the transient every robot is within 1e-2 of its own setpoint
    assert err[t >= 20].max() < 1e-2
    # and the formation error decays
    e = [err[(t >= a) & (t < a + 5)].max() for a in (0, 5, 10, 20, 30)]
    assert all(e1 > e2 for e1, e2 in zip(e, e[1:], strict=False))
    assert e[-1] < 1e-6


@pytest.mark.parametrize("seed", [0, 1])
def test_moving_ellipse_converges_to_the_paper_setpoints(seed):
    sim = simulate_ellipse(m=20, duration=45.0, dt=0.1, seed=seed, substeps=4)
    err = _errors(sim, paper_ellipse)
    t = sim.times
    assert err[0].max() > 10  # a real transient from the random start
    assert err[t >= 20].max() < 1e-2
    e = [err[(t >= a) & (t < a + 5)].max() for a in (0, 5, 10, 20, 30, 40)]
    assert all(e1 > e2 for e1, e2 in zip(e, e[1:], strict=False))
    assert e[-1] < 1e-6
    # robot i tracks setpoint i: the recorded setpoints are the paper's
    np.testing.assert_allclose(sim.setpoints[-1], paper_ellipse(t[-1], 20), atol=1e-10)
