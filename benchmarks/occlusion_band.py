"""Does the line-of-sight pessimism pile up along coasts? The archipelago barrier of
``benchmarks/occlusion.py`` against the continuous line-of-sight oracle, sample by sample.

The raster observer (line-of-sight footprints) and the oracle of
``tests/oracles/line_of_sight.py`` (shapely, no securezone code) run on the same tracks;
at the samples asked for, prints both secure areas, the violation (raster cells outside
the oracle's S, must be 0) and the missed band (missed area / perimeter of S / h), and
where the missed area lies: in coastal cells, in cells within ``d`` of a robot, or
further away (the wake of the front of X).

``--worlds``: instead, the four test worlds of ``tests/observer/test_visibility.py``
(50 m cells, d = 600 m, vbar dt = 25 m) with their tracks driven back and forth
``--legs`` times, against the oracle with X regularized (``regular=True``): the band
every 20 samples and the worst violation over every fifth sample.

Run: ``python benchmarks/occlusion_band.py [--samples 60,100,200,349] [--worlds [--legs 3]]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
import occlusion as bench  # noqa: E402
import shapely  # noqa: E402

from oracles import line_of_sight as lo  # noqa: E402
from oracles import observer as orc  # noqa: E402
from securezone.observer import Observer, ObserverSettings  # noqa: E402
from securezone.observer.visibility import occlusion_for  # noqa: E402
from securezone.world.grid import Grid, rasterize  # noqa: E402

RANGE_M = 1500.0
CELL_M = 250.0
VBAR = 1.0


def where_missed(obs: Observer, wr, grid: Grid, secure, positions) -> tuple[float, float, float]:
    """Fractions of the missed area in coastal cells, and in cells within d of a robot."""
    h = grid.h
    mask = obs.secure_inner()
    miss = shapely.difference(secure, orc.cells_to_geometry(mask, grid.x0, grid.y0, h))
    ii, jj = np.nonzero(wr.outer & ~mask)
    boxes = shapely.box(grid.x0 + jj * h, grid.y0 + ii * h, grid.x0 + (jj + 1) * h, grid.y0 + (ii + 1) * h)
    area = shapely.area(shapely.intersection(boxes, miss))
    total = area.sum()
    if total <= 0:
        return 0.0, 0.0, 0.0
    coastal = obs.model.coast_cells.index[ii, jj] > 0
    cx = grid.x0 + (jj + 0.5) * h
    cy = grid.y0 + (ii + 0.5) * h
    p = np.asarray(positions)
    near = np.min(np.hypot(cx[:, None] - p[None, :, 0], cy[:, None] - p[None, :, 1]), axis=1) <= RANGE_M
    return float(total), float(area[coastal].sum() / total), float(area[near].sum() / total)


def test_worlds(legs: int) -> None:
    """The band and the worst violation on the test worlds, driven back and forth."""
    h, d, vbar, dt = 50.0, 600.0, 1.0, 25.0
    for name in lo.WORLDS:
        w = lo.world(name)
        grid = Grid.covering(w.bounds, h)
        seq = lo.back_and_forth(name, 41, dt, legs)
        obs = Observer(rasterize(grid, w), ObserverSettings(detection_range=d, intruder_speed=vbar,
                                                            occlusion=occlusion_for(w, d, h)))
        ora = lo.LineOfSightOracle(w, d, vbar, regular=True)
        bands, worst = [], 0.0
        for k, p in enumerate(seq):
            (obs.start if k == 0 else obs.update)(k * dt, p)
            (ora.start if k == 0 else ora.update)(k * dt, p)
            if k % 5 == 0 or k == len(seq) - 1:
                c = orc.compare(obs.secure_inner(), grid.x0, grid.y0, h, w, ora.secure())
                worst = max(worst, c.violation)
                if k % 20 == 0:
                    bands.append(f"{k}: {c.band:.2f}")
        print(f"{name}: worst violation {worst:.4f} m2; band " + ", ".join(bands), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", default="20,60,100,150,200,250,300,349")
    ap.add_argument("--worlds", action="store_true")
    ap.add_argument("--legs", type=int, default=3)
    a = ap.parse_args()
    if a.worlds:
        test_worlds(a.legs)
        return
    want = sorted(int(v) for v in a.samples.split(","))
    world, times, pos = bench.archipelago()
    grid = Grid.covering(world.bounds, CELL_M)
    wr = rasterize(grid, world)
    obs = Observer(wr, ObserverSettings(detection_range=RANGE_M, intruder_speed=VBAR,
                                        occlusion=occlusion_for(world, RANGE_M, CELL_M)))
    ora = lo.LineOfSightOracle(world, RANGE_M, VBAR)
    t0 = time.perf_counter()
    for k in range(min(want[-1] + 1, len(times))):
        (obs.start if k == 0 else obs.update)(times[k], pos[k])
        (ora.start if k == 0 else ora.update)(times[k], pos[k])
        if k in want:
            sec = ora.secure()
            c = orc.compare(obs.secure_inner(), grid.x0, grid.y0, CELL_M, world, sec)
            missed, coastal, near = where_missed(obs, wr, grid, sec, pos[k])
            print(f"sample {k}: oracle S {c.oracle_area / 1e6:.1f} km2, "
                  f"raster {c.reported_area / 1e6:.1f} km2, violation {c.violation:.1f} m2, "
                  f"missed band {c.band:.2f} cells ({missed / 1e6:.2f} km2: {coastal:.0%} in coastal "
                  f"cells, {near:.0%} within d of a robot); {time.perf_counter() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
