"""The smoother of section 4.2 against an exact vector-geometry oracle.

The oracle is the paper's recursion on shapely polygons, written here and sharing nothing
with the code under test (cells are turned into polygons by this module too)::

    forward:  X_0 = O \\ U_0,          X_k = (O ∩ (X_{k-1} ⊕ D(0, vbar dt))) \\ U_k
    backward: Y_{K-1} = O \\ U_{K-1},  Y_k = (O ∩ (Y_{k+1} ⊕ D(0, vbar dt))) \\ U_k
    smoothed possible set: X_k ∩ Y_k;  complete secure zone: O \\ (X_k ∩ Y_k)

with ``U_k`` the union of the detection disks at ``t_k``. The raster's complete secure zone
(causal ∪ anticausal) must contain its causal one and lie inside the oracle's complete
secure zone, up to 0.1% of its area (arcs are polygonized with 32 segments a quarter).
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from securezone.observer import ObserverSettings
from securezone.observer.pipeline import run_smoother, unpack
from securezone.world.grid import Grid, rasterize

QUAD = 32


def _disks(points, d):
    return shapely.union_all(shapely.buffer(shapely.points(np.asarray(points)), d, quad_segs=QUAD))


def _oracle_pass(world, times, positions, d, vbar):
    X = [None] * len(times)
    X[0] = world.difference(_disks(positions[0], d))
    for k in range(1, len(times)):
        grown = shapely.buffer(X[k - 1], vbar * abs(times[k] - times[k - 1]), quad_segs=QUAD)
        X[k] = world.intersection(grown).difference(_disks(positions[k], d))
    return X


def _cells(grid: Grid, mask: np.ndarray):
    ii, jj = np.nonzero(mask)
    h = grid.h
    boxes = shapely.box(grid.x0 + jj * h, grid.y0 + ii * h, grid.x0 + (jj + 1) * h, grid.y0 + (ii + 1) * h)
    return shapely.union_all(boxes)


def _case():
    """A 60 x 40 m sea with an island; a closed chain of five robots 8 m apart (d = 6 m) sweeps
    it left to right at 1.2 m/s for 40 s; the east end is never swept."""
    world = shapely.box(0, 0, 60, 40).difference(shapely.box(25, 15, 32, 22))
    times = np.arange(41, dtype=float)
    ys = np.array([4.0, 12.0, 20.0, 28.0, 36.0])
    positions = [np.column_stack([np.full(5, 2.0 + 1.2 * t), ys]) for t in times]
    return world, times, positions, 6.0, 0.4


@pytest.fixture(scope="module")
def smoothed():
    world, times, positions, d, vbar = _case()
    grid = Grid.covering(world.bounds, 0.5)
    wr = rasterize(grid, world)
    res = run_smoother(wr, ObserverSettings(detection_range=d, intruder_speed=vbar), times, positions)
    X = _oracle_pass(world, times, positions, d, vbar)
    Yr = _oracle_pass(world, times[::-1], positions[::-1], d, vbar)
    Y = Yr[::-1]
    return world, grid, wr, res, X, Y


@pytest.mark.parametrize("k", [0, 10, 20, 30, 40])
def test_smoothed_contains_causal_and_lies_in_the_oracle(smoothed, k):
    world, grid, wr, res, X, Y = smoothed
    nx = grid.nx
    pf = unpack(res.forward.possible[k], nx)
    pb = unpack(res.backward.possible[k], nx)
    causal = wr.outer & ~pf
    complete = wr.outer & ~(pf & pb)
    # the smoother only adds: causal ⊆ complete, in cells and in area
    assert not (causal & ~complete).any()
    assert res.smoothed_area[k] >= res.forward.secure_area[k] - 1e-9
    # complete ⊆ O \ (X ∩ Y) of the oracle, up to 0.1%
    oracle_possible = X[k].intersection(Y[k])
    oracle_secure = world.difference(oracle_possible)
    raster_secure = _cells(grid, complete).intersection(world)
    violation = raster_secure.intersection(oracle_possible).area
    assert violation <= 1e-3 * oracle_secure.area + 1e-9, (violation, oracle_secure.area)
    # the pass areas reported are the ones of these masks
    assert res.smoothed_area[k] == pytest.approx(wr.area_of(complete), rel=1e-9)
    # not vacuous: the raster proves most of what the oracle proves
    assert raster_secure.area >= 0.8 * oracle_secure.area


def test_the_anticausal_part_is_real(smoothed):
    """Mid-sweep, the water ahead of the chain will be swept: the backward pass proves it."""
    world, grid, wr, res, X, Y = smoothed
    k = 15
    assert res.smoothed_area[k] > res.forward.secure_area[k] + 0.2 * world.area
    oracle_causal = world.difference(X[k]).area
    oracle_complete = world.difference(X[k].intersection(Y[k])).area
    assert oracle_complete > oracle_causal + 0.2 * world.area
    # at the last sample the backward pass knows nothing more than its start (the disks)
    assert res.smoothed_area[-1] == pytest.approx(res.forward.secure_area[-1], rel=0.05)


def test_backward_pass_alone_lies_in_the_backward_oracle(smoothed):
    world, grid, wr, res, X, Y = smoothed
    for k in (5, 25):
        anticausal = wr.outer & ~unpack(res.backward.possible[k], grid.nx)
        raster = _cells(grid, anticausal).intersection(world)
        assert raster.intersection(Y[k]).area <= 1e-3 * world.difference(Y[k]).area + 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_sea_area_of_a_packed_plane(seed):
    """``SeaArea.of_packed``: the sea fractions of the set cells, summed without unpacking
    (whole cells counted, coastal cells one by one), as the unpacked mask sums them."""
    from securezone.observer.pipeline import SeaArea

    rng = np.random.default_rng(seed)
    ny, nx = (int(v) for v in rng.integers(1, 90, 2))
    frac = np.where(rng.random((ny, nx)) < 0.7, 1.0, rng.random((ny, nx)))
    frac[rng.random((ny, nx)) < 0.1] = 0.0
    mask = rng.random((ny, nx)) < rng.uniform(0.05, 0.95)
    got = SeaArea(frac).of_packed(np.packbits(mask, axis=-1))
    assert got == pytest.approx(frac[mask].sum(), rel=1e-12, abs=1e-9)


def _same_pass(a, b):
    assert np.array_equal(a.secure_area, b.secure_area)
    assert np.array_equal(a.secure_area_outer, b.secure_area_outer)
    assert len(a.possible) == len(b.possible)
    for k in range(len(a.possible)):
        assert np.array_equal(a.possible[k], b.possible[k]), k
    assert np.array_equal(a.inner, b.inner) and np.array_equal(a.outer, b.outer)
    assert sorted(a.kept) == sorted(b.kept)
    for k in a.kept:
        assert all(np.array_equal(x, y) for x, y in zip(a.kept[k], b.kept[k], strict=True))


def test_backward_pass_in_its_own_process_is_the_same(smoothed):
    """``concurrent=True``: the backward pass runs in a process of its own while the forward
    pass runs here; both passes, their kept masks and the smoothed areas are the same to
    the bit, and the child's progress reaches the caller, every backward sample once."""
    world, times, positions, d, vbar = _case()
    _, grid, wr, res, X, Y = smoothed
    seen = []
    got = run_smoother(wr, ObserverSettings(detection_range=d, intruder_speed=vbar), times,
                       positions, keep=[3, 20], concurrent=True,
                       progress=lambda stage, k, t, f: seen.append((stage, k)))
    ref = run_smoother(wr, ObserverSettings(detection_range=d, intruder_speed=vbar), times,
                       positions, keep=[3, 20], concurrent=False)
    _same_pass(got.forward, ref.forward)
    _same_pass(got.backward, ref.backward)
    assert np.array_equal(got.smoothed_area, ref.smoothed_area)
    assert np.array_equal(got.smoothed_last, ref.smoothed_last)
    K = len(times)
    assert sorted(k for s, k in seen if s == "backward") == list(range(K))
    assert sorted(k for s, k in seen if s == "forward") == list(range(K))


