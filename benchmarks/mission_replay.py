"""Replay a mission's tracks through the guaranteed observer and the paper's OpenCV loop.

Reads the ``tracks.csv`` of a ``securezone run --out DIR`` (lon/lat, projected with the
scenario's world frame), rebuilds the scenario's world on a grid of ``--cell-m`` cells,
and times, in one process and on the same grid:

(a) the guaranteed observer's two passes (:func:`securezone.observer.pipeline.run_pass`
    forward and backward, possible sets stored), one after the other, and side by side as
    the smoother runs them on two cores (the backward pass in a process of its own,
    :class:`securezone.observer.pipeline.BackwardProcess`);
(b) the paper's bare OpenCV loop (:func:`securezone.observer.baseline.baseline_loop`,
    1 thread) run twice (forward and on reversed time).

It prints the ratio (a) / (b), then a per-kernel breakdown of a step of (a): each
numba kernel of :mod:`securezone.observer.kernels` and the Python helpers of
:mod:`securezone.observer.bound` are wrapped in timers (the wrappers add ~1 us a call).

Examples
--------
    securezone run biscay --out /tmp/r1k --no-occlusion
    python benchmarks/mission_replay.py /tmp/r1k/tracks.csv --cell-m 1000 --no-occlusion
    python benchmarks/mission_replay.py /tmp/r1k/tracks.csv --cell-m 250 --steps 200

``--steps N`` replays the first N samples only (the 250 m full replay takes many minutes
on a 2-core machine); ``--repeat`` repeats (a) and (b) and reports medians.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

# as the command runs: idle OpenMP threads sleep (securezone.cli.main), read when numba's
# first parallel kernel starts its threads
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from securezone.io import read_tracks
from securezone.mission.runner import observer_settings
from securezone.mission.scenario import resolve_scenario
from securezone.observer import bound as B
from securezone.observer import eager as EG
from securezone.observer import kernels as K
from securezone.observer import pipeline
from securezone.observer.baseline import baseline_loop
from securezone.world.grid import Grid, rasterize
from securezone.world.sea import load_world

sys.path.insert(0, str(Path(__file__).parent))
from eager_variants import cell_search  # noqa: E402

# what each timed name belongs to in the docs' table
GROUPS = {
    "retighten_near": "eager pass around robots (retighten_near, _parallel)",
    "retighten_near_parallel": "eager pass around robots (retighten_near, _parallel)",
    "block_gaps": "lazy pass (retighten, block_gaps)",
    "block_gaps_near": "lazy pass (retighten, block_gaps)",
    "seen_raise": "disk raise (seen_raise)",
    "los_raise": "line-of-sight raise (los_raise)",
    "apply_sources": "open-boundary sources",
    "retighten": "lazy pass (retighten, block_gaps)",
    "outer_cut": "outer bound: cut (outer_cut)",
    "outer_sources": "outer bound: cut (outer_sources)",
    "_relax": "outer bound: relaxation (_relax incl. outer_relax)",
    "_tile_gap": "tile gap (_tile_gap)",
    "tile_stats_inner": "bookkeeping (tile_stats_inner/outer)",
    "tile_stats_outer": "bookkeeping (tile_stats_inner/outer)",
    "secure_masks": "masks + packing (secure_masks, packbits, possible_packed)",
    "packbits": "masks + packing (secure_masks, packbits, possible_packed)",
    "possible_packed": "masks + packing (secure_masks, packbits, possible_packed)",
    "__setitem__": "compression of the planes (PackedPlanes.__setitem__)",
    "rebase": "re-basing (rebase)",
}


def load_case(tracks: Path, scenario: str, cell_m: float, occlusion: bool):
    """World raster, observer settings, sample times and positions of a run's tracks."""

    sc = resolve_scenario(scenario)
    world = load_world(sc.world_spec())
    grid = Grid.covering(world.bounds, cell_m)
    wr = rasterize(grid, world.geometry)
    frame = world.frame
    settings = observer_settings(sc, world, grid, occlusion=occlusion)
    tr = read_tracks(tracks)
    x, y = (frame.to_metric(tr.x, tr.y) if tr.geographic else (tr.x, tr.y))
    x, y = np.asarray(x), np.asarray(y)
    times = np.unique(tr.t)
    order = np.lexsort((tr.robot, tr.t))
    k = np.searchsorted(times, tr.t[order])
    starts = np.searchsorted(k, np.arange(len(times) + 1))
    xy = np.column_stack([x[order], y[order]])
    positions = [xy[starts[i] : starts[i + 1]] for i in range(len(times))]
    return wr, settings, times, positions


#: CPU seconds (``time.process_time``, all threads) of the last :func:`guaranteed` and
#: :func:`opencv_twice`: on a shared machine other jobs inflate them far less than wall time
CPU: dict[str, float] = {}


