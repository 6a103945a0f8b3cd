"""What line-of-sight footprints (issue 17) cost and change, with and without occlusion.

1. An archipelago: a 40 x 24 km closed sea with 30 islands (0.2-0.6 km) between the
   lanes of a 12-robot barrier (d = 1.5 km, 2 m/s, lanes 2 km apart, no robot ever over
   land) sweeping it west to east against intruders of 1 m/s, 250 m cells, dt = 60 s:
   forward pass and smoother, with and without occlusion.
2. The Bay of Biscay default (``securezone run``'s fleet, simulated once, or read from
   a run folder with ``--run DIR``): the forward pass of the observer over the same
   tracks with and without occlusion, and the time spent in the line-of-sight kernel.

Prints the secured fraction at the end, the time to 95% (forward / smoothed) and the
seconds of each pass, measured in the same process, alternating the two settings.

Run: ``python benchmarks/occlusion.py [--skip-biscay] [--run DIR]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import shapely

from securezone.observer import ObserverSettings
from securezone.observer import visibility as vis
from securezone.observer.pipeline import run_pass, run_smoother
from securezone.observer.visibility import occlusion_for
from securezone.world.grid import Grid, rasterize


def first_time(times, frac, level=0.95):
    k = np.flatnonzero(frac >= level)
    return None if len(k) == 0 else float(times[k[0]])


def archipelago():
    rng = np.random.default_rng(17)
    W, Hh = 40_000.0, 24_000.0
    lanes = np.arange(1_000.0, Hh, 2_000.0)  # 12 robots, y = 1, 3, ..., 23 km
    cx = rng.uniform(4_000, 36_000, 30)
    cy = rng.choice(lanes[:-1] + 1_000.0, 30) + rng.uniform(-200, 200, 30)
    r = rng.uniform(200, 600, 30)
    land = shapely.union_all(shapely.buffer(shapely.points(np.c_[cx, cy]), r, quad_segs=4))
    world = shapely.difference(shapely.box(0, 0, W, Hh), land)
    speed, dt = 2.0, 60.0
    times = np.arange(0.0, (W + 2_000) / speed, dt)
    pos = [np.c_[np.full(len(lanes), min(200.0 + speed * t, W - 200.0)), lanes] for t in times]
    return world, times, pos


def compare(label, wr, world, settings_kw, times, pos, h, smoother=True):
    print(f"\n{label}: {wr.grid.ny} x {wr.grid.nx} cells of {h:g} m, {len(times)} samples, "
          f"{len(pos[0])} robots")
    area = wr.area
    for occ in (False, True, False, True):
        occl = occlusion_for(world, settings_kw["detection_range"], h, occ)
        st = ObserverSettings(**settings_kw, occlusion=occl)
        spent = [0.0, 0]
        real = vis.los_raise

        def timed(*a, real=real, spent=spent):
            t0 = time.perf_counter()
            real(*a)
            spent[0] += time.perf_counter() - t0
            spent[1] += len(a[2])

        vis.los_raise = timed
        try:
            t0 = time.perf_counter()
            if smoother:
                res = run_smoother(wr, st, times, pos)
                fwd, sm = res.forward.secure_area / area, res.smoothed_area / area
            else:
                fwd = run_pass(wr, st, times, pos).secure_area / area
                sm = None
            el = time.perf_counter() - t0
        finally:
            vis.los_raise = real
        t95 = first_time(times, fwd)
        t95s = None if sm is None else first_time(times, sm)
        smtxt = "" if sm is None else f", smoothed {100 * sm[-1]:.2f}% (95% at {_h(t95s)})"
        print(f"  occlusion={occ!s:5}: forward {100 * fwd[-1]:.2f}% (95% at {_h(t95)}){smtxt}; "
              f"{el:.1f} s, of which line-of-sight kernel {spent[0]:.2f} s over {spent[1]} robot samples")


def _h(t):
    return "never" if t is None else f"{t / 3600:.2f} h"


def biscay(run_dir):
    from securezone.mission.runner import run_mission
    from securezone.mission.scenario import resolve_scenario
    from securezone.world.sea import load_world

    sc = resolve_scenario("biscay")
    world = load_world(sc.world_spec())
    if run_dir:
        from securezone.proof.run import Run

        r = Run.load(run_dir)
        times = r.times
        pos = [r.positions_at(k) for k in range(len(times))]
    else:
        t0 = time.perf_counter()
        res = run_mission(sc.model_copy(update={"smoother": False, "occlusion": False}), "/tmp/unused",
                          outputs=False)
        times, pos = res.times, [res.positions[k] for k in range(len(res.times))]
        print(f"biscay fleet + one plain pass: {time.perf_counter() - t0:.0f} s")
    grid = Grid.covering(world.bounds, sc.cell_m)
    wr = rasterize(grid, world.geometry)
    kw = dict(detection_range=sc.range_m, intruder_speed=sc.intruder_speed_mps,
              position_error=sc.position_error_m,
              scale_min=world.frame.scale_min, scale_max=world.frame.scale_max)
    compare("Bay of Biscay default (forward pass)", wr, world.geometry, kw, times, pos, grid.h,
            smoother=False)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-biscay", action="store_true")
    ap.add_argument("--run", default=None, help="a `securezone run` folder to read the tracks from")
    a = ap.parse_args()
    world, times, pos = archipelago()
    h = 250.0
    wr = rasterize(Grid.covering(world.bounds, h), world)
    compare("archipelago", wr, world, dict(detection_range=1_500.0, intruder_speed=1.0), times, pos, h)
    if not a.skip_biscay:
        biscay(a.run)


if __name__ == "__main__":
    main()
