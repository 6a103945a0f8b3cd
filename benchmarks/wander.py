"""Wandering robots: the guaranteed observer against the paper's bare OpenCV loop.

Robots wander over an open square of sea (random headings that drift, 2 cells a step,
turning back at the edges); intruders move 1 cell a step (``vbar dt = h``). For each
grid, range and fleet size, in one process: the guaranteed observer's step (its eager
pass as now, and with the cell-by-cell search it had before issue 13,
``eager_variants.cell_search``) against :func:`securezone.observer.baseline.baseline_loop`
(dilate + AND + disks, OpenCV on 1 thread) on the same tracks; times per step and the
ratios, medians of ``--repeat`` runs.

Run: ``python benchmarks/wander.py [--sizes 4096 8192] [--steps 150] [--repeat 1] [--command]``
(``--command``: also the whole ``securezone observe`` on the same tracks against the bare
loop, each with its own rasterization).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import shapely

from securezone.observer import ObserverSettings
from securezone.observer.baseline import baseline_loop
from securezone.observer.bound import ObserverModel, init, step
from securezone.world.grid import Grid, rasterize

sys.path.insert(0, str(Path(__file__).parent))
from eager_variants import cell_search  # noqa: E402

H = 10.0
VBAR = 1.0
DT = H / VBAR  # intruders: 1 cell a step
SPEED = 2.0 * H / DT  # robots: 2 cells a step


def wander(n_cells: int, robots: int, steps: int, seed: int = 0) -> list[np.ndarray]:
    """``(robots, 2)`` positions per step: headings drift by N(0, 0.3 rad) a step."""
    rng = np.random.default_rng(seed)
    side = n_cells * H
    p = rng.uniform(0.1, 0.9, (robots, 2)) * side
    ang = rng.uniform(0, 2 * np.pi, robots)
    out = []
    for _ in range(steps):
        out.append(p.copy())
        ang = ang + rng.normal(0.0, 0.3, robots)
        p = p + SPEED * DT * np.column_stack([np.cos(ang), np.sin(ang)])
        off = (p < 0.02 * side) | (p > 0.98 * side)  # turn back at the edges
        ang = np.where(off.any(axis=1), ang + np.pi, ang)
        p = np.clip(p, 0.02 * side, 0.98 * side)
    return out


def time_guaranteed(wr, positions, rng_m) -> float:
    """Seconds a step (the first step compiles and is not counted)."""
    model = ObserverModel.build(wr, ObserverSettings(detection_range=rng_m, intruder_speed=VBAR))
    st = init(model, 0.0, positions[0])
    st = step(model, st, DT, positions[1], inplace=True)
    t0 = time.perf_counter()
    for k in range(2, len(positions)):
        st = step(model, st, k * DT, positions[k], inplace=True)
    return (time.perf_counter() - t0) / (len(positions) - 2)


def time_opencv(wr, grid, positions, rng_m) -> float:
    world = wr.outer.astype(np.uint8)
    times = np.arange(len(positions)) * DT
    baseline_loop(world, positions[:2], times[:2], rng_m, VBAR, H, grid.x0, grid.y0)
    t0 = time.perf_counter()
    baseline_loop(world, positions, times, rng_m, VBAR, H, grid.x0, grid.y0)
    return (time.perf_counter() - t0) / (len(positions) - 1)


def time_command(n: int, positions, rng_m, tmp: Path) -> tuple[float, float]:
    """The whole ``securezone observe`` on these tracks (rasterize, both bounds, GeoJSON,
    PNG, run record; no GIS layers, which the paper's loop has no counterpart of), and
    the bare OpenCV loop over the same tracks with its own rasterization: seconds each."""
    from securezone.commands.observe import observe_tracks
    from securezone.io import write_tracks

    nr = positions[0].shape[0]
    tp = tmp / f"wander_{n}_{nr}_{rng_m:g}.csv"
    steps = len(positions)
    xy = np.concatenate(positions)
    write_tracks(tp, np.repeat(np.arange(steps) * DT, nr), np.tile(np.arange(nr), steps),
                 xy[:, 0], xy[:, 1], geographic=False)
    world = shapely.box(0, 0, n * H, n * H)
    t0 = time.perf_counter()
    grid = Grid.covering(world.bounds, H, pad=0)
    wr = rasterize(grid, world)
    baseline_loop(wr.outer.astype(np.uint8), positions, np.arange(steps) * DT, rng_m, VBAR, H,
                  grid.x0, grid.y0)
    t_base = time.perf_counter() - t0
    del wr
    t0 = time.perf_counter()
    observe_tracks(tp, range_m=rng_m, intruder_speed=VBAR, out=tmp / f"out_{n}_{nr}_{rng_m:g}",
                   bbox=f"0,0,{n * H:g},{n * H:g}", cell=H, progress=False, png=True, gis=False)
    return time.perf_counter() - t0, t_base


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[4096])
    ap.add_argument("--ranges", type=int, nargs="+", default=[10, 20], help="cells")
    ap.add_argument("--robots", type=int, nargs="+", default=[20, 100])
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--no-before", dest="before", action="store_false",
                    help="skip the cell-by-cell eager search")
    ap.add_argument("--command", action="store_true",
                    help="also time the whole observe command against the bare OpenCV loop")
    a = ap.parse_args(argv)
    cv2.setNumThreads(1)
    print(f"numba threads {os.environ.get('NUMBA_NUM_THREADS', 'default')}, "
          f"load {os.getloadavg()[0]:.1f}; ms a step, medians of {a.repeat}")
    print("| grid | range (cells) | robots | guaranteed | guaranteed, cell search (before) "
          "| OpenCV | ratio | ratio before |\n|---|---|---|---|---|---|---|---|")
    for n in a.sizes:
        world = shapely.box(0, 0, n * H, n * H)
        grid = Grid.covering(world.bounds, H, pad=0)
        wr = rasterize(grid, world)
        for rc in a.ranges:
            for nr in a.robots:
                pos = wander(n, nr, a.steps, seed=rc * 1000 + nr)
                tg, tb, tc = [], [], []
                for _ in range(a.repeat):
                    tg.append(time_guaranteed(wr, pos, rc * H))
                    if a.before:
                        with cell_search():
                            tb.append(time_guaranteed(wr, pos, rc * H))
                    tc.append(time_opencv(wr, grid, pos, rc * H))
                g, c = statistics.median(tg), statistics.median(tc)
                b = statistics.median(tb) if tb else float("nan")
                print(f"| {n}² | {rc} | {nr} | {1e3 * g:.1f} | {1e3 * b:.1f} | {1e3 * c:.1f} | "
                      f"{g / c:.2f} | {b / c:.2f} |", flush=True)
        del wr
    if a.command:
        import tempfile

        print("\nThe whole command (s): `securezone observe` against the bare OpenCV loop "
              "(each with its rasterization), one run each\n\n"
              "| grid | range (cells) | robots | observe | OpenCV loop | ratio |\n|---|---|---|---|---|---|")
        with tempfile.TemporaryDirectory() as tmp:
            for n in a.sizes:
                for rc in a.ranges:
                    for nr in a.robots:
                        pos = wander(n, nr, a.steps, seed=rc * 1000 + nr)
                        tcmd, tb = time_command(n, pos, rc * H, Path(tmp))
                        print(f"| {n}² | {rc} | {nr} | {tcmd:.1f} | {tb:.1f} | {tcmd / tb:.2f} |",
                              flush=True)
    print(f"load at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