def guaranteed(wr, settings, times, positions) -> tuple[float, float, np.ndarray]:
    """Seconds of the forward and backward passes (possible sets stored, as the smoother)."""
    c0 = time.process_time()
    f = pipeline.run_pass(wr, settings, times, positions, store_possible=True)
    b = pipeline.run_pass(wr, settings, times, positions, reverse=True, store_possible=True)
    CPU["guaranteed"] = time.process_time() - c0
    return f.elapsed_s, b.elapsed_s, f.secure_area


def side_by_side(wr, settings, times, positions) -> float:
    """Wall seconds of ``run_smoother`` with the backward pass in its own process beside
    the forward pass (what it does on two cores or more): the process's start-up and the
    smoother's sample-by-sample intersection included."""
    t0 = time.perf_counter()
    pipeline.run_smoother(wr, settings, times, positions, concurrent=True)
    return time.perf_counter() - t0


def opencv_twice(wr, settings, times, positions) -> float:
    """Seconds of the paper's OpenCV loop, forward then on reversed time."""
    g = wr.grid
    mask = (wr.fraction >= 0.5).astype(np.uint8)
    d = settings.detection_range - settings.position_error
    t0, c0 = time.perf_counter(), time.process_time()
    baseline_loop(mask, positions, times, d, settings.intruder_speed, g.h, g.x0, g.y0)
    rt = -np.asarray(times)[::-1]
    baseline_loop(mask, positions[::-1], rt, d, settings.intruder_speed, g.h, g.x0, g.y0)
    CPU["opencv"] = time.process_time() - c0
    return time.perf_counter() - t0


class Timers:
    """Wrap kernels and helpers with timers (restored by :meth:`restore`)."""

    def __init__(self, clock=time.perf_counter):
        self.clock = clock  # wall clock; time.process_time for CPU seconds on a shared machine
        self.total: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._saved: list[tuple[object, str, object]] = []

    def wrap(self, mod, name: str) -> None:
        fn = getattr(mod, name)
        tot, calls, clock = self.total, self.calls, self.clock

        def timed(*a, **kw):
            t0 = clock()
            try:
                return fn(*a, **kw)
            finally:
                tot[name] += clock() - t0
                calls[name] += 1

        self._saved.append((mod, name, fn))
        setattr(mod, name, timed)

    def restore(self) -> None:
        for mod, name, fn in reversed(self._saved):
            setattr(mod, name, fn)
        self._saved.clear()


