"""The compiled closed loop (fleet.compiled) against the numpy path of step_tracking."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from securezone.fleet.control.tracking import Reference, TrackingGains
from securezone.fleet.dynamics import Unicycle, UnicycleParams
from securezone.fleet.simulate import step_tracking


def _numpy_path(x, t, dt, ref, dyn, gains, sub):
    # a reference *function* takes step_tracking's numpy path: same law, array by array
    return step_tracking(x, t, dt, lambda s: ref.extrapolate(s - t), dyn, gains, sub)


limits = st.sampled_from([
    UnicycleParams(),
    UnicycleParams(speed_min=0.0, speed_max=2.0, turn_rate_max=0.1, accel_max=0.05),
    UnicycleParams(speed_min=0.5, speed_max=1.0),
    UnicycleParams(turn_rate_max=0.02),
])
gains = st.sampled_from([
    TrackingGains(),
    TrackingGains(kp=0.01, kd=0.2, heading_gain=0.05),
    TrackingGains(kd=1.0, feedforward=False, v_eps=0.2),
])


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), limits, gains, st.integers(1, 4), st.floats(0.5, 60.0),
       st.floats(-1e4, 1e6))
def test_compiled_loop_is_the_numpy_loop(seed, params, g, sub, dt, t):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    x = np.column_stack([rng.normal(0, 5e3, n), rng.normal(0, 5e3, n), rng.uniform(-7, 7, n),
                         rng.choice([0.0, 1e-3, -0.01, 1.5, 3.0], n) + rng.normal(0, 0.3, n)])
    ref = Reference(rng.normal(0, 5e3, (n, 2)), rng.normal(0, 2, (n, 2)), rng.normal(0, 1e-3, (n, 2)))
    dyn = Unicycle(params)
    got = step_tracking(x, t, dt, ref, dyn, g, sub)
    want = _numpy_path(x, t, dt, ref, dyn, g, sub)
    # numpy's and libm's cos/sin may differ in the last bit; nothing else may
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    if not (math.isinf(params.speed_min) and math.isinf(params.speed_max)):
        assert (got[:, 3] >= params.speed_min).all() and (got[:, 3] <= params.speed_max).all()


def test_compiled_loop_converges_to_a_moving_reference():
    # equation (1): both poles at -1, so the error decays like t e^-t
    n = 5
    x = np.column_stack([np.arange(n) * 10.0, np.zeros(n), np.zeros(n), np.ones(n)])
    t, dt = 0.0, 0.1
    for _ in range(300):
        w = np.column_stack([np.full(n, 2.0 * t), 5.0 + np.zeros(n)])
        ref = Reference(w, np.tile([2.0, 0.0], (n, 1)), np.zeros((n, 2)))
        x = step_tracking(x, t, dt, ref, None, None, 2)
        t += dt
    err = np.hypot(x[:, 0] - 2.0 * t, x[:, 1] - 5.0)
    assert err.max() < 1e-6