def test_an_error_in_the_backward_process_reaches_the_caller():
    """The child's exception is raised here, its type and message kept, the child's
    traceback in a note; the child is gone afterwards."""
    from securezone.errors import InputError
    from securezone.observer.pipeline import BackwardProcess, run_pass

    world, times, positions, d, vbar = _case()
    wr = rasterize(Grid.covering(world.bounds, 2.0), world)
    bad = list(positions)
    bad[-1] = np.full((5, 2), np.nan)  # the first sample the backward pass reads
    s = ObserverSettings(detection_range=d, intruder_speed=vbar)
    job = BackwardProcess(wr, s, times, bad)
    try:
        with pytest.raises(InputError) as caught:
            job.result()
    finally:
        job.close()
    with pytest.raises(InputError) as direct:
        run_pass(wr, s, times, bad, reverse=True)
    assert str(caught.value) == str(direct.value)
    assert any("backward pass's process" in n for n in caught.value.__notes__)
    assert job._proc.poll() is not None


def test_concurrent_passes_choice(monkeypatch):
    """Auto: only for passes large enough to pay for a process, with two cores, and not
    in a daemonic process (a Dask worker's, whose sweep already fills the cores)."""
    import multiprocessing as mp

    from securezone.observer import pipeline as P

    world, *_ = _case()
    wr = rasterize(Grid.covering(world.bounds, 0.5), world)
    cells = wr.grid.ny * wr.grid.nx
    monkeypatch.setattr(P, "_cores", lambda: 2)
    assert not P.concurrent_passes(wr, 10)
    assert P.concurrent_passes(wr, int(P.CONCURRENT_MIN_WORK / cells) + 1)
    assert P.concurrent_passes(wr, 10, True) and not P.concurrent_passes(wr, 10**9, False)
    monkeypatch.setattr(P, "_cores", lambda: 1)
    assert not P.concurrent_passes(wr, 10**9)
    monkeypatch.setattr(P, "_cores", lambda: 2)
    monkeypatch.setattr(mp.current_process(), "_config", {**mp.current_process()._config,
                                                          "daemon": True})
    assert not P.concurrent_passes(wr, 10**9)
    assert P.concurrent_passes(wr, 10, True)


def test_an_unguarded_script_runs_once(tmp_path):
    """A user's script without a ``__main__`` guard, calling the smoother with the backward
    pass in its own process: the script runs once (the child does not import it again),
    and the result is the in-process one."""
    import subprocess
    import sys

    script = tmp_path / "mission.py"
    count = tmp_path / "count.txt"
    script.write_text(f"""
import numpy as np, shapely
from securezone.observer import ObserverSettings
from securezone.observer.pipeline import run_smoother
from securezone.world.grid import Grid, rasterize
with open({str(count)!r}, "a") as f:
    f.write("ran\\n")
world = shapely.box(0, 0, 60, 40)
wr = rasterize(Grid.covering(world.bounds, 2.0), world)
times = np.arange(11, dtype=float)
pos = [np.array([[2.0 + 3 * t, 20.0]]) for t in times]
s = ObserverSettings(detection_range=6.0, intruder_speed=0.4)
a = run_smoother(wr, s, times, pos, concurrent=True).smoothed_area
b = run_smoother(wr, s, times, pos, concurrent=False).smoothed_area
print("same" if np.array_equal(a, b) else "differ")
""")
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["same"]
    assert count.read_text().split() == ["ran"]
