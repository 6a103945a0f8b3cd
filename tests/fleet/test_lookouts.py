"""Lookouts: robots sent where a rehearsal of the plan through the observer shows leaks.

The mission test is the cleaners' basin with two hooked coves (`test_cleaners.py`):
measured, line of sight, 8 robots: 27 % proven without help, 62 % with two cleaners
(they react to leaks once the observer shows them), 91 % with two lookouts and 100 %
with three (they are in the coves when the chain passes their entrances).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from test_cleaners import _hooks_world
from test_fronts import _basin, _ctx, _scenario

from securezone.errors import InputError
from securezone.fleet.strategies import FrontsParams, FrontsStrategy
from securezone.fleet.strategies.lookouts import LookoutSquad, Visit, schedule
from securezone.mission.runner import run_mission
from securezone.world.sea import World


def _straight(a, b):
    return np.vstack([a, b])


def test_schedule_meets_visits_on_time_and_starts_fresh_lookouts_there():
    v = [Visit((0.0, 0.0), 1000.0, 1600.0), Visit((1000.0, 0.0), 3000.0, 3600.0)]
    lines, log = schedule(np.array([[5e4, 0.0], [6e4, 0.0]]), v, 1.0, _straight)
    assert log["visits"] == 2 and log["visits_dropped"] == 0 and log["visits_late"] == 0
    sq = LookoutSquad(np.array([[5e4, 0.0], [6e4, 0.0]]), 1.0)
    sq.plan(v, _straight)
    # the first lookout starts at the first visit, waits there, then goes to the second
    # (1 km at 1 m/s: it leaves at 2000 s) and stays to 3600 s; the other is not needed
    np.testing.assert_allclose(sq.initial_points()[0], (0.0, 0.0))
    for t, p in ((1200.0, (0.0, 0.0)), (2000.0, (0.0, 0.0)), (2500.0, (500.0, 0.0)),
                 (3100.0, (1000.0, 0.0)), (3500.0, (1000.0, 0.0))):
        np.testing.assert_allclose(sq.references(t)[0][0], p, atol=1e-6)
    np.testing.assert_allclose(sq.references(2500.0)[1][0], (1.0, 0.0))  # travelling at 1 m/s
    np.testing.assert_allclose(sq.references(3200.0)[1][0], (0.0, 0.0))  # waiting
    np.testing.assert_allclose(sq.initial_points()[1], (6e4, 0.0))


def test_schedule_uses_another_lookout_when_one_cannot_be_in_time():
    v = [Visit((0.0, 0.0), 100.0, 200.0), Visit((1e5, 0.0), 300.0, 400.0)]
    lines, log = schedule(np.zeros((2, 2)), v, 1.0, _straight)
    assert log["visits"] == 2 and log["visits_late"] == 0
    assert {tuple(np.round(tl.p[0])) for tl in lines} == {(0.0, 0.0), (1e5, 0.0)}
    # one lookout only: the far visit is 100 km away, 27 h at 1 m/s: dropped
    lines, log = schedule(np.zeros((1, 2)), v, 1.0, _straight, max_late_s=3600.0)
    assert log["visits"] == 1 and log["visits_dropped"] == 1


def test_a_visit_that_stays_holds_its_lookout_for_good():
    v = [Visit((0.0, 0.0), 100.0, math.inf), Visit((10.0, 0.0), 5000.0, 5100.0)]
    lines, log = schedule(np.zeros((1, 2)), v, 1.0, _straight)
    assert log["holding"] == 1 and log["visits_dropped"] == 1
    sq = LookoutSquad(np.zeros((1, 2)), 1.0)
    sq.plan(v, _straight)
    np.testing.assert_allclose(sq.references(1e6)[0][0], (0.0, 0.0))


def test_lookouts_are_robots_kept_back_with_a_plan_of_their_own():
    sea, mouth = _basin(0)
    st = FrontsStrategy(FrontsParams(seeds=(), knot_dt=120.0, lookouts=2))
    st.configure(_ctx())
    x0 = st.reset(World(geometry=sea, mouth=mouth), 14)
    assert st.wants_rehearsal and not st.needs_secure_zone  # nothing read during the mission
    assert x0.shape == (14, 4) and st.plan.points.shape[1] == 12
    # their references are a function of time only (not of the fleet's state)
    st.lookout_squad.plan([Visit((3000.0, 3000.0), 600.0, 1200.0)], st._route)
    a = st.references(900.0, x0).w
    b = st.references(900.0, x0 + 5000.0).w
    np.testing.assert_array_equal(a, b)
    # waiting: on its holding circle about the point
    assert np.linalg.norm(a[12:] - (3000.0, 3000.0), axis=1).min() <= st.params.loiter_radius + 1.0
    st2 = FrontsStrategy(FrontsParams(seeds=(), lookouts=7, cleaners=7))
    st2.configure(_ctx())
    with pytest.raises(InputError, match="lookouts"):
        st2.reset(World(geometry=sea, mouth=mouth), 14)


def test_lookouts_see_into_the_coves_the_chain_passes(tmp_path):
    path = _hooks_world(tmp_path)
    frac = {}
    for kw in ({}, {"lookouts": 3}):
        sc = _scenario(path, 8, strategy={"name": "fronts", "seeds": [], "knot_dt": 120.0, **kw})
        assert sc.occlusion  # line of sight: land hides the coves
        res = run_mission(sc, tmp_path / f"hooks{len(kw)}", outputs=False)
        frac[len(kw)] = res.summary["secured_fraction_final"]
        dist = shapely.distance(res.world.geometry, shapely.points(res.positions.reshape(-1, 2)))
        assert dist.max() <= res.raster.grid.h  # lookouts too stay at sea
    log = res.summary["strategy"]["lookouts_log"]
    assert log["rounds"][0]["new_leaks"] >= 2  # the plan alone leaks from both coves
    # measured 0.27 without and 1.00 with three lookouts
    assert frac[0] < 0.5
    assert frac[1] > 0.95


def test_plan_command_rehearses_and_counts_the_lookouts(tmp_path, capsys):
    from securezone.cli import main

    path = _hooks_world(tmp_path)
    text = (f"world: {path}\nrobots: 8\nrange_m: 2000\ncell_m: 200\ndt_s: 120\ncontrol_dt_s: 30\n"
            "intruder_speed_mps: 1.0\nwaist_cells: 5\nhold_s: 600\n"
            "strategy:\n  name: fronts\n  seeds: []\n  knot_dt: 120\n  lookouts: 3\n")
    (tmp_path / "look.yaml").write_text(text)
    assert main(["plan", str(tmp_path / "look.yaml")]) == 0
    out = capsys.readouterr().out
    assert "+ 3 lookouts" in out and "rehearsals of the plan" in out and "OK" in out