def profile(wr, settings, times, positions) -> tuple[dict[str, float], float, int]:
    """Per-group seconds over one forward pass (+ its packing), the pass's seconds, steps."""
    tm = Timers()
    for name in ("retighten_near", "retighten_near_parallel", "block_gaps", "block_gaps_near"):
        tm.wrap(EG, name)
    for name in ("retighten_near", "seen_raise", "apply_sources", "retighten", "outer_cut",
                 "outer_sources", "tile_stats_inner", "tile_stats_outer", "rebase"):
        tm.wrap(K, name)
    for name in ("_tile_gap", "_relax"):
        tm.wrap(B, name)
    tm.wrap(pipeline, "secure_masks")
    if hasattr(pipeline, "possible_packed"):
        tm.wrap(pipeline, "possible_packed")
    if hasattr(pipeline, "PackedPlanes"):
        tm.wrap(pipeline.PackedPlanes, "__setitem__")
    try:
        from securezone.observer import visibility as V

        tm.wrap(V, "los_raise")
    except (ImportError, AttributeError):
        pass

    class _NP:  # pipeline's np with a timed packbits
        def __getattr__(self, a):
            return getattr(np, a)

        @staticmethod
        def packbits(*a, **kw):
            t0 = time.perf_counter()
            try:
                return np.packbits(*a, **kw)
            finally:
                tm.total["packbits"] += time.perf_counter() - t0
                tm.calls["packbits"] += 1

    saved_np = pipeline.np
    pipeline.np = _NP()
    try:
        t0 = time.perf_counter()
        pipeline.run_pass(wr, settings, times, positions, store_possible=True)
        wall = time.perf_counter() - t0
    finally:
        pipeline.np = saved_np
        tm.restore()
    groups: dict[str, float] = defaultdict(float)
    for name, s in tm.total.items():
        groups[GROUPS.get(name, name)] += s
    return dict(groups), wall, len(times)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("tracks", type=Path, help="tracks.csv of a securezone run")
    ap.add_argument("--scenario", default="biscay")
    ap.add_argument("--cell-m", type=float, default=1000.0)
    ap.add_argument("--steps", type=int, default=0, help="replay the first N samples (0: all)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--occlusion", action=argparse.BooleanOptionalAction, default=False,
                    help="line-of-sight footprints (default: plain disks)")
    ap.add_argument("--no-profile", dest="profile", action="store_false")
    ap.add_argument("--eager-parallel", action=argparse.BooleanOptionalAction, default=None,
                    help="ObserverSettings.eager_parallel (the independent eager searches "
                         "in parallel; default: the settings' default)")
    ap.add_argument("--before", action="store_true",
                    help="also time (and profile) the cell-by-cell eager search of before "
                         "issue 13 (benchmarks/eager_variants.py), interleaved")
    a = ap.parse_args(argv)
    cv2.setNumThreads(1)
    wr, settings, times, positions = load_case(a.tracks, a.scenario, a.cell_m, a.occlusion)
    if a.eager_parallel is not None:
        settings = dataclasses.replace(settings, eager_parallel=a.eager_parallel)
    if a.steps:
        times, positions = times[: a.steps], positions[: a.steps]
    g = wr.grid
    print(f"grid {g.ny} x {g.nx} ({g.ny * g.nx / 1e6:.2f} M cells, h = {g.h:g} m), "
          f"{len(times)} samples, {len(positions[0])} robots, occlusion {a.occlusion}, "
          f"eager_parallel {settings.eager_parallel}, "
          f"numba threads {os.environ.get('NUMBA_NUM_THREADS', 'default')}, "
          f"load {os.getloadavg()[0]:.1f}")
    guaranteed(wr, settings, times[:3], positions[:3])  # compile / warm the caches
    fw, bw, cv, old, sbs = [], [], [], [], []
    cpu_g, cpu_c = [], []
    area = area_old = None
    for _ in range(a.repeat):
        f, b, area = guaranteed(wr, settings, times, positions)
        fw.append(f)
        bw.append(b)
        cpu_g.append(CPU["guaranteed"])
        if a.before:
            with cell_search():
                f0, b0, area_old = guaranteed(wr, settings, times, positions)
            old.append(f0 + b0)
        sbs.append(side_by_side(wr, settings, times, positions))
        cv.append(opencv_twice(wr, settings, times, positions))
        cpu_c.append(CPU["opencv"])
    obs = [f + b for f, b in zip(fw, bw, strict=True)]
    mo, mc = statistics.median(obs), statistics.median(cv)
    n = len(times)
    print(f"guaranteed observer, 2 passes: {mo:.2f} s (forward {statistics.median(fw):.2f}, "
          f"backward {statistics.median(bw):.2f}; {1e3 * mo / (2 * n):.2f} ms a step); "
          f"runs {', '.join(f'{v:.2f}' for v in obs)}")
    if a.before:
        mb = statistics.median(old)
        print(f"same, cell-by-cell eager search (before): {mb:.2f} s "
              f"({1e3 * mb / (2 * n):.2f} ms a step; ratio to OpenCV {mb / mc:.1f}x; "
              f"speed-up {mb / mo:.2f}x); runs {', '.join(f'{v:.2f}' for v in old)}; "
              f"same forward areas: {np.array_equal(area, area_old)}")
    print(f"OpenCV loop, run twice:        {mc:.2f} s ({1e3 * mc / (2 * n):.2f} ms a step); "
          f"runs {', '.join(f'{v:.2f}' for v in cv)}")
    print(f"ratio guaranteed / OpenCV: {mo / mc:.1f}x  (final forward secure area "
          f"{area[-1] / 1e6:.0f} km2)")
    ms = statistics.median(sbs)
    print(f"2 passes side by side (the smoother's way on two cores): {ms:.2f} s, ratio to "
          f"OpenCV {ms / mc:.1f}x, {mo / ms:.2f}x faster than one after the other; runs "
          f"{', '.join(f'{v:.2f}' for v in sbs)}")
    gc, ocv = statistics.median(cpu_g), statistics.median(cpu_c)
    print(f"CPU seconds (all threads): guaranteed 2 passes {gc:.2f}, OpenCV twice {ocv:.2f}, "
          f"ratio {gc / ocv:.1f}x")
    if a.profile:
        runs = [("", None)] + ([(" (before: cell-by-cell eager search)", cell_search)]
                               if a.before else [])
        for label, ctx in runs:
            if ctx is None:
                groups, wall, steps = profile(wr, settings, times, positions)
            else:
                with ctx():
                    groups, wall, steps = profile(wr, settings, times, positions)
            print(f"\nper-kernel breakdown of one forward pass{label} ({wall:.2f} s, {steps} "
                  f"steps, load {os.getloadavg()[0]:.1f}):")
            print("| part | ms a step | share |\n|---|---|---|")
            for name, s in sorted(groups.items(), key=lambda kv: -kv[1]):
                print(f"| {name} | {1e3 * s / steps:.2f} | {100 * s / wall:.0f}% |")
            rest = wall - sum(groups.values())
            print(f"| other (Python glue, tile masks, positions) | {1e3 * rest / steps:.2f} | "
                  f"{100 * rest / wall:.0f}% |")


if __name__ == "__main__":
    main()
