"""Fault injection in scenarios (issue 14): the ``failures:`` key, what a failed robot
does and reports in a mission, the summary keys, and the audit of a run with failures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely

from securezone.commands.audit import audit_command
from securezone.errors import InputError
from securezone.fleet.failures import Failure, area_lost, reported_mask
from securezone.mission.runner import run_mission
from securezone.mission.scenario import Scenario, load_scenario
from securezone.proof.run import Run


def _err(tmp_path: Path, text: str) -> str:
    p = tmp_path / "f.yaml"
    p.write_text(text)
    with pytest.raises(InputError) as e:
        load_scenario(p)
    return str(e.value)


@pytest.mark.parametrize(
    "entry, words",
    [
        ("{robot: 1, at: 1 h, kind: explode}", ["failures[0].kind", "stop"]),
        ("{robot: 1, at: 1 h, kind: drift, for: 2 h}", ["failures[0]", "error_m"]),
        ("{robot: 1, at: 1 h, kind: silent}", ["failures[0]", "for"]),
        ("{robot: 1, at: 1 h, kind: stop, error_m: 50}", ["failures[0]", "drift"]),
        ("{robot: 1, at: soon, kind: stop}", ["failures[0].at", "not a duration"]),
        ("{robot: 12, at: 1 h, kind: stop}", ["failures[0].robot", "does not exist", "0 to 9"]),
        ("{robot: 1, at: 1 h, kind: stop, when: 3}", ["failures[0].when", "unknown key"]),
    ],
)
def test_bad_failures_name_the_key_and_the_line(tmp_path, entry, words):
    msg = _err(tmp_path, f"name: x\nrobots: 10\nfailures:\n  - {{robot: 0, at: 0, kind: stop}}\n  - {entry}\n"
               .replace("failures[0]", "failures[1]"))
    assert ":5" in msg or "line 5" in msg, msg
    for w in words:
        assert w.replace("failures[0]", "failures[1]") in msg, msg
    assert "\n" not in msg


def test_durations_and_spans():
    f = Failure.model_validate({"robot": 2, "at": "1.5 d", "kind": "silent", "for": "2 h"})
    assert (f.at, f.end) == (1.5 * 86400, 1.5 * 86400 + 7200)
    s = Failure.model_validate({"robot": 0, "at": 100, "kind": "stop"})
    assert s.end == np.inf
    rep = reported_mask([f, s], np.array([0.0, 100.0, 1.5 * 86400, 1.5 * 86400 + 7200]), 3)
    assert rep.tolist() == [[True, True, True], [False, True, True], [False, True, False],
                            [False, True, True]]
    early = Failure(robot=0, at=1, kind="stop")
    assert area_lost(np.arange(5.0), np.array([1.0, 3.0, 2.0, 4.0, 1.5]), [early]) == 2.5
    assert area_lost(np.arange(5.0), np.array([5.0, 3.0, 2.0, 4.0, 4.5]), [early]) == 1.0
    assert area_lost(np.arange(3.0), np.array([3.0, 1.0, 2.0]), []) == 0.0


# ---------------------------------------------------------------- a small mission
W, H = 12000.0, 8000.0
STOPPED, SILENT = (2, 3, 4, 5, 6), (8, 9)
FAILS = ([{"robot": i, "at": "20 min", "kind": "stop"} for i in STOPPED]
         + [{"robot": i, "at": "10 min", "kind": "silent", "for": "30 min"} for i in SILENT]
         + [{"robot": 10, "at": "15 min", "kind": "drift", "for": "20 min", "error_m": 300}])


@pytest.fixture(scope="module")
def failed_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("failures")
    sea = shapely.box(0, 0, W, H)
    feats = [{"type": "Feature", "properties": {}, "geometry": shapely.geometry.mapping(sea)},
             {"type": "Feature", "properties": {"mouth": True},
              "geometry": shapely.geometry.mapping(shapely.LineString([(0, 0), (0, H)]))}]
    (tmp / "box.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    sc = Scenario(name="failures-test", world=str(tmp / "box.geojson"), robots=12, range_m=2000.0,
                  cell_m=200.0, dt_s=120.0, control_dt_s=30.0, max_substep_s=10.0, intruder_speed_mps=1.0,
                  hold_s=600.0, smoother=False,
                  robot={"speed_max_mps": 2.0, "turn_rate_max_radps": 0.1, "accel_max_mps2": 0.05},
                  strategy={"name": "fronts", "seeds": [], "knot_dt": 120.0}, failures=FAILS)
    return sc, tmp / "out", run_mission(sc, tmp / "out", progress=False)


def test_failed_robots_move_and_report_as_told(failed_run):
    sc, out, res = failed_run
    t, pos, rep = res.times, res.positions, res.reported
    k_stop = int(np.searchsorted(t, 1200.0))
    # stopped robots hold their position from the stop on, and report nothing
    for i in STOPPED:
        assert np.allclose(pos[k_stop:, i], pos[k_stop, i])
        assert not rep[k_stop:, i].any() and rep[:k_stop, i].all()
    # silent robots keep moving while silent
    span = (t >= 600) & (t < 2400)
    assert np.linalg.norm(pos[span, 8][-1] - pos[span, 8][0]) > 1000
    assert not rep[span][:, list(SILENT)].any()
    assert rep[~span][:, 8].all()
    # the run record (escape, audit) and tracks.csv hold only the reported positions
    run = Run.load(out)
    for k in (0, k_stop, len(t) - 1):
        assert len(run.positions_at(k)) == int(rep[k].sum())
    assert np.allclose(np.sort(run.positions_at(k_stop)[:, 0]), np.sort(pos[k_stop][rep[k_stop], 0]))
    lines = (out / "tracks.csv").read_text().strip().splitlines()
    assert len(lines) - 1 == int(rep.sum())


def test_summary_reports_the_failures(failed_run):
    sc, out, res = failed_run
    s = json.loads((out / "summary.json").read_text())
    assert [f["robot"] for f in s["failures"]] == [*STOPPED, *SILENT, 10]
    assert s["failures"][0] == {"robot": 2, "kind": "stop", "start_s": 1200.0, "end_s": None}
    assert s["failures"][5]["end_s"] == 2400.0 and s["failures"][7]["error_m"] == 300.0
    a = np.array(s["secure_area_km2"])
    k0 = int(np.searchsorted(np.array(s["times_s"]), 600.0))
    want = max(float(np.max(np.maximum.accumulate(a[k0:]) - a[k0:])), 0.0)
    assert s["area_lost_km2"] == pytest.approx(want)
    assert s["recovered"] == (s["secured_fraction_final"] >= 0.95)
    # five of twelve robots lost for good: the open-loop sweep leaks and does not recover
    assert s["area_lost_km2"] > 1.0 and not s["recovered"]
    print({k: s[k] for k in ("area_lost_km2", "recovered", "secured_fraction_final")})


def test_audit_of_a_run_with_failures(failed_run):
    """Evasive intruders against the reported positions: none undetected inside S."""
    sc, out, res = failed_run
    s = audit_command(out, intruders=2000, seed=3, progress=False)
    print({k: s[k] for k in ("detected", "undetected", "inside_secure_zone")})
    assert s["detected"] + s["undetected"] == 2000
    assert s["undetected"] > 0  # the gaps let intruders through: the audit has work to do
    assert s["inside_secure_zone"] == 0
    assert s["witness_fraction"]["witnesses_into_secure_zone"] == 0
