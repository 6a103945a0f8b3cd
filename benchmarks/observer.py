"""Guaranteed observer vs the paper's plain OpenCV observer, on the same grids and tracks.

Prints, for each grid (1024², 4096², 8192² cells) and vbar·dt (1, 2, 5 cells), the time
per step of both and their ratio (guaranteed / baseline: below 1 is faster), measured in
the same run; then the whole ``securezone observe`` command on an 8192² world (10 m
cells, 20 robots, 150 steps) against the baseline's bare loop on the same tracks.

Run: ``python benchmarks/observer.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import shapely

from securezone.io import write_tracks
from securezone.observer import ObserverSettings
from securezone.observer.baseline import baseline_loop
from securezone.observer.bound import ObserverModel, init, step
from securezone.world.grid import Grid, rasterize

H = 10.0
ROBOTS = 20
RANGE = 100.0  # 10 cells
VBAR = 1.0


def tracks(n_cells: int, steps: int, dt: float, seed: int = 0) -> list[np.ndarray]:
    """20 robots crossing the world on straight lines at 2 m/s."""
    rng = np.random.default_rng(seed)
    side = n_cells * H
    p0 = rng.uniform(0.15, 0.85, (ROBOTS, 2)) * side
    ang = rng.uniform(0, 2 * np.pi, ROBOTS)
    v = 2.0 * np.column_stack([np.cos(ang), np.sin(ang)])
    return [np.clip(p0 + v * (k * dt), 0, side) for k in range(steps)]


def time_guaranteed(wr, positions, dt) -> float:
    model = ObserverModel.build(wr, ObserverSettings(detection_range=RANGE, intruder_speed=VBAR))
    st = init(model, 0.0, positions[0])
    st = step(model, st, dt, positions[1], inplace=True)  # compile
    t0 = time.perf_counter()
    for k in range(2, len(positions)):
        st = step(model, st, k * dt, positions[k], inplace=True)
    return (time.perf_counter() - t0) / (len(positions) - 2)


def time_baseline(wr, grid, positions, dt) -> float:
    world = wr.outer.astype(np.uint8)
    times = np.arange(len(positions)) * dt
    baseline_loop(world, positions[:2], times[:2], RANGE, VBAR, H, grid.x0, grid.y0)
    t0 = time.perf_counter()
    baseline_loop(world, positions, times, RANGE, VBAR, H, grid.x0, grid.y0)
    return (time.perf_counter() - t0) / (len(positions) - 1)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="1024² and 4096² only, fewer steps")
    args = ap.parse_args()
    cv2.setNumThreads(1)  # measured faster than 2 threads on this machine (field notes)
    sizes = [1024, 4096] if args.quick else [1024, 4096, 8192]
    steps = 12 if args.quick else 30
    print(f"{'grid':>10} {'vbar dt':>8} {'guaranteed':>12} {'baseline':>10} {'ratio':>7}")
    for n in sizes:
        world = shapely.box(0, 0, n * H, n * H)
        grid = Grid.covering(world.bounds, H, pad=0)
        wr = rasterize(grid, world)
        for cells in (1, 2, 5):
            dt = cells * H / VBAR
            pos = tracks(n, steps, dt)
            tg = time_guaranteed(wr, pos, dt)
            tb = time_baseline(wr, grid, pos, dt)
            print(
                f"{n:>5}x{n:<4} {cells:>6} c {tg * 1e3:>9.1f} ms {tb * 1e3:>7.1f} ms {tg / tb:>7.2f}"
            )
            sys.stdout.flush()
        del wr
    if args.quick:
        return 0
    # the whole command on 8192² cells, 150 steps, against the baseline's bare loop;
    # this machine's memory and CPU time vary run to run by as much as the
    # difference measured, so both run three times, interleaved, and the medians compare
    n = 8192
    dt = 2 * H / VBAR
    pos = tracks(n, 150, dt, seed=1)
    world = shapely.box(0, 0, n * H, n * H)
    grid = Grid.covering(world.bounds, H, pad=0)
    from securezone.commands.observe import observe_tracks

    t_cmd, t_base = [], []
    with tempfile.TemporaryDirectory() as tmp:
        tp = Path(tmp) / "tracks.csv"
        t_all = np.repeat(np.arange(150) * dt, ROBOTS)
        rob = np.tile(np.arange(ROBOTS), 150)
        xy = np.concatenate(pos)
        write_tracks(tp, t_all, rob, xy[:, 0], xy[:, 1], geographic=False)
        for rep in range(3):
            wr = rasterize(grid, world)
            t_base.append(time_baseline(wr, grid, pos, dt) * 149)
            del wr
            t0 = time.perf_counter()
            observe_tracks(
                tp,
                range_m=RANGE,
                intruder_speed=VBAR,
                out=Path(tmp) / f"out{rep}",
                bbox=f"0,0,{n * H:g},{n * H:g}",
                cell=H,
                progress=False,
                png=True,
                gis=False,  # the GIS layers and report are not part of the paper's loop
            )
            t_cmd.append(time.perf_counter() - t0)
    tc, tb = float(np.median(t_cmd)), float(np.median(t_base))
    runs = ", ".join(f"{c:.1f}/{b:.1f}" for c, b in zip(t_cmd, t_base, strict=True))
    print(
        f"securezone observe, 8192² cells, 20 robots, 150 steps (rasterize, observe, write "
        f"GeoJSON, PNG, run record): median {tc:.1f} s; baseline bare loop: median {tb:.1f} s; "
        f"ratio {tc / tb:.2f} (runs, command/baseline: {runs} s)"
    )
    return 0


if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "2")
    sys.exit(main())
