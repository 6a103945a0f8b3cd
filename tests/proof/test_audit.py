"""The audit of the guarantee (issue 5): evasive intruders against the recorded fleet.

- on sound runs no undetected intruder is ever inside the reported secure zone;
- the simulated intruders obey the rules (checked with the independent checker);
- the audit fails when the observer is made unsound, two ways: the observer run with
  disks one cell too large, and a stored possible set tampered with.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from oracles import escape_cases as ec
from securezone.cli import app
from securezone.commands.audit import audit_command
from securezone.proof.audit import audit
from securezone.proof.check import check_witness
from securezone.proof.run import Run, positions_by_time


@pytest.fixture(scope="module")
def line_run(tmp_path_factory):
    return ec.observe_case(ec.line_case(), tmp_path_factory.mktemp("audit") / "line")


def test_audit_small_run_nothing_inside(line_run):
    s = audit_command(line_run, intruders=3000, seed=1, progress=False)
    print({k: s[k] for k in ("detected", "undetected", "inside_secure_zone", "elapsed_s")},
          s["witness_fraction"]["outside_band"])
    assert s["intruders"] == 3000
    assert s["detected"] + s["undetected"] == 3000
    assert s["detected"] > 0 and s["undetected"] > 0
    assert s["inside_secure_zone"] == 0
    assert s["witness_fraction"]["outside_band"] >= 0.95
    assert s["witness_fraction"]["witnesses_into_secure_zone"] == 0
    data = json.loads((line_run / "audit.json").read_text())
    for key in ("intruders", "detected", "undetected", "inside_secure_zone", "witness_fraction"):
        assert key in data
    assert set(data["witness_fraction"]) >= {"outside_band", "all"}
    assert (line_run / "audit.png").stat().st_size > 10_000
    assert all(p["intruders"] > 0 for p in data["policies"].values())


@pytest.mark.parametrize("make", [lambda: ec.ring_case(), lambda: ec.barrier_case(c=0.4)],
                         ids=["ring", "barrier"])
def test_audit_sound_scenarios(tmp_path, make):
    run = Run.load(ec.observe_case(make(), tmp_path))
    res = audit(run, intruders=2000, seed=2)
    assert res.inside_secure_zone == 0
    assert res.witness_fraction["witnesses_into_secure_zone"] == 0


def test_intruders_obey_the_rules(line_run):
    """Every simulated trajectory, up to its detection, is a valid undetected path."""
    run = Run.load(line_run)
    res = audit(run, intruders=600, seed=4, keep_history=True)
    pos = positions_by_time(run.times, run.pos_t, run.pos_x, run.pos_y)
    rng = np.random.default_rng(0)
    for v in rng.choice(res.intruders, 120, replace=False):
        kd = res.detected_at[v]
        end = len(run.times) if kd < 0 else kd  # vertices before the detection
        if end == 0:
            continue
        path = res.history[:end, v]
        probs = check_witness(path, run.times[:end], run.world.geometry, pos[:end], run.detection_range,
                              run.intruder_speed)
        assert probs == [], (v, res.policy_of[v], probs)
        if kd >= 0:  # and it really is seen at kd
            p = res.history[kd, v]
            assert np.min(np.hypot(*(pos[kd] - p).T)) <= run.detection_range


def test_audit_catches_disks_one_cell_too_large(tmp_path):
    """The observer run with range d + h claims too much; intruders at the true range d
    get inside its secure zone undetected, and the CLI fails with exit status 1."""
    case = ec.ring_case()
    run_dir = ec.observe_case(case, tmp_path, range_m=case["d"] + ec.H)
    res = audit(Run.load(run_dir), intruders=1500, seed=3, true_range=case["d"])
    print("unsound ring:", res.inside_secure_zone, "inside,", res.confirmed, "confirmed;",
          res.witness_fraction["witnesses_into_secure_zone"], "witnesses into the secure zone")
    assert res.inside_secure_zone > 0
    assert res.confirmed > 0 and res.unconfirmed == 0
    assert res.witness_fraction["witnesses_into_secure_zone"] > 0
    r = CliRunner().invoke(app, ["audit", str(run_dir), "--intruders", "500", "--range",
                                 f"{case['d']:g}", "--no-progress"])
    assert r.exit_code == 1
    assert "GUARANTEE FAILED" in r.output


def test_audit_catches_a_tampered_possible_set(line_run, tmp_path):
    """Clear the stored possible set in a band of cells at every sample: the audit sees
    undetected intruders in what the run now claims is secure."""
    import shutil

    run_dir = tmp_path / "tampered"
    shutil.copytree(line_run, run_dir)
    run = Run.load(run_dir)
    m = np.array(run.possible)  # the packed (K, ny, ceil(nx/8)) stack
    m[:, 20:24, :] = 0  # rows 20-23 of every sample "secure"
    run.possible = m
    res = audit(run, intruders=1500, seed=5)
    assert res.inside_secure_zone > 0
    assert res.confirmed == res.inside_secure_zone


def test_audit_smoothed_run(tmp_path):
    run = Run.load(ec.smoothed_case_run(ec.line_case(), tmp_path))
    res = audit(run, intruders=1500, seed=6)
    assert res.meta["smoothed"]
    assert res.inside_secure_zone == 0
    assert res.witness_fraction["complete"]
