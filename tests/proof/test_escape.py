"""Witness paths (issue 5): the escape problem, checked in exact geometry.

- every witness passes :func:`check_witness`, re-run here on the returned paths;
- no point of the reported secure zone gets a witness;
- witnesses exist for >= 95% of the sampled points of X outside the 2-cell band along
  the secure zone's boundary (the numbers are printed);
- against the vector-geometry oracle of the observer's tests: every point well inside
  the true X has a witness, so what is left without one is the observer's pessimism;
- ``securezone escape`` (one target, ``--map``), smoothed runs, an open boundary and a
  geographic (lon/lat) run.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely
from typer.testing import CliRunner

from oracles import escape_cases as ec
from securezone.cli import app
from securezone.proof.check import check_witness
from securezone.proof.classify import classify_targets, sample_targets, witness_fraction
from securezone.proof.problem import EscapeProblem
from securezone.proof.run import PossibleSets, Run
from securezone.proof.search import check_path, find_witnesses

CASES = {
    "line": lambda: ec.line_case(),
    "barrier": lambda: ec.barrier_case(c=0.4),
    "ring": lambda: ec.ring_case(),
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("escape")
    return {name: ec.observe_case(make(), base / name) for name, make in CASES.items()}


# --- the checker --------------------------------------------------------------------
def test_checker_rules():
    world = shapely.box(0, 0, 100, 100).difference(shapely.box(40, 40, 60, 60))
    pos = [np.array([[90.0, 90.0]]), np.zeros((0, 2)), np.array([[10.0, 90.0], [90.0, 10.0]])]
    t = [0.0, 1.0, 2.0]
    assert check_witness([[5, 5], [7, 5], [9, 5]], t, world, pos, 5.0, 2.0) == []
    assert check_witness([[5, 5], [7, 5], [9, 5]], t, world, pos, 5.0, 2.0, target=(9, 5)) == []
    # too fast
    assert any("exceeds" in p for p in check_witness([[5, 5], [8, 5], [9, 5]], t, world, pos, 5, 2))
    # a segment across the hole (both ends in O)
    probs = check_witness([[30, 50], [70, 50]], [0, 1], world, pos[:2], 5, 100)
    assert any("leaves" in p for p in probs)
    # seen: within d (closed disk) of a robot at its time
    assert any("detection" in p for p in check_witness([[5, 5], [7, 5], [86, 10]], t, world, pos, 5, 100))
    assert any("detection" in p for p in check_witness([[85, 90]], [0], world, pos[:1], 5, 1))
    assert check_witness([[84.9, 90]], [0], world, pos[:1], 5, 1) == []
    # wrong end point, wrong lengths
    assert check_witness([[5, 5], [6, 5]], [0, 1], world, pos[:2], 5, 2, target=(6, 6))
    assert check_witness([[5, 5], [6, 5]], [0, 1, 2], world, pos, 5, 2)


# --- witnesses on the scenarios -----------------------------------------------------
@pytest.mark.parametrize("name", list(CASES))
def test_witnesses_checked_and_tight(runs, name):
    run = Run.load(runs[name])
    prob = EscapeProblem.from_run(run)
    K = len(run.times)
    rng = np.random.default_rng(3)
    for k in (K // 2, K - 1):
        pm = run.possible_mask(k)
        wf = witness_fraction(prob, pm, k, 600, rng)
        cl = wf.pop("classified")
        print(f"{name} k={k}: witness fraction {wf['outside_band']:.4f} outside the 2-cell band "
              f"({wf['samples_outside_band']} points), {wf['all']:.4f} of all {wf['samples']}")
        assert wf["check_failures"] == 0
        assert wf["outside_band"] >= 0.95
        found = [(i, w) for i, w in enumerate(cl.witnesses) if w is not None]
        assert found
        for i, w in found:
            assert len(w.points) == k + 1 and w.start_index == 0
            assert np.array_equal(w.times, run.times[: k + 1])
            probs = check_witness(w.points, w.times, run.world.geometry,
                                  [run.positions_at(j) for j in range(k + 1)], run.detection_range,
                                  run.intruder_speed, target=cl.targets[i])
            assert probs == [], probs


@pytest.mark.parametrize("name", list(CASES))
def test_secure_points_get_no_witness(runs, name):
    run = Run.load(runs[name])
    prob = EscapeProblem.from_run(run)
    K = len(run.times)
    rng = np.random.default_rng(5)
    queries = {}
    for k in (0, K // 3, K - 1):
        sec = prob.raster.outer & ~run.possible_mask(k)
        queries[k] = sample_targets(prob.raster, sec, 150, rng, prob.geometry)
    res = find_witnesses(prob, queries)
    for k, lst in res.witnesses.items():
        assert len(queries[k]) > 0
        assert all(w is None for w in lst), f"a witness into the secure zone at k={k}"


def test_search_is_complete_against_oracle(tmp_path):
    """Behind a barrier a little faster than vbar, every point without a witness is
    either outside the true X (the observer's pessimism) or within a cell of its
    boundary (the raster search's own resolution): the search misses nothing deep."""
    from oracles import observer as orc

    case = ec.barrier_case(c=1.0)
    run = Run.load(ec.observe_case(case, tmp_path))
    prob = EscapeProblem.from_run(run)
    k = len(run.times) - 1
    o = orc.Oracle(prob.geometry, prob.d, prob.vbar, mode="outer")  # X inside the true X
    o.start(prob.times[0], prob.positions[0])
    for j in range(1, k + 1):
        o.update(prob.times[j], prob.positions[j])
    pm = run.possible_mask(k)
    tg = sample_targets(prob.raster, pm, 800, np.random.default_rng(0), prob.geometry)
    res = find_witnesses(prob, {k: tg})
    has = np.array([w is not None for w in res[k]])
    deep = shapely.contains_xy(o.X.buffer(-prob.grid.h), tg[:, 0], tg[:, 1])
    truly_x = shapely.contains_xy(o.X, tg[:, 0], tg[:, 1])
    print(f"barrier c=1: witnesses for {has.mean():.3f} of X (raster); {has[deep].mean():.4f} of the "
          f"points 1 cell inside the oracle's X; of the {int((~has).sum())} points without a "
          f"witness, {int((~truly_x[~has]).sum())} are outside the oracle's X and "
          f"{int((truly_x & ~deep & ~has).sum())} within a cell of its boundary")
    assert has.mean() >= 0.9
    assert has[deep].mean() >= 0.99
    assert np.mean((~truly_x | ~deep)[~has]) >= 0.95


def test_possible_sets_recomputed_when_not_stored(runs):
    run = Run.load(runs["line"])
    stored = PossibleSets(run)
    run.possible = None  # what a very large run keeps
    again = PossibleSets(run)
    for k in (0, len(run.times) // 2, len(run.times) - 1):
        assert np.array_equal(stored.mask(k), again.mask(k))


# --- smoothed runs and the open boundary -------------------------------------------
def test_complete_witnesses_smoothed_open_boundary(tmp_path):
    case = ec.barrier_case(c=0.4)
    run = Run.load(ec.smoothed_case_run(case, tmp_path, open_boundary=True))
    prob = EscapeProblem.from_run(run)
    assert prob.mouth is not None
    sets = PossibleSets(run, prob.raster)
    assert sets.smoothed
    K = len(run.times)
    k = K // 2
    pm = sets.mask(k)
    tg = sample_targets(prob.raster, pm, 400, np.random.default_rng(1), prob.geometry)
    sec = sample_targets(prob.raster, prob.raster.outer & ~pm, 100, np.random.default_rng(2),
                         prob.geometry)
    res = find_witnesses(prob, {k: np.vstack([tg, sec])}, complete=True)
    assert res.check_failures == 0
    cl = classify_targets(prob, k, np.vstack([tg, sec]), pm, res[k])
    has = cl.status == "witness"
    far = ~cl.in_band_zone
    far[len(tg):] = False
    print(f"smoothed barrier k={k}: complete witnesses for {has[far].mean():.4f} outside the band")
    assert has[far].mean() >= 0.95
    assert not has[len(tg):].any()
    for w in res[k]:
        if w is None:
            continue
        # a complete witness passes through the target and goes on to the end (or the mouth)
        assert w.start_index + len(w.points) - 1 <= K - 1
        assert check_path(prob, w) == []
        if w.entry == "initial":
            assert w.start_index == 0


def test_witness_entering_through_the_mouth():
    """With an open boundary an intruder may appear at the mouth at any sample."""
    world = shapely.box(0, 0, 400, 100)
    mouth = shapely.LineString([(0, 0), (0, 100)])
    from securezone.world.grid import Grid, rasterize

    grid = Grid.covering(world.bounds, 10.0)
    K = 30
    # a wall of robots sweeps the whole box from the mouth: nothing survives from t0
    ys = np.arange(5.0, 100.0, 10.0)
    pos = [np.column_stack([np.full(len(ys), 5.0 + 14.0 * k), ys]) for k in range(K)]
    prob = EscapeProblem(grid=grid, geometry=world, raster=rasterize(grid, world),
                         times=np.arange(K, dtype=float), positions=pos, d=12.0, vbar=10.0,
                         mouth=mouth)
    target = np.array([[60.0, 50.0]])
    res = find_witnesses(prob, {K - 1: target})
    w = res[K - 1][0]
    assert w is not None and w.entry == "mouth" and w.start_index > 0
    assert check_path(prob, w, target=target[0]) == []
    closed = EscapeProblem(grid=grid, geometry=world, raster=prob.raster, times=prob.times,
                           positions=pos, d=12.0, vbar=10.0)
    assert find_witnesses(closed, {K - 1: target})[K - 1][0] is None


# --- the command --------------------------------------------------------------------
def _feature_path(feat: dict, run) -> np.ndarray:
    coords = np.asarray(feat["geometry"]["coordinates"], float).reshape(-1, 2)
    x, y = run.world.frame.to_metric(coords[:, 0], coords[:, 1])
    return np.column_stack([x, y])


def test_escape_cli_found_secure_and_map(runs, tmp_path):
    run_dir = runs["line"]
    run = Run.load(run_dir)
    k = 40
    prob = EscapeProblem.from_run(run)
    pm = run.possible_mask(k)
    rng = np.random.default_rng(0)
    far = ~(ndi_dilate(prob.raster.outer & ~pm, 3)) & pm
    p = sample_targets(prob.raster, far, 1, rng, prob.geometry)[0]
    out = tmp_path / "e.geojson"
    cli = CliRunner()
    r = cli.invoke(app, ["escape", str(run_dir), "--to", f"{float(p[0])!r},{float(p[1])!r}", "--at",
                         f"{run.times[k]:g}", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "witness found" in r.output
    feat = json.loads(out.read_text())
    assert feat["type"] == "Feature" and feat["geometry"]["type"] == "LineString"
    assert feat["properties"]["times"] == [float(t) for t in run.times[: k + 1]]
    path = _feature_path(feat, run)
    assert len(path) == k + 1
    assert check_witness(path, run.times[: k + 1], run.world.geometry,
                         [run.positions_at(j) for j in range(k + 1)], run.detection_range,
                         run.intruder_speed, target=p) == []
    # a secure point: exit 3, a Feature without geometry, and the default file name
    sec = sample_targets(prob.raster, prob.raster.outer & ~pm, 1, rng, prob.geometry)[0]
    r = cli.invoke(app, ["escape", str(run_dir), "--to", f"{float(sec[0])!r},{float(sec[1])!r}", "--at",
                         f"{run.times[k]:g}"])
    assert r.exit_code == 3, r.output
    feat = json.loads((run_dir / "escape.geojson").read_text())
    assert feat["geometry"] is None and feat["properties"]["status"] == "secure"
    # not a sample time, bad point: one-line input errors (exit 2 through main)
    from securezone.cli import main

    assert main(["escape", str(run_dir), "--to", "1,2", "--at", "0.5"]) == 2
    assert main(["escape", str(run_dir), "--to", "1;2"]) == 2
    # the map
    r = cli.invoke(app, ["escape", str(run_dir), "--map", "--samples", "150"])
    assert r.exit_code == 0, r.output
    assert (run_dir / "escape_map.png").stat().st_size > 10_000
    summary = json.loads((run_dir / "escape_map.json").read_text())
    assert summary["witness_in_secure"] == 0 and summary["check_failures"] == 0
    assert summary["counts"]["witness"] > 0


def ndi_dilate(mask: np.ndarray, cells: int) -> np.ndarray:
    from scipy import ndimage

    return ndimage.binary_dilation(mask, structure=np.ones((2 * cells + 1,) * 2, bool))


def test_escape_geographic_run(tmp_path):
    """lon/lat in and out: the path written in lon/lat converts back to a witness."""
    from securezone.commands.observe import observe_tracks

    K = 40
    lon = np.linspace(0.01, 0.09, K)
    rows = ["t,robot,lon,lat"] + [f"{60.0 * k:.1f},a,{lon[k]:.6f},45.025" for k in range(K)]
    tracks = tmp_path / "tracks.csv"
    tracks.write_text("\n".join(rows) + "\n")
    out = tmp_path / "run"
    observe_tracks(tracks, range_m=600.0, intruder_speed=2.0, out=out, bbox="0,45,0.1,45.05",
                   cell=100.0, progress=False, png=False)
    run = Run.load(out)
    assert run.world.frame.geographic
    r = CliRunner().invoke(app, ["escape", str(out), "--to", "0.02,45.03"])
    assert r.exit_code == 0, r.output
    feat = json.loads((out / "escape.geojson").read_text())
    coords = np.asarray(feat["geometry"]["coordinates"])
    assert np.all((coords[:, 0] > -0.01) & (coords[:, 0] < 0.11) & (coords[:, 1] > 44.99))
    # the metric path (what was checked) ends at the target's metric image
    tx, ty = run.world.frame.to_metric(np.array([0.02]), np.array([45.03]))
    prob = EscapeProblem.from_run(run)
    res = find_witnesses(prob, {K - 1: np.array([[float(tx[0]), float(ty[0])]])})
    assert res[K - 1][0] is not None
    assert np.allclose(_feature_path(feat, run), res[K - 1][0].points, atol=1e-3)
