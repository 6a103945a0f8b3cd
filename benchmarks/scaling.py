"""How the guaranteed observer's step scales: cells, robots and range (issue 13).

A square of open sea (10 m cells) with wandering robots (``benchmarks/wander.py``: headings
drifting by N(0, 0.3 rad) a step, 2 cells a step; intruders 1 cell a step, plain disks).
For each case, in one process and on the same tracks: ``--warmup`` steps of both
observers, then ``--steps`` timed steps each (one ``securezone.observer.bound.step``
of the guaranteed observer; one update of the paper's OpenCV observer,
``BaselineObserver(draw="opencv")``: dilate + AND + disks, 1 thread, what
``baseline.baseline_loop`` does a step). Steps are timed in CPU time of the process
(``time.process_time``; with one numba and one OpenCV thread, the step's own work, which
the other jobs on a shared machine inflate far less than the wall clock) and in wall
time. It prints the medians and their ratio, the
size of the front of X (cells of X with a 4-neighbour of O outside X) and of the
footprints (cells within ``d`` of a robot) at the last step, and the guaranteed step's
per-kernel split (the timers of ``benchmarks/mission_replay.py``, about 1 us a call).

The cases vary one factor at a time around 4096² cells, 100 robots, range 10 cells:
cells 1 M to 100 M (1024² ... 10240²), robots 10 to 1,000, range 5 to 50 cells; and
cells again with 10 robots (a small front on a large grid), and the 1024² scene's
robots and tracks in a 1024² corner of larger grids (the same work; only the grid grows).

Run: ``NUMBA_NUM_THREADS=1 nice python benchmarks/scaling.py`` (``--quick``: a smoke
test of a few seconds; ``--only cells`` etc. for one series).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import shapely

from securezone.observer import ObserverSettings
from securezone.observer.baseline import BaselineObserver
from securezone.observer.bound import ObserverModel, init, secure_masks, step
from securezone.world.grid import Grid, rasterize

sys.path.insert(0, str(Path(__file__).parent))
from mission_replay import GROUPS, Timers  # noqa: E402
from wander import DT, VBAR, H, wander  # noqa: E402


@dataclass(frozen=True)
class Case:
    """One scene: ``side`` x ``side`` cells, ``robots`` robots of range ``range_cells``."""

    series: str
    side: int
    robots: int
    range_cells: int
    #: side of the square (from the grid's corner) the robots wander in; None: the whole grid
    wander_side: int | None = None


def cases(quick: bool, only: str | None) -> list[Case]:
    """The one-factor-at-a-time cases (``--quick``: tiny ones)."""
    if quick:
        out = [Case("cells", 256, 10, 5), Case("cells", 512, 10, 5), Case("robots", 256, 30, 5),
               Case("range", 256, 10, 10)]
    else:
        base = dict(side=4096, robots=100, range_cells=10)
        out = [Case("cells", s, 100, 10) for s in (1024, 2048, 4096, 8192, 10240)]
        out += [Case("robots", 4096, n, 10) for n in (10, 1000)]
        out += [Case("range", 4096, 100, r) for r in (5, 20, 50)]
        out += [Case("cells, 10 robots", s, 10, 10) for s in (1024, 4096, 10240)]
        # the 1024² scene's robots in a 1024² corner of larger grids: what the grid itself costs
        out += [Case("cells, robots in a 1024² corner", s, 100, 10, 1024) for s in (4096, 10240)]
        assert Case("cells", **base) in out
    return [c for c in out if only is None or c.series.startswith(only)]


def _front(possible: np.ndarray, sea: np.ndarray) -> int:
    """Cells of X with a 4-neighbour in O that is not in X (the front of X)."""
    free = sea & ~possible
    nb = np.zeros_like(possible)
    nb[1:] |= free[:-1]
    nb[:-1] |= free[1:]
    nb[:, 1:] |= free[:, :-1]
    nb[:, :-1] |= free[:, 1:]
    return int((possible & nb).sum())


def _footprint_cells(grid: Grid, positions: np.ndarray, radius: float) -> int:
    """Cells whose centre lies within ``radius`` of a robot (the union of the disks)."""
    seen = np.zeros(grid.shape, bool)
    r = int(np.ceil(radius / grid.h)) + 1
    for x, y in positions:
        j, i = int((x - grid.x0) / grid.h), int((y - grid.y0) / grid.h)
        i0, i1, j0, j1 = max(i - r, 0), min(i + r + 1, grid.ny), max(j - r, 0), min(j + r + 1, grid.nx)
        yy = grid.y0 + (np.arange(i0, i1) + 0.5) * grid.h - y
        xx = grid.x0 + (np.arange(j0, j1) + 0.5) * grid.h - x
        seen[i0:i1, j0:j1] |= yy[:, None] ** 2 + xx[None, :] ** 2 <= radius * radius
    return int(seen.sum())


def run_case(c: Case, warmup: int, steps: int) -> dict:
    """Medians (s) of a guaranteed and an OpenCV step, the front, the per-kernel split."""
    world = shapely.box(0, 0, c.side * H, c.side * H)
    grid = Grid.covering(world.bounds, H, pad=0)
    wr = rasterize(grid, world)
    rng_m = c.range_cells * H
    area = c.wander_side or c.side
    pos = wander(area, c.robots, warmup + steps + 1, seed=area + 7 * c.robots + c.range_cells)
    settings = ObserverSettings(detection_range=rng_m, intruder_speed=VBAR)
    t0 = time.perf_counter()
    model = ObserverModel.build(wr, settings)
    st = init(model, 0.0, pos[0])
    build_s = time.perf_counter() - t0
    cvo = BaselineObserver(wr, settings, world_mask=wr.outer, draw="opencv")
    cvo.start(0.0, pos[0])
    for k in range(1, warmup + 1):
        st = step(model, st, k * DT, pos[k], inplace=True)
        cvo.update(k * DT, pos[k])
    tm = Timers(clock=time.process_time)
    from securezone.observer import bound as B
    from securezone.observer import eager as EG
    from securezone.observer import kernels as K

    for name in ("retighten_near", "retighten_near_parallel", "block_gaps_near"):
        tm.wrap(EG, name)
    for name in ("retighten_near", "seen_raise", "retighten", "outer_cut", "tile_stats_inner",
                 "tile_stats_outer", "rebase"):
        tm.wrap(K, name)
    for name in ("_tile_gap", "_relax"):
        tm.wrap(B, name)
    tg, tc, wg, wc = [], [], [], []  # CPU and wall seconds a step
    faults0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    try:
        for k in range(warmup + 1, warmup + steps + 1):
            a, wa = time.process_time(), time.perf_counter()
            st = step(model, st, k * DT, pos[k], inplace=True)
            b, wb = time.process_time(), time.perf_counter()
            cvo.update(k * DT, pos[k])
            tg.append(b - a)
            tc.append(time.process_time() - b)
            wg.append(wb - wa)
            wc.append(time.perf_counter() - wb)
    finally:
        tm.restore()
    faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults0) / steps
    groups: dict[str, float] = defaultdict(float)
    for name, s in tm.total.items():
        groups[GROUPS.get(name, name)] += s / steps
    groups["other (Python glue, tile masks)"] = max(statistics.mean(tg) - sum(groups.values()), 0.0)
    inner, _ = secure_masks(model, st)
    possible = wr.outer & ~inner
    return dict(
        case=c, guaranteed=statistics.median(tg), opencv=statistics.median(tc), build=build_s,
        wall_ratio=statistics.median(wg) / statistics.median(wc),
        front=_front(possible, wr.outer), footprints=_footprint_cells(grid, pos[-1], rng_m),
        possible=int(possible.sum()), groups=dict(groups), faults=faults,
        rss_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6,
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny cases: a smoke test")
    ap.add_argument("--warmup", type=int, default=None, help="steps before timing (default 20; quick 3)")
    ap.add_argument("--steps", type=int, default=None, help="timed steps (default 15; quick 10)")
    ap.add_argument("--only", default=None, help="one series: cells, robots, range")
    ap.add_argument("--repeat", type=int, default=1,
                    help="run every case this many times, round robin; report the fastest run's "
                         "median (and the fastest OpenCV median)")
    a = ap.parse_args(argv)
    warmup = a.warmup if a.warmup is not None else (3 if a.quick else 20)
    steps = a.steps if a.steps is not None else (10 if a.quick else 15)
    cv2.setNumThreads(1)
    print(f"numba threads {os.environ.get('NUMBA_NUM_THREADS', 'default')}, OpenCV 1 thread, "
          f"load {os.getloadavg()[0]:.1f}; {warmup} warm-up steps, medians of {steps} steps, "
          f"fastest of {a.repeat} runs; "
          "10 m cells, robots 2 cells a step, vbar dt = 1 cell, plain disks")
    print("| series | cells | robots | range (cells) | guaranteed (ms CPU) | OpenCV (ms CPU) | ratio | "
          "ratio (wall) | "
          "front of X (cells) | footprints (cells) | X (cells) | eager | lazy | relax | "
          "bookkeeping | other | page faults a step |")
    print("|---" * 17 + "|")
    todo = cases(a.quick, a.only)
    runs: list[list[dict]] = [[] for _ in todo]
    for rep in range(a.repeat):  # round robin: a slow spell of the machine hits every case
        for i, c in enumerate(todo):
            runs[i].append(run_case(c, warmup, steps))
            print(f"repeat {rep + 1}/{a.repeat}: {c} {1e3 * runs[i][-1]['guaranteed']:.3g} ms, "
                  f"load {os.getloadavg()[0]:.1f}", file=sys.stderr, flush=True)
    rows = []
    for c, reps in zip(todo, runs, strict=True):
        r = min(reps, key=lambda x: x["guaranteed"])  # other loads only add time
        r = dict(r, opencv=min(x["opencv"] for x in reps),
                 wall_ratio=statistics.median(x["wall_ratio"] for x in reps))
        rows.append(r)
        gr = r["groups"]

        def ms(*keys, gr=gr):
            return 1e3 * sum(v for k, v in gr.items() if any(k.startswith(p) for p in keys))

        where = f" (robots in {c.wander_side}²)" if c.wander_side else ""
        print(f"| {c.series} | {c.side}² ({c.side * c.side / 1e6:.3g} M){where} | {c.robots} | "
              f"{c.range_cells} | {1e3 * r['guaranteed']:.3g} | {1e3 * r['opencv']:.3g} | "
              f"{r['guaranteed'] / r['opencv']:.2f} | {r['wall_ratio']:.2f} | {r['front']:,} | "
              f"{r['footprints']:,} | "
              f"{r['possible']:,} | {ms('eager'):.1f} | {ms('lazy'):.1f} | {ms('outer'):.1f} | "
              f"{ms('bookkeeping', 'tile gap', 'disk raise'):.1f} | {ms('other'):.1f} | "
              f"{r['faults']:,.0f} |", flush=True)
    print(f"(times: CPU time of the process (time.process_time, user + system, 1 thread), which "
          f"other engineers' runs on the shared cores do not inflate; ratio (wall): the same with "
          f"wall-clock medians. Per-kernel columns: CPU ms a step, means over the timed steps: "
          f"eager = retighten_near (serial or parallel); "
          f"lazy = retighten and its block gaps; relax = outer bound relaxation and cut; "
          f"bookkeeping = tile stats, tile gap and disk raise; other = the rest of bound.step; "
          f"page faults: minor faults of the process a step, both observers, first touches of "
          f"untouched memory included.) "
          f"peak RSS {max(r['rss_gb'] for r in rows):.2f} GB, load at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
