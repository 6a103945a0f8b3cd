"""The convoy (section 2.3): virtual odometer, history, and spacing along the path."""

from __future__ import annotations

import numpy as np
import pytest

from securezone.fleet.control.convoy import (
    ConvoyParams,
    convoy_control,
    convoy_history_init,
    convoy_history_update,
    convoy_targets,
    leader_reference,
)
from securezone.fleet.control.tracking import TrackingGains
from securezone.fleet.simulate import simulate_convoy

LX, LY, OMEGA, D = 20.0, 5.0, 0.1, 5.0


def _straight(hist, x0, v, dt, steps):
    """Leader on the x axis at constant speed v, stepping the odometer."""
    prev = np.array([x0, 0.0, 0.0, v])
    for _ in range(steps):
        cur = prev + [v * dt, 0, 0, 0]
        hist = convoy_history_update(hist, prev, cur, dt)
        prev = cur
    return hist, prev


@pytest.mark.parametrize("dt", [0.01, 0.37])
def test_odometer_stores_a_row_every_ds_of_path(dt):
    p = ConvoyParams(followers=2, spacing=1.0, ds=0.1)
    hist = convoy_history_init([0.0, 0.0, 0.0, 1.0], p)
    hist, leader = _straight(hist, 0.0, 1.0, dt, 40)
    travelled = leader[0]
    # one row at the start, then one per ds travelled (up to rounding at the last one)
    assert hist.count - 1 == pytest.approx(travelled / 0.1, abs=1.0 + 1e-9)
    assert 0.0 <= hist.s < 0.1
    rows = hist.path()
    np.testing.assert_allclose(np.diff(rows[:, 0]), 0.1, atol=1e-12)  # exactly ds apart
    assert rows[-1, 0] + hist.s == pytest.approx(travelled)  # the leader is s past the newest
    # rows beyond the capacity were overwritten: the ring keeps the newest ones
    assert rows.shape[0] == min(hist.count, p.capacity)


def test_targets_on_a_straight_path_are_d_i_metres_behind():
    p = ConvoyParams(followers=4, spacing=2.0, ds=0.1)
    hist = convoy_history_init([0.0, 0.0, 0.0, 1.5], p)
    hist, leader = _straight(hist, 0.0, 1.5, 0.05, 100)  # 7.5 m travelled
    pos, heading, kappa, ready = convoy_targets(hist, p)
    np.testing.assert_array_equal(ready, [True, True, True, False])
    np.testing.assert_allclose(pos[:3, 0], leader[0] - 2.0 * np.arange(1, 4), atol=1e-9)
    np.testing.assert_allclose(pos[:, 1], 0.0)
    np.testing.assert_allclose(heading, 0.0)
    np.testing.assert_allclose(kappa, 0.0)
    assert pos[3, 0] == pytest.approx(0.0)  # not ready: the oldest row, the start
    # the history is explicit state: an update returns a new one, the old is untouched
    S = hist.S.copy()
    new = convoy_history_update(hist, leader, leader + [1.0, 0, 0, 0], 1 / 1.5)
    np.testing.assert_array_equal(hist.S, S)
    assert new.count > hist.count


def test_prefilled_history_lies_on_the_planned_path():
    p = ConvoyParams()
    start = leader_reference(0.0, p)
    state = [*start.w[0], np.arctan2(start.dw[0, 1], start.dw[0, 0]), np.hypot(*start.dw[0])]
    hist = convoy_history_init(state, p, lambda t: leader_reference(t, p))
    rows = hist.path()
    assert rows.shape[0] == p.capacity
    np.testing.assert_allclose((rows[:, 0] / LX) ** 2 + (rows[:, 1] / LY) ** 2, 1.0, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(np.diff(rows[:, :2], axis=0), axis=1), p.ds,
                               rtol=1e-3)
    # every follower is ready from the start and its target is d i metres behind
    pos, _, _, ready = convoy_targets(hist, p)
    assert ready.all()


