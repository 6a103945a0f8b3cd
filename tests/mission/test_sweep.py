"""`securezone sweep`: axes and their errors, the answer, and the sweep on a 2-worker
``LocalCluster`` against the same cases run one by one, with a worker killed in the
middle and a stopped sweep resumed."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from securezone.cli import main
from securezone.errors import InputError
from securezone.mission.scenario import builtin_scenarios
from securezone.mission.sweep import (
    FIGURES,
    Study,
    case_figures,
    case_id,
    load_study,
    parse_values,
    plan_cases,
    run_case,
    run_sweep,
    smallest_meeting,
)

pa = pytest.importorskip("pyarrow")
distributed = pytest.importorskip("distributed")

#: The coarse mission of the tests: biscay-quick (4 km cells) over 6 hours, no smoother:
#: about a second a case; 24 robots with a 20 km range cannot close the chain (a failing case).
SWEEP = """
sweep:
  product:
    robots: 24:32:8
    range_m: [20000, 24000]
  target: 0.1
  within: 6 h
"""


def _coarse(tmp_path: Path, block: str = SWEEP, name: str = "coarse.yaml") -> Path:
    src = builtin_scenarios()["biscay-quick"].read_text()
    src = src.replace("duration_s: auto", "duration_s: 6 h").replace("smoother: true", "smoother: false")
    assert "duration_s: 6 h" in src and "smoother: false" in src
    p = tmp_path / name
    p.write_text(src + block)
    return p


# ---------------------------------------------------------------- axes and bad input
def test_values_ranges_include_their_stop():
    assert parse_values("40:120:10", "robots") == [40, 50, 60, 70, 80, 90, 100, 110, 120]
    assert parse_values("4000,6000,8000", "range_m") == [4000, 6000, 8000]
    assert parse_values("1:1.5:0.25", "v") == [1.0, 1.25, 1.5]
    assert parse_values("3:5", "k") == [3, 4, 5]
    assert parse_values("10 min,20 min", "dt_s") == ["10 min", "20 min"]
    assert parse_values([1, "2"], "k") == [1, 2]
    with pytest.raises(InputError, match="robots.*empty range"):
        parse_values("120:40:10", "robots")
    with pytest.raises(InputError, match="robots.*positive"):
        parse_values("40:120:0", "robots")


def test_the_product_and_zipped_axes(tmp_path):
    p = _coarse(tmp_path, """
sweep:
  product:
    robots: 30:34:2
  zip:
    range_m: [20000, 22000]
    intruder_speed_mps: [1.0, 0.5]
