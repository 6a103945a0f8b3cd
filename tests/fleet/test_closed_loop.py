"""The closed loop (issue 14, ``securezone.fleet.strategies.closed_loop``): loss detection,
re-spacing, the plan-time warp driven by the secure zone, and missions on a small box
where a loss mid-sweep is recovered."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from test_strategy_reports import box_world, small_barrier

from securezone.commands.audit import audit_command
from securezone.errors import InputError
from securezone.fleet.strategies import (
    MissionContext,
    SecureZoneView,
    ellipse_perimeter_points,
    make_strategy,
)
from securezone.fleet.strategies.closed_loop import ClosedLoop
from securezone.mission.runner import run_mission
from securezone.mission.scenario import load_scenario
from securezone.world.grid import Grid, rasterize
from securezone.world.sea import load_world

STOPS = [{"robot": i, "at": "30 min", "kind": "stop"} for i in (1, 4)]
FLEET = dict(robots=6, range_m=1500.0, intruder_speed_mps=1.0)
PLAN = {"name": "barrier", "minor_axis": 400.0, "lookahead": 1000.0, "knot_dt": 60.0}


def _run(tmp_path, name, *, loop: bool, failures, outputs=False):
    strat = {**PLAN, **({"closed_loop": True} if loop else {})}
    sc = small_barrier(tmp_path, strategy=strat, failures=failures, name=name, **FLEET)
    return run_mission(sc, tmp_path / name, progress=False, outputs=outputs)


@pytest.fixture(scope="module")
def box_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("closed")
    return {
        "free": _run(tmp, "free", loop=False, failures=[]),
        "open": _run(tmp, "open", loop=False, failures=STOPS),
        "closed": _run(tmp, "closed", loop=True, failures=STOPS, outputs=True),
    }


def test_a_loss_mid_sweep_is_recovered(box_runs):
    """Two of six robots stop mid-sweep: the open-loop plan leaks and stays lost; the
    closed loop re-spaces the four others and ends >= 95% secure within 1.5 times the
    failure-free time to 95%."""
    free, opn, closed = (box_runs[k].summary for k in ("free", "open", "closed"))
    assert free["secured_fraction_final"] >= 0.99
    assert opn["area_lost_km2"] > 5.0 and opn["secured_fraction_final"] < 0.5 and not opn["recovered"]
    assert closed["secured_fraction_final"] >= 0.95 and closed["recovered"]
    assert closed["time_to_95_percent_s"] <= 1.5 * free["time_to_95_percent_s"]
    cl = closed["strategy"]["closed_loop"]
    # lost after two missed samples (stopped at 1800 s, samples every 120 s)
    assert [(e["robot"], e["t_s"]) for e in cl["lost"]] == [(1, 1920.0), (4, 1920.0)]
    assert [e["robots"] for e in cl["respaced"]] == [4]
    print({k: closed[k] for k in ("secured_fraction_final", "time_to_95_percent_s", "area_lost_km2")},
          free["time_to_95_percent_s"])


def test_audit_of_a_closed_loop_run_with_losses(box_runs):
    res = box_runs["closed"]
    s = audit_command(res.out, intruders=1000, seed=5, progress=False)
    assert s["detected"] + s["undetected"] == 1000
    assert s["inside_secure_zone"] == 0
    assert s["witness_fraction"]["witnesses_into_secure_zone"] == 0


def _loop(tmp_path, **loop) -> tuple[ClosedLoop, object]:
    world = load_world(box_world(tmp_path))
    params = {k: v for k, v in PLAN.items() if k != "name"}
    strat = make_strategy("barrier", {**params, "reference_speed": 1.7, "closed_loop": loop or True})
    assert isinstance(strat, ClosedLoop) and strat.needs_secure_zone
    strat.configure(MissionContext(range_m=1500.0, cell_m=200.0, dt_s=120.0, intruder_speed_mps=1.0,
                                   speed_max_mps=2.0))
    x = strat.reset(world, 6)
    return strat, world, x


def test_respacing_spreads_the_survivors_evenly_with_the_least_motion(tmp_path):
    strat, world, x = _loop(tmp_path)
    rep = np.ones(6, bool)
    t = 0.0
    for _ in range(10):  # 20 min of sweep
        ref = strat.references(t, x)
        t += 120.0
        x = np.column_stack([strat.references(t, x).w, x[:, 2:]])
        strat.report(t, rep, x)
    assert strat.alive.all()
    rep[[1, 4]] = False
    for _ in range(2):  # robots 1 and 4 miss two samples
        t += 120.0
        ref = strat.references(t, x)
        x[rep, :2] = ref.w[rep]
        strat.report(t, rep, x)
    assert strat.alive.tolist() == [True, False, True, True, False, True]
    new = strat.layout.new
    tau = strat.tau
    # the four slots are evenly spaced by arc length on the ellipse (with the chosen shift)
    c, u, nrm, a, b = strat.form.plan.geometry_at(tau)
    xi, eta = ellipse_perimeter_points(np.array([a]), np.array([b]), 4, strat.form.plan.phase + new.shift)
    slots = c + xi[0][:, None] * u - eta[0][:, None] * nrm
    live = [0, 2, 3, 5]
    assert np.allclose(np.sort(new.slot[live]), np.arange(4))
    assert np.allclose(new.at(strat.form, tau, t)[live], slots[new.slot[live]])
    # the assignment moves the robots least (brute force over shifts and permutations)
    here = x[live, :2]
    best = min(
        sum(float(((here[i] - strat.form.slots(tau, 4, sh)[p[i]]) ** 2).sum()) for i in range(4))
        for sh in np.arange(strat.params.shifts) / strat.params.shifts
        for p in itertools.permutations(range(4)))
    got = sum(float(((here[i] - slots[new.slot[live][i]]) ** 2).sum()) for i in range(4))
    assert got <= best * (1 + 1e-9) + 1e-6
    # the re-spacing motion never asks for more than the reference speed (the points
    # move no faster than the robots' 2 m/s even across the switch at the blend's end)
    prev = strat.references(t, x).w
    for _ in range(int(strat.layout.length // 30) + 5):
        t += 30.0
        ref = strat.references(t, x)
        assert np.max(np.linalg.norm(ref.dw, axis=1)) <= 1.7 * (1 + 1e-2)
        assert np.max(np.linalg.norm(ref.w - prev, axis=1)) / 30.0 <= 2.0
        prev = ref.w
    assert not hasattr(strat.layout, "new")  # the blend is over
    # robot 1 was only silent: it reports again and is counted back (five slots)
    rep[1] = True
    t += 120.0
    x[rep, :2] = strat.references(t, x).w[rep]
    strat.report(t, rep, x)
    assert strat.alive.tolist() == [True, True, True, True, False, True]
    assert strat.layout.new.m == 5 and [e["robot"] for e in strat.events.back] == [1]


def test_the_plan_time_retreats_where_x_leaked_then_advances_again(tmp_path):
    strat, world, x = _loop(tmp_path, leak_cells=3)
    g = Grid.covering(world.bounds, 200.0)
    sea = rasterize(g, world.geometry).outer
    cx = g.x0 + (np.arange(g.nx) + 0.5) * g.h
    t, taus = 0.0, []
    for _ in range(60):  # X only ahead of the plan's front (east of x = 9 km): tau follows t
        secure = sea & (cx[None, :] < 9000.0)
        strat.references(t, x, SecureZoneView(t=t, grid=g, secure=secure, fraction=0.0))
        taus.append(strat.tau)
        t += 60.0
    assert np.allclose(np.diff(taus), 60.0)  # X is only ahead of the front: no retreat
    # X behind the front: every cell the plan swept more than margin ago is X again
    swept = strat.swept_at <= strat.tau
    assert swept.sum() > 20
    tau0 = strat.tau
    secure = sea & ~swept  # the worst leak: X exactly where the plan says it was swept
    zone = SecureZoneView(t=t, grid=g, secure=secure, fraction=0.0)
    strat.references(t, x, zone)
    assert strat.retreat_to is not None and strat.retreat_to < tau0
    taus = []
    prev = strat.references(t, x, zone).w
    while strat.retreat_to is not None:
        t += 60.0
        ref = strat.references(t, x, zone)
        assert np.max(np.linalg.norm(ref.dw, axis=1)) <= 1.7 * (1 + 1e-2)
        assert np.max(np.linalg.norm(ref.w - prev, axis=1)) / 60.0 <= 2.0
        prev = ref.w
        taus.append(strat.tau)
    rates = np.diff(taus) / 60.0
    assert rates.min() == pytest.approx(-1.0) and np.all(np.diff(rates) <= 1e-9)  # slews down to -1
    floor = max(strat.form.t_start, tau0 - strat.params.max_retreat_s)
    assert taus[-1] == pytest.approx(floor, abs=61.0)
    # then forward again (the zone now secure everywhere behind): the rate slews up to 1
    full = SecureZoneView(t=t + 60.0, grid=g, secure=sea.copy(), fraction=1.0)
    taus = []
    for _ in range(int(2 * strat.params.rate_slew_s / 60) + 10):
        t += 60.0
        strat.references(t, x, full)
        taus.append(strat.tau)
    assert min(taus) >= strat.form.t_start
    assert np.diff(taus)[-1] == pytest.approx(60.0) and strat.retreat_to is None


def test_closed_loop_settings_are_checked(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("name: x\nrobots: 10\nstrategy:\n  name: barrier\n  closed_loop: {lost_after: 0}\n")
    with pytest.raises(InputError, match=r"strategy\.closed_loop.*lost_after.*:5|:5.*lost_after"):
        load_scenario(p)
    p.write_text("name: x\nrobots: 10\nstrategy:\n  name: barrier\n  closed_loop: {when: 3}\n")
    with pytest.raises(InputError, match="unknown closed_loop setting 'when'"):
        load_scenario(p)
    p.write_text("name: x\nrobots: 10\nstrategy:\n  name: fronts\n  closed_loop: true\n")
    with pytest.raises(InputError, match="closed_loop works with the barrier"):
        load_scenario(p)
