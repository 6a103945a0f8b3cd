"""A strategy reads only what the fleet reported (issue 14): a spy strategy records the
states it is handed; a silent robot's row is its last report, never its true state."""

from __future__ import annotations

import json

import numpy as np
import shapely

from securezone.fleet import strategies
from securezone.fleet.strategies import BarrierParams, BarrierStrategy
from securezone.mission.runner import run_mission
from securezone.mission.scenario import Scenario

W, H = 12000.0, 6000.0


class SpyStrategy(BarrierStrategy):
    """The barrier, recording every state and report it receives."""

    name = "spy"
    seen: list = []
    reports: list = []

    def references(self, t, fleet_state, secure_zone=None):
        if SpyStrategy.reports:  # not the planning call inside reset()
            SpyStrategy.seen.append((float(t), np.array(fleet_state)))
        return super().references(t, fleet_state, secure_zone)

    def report(self, t, reported, fleet_state):
        SpyStrategy.reports.append((float(t), np.array(reported), np.array(fleet_state)))


def box_world(folder) -> str:
    """A 12 x 6 km box with its mouth on the west side (x = 0), as GeoJSON."""
    sea = shapely.box(0, 0, W, H)
    feats = [{"type": "Feature", "properties": {}, "geometry": shapely.geometry.mapping(sea)},
             {"type": "Feature", "properties": {"mouth": True},
              "geometry": shapely.geometry.mapping(shapely.LineString([(0, 0), (0, H)]))}]
    p = folder / "box.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    return str(p)


def small_barrier(folder, **kw) -> Scenario:
    """A barrier of 10 robots sweeping the box (d = 2 km, 200 m cells, 2 min samples)."""
    base = dict(name="box-barrier", world=box_world(folder), robots=10, range_m=2000.0, cell_m=200.0,
                dt_s=120.0, control_dt_s=30.0, max_substep_s=10.0, intruder_speed_mps=0.5, hold_s=600.0,
                smoother=False, robot={"speed_max_mps": 2.0, "turn_rate_max_radps": 0.1,
                                       "accel_max_mps2": 0.05},
                strategy={"name": "barrier", "minor_axis": 400.0, "lookahead": 1000.0, "knot_dt": 60.0},
                outputs={"animation": False})
    base.update(kw)
    return Scenario(**base)


def test_the_strategy_never_reads_a_silent_robots_true_state(tmp_path, monkeypatch):
    monkeypatch.setitem(strategies.STRATEGIES, "spy", (SpyStrategy, BarrierParams))
    SpyStrategy.seen, SpyStrategy.reports = [], []
    silent = [{"robot": 3, "at": "10 min", "kind": "silent", "for": "20 min"},
              {"robot": 6, "at": "6 min", "kind": "stop"}]
    sc = small_barrier(tmp_path, strategy={"name": "spy", "minor_axis": 400.0, "lookahead": 1000.0},
                       failures=silent, duration_s=2400.0)
    res = run_mission(sc, tmp_path / "out", progress=False, outputs=False)
    t, pos = res.times, res.positions
    k10, k30 = int(np.searchsorted(t, 600.0)), int(np.searchsorted(t, 1800.0))
    last = pos[k10 - 1, 3]  # robot 3's last report before the silence
    during = [(tt, st) for tt, st in SpyStrategy.seen if 600.0 <= tt < 1800.0]
    assert len(during) > 10
    for tt, st in during:
        assert np.allclose(st[3, :2], last), tt  # the last report, not where it is
    # ... while it really moved: the check can fail
    assert np.linalg.norm(pos[k30 - 1, 3] - last) > 500.0
    # the reports say who reported; after the silence robot 3 is back, robot 6 never is
    rep = {tt: r for tt, r, _ in SpyStrategy.reports}
    assert not rep[600.0][3] and not rep[1680.0][3] and rep[1800.0][3]
    assert not any(r[6] for tt, r in rep.items() if tt >= 360.0)
    after = [st for tt, st in SpyStrategy.seen if tt >= 1800.0 + 1e-9 and tt < 1920.0]
    assert np.allclose(after[0][3, :2], pos[k30, 3])
    # every row of every state handed over is some robot's report at some sample
    for tt, st in SpyStrategy.seen[::7]:
        k = int(np.searchsorted(t, tt, side="right")) - 1
        reported_before = pos[: k + 1][res.reported[: k + 1]]
        for i in range(sc.robots):
            assert np.min(np.linalg.norm(reported_before - st[i, :2], axis=1)) < 1e-9, (tt, i)