""")
    study = load_study(p, vary=["dt_s=30 min,15 min"])
    cases = plan_cases(study)
    assert study.keys == ("robots", "range_m", "intruder_speed_mps", "dt_s")
    assert len(cases) == 3 * 2 * 2
    got = {(c.values["robots"], c.values["range_m"], c.values["intruder_speed_mps"], c.values["dt_s"])
           for c in cases}
    want = {(r, d, v, t) for r in (30, 32, 34) for d, v in ((20000, 1.0), (22000, 0.5))
            for t in ("30 min", "15 min")}
    assert got == want
    for c in cases:  # the scenario is the base with the case's values, and never an animation
        sc = c.scenario
        assert (sc.robots, sc.range_m, sc.intruder_speed_mps) == (c.values["robots"], c.values["range_m"],
                                                                  c.values["intruder_speed_mps"])
        assert sc.dt_s == {"30 min": 1800.0, "15 min": 900.0}[c.values["dt_s"]]
        assert sc.outputs.animation is False and sc.cell_m == 4000
    assert len({c.id for c in cases}) == len(cases)
    # the id is the resolved scenario's: the same case from another spelling has the same id
    again = plan_cases(load_study(p, vary=["dt_s=1800,900"]))
    assert sorted(c.id for c in again) == sorted(c.id for c in cases)


@pytest.mark.parametrize("args, words", [
    (["--vary", "robotz=1,2"], ["robotz", "unknown scenario key", "robots"]),
    (["--vary", "robots=abc,4"], ["robots", "abc", "integer"]),
    (["--vary", "robots=120:40:10"], ["robots", "empty range"]),
    (["--vary", "range_m=-5"], ["range_m", "greater than 0"]),
    (["--vary", "robot.speed_maxx=3"], ["robot.speed_maxx", "unknown", "speed_max_mps"]),
    (["--vary", "strategy.lookahed=1"], ["lookahed"]),
    (["--vary", "robots"], ["robots", "KEY=VALUES"]),
    (["--zip", "robots=30,32", "--zip", "range_m=1,2,3"], ["--zip", "robots: 2", "range_m: 3"]),
    (["--vary", "robots=30", "--vary", "robots=32"], ["robots", "twice"]),
    (["--vary", "robots=30", "--target", "0.9"], ["--target", "--within"]),
    (["--vary", "robots=30", "--target", "1.5", "--within", "2d"], ["--target", "fraction"]),
    (["--vary", "robots=30", "--target", "0.9", "--within", "soon"], ["--within", "duration"]),
    (["--vary", "robots=30", "--repeat", "3"], ["--repeat", "no random element"]),
    ([], ["nothing to vary"]),
])
def test_bad_input_one_line_naming_the_key_exit_2_before_any_case(tmp_path, capsys, args, words):
    out = tmp_path / "sweep"
    rc = main(["sweep", "biscay-quick", "--out", str(out), "--workers", "0", *args])
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("securezone: error: "), err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not out.exists()  # nothing ran, nothing written


@pytest.mark.parametrize("block, line, words", [
    ("sweep:\n  product:\n    robots: 30:40:5\n    range_mm: [1, 2]\n", 4,
     ["sweep.product.range_mm", "unknown"]),
    ("sweep:\n  product:\n    robots: 40:30:5\n", 3, ["sweep.product.robots", "empty range"]),
    ("sweep:\n  product:\n    robots: [30, 3.5]\n", 3, ["sweep.product.robots", "3.5", "integer"]),
    ("sweep:\n  produkt:\n    robots: [30]\n", 2, ["sweep.produkt", "unknown", "product"]),
    ("sweep:\n  product: {robots: [30]}\n  target: 2\n  within: 1 d\n", 3, ["sweep.target", "fraction"]),
])
def test_sweep_block_errors_name_the_file_line_and_key(tmp_path, capsys, block, line, words):
    p = _coarse(tmp_path, "\n" + block)
    base_lines = len(builtin_scenarios()["biscay-quick"].read_text().splitlines())
    rc = main(["sweep", str(p), "--out", str(tmp_path / "o"), "--workers", "0"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert f"{p}:{base_lines + 1 + line}:" in err, err
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------- figures and the answer
def test_figures_read_what_the_summary_has_and_compute_time_to_95_from_the_curve():
    # a summary before the other engineer's keys: time_to_95 from the curve, the rest NaN
    s = {"times_s": [0, 600, 1200, 1800], "secure_area_km2": [0, 50, 96, 99], "world_area_km2": 100.0,
         "secured_fraction_final": 0.99, "elapsed_s": 3.0}
    f = case_figures(s, target=0.5)
    assert f["time_to_95_percent_s"] == 1200 and f["time_to_50_percent_s"] == 600
    assert f["secured_fraction_final"] == 0.99 and f["elapsed_s"] == 3.0
    assert math.isnan(f["sweep_efficiency"]) and math.isnan(f["robots_on_land_fraction"])
    # a summary that gives the key wins; "never reached" (None) stays NaN
    assert case_figures({**s, "time_to_95_percent_s": 1000.0})["time_to_95_percent_s"] == 1000.0
    assert math.isnan(case_figures({**s, "time_to_95_percent_s": None})["time_to_95_percent_s"])
    assert math.isnan(case_figures({**s, "secure_area_km2": [0, 1, 2, 3]})["time_to_95_percent_s"])
    assert set(FIGURES) <= set(case_figures(None))


def test_smallest_fleet_meeting_the_target_per_range(tmp_path):
    study = load_study("biscay-quick", ["robots=40:60:10", "range_m=4000,8000"], target=0.95, within="2d")
    day = 86400.0
    t = {(40, 4000): 3 * day, (50, 4000): 2.5 * day, (60, 4000): 2.1 * day,
         (40, 8000): math.nan, (50, 8000): 1.9 * day, (60, 8000): 1.5 * day}
    rows = [{"robots": r, "range_m": d, "time_to_95_percent_s": v, "error": None} for (r, d), v in t.items()]
    rows[3]["error"] = "InputError: too few robots"
    ans = {a["group"]["range_m"]: (a["smallest"], a["time_s"]) for a in smallest_meeting(study, rows)}
    assert ans == {4000: (None, None), 8000: (50, 1.9 * day)}
    # a failing smaller fleet does not count, but a working one after it does
    rows[4]["time_to_95_percent_s"] = 2.0 * day + 1
    ans = {a["group"]["range_m"]: a["smallest"] for a in smallest_meeting(study, rows)}
    assert ans == {4000: None, 8000: 60}


# ---------------------------------------------------------------- on a LocalCluster
@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    """The coarse study, its cases, and each case run one by one in this process."""
    folder = tmp_path_factory.mktemp("coarse")
    study = load_study(_coarse(folder))
    cases = plan_cases(study)
    serial = {c.id: run_case(c.scenario) for c in cases}
    return study, cases, serial


@pytest.fixture(scope="module")
def cluster():
    from distributed import Client

    from securezone.mission.sweep import local_cluster

    with local_cluster(2) as lc:  # the sweep's own local cluster
        with Client(lc) as client:
            yield client


def _worker_numba():
    """A parallel kernel run, then a new one compiled, as a case on a worker does (cached
    kernels first, then whatever the cache lacks); the numba threads it ran on."""
    import numba

    from securezone.mission import sweep

    def make():
        @numba.njit(parallel=True, cache=False)
        def total(a):
            s = 0.0
            for i in numba.prange(a.shape[0]):
                s += a[i]
            return s

        return total

    sweep.use_case_threads()  # as run_case_on_worker does
    first = make()(np.ones(1000))
    second = make()(np.ones(1000))  # compiled after the threads were launched
    numba.config.reload_config()  # what each compile does: raises if the environment moved
    return first + second, numba.get_num_threads()


def test_local_workers_compile_after_their_threads_started(cluster, monkeypatch):
    """On the sweep's own workers a kernel compiled after the threads have run (cold
    caches) compiles, and the case runs on one numba thread; the process that started the
    cluster keeps its environment. (``NUMBA_NUM_THREADS`` set in the worker's environment
    after numba had started its threads made such a compile fail, every case of a sweep
    on cold caches.)"""
    from securezone.mission.sweep import local_cluster

    for _ in range(2):
        assert cluster.submit(_worker_numba, pure=False).result() == (2000.0, 1)
    # (the fixture's cluster started before this test: a variable it leaked would be there)
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    before = dict(os.environ)
    with local_cluster(1):
        pass
    assert dict(os.environ) == before


def _same_as_serial(out: Path, cases, serial) -> None:
    """Each case's record and summary against the same case run alone (not the sweep's code)."""
    import pyarrow.parquet as pq

    table = {r["case_id"]: r for r in pq.read_table(out / "sweep.parquet").to_pylist()}
    assert set(table) == {c.id for c in cases}
    for c in cases:
        ref = serial[c.id]
        row = table[c.id]
        assert row["robots"] == c.values["robots"] and row["range_m"] == c.values["range_m"]
        if ref["error"] is not None:
            assert row["error"] == ref["error"] and row["secured_fraction_final"] is None
            continue
        assert row["error"] is None
        got = json.loads((out / "cases" / c.id / "summary.json").read_text())
        for key in ("times_s", "secure_area_km2", "secure_area_outer_km2", "robots_on_land_fraction",
                    "sweep_efficiency", "secured_fraction_final"):
            assert got[key] == ref["summary"][key], key  # bit for bit
        assert row["secured_fraction_final"] == ref["summary"]["secured_fraction_final"]
        frac = np.array(ref["summary"]["secure_area_km2"]) / ref["summary"]["world_area_km2"]
        k = np.flatnonzero(frac >= 0.1)
        assert row["time_to_10_percent_s"] == ref["summary"]["times_s"][k[0]]


def test_sweep_on_two_workers_equals_the_cases_run_one_by_one(coarse, cluster, tmp_path):
    study, cases, serial = coarse
    assert sum(r["error"] is not None for r in serial.values()) == 1  # 24 robots at 20 km
    out = tmp_path / "sweep"
    res = run_sweep(study, out, client=cluster)
    assert sorted(res.ran) == sorted(c.id for c in cases) and res.skipped == []
    _same_as_serial(out, cases, serial)
    pids = {json.loads((out / "cases" / c.id / "case.json").read_text())["pid"] for c in cases}
    assert os.getpid() not in pids and len(pids) == 2  # run by both workers, not here
    with open(out / "sweep.csv") as f:
        header = f.readline().strip().split(",")
    assert header[:3] == ["case_id", "robots", "range_m"] and set(FIGURES) <= set(header)
    assert (out / "sweep.png").stat().st_size > 10_000
    meta = json.loads((out / "sweep.json").read_text())
    ans = {a["group"]["range_m"]: a["smallest"] for a in meta["answer"]}
    assert ans == {20000: 32, 24000: 24}  # the failing 24-robot case cannot be the answer
    # a rerun does nothing and rewrites nothing of the cases
    stamps = {p: p.stat().st_mtime_ns for p in (out / "cases").rglob("*.json")}
    again = run_sweep(study, out, client=cluster)
    assert again.ran == [] and sorted(again.skipped) == sorted(c.id for c in cases)
    assert {p: p.stat().st_mtime_ns for p in (out / "cases").rglob("*.json")} == stamps


def test_scheduler_address(coarse, cluster, tmp_path, capsys):
    """`--scheduler ADDRESS` runs the cases on that cluster's workers, not here."""
    study, cases, serial = coarse
    out = tmp_path / "remote"
    addr = cluster.scheduler_info()["address"]
    rc = main(["sweep", str(_coarse(tmp_path)), "--scheduler", addr, "--out", str(out), "--no-progress"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert f"on {addr}" in cap.err
    _same_as_serial(out, cases, serial)
    worker_pids = set(cluster.run(os.getpid).values())
    pids = {json.loads(p.read_text())["pid"] for p in (out / "cases").glob("*/case.json")}
    assert pids <= worker_pids and os.getpid() not in pids


def _executing(dask_worker) -> list[str]:
    return [str(ts.key) for ts in dask_worker.state.executing]


def test_a_worker_killed_in_the_middle_of_a_case(coarse, cluster, tmp_path):
    """SIGKILL the worker that is running a case: Dask reruns it on a new worker and the
    sweep completes with the same results."""
    study, cases, serial = coarse
    out = tmp_path / "sweep"
    box: dict = {}
    th = threading.Thread(target=lambda: box.setdefault("res", run_sweep(study, out, client=cluster)))
    th.start()
    killed = None
    seen: dict[str, float] = {}  # when each running case was first seen running
    deadline = time.monotonic() + 60
    while killed is None and time.monotonic() < deadline and th.is_alive():
        now = time.monotonic()
        busy = {w: keys for w, keys in cluster.run(_executing).items() if keys}
        for keys in busy.values():
            for k in keys:
                seen.setdefault(k, now)
        # a case is finished and another one has been running a while (killed just as
        # it ends, its result may already be on its way: then nothing is rerun)
        ripe = [(w, k) for w, keys in busy.items() for k in keys if now - seen[k] >= 0.3]
        if ripe and (out / "cases").is_dir():
            w, key = ripe[0]
            pid = cluster.run(os.getpid, workers=[w])[w]
            os.kill(pid, signal.SIGKILL)
            killed = (pid, key)
        time.sleep(0.05)
    th.join(timeout=120)
    assert killed is not None, "no case was running to kill"
    res = box["res"]
    assert sorted(res.ran) == sorted(c.id for c in cases)
    _same_as_serial(out, cases, serial)
    cid = killed[1].removeprefix("securezone-case-")
    rec = json.loads((out / "cases" / cid / "case.json").read_text())
    assert rec["pid"] != killed[0]  # finished by another process
    cluster.wait_for_workers(2, timeout=30)


def test_a_stopped_sweep_resumes_without_redoing_finished_cases(coarse, tmp_path):
    """Kill the whole `securezone sweep` (client and its local cluster) after the first
    finished case; the rerun computes only the cases that have no record."""
    study, cases, serial = coarse
    out = tmp_path / "sweep"
    scen = _coarse(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2] / "src")}
    proc = subprocess.Popen([sys.executable, "-m", "securezone.cli", "sweep", str(scen), "--out", str(out),
                             "--workers", "1", "--no-progress"], env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if list((out / "cases").glob("*/case.json")):
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep ended before it could be stopped"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = {p.parent.name: p.stat().st_mtime_ns for p in (out / "cases").glob("*/case.json")}
    assert 1 <= len(done) < len(cases)
    assert not (out / "sweep.parquet").exists()
    res = run_sweep(study, out, workers=0)
    assert sorted(res.skipped) == sorted(done)
    assert sorted(res.ran) == sorted({c.id for c in cases} - set(done))
    assert {cid: (out / "cases" / cid / "case.json").stat().st_mtime_ns for cid in done} == done
    _same_as_serial(out, cases, serial)


def test_the_command_prints_the_answer(coarse, tmp_path, capsys):
    """`securezone sweep` end to end, one by one in this process (--workers 0)."""
    study, cases, serial = coarse
    p = _coarse(tmp_path, "")
    out = tmp_path / "cli"
    rc = main(["sweep", str(p), "--vary", "robots=32", "--vary", "range_m=20000,24000", "--target", "0.1",
               "--within", "6h", "--workers", "0", "--out", str(out), "--no-progress"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert "2 cases: 2 run, 0 already done, 0 failed" in cap.out
    assert "range_m=20000: robots=32" in cap.out and "range_m=24000: robots=32" in cap.out
    import pyarrow.parquet as pq

    t = pq.read_table(out / "sweep.parquet")
    assert t.schema.field("time_to_95_percent_s").type == pa.float64()  # never reached: nulls, not text
    assert t.column("time_to_95_percent_s").null_count == 2
    ids = {c.id: c for c in cases}
    for r in t.to_pylist():  # the same missions as the module's cases, by their hash
        assert ids[r["case_id"]].values == {"robots": r["robots"], "range_m": r["range_m"]}
        assert r["secured_fraction_final"] == serial[r["case_id"]]["summary"]["secured_fraction_final"]


def test_case_id_is_the_resolved_scenarios(coarse):
    study, cases, _ = coarse
    c = cases[0]
    assert case_id(c.scenario) == c.id
    assert case_id(c.scenario.model_copy(update={"description": "other words"})) == c.id
    assert case_id(c.scenario.model_copy(update={"dt_s": 900.0})) != c.id
    assert isinstance(study, Study)


def test_case_outputs_are_light_and_failed_cases_can_be_retried(tmp_path):
    p = _coarse(tmp_path, "")
    out = tmp_path / "o"
    study = load_study(p, ["robots=24", "range_m=20000,24000"])
    res = run_sweep(study, out, workers=0, case_outputs=True, picture=False)
    failed = [r["case_id"] for r in res.rows if r["error"]]
    good = [r["case_id"] for r in res.rows if not r["error"]]
    assert len(failed) == 1 and len(good) == 1 and "at least" in res.rows[0]["error"]
    mission = out / "cases" / good[0] / "mission"
    for name in ("summary.json", "map.png", "run.json", "run.npz"):
        assert (mission / name).is_file(), name
    assert not [q for q in mission.iterdir() if q.suffix in (".gif", ".mp4")]  # never an animation
    again = run_sweep(study, out, workers=0, picture=False)
    assert again.ran == [] and sorted(again.skipped) == sorted(failed + good)
    retried = run_sweep(study, out, workers=0, retry_failed=True, picture=False)
    assert retried.ran == failed and retried.skipped == good
