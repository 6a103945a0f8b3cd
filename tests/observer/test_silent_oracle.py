"""A silent span of 2 h for 10 robots (issue 14), against the shapely oracle (``oracle.py``).

Two lines of 10 robots sweep a closed 40 x 16 km box eastwards at 2 m/s, the second
20 km behind the first. The whole lead line goes silent for 2 h: its reports are lost,
X flows back behind it, and the secure zone shrinks. The oracle runs eq. (2) on exactly
the reported disks; the observer's lost cells must be the oracle's lost region (up to a
cell along its rim) and the trailing line must win everything back.
"""

from __future__ import annotations

import numpy as np
import shapely

from oracles import observer as orc
from securezone.fleet.failures import Failure, reported_mask
from securezone.observer import ObserverSettings
from securezone.observer.pipeline import run_pass, unpack
from securezone.world.grid import Grid, rasterize

WX, WY = 40000.0, 16000.0
D, VBAR, DT, V, H = 2000.0, 1.0, 300.0, 2.0, 250.0
WORLD = shapely.box(0, 0, WX, WY)
YS = 800.0 + 1600.0 * np.arange(10)  # spacing 1.6 km: waist 2 sqrt(d² - 800²) = 3.7 km
TIMES = DT * np.arange(int(4.5 * 3600 / DT) + 1)
SILENT = [Failure(robot=i, at=1800, kind="silent", **{"for": "2 h"}) for i in range(10)]


def _fleet() -> np.ndarray:
    """``(K, 20, 2)``: robots 0-9 lead from x = 0, robots 10-19 follow from x = -20 km."""
    x0 = np.r_[np.zeros(10), np.full(10, -20000.0)]
    xs = x0[None, :] + V * TIMES[:, None]
    return np.stack([xs, np.broadcast_to(np.r_[YS, YS], xs.shape)], axis=-1)


POS = _fleet()


def test_two_silent_hours_shrink_the_zone_where_an_intruder_could_pass_and_it_grows_back():
    grid = Grid.covering(WORLD.bounds, H)
    wr = rasterize(grid, WORLD)
    rep = reported_mask(SILENT, TIMES, POS.shape[1])
    assert not rep[(TIMES >= 1800) & (TIMES < 9000)][:, :10].any()
    res = run_pass(wr, ObserverSettings(detection_range=D, intruder_speed=VBAR), TIMES,
                   [POS[k][rep[k]] for k in range(len(TIMES))], store_possible=True)
    k_before, k_end_silence = int(np.searchsorted(TIMES, 1500.0)), int(np.searchsorted(TIMES, 8700.0))
    k_last = len(TIMES) - 1
    keep = {k_before, k_end_silence, k_last}
    oracle = orc.Oracle(WORLD, D, VBAR)
    want = {}
    for k, t in enumerate(TIMES):
        (oracle.start if k == 0 else oracle.update)(t, POS[k][rep[k]])
        if k in keep:
            want[k] = oracle.secure()

    def secure(k):
        return wr.outer & ~unpack(res.possible[k], grid.nx)

    for k in keep:  # never more than the oracle
        c = orc.compare(secure(k), grid.x0, grid.y0, grid.h, WORLD, want[k])
        assert c.violation <= 1e-3 * max(c.oracle_area, grid.h ** 2), (k, c.violation_pct)
    # it shrinks: what was secure before the silence and is lost at its end
    lost = secure(k_before) & ~secure(k_end_silence)
    lost_g = shapely.intersection(orc.cells_to_geometry(lost, grid.x0, grid.y0, grid.h), WORLD)
    oracle_lost = shapely.difference(want[k_before], want[k_end_silence])
    assert oracle_lost.area > 5e6 and lost_g.area > 5e6
    rim = grid.h * oracle_lost.length  # one cell along the lost region's boundary
    assert shapely.intersection(lost_g, want[k_end_silence]).area <= rim  # lost only where X can be
    assert shapely.difference(oracle_lost, lost_g).area <= rim  # and everywhere it can be
    # it grows back: the trailing line re-sweeps the leak, the lead line reports again
    assert not (secure(k_before) & ~secure(k_last)).any()
    assert wr.area_of(secure(k_last)) > wr.area_of(secure(k_end_silence)) + 50e6
