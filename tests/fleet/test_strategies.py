"""The barrier strategy (paper section 4.3): perimeter spacing, ends on the coast, plan."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from securezone.errors import InputError
from securezone.fleet.strategies import (
    BarrierParams,
    BarrierStrategy,
    Strategy,
    ellipse_perimeter_points,
    make_strategy,
)
from securezone.fleet.strategies.barrier import sea_path
from securezone.world.sea import World, builtin_world


def _arc_positions(a, b, xi, eta, samples=200_000):
    """Arc length (from the end φ = 0, counter-clockwise) of points on the ellipse."""
    phi = np.linspace(0, 2 * np.pi, samples + 1)
    sp = np.hypot(a * np.sin(phi), b * np.cos(phi))
    arc = np.concatenate([[0], np.cumsum(0.5 * (sp[1:] + sp[:-1]) * np.diff(phi))])
    ang = np.mod(np.arctan2(eta / b, xi / a), 2 * np.pi)
    return np.interp(ang, phi, arc), arc[-1]


@pytest.mark.parametrize("a, b, n", [(100.0, 1.0, 40), (50.0, 20.0, 17), (300.0, 0.5, 97)])
def test_points_are_evenly_spaced_along_the_perimeter(a, b, n):
    xi, eta = ellipse_perimeter_points(np.array([a]), np.array([b]), n, phase=0.25)
    s, P = _arc_positions(a, b, xi[0], eta[0])
    gaps = np.diff(np.sort(np.concatenate([s, [s.min() + P]])))
    np.testing.assert_allclose(gaps, P / n, rtol=2e-3)
    # on the ellipse
    np.testing.assert_allclose((xi / a) ** 2 + (eta / b) ** 2, 1.0, atol=1e-9)


def test_angle_parametrization_crowds_the_ends_but_arc_length_does_not():
    a, b, n = 100.0, 1.0, 40
    phi = 2 * np.pi * (np.arange(n) + 0.25) / n  # section 2.2's c_i, stretched by D
    s_angle, P = _arc_positions(a, b, a * np.cos(phi), b * np.sin(phi))
    xi, eta = ellipse_perimeter_points(np.array([a]), np.array([b]), n)
    s_arc, _ = _arc_positions(a, b, xi[0], eta[0])

    def spread(s):
        g = np.diff(np.sort(np.concatenate([s, [s.min() + P]])))
        return g.max() / g.min()

    assert spread(s_angle) > 5
    assert spread(s_arc) < 1.01


def test_quarter_phase_interleaves_the_two_sides():
    """With phase 1/4 the two sides of a flat ellipse act as one row of half the spacing."""
    a, b, n = 100.0, 1.0, 40
    xi, eta = ellipse_perimeter_points(np.array([a]), np.array([b]), n, phase=0.25)
    x = np.sort(xi[0])
    inner = np.diff(x)[2:-2]  # away from the tips
    np.testing.assert_allclose(inner, inner.mean(), rtol=0.02)
    assert inner.mean() == pytest.approx(2 * a / n, rel=0.02)
    # and the sides alternate
    side = np.sign(eta[0][np.argsort(xi[0])])[2:-2]
    assert np.all(side[1:] != side[:-1])


def _toy_bay():
    """A 100 x 60 km bay open to the west (mouth x = 0), with a ria on its north coast and an
    island, in metres."""
    sea = shapely.Polygon([(0, 0), (100e3, 10e3), (100e3, 50e3), (0, 60e3)])
    ria = shapely.box(40e3, 52e3, 43e3, 70e3)  # a 3 km wide ria, 15 km deep
    island = shapely.Point(60e3, 30e3).buffer(4e3)
    geom = shapely.union_all([sea, ria]).difference(island)
    return World(geometry=geom, name="toy", mouth=shapely.LineString([(0, 0), (0, 60e3)]))


def test_barrier_ends_on_the_coast_and_covers_every_chord():
    world = _toy_bay()
    st = BarrierStrategy(BarrierParams(reference_speed=1.7, minor_axis=200.0, lookahead=3000.0))
    x0 = st.reset(world, 30)
    assert x0.shape == (30, 4)
    plan = st.plan
    coast = world.geometry.exterior
    for t in np.linspace(0.0, plan.sweep_time, 25)[1:-1]:
        ref = st.references(float(t), x0)
        c, u, nrm, a, b = plan.geometry_at(float(t))
        ends = np.array([c - a * u, c + a * u])
        # the ends are on the coast (within the half-width of the ellipse), or beyond it
        line = shapely.LineString([c - 2e5 * u, c + 2e5 * u])
        cut = line.intersection(world.geometry)
        pts = shapely.get_coordinates(cut)
        sig = (pts - c) @ u
        # the chain covers the hull of the line inside O: every crossing lies within the ends
        # (up to 200 m at the world's bounding box, which the chain does not leave)
        assert sig.min() >= -a - 201.0 and sig.max() <= a + 201.0
        # the ends are at the coast or over land, never out in the open sea, and not far
        for e in ends:
            pt = shapely.Point(e)
            assert pt.distance(coast) < 6e3
            assert pt.distance(coast) < 500.0 or not world.geometry.contains(pt)
        # reference points lie on the ellipse
        rel = ref.w[:30] - c
        q = (rel @ u / a) ** 2 + (rel @ nrm / b) ** 2
        np.testing.assert_allclose(q, 1.0, atol=1e-2)


def test_the_ria_is_swept_the_chain_reaches_into_it():
    world = _toy_bay()
    st = BarrierStrategy(BarrierParams(minor_axis=200.0, lookahead=3000.0))
    st.reset(world, 30)
    plan = st.plan
    # when the front crosses the ria (x = 40..43 km), the chain reaches its far end (y = 70 km)
    k = np.searchsorted(plan.s, 41.5e3)
    u = np.array([-plan.normal[k, 1], plan.normal[k, 0]])
    top = plan.offset[k] * plan.normal[k] + plan.hi[k] * u
    bot = plan.offset[k] * plan.normal[k] + plan.lo[k] * u
    assert max(top[1], bot[1]) >= 70e3 - 201.0  # the box margin


def test_reference_derivatives_are_consistent():
    world = _toy_bay()
    st = BarrierStrategy(BarrierParams(minor_axis=200.0))
    st.reset(world, 20)
    for t in (3600.0, 0.4 * st.duration, 0.8 * st.duration):
        h = 5.0
        r0, rm, rp = st.references(t, None), st.references(t - h, None), st.references(t + h, None)
        np.testing.assert_allclose(r0.dw, (rp.w - rm.w) / (2 * h), atol=2e-3)
        np.testing.assert_allclose(r0.ddw, (rp.w - 2 * r0.w + rm.w) / h**2, atol=2e-4)
        assert np.linalg.norm(r0.dw, axis=1).max() <= 1.7 * 1.05


def test_hold_after_the_sweep_keeps_moving_on_loiter_circles():
    world = _toy_bay()
    st = BarrierStrategy(BarrierParams(minor_axis=200.0, loiter_radius=300.0, loiter_speed=0.5))
    st.reset(world, 20)
    T = st.duration
    r = st.references(T + 1000.0, None)
    np.testing.assert_allclose(np.linalg.norm(r.dw, axis=1), 0.5, rtol=1e-9)
    w_end = st.references(T, None).w
    assert np.linalg.norm(r.w - w_end, axis=1).max() <= 2 * 300.0 + 1e-6


def test_sentinel_seals_an_inlet_and_goes_there_by_sea():
    world = _toy_bay()
    # a sentinel at the ria's mouth: the ria is sealed, the chain no longer reaches into it
    # (the front is held to 1 m/s: a sentinel at 1.7 m/s must get there first)
    st = BarrierStrategy(BarrierParams(minor_axis=200.0, lookahead=3000.0, sentinels=((41.5e3, 55e3),),
                                       seal_radius=3000.0, max_advance_speed=1.0))
    x0 = st.reset(world, 31)
    assert len(st.sentinels) == 1
    q = st.sentinels[0]
    assert q.sealed_area == pytest.approx(3e3 * 15e3, rel=0.3)
    assert q.arrive <= q.passes
    k = np.searchsorted(st.plan.s, 41.5e3)
    u = np.array([-st.plan.normal[k, 1], st.plan.normal[k, 0]])
    ends = [st.plan.offset[k] * st.plan.normal[k] + e * u for e in (st.plan.lo[k], st.plan.hi[k])]
    assert max(e[1] for e in ends) < 65e3
    # the sentinel's route stays in the sea and it ends up circling its station
    sea = world.geometry.buffer(1.0)
    assert sea.covers(shapely.LineString(q.path))
    r = st.references(q.arrive + 5000.0, x0)
    assert np.linalg.norm(r.w[-1] - q.station) <= 2 * st.params.loiter_radius + 1.0


def test_sea_path_goes_around_land():
    sea = shapely.box(0, 0, 100, 100).difference(shapely.box(40, -1, 60, 80))
    p = sea_path(sea, np.array([10.0, 10.0]), np.array([90.0, 10.0]), 2.0)
    line = shapely.LineString(p)
    assert sea.buffer(1.5).covers(line)
    assert 172 - 1 < line.length < 1.15 * 172  # around the wall's end (40, 80)-(60, 80)


def test_too_few_robots_is_an_input_error():
    world = _toy_bay()
    st = BarrierStrategy(BarrierParams(max_spacing=2000.0))
    with pytest.raises(InputError, match="at least"):
        st.reset(world, 10)


def test_make_strategy_refuses_unknown_parameters():
    with pytest.raises(InputError, match="unknown parameter 'speed'"):
        make_strategy("barrier", {"speed": 3})
    with pytest.raises(InputError, match="unknown strategy"):
        make_strategy("spiral", {})
    assert isinstance(make_strategy("barrier", {"minor_axis": 500}), Strategy)


def test_biscay_plan_ends_on_both_coasts():
    """The default Biscay barrier starts on the mouth and its ends stay at the coast."""
    world = builtin_world("biscay")
    st = BarrierStrategy(BarrierParams(sentinels=((-1.0623, 45.5812), (-1.0503, 45.6062)),
                                       seal_radius=3300.0, turn_deg=10.0))
    x0 = st.reset(world, 100)
    plan = st.plan
    assert plan.info["start_chord_m"] == pytest.approx(world.mouth.length, rel=1e-3)
    assert 3 * 86400 < plan.sweep_time < 7 * 86400
    coast = world.geometry.exterior
    mouth = world.mouth
    # at the start the chain lies on the mouth's line (the two sides 2 b = 2 km apart) and
    # reaches a little past its ends where the coast ahead bends out
    a0, a1 = shapely.get_coordinates(mouth)[[0, -1]]
    u0 = (a1 - a0) / np.linalg.norm(a1 - a0)
    rel = x0[:98, :2] - a0
    across = np.abs(rel @ np.array([u0[1], -u0[0]]))
    along = rel @ u0
    assert across.max() < 1.0e3 + 10.0
    assert along.min() > -15e3 and along.max() < mouth.length + 15e3
    for t in np.linspace(0.05, 0.9, 8) * plan.sweep_time:
        c, u, nrm, a, b = plan.geometry_at(float(t))
        for e in (c - a * u, c + a * u):
            # an end is never out in the open sea: it is at the coast, or over land
            pt = shapely.Point(e)
            assert pt.distance(coast) < 1.5e3 or not world.geometry.contains(pt)