def test_leader_law_is_the_papers():
    # u_a = A^-1 ((â - p) + dâ/dt - v (cos θ, sin θ)): y'' = that, for the leader row
    p = ConvoyParams(followers=1)
    x = np.array([[3.0, -1.0, 0.4, 1.2], [0.0, 0.0, 0.0, 1.0]])
    hist = convoy_history_init(x[0], p)
    t = 7.0
    u = convoy_control(t, x, hist, p)
    th, v = x[0, 2], x[0, 3]
    ahat = np.array([LX * np.sin(OMEGA * t), LY * np.cos(OMEGA * t)])
    dahat = np.array([OMEGA * LX * np.cos(OMEGA * t), -OMEGA * LY * np.sin(OMEGA * t)])
    want = (ahat - x[0, :2]) + dahat - v * np.array([np.cos(th), np.sin(th)])
    yddot = np.array([u[0, 1] * np.cos(th) - v * u[0, 0] * np.sin(th),
                      u[0, 1] * np.sin(th) + v * u[0, 0] * np.cos(th)])
    np.testing.assert_allclose(yddot, want, atol=1e-12)


# ------------------------------------------------------------------ the whole convoy
def _ellipse_table(n=100_001):
    phi = np.linspace(0, 2 * np.pi, n)
    ex, ey = LX * np.sin(phi), LY * np.cos(phi)
    s = np.concatenate([[0], np.cumsum(np.hypot(np.diff(ex), np.diff(ey)))])
    return phi, ex, ey, s


def _arc_along(path, arc, p, k, window=60.0):
    """Arc coordinate of the point of the leader's own path nearest to p (recent part)."""
    lo = np.searchsorted(arc, arc[k] - window)
    d = np.linalg.norm(path[lo : k + 1] - p, axis=1)
    j = np.argmin(d)
    return arc[lo + j], d[j]


@pytest.fixture(scope="module", params=[3])
def convoy_run(request):
    return simulate_convoy(followers=6, duration=110.0, dt=0.05, seed=request.param, substeps=2)


def test_spacing_along_the_leaders_path_is_d(convoy_run):
    sim = convoy_run
    t = sim.times
    leader = sim.positions[:, 0]
    arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(leader, axis=0), axis=1))])
    worst, off = 0.0, 0.0
    for k in np.flatnonzero(t >= 50)[::4]:
        a = [_arc_along(leader, arc, sim.positions[k, i], k) for i in range(7)]
        gaps = -np.diff([g[0] for g in a])
        worst = max(worst, float(np.abs(gaps - D).max()))
        off = max(off, max(g[1] for g in a))
    assert worst < 0.05 * D  # within 5% of d
    assert off < 0.25  # and on the leader's path


def test_straight_line_spacing_depends_only_on_the_place_on_the_ellipse(convoy_run):
    # The chord between successive robots is the chord of an arc d of the paper's ellipse
    # (Lx sin φ, Ly cos φ) at that place, whichever robots, whichever lap: it does not
    # bunch at the ends as the phase-uniform chain of section 2.2 does.
    sim = convoy_run
    phi, ex, ey, s = _ellipse_table()
    L = s[-1]
    P = sim.positions[sim.times >= 50]
    front, back = P[:, :-1], P[:, 1:]
    chord = np.linalg.norm(front - back, axis=2)
    ph = np.arctan2(front[..., 0] / LX, front[..., 1] / LY) % (2 * np.pi)
    a = np.interp(ph, phi, s)
    b = (a - D) % L
    geo = np.hypot(np.interp(a, s, ex) - np.interp(b, s, ex),
                   np.interp(a, s, ey) - np.interp(b, s, ey))
    assert np.abs(chord - geo).max() < 0.02 * D
    assert chord.min() > 0.7 * D and chord.max() < 1.01 * D
    # the chain of section 2.2 with the same mean spacing: chords from 0.3 d to 1.4 d
    dphi = 2 * np.pi * D / L
    ring = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    pts = np.stack([LX * np.sin(ring), LY * np.cos(ring)], -1)
    nxt = np.stack([LX * np.sin(ring - dphi), LY * np.cos(ring - dphi)], -1)
    uniform = np.linalg.norm(pts - nxt, axis=1)
    assert uniform.max() / uniform.min() > 3 * chord.max() / chord.min()


def test_the_papers_exact_follower_law_is_available():
    # feedforward=False is the paper's law to the letter; it runs and follows (loosely)
    p = ConvoyParams(follower_gains=TrackingGains(kp=1.0, kd=1.0, feedforward=False))
    sim = simulate_convoy(followers=3, duration=60.0, dt=0.1, seed=0, params=p, substeps=2)
    err = np.linalg.norm(sim.positions[:, 1:] - sim.setpoints[:, 1:], axis=2)
    assert err[sim.times >= 40].max() < 2.0
