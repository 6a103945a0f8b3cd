"""Dynamics and the shared RK4 integrator, against closed-form solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from securezone.fleet.dynamics import (
    Unicycle,
    UnicycleParams,
    UnitUnicycle,
    UnitUnicycleParams,
    closed_loop,
    integrate,
    rk4_step,
    wrap_angle,
)


def test_rk4_harmonic_oscillator_closed_form_and_fourth_order():
    # x'' = -w^2 x on (n, 2) arrays: x(t) = x0 cos wt + v0/w sin wt
    w = np.array([[1.0], [2.0], [0.5]])
    x0 = np.array([[1.0, 0.0], [0.3, -1.0], [-2.0, 0.7]])  # columns: position, velocity

    def fun(t, x):
        return np.column_stack([x[:, 1], -(w[:, 0] ** 2) * x[:, 0]])

    T = 3.0

    def exact(t):
        pos = x0[:, :1] * np.cos(w * t) + x0[:, 1:] / w * np.sin(w * t)
        vel = -x0[:, :1] * w * np.sin(w * t) + x0[:, 1:] * np.cos(w * t)
        return np.column_stack([pos[:, 0], vel[:, 0]])

    errs = []
    for n in (30, 60, 120):
        times, states = integrate(fun, x0, 0.0, T / n, n)
        assert states.shape == (n + 1, 3, 2)
        assert times[-1] == pytest.approx(T)
        errs.append(np.abs(states[-1] - exact(T)).max())
    assert errs[-1] < 1e-6
    # fourth order: halving the step divides the error by about 16
    for e1, e2 in zip(errs, errs[1:], strict=False):
        assert 12 < e1 / e2 < 20


def test_rk4_substeps_equal_smaller_steps_and_time_dependence():
    # x' = cos(t) x: x(t) = x0 exp(sin t)
    def fun(t, x):
        return math.cos(t) * x

    x0 = np.array([[1.0, -2.0]])
    one = rk4_step(fun, 0.2, x0, 0.5, substeps=5)
    many = x0
    for k in range(5):
        many = rk4_step(fun, 0.2 + 0.1 * k, many, 0.1)
    np.testing.assert_allclose(one, many, rtol=0, atol=1e-15)
    np.testing.assert_allclose(one, x0 * math.exp(math.sin(0.7) - math.sin(0.2)), rtol=1e-6)
    with pytest.raises(ValueError):
        rk4_step(fun, 0.0, x0, 0.1, substeps=0)


def test_unit_unicycle_constant_turn_rate_is_a_circle():
    # x' = cos th, y' = sin th, th' = u (section 2.1), u constant per robot
    rng = np.random.default_rng(3)
    n = 50
    x0 = np.column_stack([rng.normal(size=n), rng.normal(size=n), rng.uniform(-3, 3, n)])
    u = rng.uniform(0.2, 1.5, n) * rng.choice([-1, 1], n)
    dyn = UnitUnicycle()
    fun = closed_loop(dyn, lambda t, x: u[:, None])
    T = 4.0
    _, states = integrate(fun, x0, 0.0, 0.01, 400)
    th = x0[:, 2] + u * T
    ex = x0[:, 0] + (np.sin(th) - np.sin(x0[:, 2])) / u
    ey = x0[:, 1] - (np.cos(th) - np.cos(x0[:, 2])) / u
    np.testing.assert_allclose(states[-1, :, 0], ex, atol=1e-9)
    np.testing.assert_allclose(states[-1, :, 1], ey, atol=1e-9)
    np.testing.assert_allclose(states[-1, :, 2], th, atol=1e-12)
    assert dyn.state_names == ("x", "y", "theta") and dyn.index("theta") == 2


def test_unicycle_constant_acceleration_closed_form_vectorized():
    # x1' = x4 cos x3, x2' = x4 sin x3, x3' = u1, x4' = u2 with u1 = 0, u2 = a
    rng = np.random.default_rng(0)
    n = 1000
    x0 = np.column_stack([rng.normal(size=n), rng.normal(size=n), rng.uniform(-3, 3, n),
                          rng.uniform(0, 2, n)])
    acc = rng.uniform(-0.5, 0.5, n)
    dyn = Unicycle()
    fun = closed_loop(dyn, lambda t, x: np.column_stack([np.zeros(n), acc]))
    T = 2.0
    x = rk4_step(fun, 0.0, x0, T, substeps=20)
    dist = x0[:, 3] * T + 0.5 * acc * T**2
    np.testing.assert_allclose(x[:, 0], x0[:, 0] + dist * np.cos(x0[:, 2]), atol=1e-12)
    np.testing.assert_allclose(x[:, 1], x0[:, 1] + dist * np.sin(x0[:, 2]), atol=1e-12)
    np.testing.assert_allclose(x[:, 3], x0[:, 3] + acc * T, atol=1e-12)
    # vectorized = robot by robot
    for i in (0, 17, 999):
        xi = rk4_step(
            lambda t, s, i=i: dyn.f(t, s, np.array([[0.0, acc[i]]])), 0.0, x0[i : i + 1], T, 20
        )
        np.testing.assert_allclose(xi[0], x[i], atol=1e-13)
    assert dyn.index("v") == 3 and dyn.index("u2") == 1
    with pytest.raises(KeyError):
        dyn.index("z")


def test_unicycle_limits_speed_turn_rate_acceleration():
    p = UnicycleParams(speed_min=0.0, speed_max=2.0, turn_rate_max=0.5, accel_max=1.0)
    dyn = Unicycle(p)
    x0 = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.5]])
    u = np.array([[10.0, 5.0], [-10.0, -5.0]])
    np.testing.assert_allclose(dyn.saturate(x0, u), [[0.5, 1.0], [-0.5, -1.0]])
    fun = closed_loop(dyn, lambda t, x: u)
    _, states = integrate(fun, x0, 0.0, 0.05, 100, project=dyn.project)
    v = states[:, :, 3]
    assert v.max() <= 2.0 and v.min() >= 0.0
    # robot 0 accelerates at 1 m/s^2 until the 2 m/s limit (t = 2 s), then holds it
    # (RK4 is first order on the step that hits the bound)
    k2 = 40
    np.testing.assert_allclose(v[:k2, 0], 0.05 * np.arange(k2), atol=1e-12)
    assert 2.0 - 0.05 <= v[k2, 0] <= 2.0
    np.testing.assert_allclose(v[k2 + 1 :, 0], 2.0, atol=1e-12)
    # and never moves faster than the bound
    step = np.linalg.norm(np.diff(states[:, 0, :2], axis=0), axis=1)
    assert step.max() <= 2.0 * 0.05 + 1e-12
    # robot 1 brakes at 1 m/s^2 down to 0 and stays there; turn rate at the limit
    assert 0.0 <= v[30, 1] <= 0.05
    np.testing.assert_allclose(v[31:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(states[:, :, 2], np.outer(0.05 * np.arange(101), [0.5, -0.5]))
    # defaults are the paper's: unlimited
    assert not UnicycleParams().limited
    np.testing.assert_array_equal(Unicycle().saturate(x0, u), u)
    with pytest.raises(ValueError):
        UnicycleParams(speed_min=3.0, speed_max=1.0)


def test_unit_unicycle_turn_rate_limit_and_speed():
    dyn = UnitUnicycle(UnitUnicycleParams(speed=2.0, turn_rate_max=0.1))
    x0 = np.zeros((1, 3))
    x = rk4_step(closed_loop(dyn, lambda t, x: np.array([[5.0]])), 0.0, x0, 1.0, 10)
    assert x[0, 2] == pytest.approx(0.1)
    assert math.hypot(x[0, 0], x[0, 1]) == pytest.approx(2 * 2 / 0.1 * math.sin(0.05), rel=1e-9)


def test_wrap_angle_range():
    a = np.array([-3 * np.pi, -np.pi, -1.0, 0.0, np.pi, 3 * np.pi, 7.0, 100.0])
    w = wrap_angle(a)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    assert wrap_angle(np.pi) == pytest.approx(np.pi) and wrap_angle(-np.pi) == pytest.approx(np.pi)
