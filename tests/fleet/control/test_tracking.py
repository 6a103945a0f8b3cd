"""The feedback-linearizing controller of equation (1)."""

from __future__ import annotations

import numpy as np
import pytest

from securezone.fleet.control.tracking import (
    Reference,
    TrackingGains,
    feedback_linearization,
    track,
)
from securezone.fleet.dynamics import Unicycle, UnicycleParams
from securezone.fleet.simulate import simulate_tracking, step_tracking


def _output_accel(x, u):
    """y'' of y = (x1, x2) for the 4-state unicycle, from its equations."""
    th, v = x[:, 2], x[:, 3]
    return np.column_stack([
        u[:, 1] * np.cos(th) - v * u[:, 0] * np.sin(th),
        u[:, 1] * np.sin(th) + v * u[:, 0] * np.cos(th),
    ])


def test_equation_1_linearizes_the_output():
    # y'' = (w - y) + 2 (w' - y') + w'' exactly, for every robot with |v| >= v_eps
    rng = np.random.default_rng(7)
    n = 200
    x = np.column_stack([rng.normal(size=n), rng.normal(size=n), rng.uniform(-4, 4, n),
                         rng.uniform(0.1, 3, n) * rng.choice([-1, 1], n)])
    w, dw, ddw = (rng.normal(size=(n, 2)) for _ in range(3))
    u = feedback_linearization(x, w, dw, ddw)
    ydot = x[:, 3:4] * np.column_stack([np.cos(x[:, 2]), np.sin(x[:, 2])])
    want = (w - x[:, :2]) + 2 * (dw - ydot) + ddw
    np.testing.assert_allclose(_output_accel(x, u), want, atol=1e-11)
    # other gains, no feed-forward
    g = TrackingGains(kp=3.0, kd=0.5, feedforward=False)
    u = feedback_linearization(x, w, dw, ddw, g)
    np.testing.assert_allclose(_output_accel(x, u), 3 * (w - x[:, :2]) + 0.5 * (dw - ydot),
                               atol=1e-11)


def test_speed_guard_near_zero():
    # det A = -x4: at zero speed the turn rate is computed with v_eps, stays finite
    x = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, -0.0], [0, 0, 0, 1e-9]])
    w = np.array([[0.0, 1.0]] * 3)
    z = np.zeros((3, 2))
    u = feedback_linearization(x, w, z, z, TrackingGains(v_eps=0.1))
    assert np.all(np.isfinite(u))
    np.testing.assert_allclose(np.abs(u[:, 0]), 1.0 / 0.1)
    with pytest.raises(ValueError):
        TrackingGains(v_eps=0.0)


def test_track_accepts_reference_or_function_and_checks_size():
    x = np.zeros((2, 4)) + [0, 0, 0, 1]
    ref = Reference(np.ones((2, 2)), np.zeros((2, 2)), np.zeros((2, 2)))
    np.testing.assert_array_equal(track(0.0, x, ref), track(0.0, x, lambda t: ref))
    with pytest.raises(ValueError):
        track(0.0, np.zeros((3, 4)), ref)
    with pytest.raises(ValueError):
        Reference(np.ones((2, 3)), np.ones((2, 3)), np.ones((2, 3)))


def test_tracking_a_moving_point_with_a_speed_limit():
    # w(t) = (3t, 0) is faster than the 2 m/s limit: the robot runs at the limit, never above
    dyn = Unicycle(UnicycleParams(speed_min=0.0, speed_max=2.0))

    def ref(t):
        return Reference(np.array([[3.0 * t, 1.0]]), np.array([[3.0, 0.0]]), np.zeros((1, 2)))

    x0 = np.array([[0.0, 0.0, 0.0, 1.0]])
    sim = simulate_tracking(x0, ref, 20.0, 0.1, dynamics=dyn, substeps=2)
    assert sim.speeds.max() <= 2.0
    assert sim.speeds[-50:].min() > 1.99
    # with the limit lifted the same robot catches the point (error dies like (1+t)e^-t)
    sim = simulate_tracking(x0, ref, 20.0, 0.1, substeps=2)
    assert np.linalg.norm(sim.positions[-1] - sim.setpoints[-1]) < 1e-5


def test_step_tracking_with_a_snapshot_extrapolates_to_second_order():
    # a Reference snapshot is held to second order over the step: the same as the function
    # for a reference with constant acceleration
    acc = np.array([[0.2, -0.1]])

    def ref(t):
        return Reference(0.5 * acc * t * t + [[1.0, 2.0]], acc * t, acc)

    x = np.array([[0.0, 0.0, 0.5, 1.0]])
    a = step_tracking(x, 1.0, 0.5, ref)
    b = step_tracking(x, 1.0, 0.5, ref(1.0))
    np.testing.assert_allclose(a, b, atol=1e-14)


def _chase(heading_gain, hours=3.0):
    """A slow robot (0.1 m/s) whose point runs away at 1.7 m/s, 100 degrees off its
    heading, on the missions' 10 s RK4 steps and 0.1 rad/s turn limit (the case that
    left a robot 27 km behind its point on the Seto Inland Sea)."""
    dyn = Unicycle(UnicycleParams(speed_min=0.05, speed_max=2.0, turn_rate_max=0.1, accel_max=0.05))
    gains = TrackingGains(kp=0.01, kd=0.2, heading_gain=heading_gain)
    v = 1.7 * np.array([np.cos(np.radians(45.0)), np.sin(np.radians(45.0))])
    x = np.array([[0.0, 0.0, np.radians(145.0), 0.1]])
    errs = []
    for k in range(int(hours * 120)):  # 30 s control steps
        t = 30.0 * k

        def ref(s, t=t):
            return Reference((np.array([300.0, 300.0]) + v * s)[None], v[None], np.zeros((1, 2)))

        x = step_tracking(x, t, 30.0, ref, dyn, gains, 3)
        errs.append(float(np.hypot(*(ref(t + 30.0).w[0] - x[0, :2]))))
    return np.array(errs)


def test_heading_gain_keeps_a_slow_robot_from_circling():
    plain = _chase(None)
    capped = _chase(0.05)
    # equation (1) as it is: bang-bang turns of 1 rad a step, the robot never gets going
    assert plain[-1] > 10_000
    # with the heading loop's gain below 1 / step the robot turns, speeds up and catches up
    assert capped[-1] < 200 and capped.max() < 3_000


def test_heading_gain_leaves_small_errors_to_equation_1():
    """The cap binds only where the commanded acceleration exceeds heading_gain x speed:
    a robot near its point (here |a| = 0.02 m/s² at 1.5 m/s) follows equation (1)."""
    x = np.array([[0.0, 0.0, 0.0, 1.5]])
    w, dw = np.array([[2.0, 0.5]]), np.array([[1.5, 0.01]])
    g0 = TrackingGains(kp=0.01, kd=0.2)
    g1 = TrackingGains(kp=0.01, kd=0.2, heading_gain=0.05)
    np.testing.assert_allclose(feedback_linearization(x, w, dw, None, g1),
                               feedback_linearization(x, w, dw, None, g0))
    with pytest.raises(ValueError, match="heading_gain"):
        TrackingGains(heading_gain=0.0)
