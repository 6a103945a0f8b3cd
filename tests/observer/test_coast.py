"""Coastal cells and long missions against the exact oracle (issue 10).

A coastal cell is judged on its part inside O: a chain whose end disks reach only a
fraction of a cell past a coast that lies off the grid lines clears the coast in the
continuum, and the raster must keep that (a whole-square test lost 16-20 cells of
band here, growing with the steps). The float32 bounds are re-based, so a reach of
1e7 cells costs no more band than a short mission.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from oracles import harness
from oracles import scenarios as sc
from securezone.observer import Observer, ObserverSettings
from securezone.world.grid import Grid, mask_to_geometry, rasterize

TOL = 1e-3
BAND = 2.0

COASTS = [  # (angle to the grid, offset in cells, end disks' overshoot in cells, range in cells)
    (0.0, 0.37, 0.3, 10),
    (1.0, 0.61, 0.3, 10),
    (7.0, 0.2, 0.4, 8),
    (30.0, 0.37, 0.3, 10),
    (45.0, 0.9, 0.4, 8),
    (63.0, 0.5, 0.3, 10),
    (90.0, 0.13, 0.4, 8),
]


@pytest.mark.parametrize(("angle", "offset", "overshoot", "d_cells"), COASTS,
                         ids=[f"{a:g}deg" for a, *_ in COASTS])
def test_coast_band_is_flat_and_sound(angle, offset, overshoot, d_cells):
    s = sc.coast(angle, offset=offset, overshoot=overshoot, d_cells=d_cells, steps=150, speed=2.0)
    r = harness.simulate(s, checkpoints=list(range(10, 150, 20)) + [149])
    for snap in r.snapshots.values():
        c = snap.inner
        assert c.violation <= TOL * c.oracle_area, (snap.k, c.violation_pct)
        assert c.band <= BAND, f"step {snap.k}: band {c.band:.2f} cells"
        assert snap.outer.missed <= TOL * snap.outer.oracle_area, snap.k


def test_coastal_cells_are_described_from_their_sea_part():
    """Every description of a coastal cell contains the cell's part in O."""
    h = 3.0
    world = shapely.Polygon([(1.3, 0.7), (61.1, 13.9), (55.2, 58.4), (4.4, 47.5)]).difference(
        shapely.Point(30.2, 30.1).buffer(7.3))
    grid = Grid.covering(world.bounds, h)
    wr = rasterize(grid, world)
    cc = wr.coast
    ii, jj = np.nonzero(cc.index)
    assert len(ii) > 50
    for i, j in zip(ii, jj, strict=True):
        c = cc.index[i, j] - 1
        cell = shapely.box(grid.x0 + j * h, grid.y0 + i * h, grid.x0 + (j + 1) * h, grid.y0 + (i + 1) * h)
        part = cell.intersection(world)
        if part.area == 0:
            continue
        x0, y0, x1, y1 = cc.bbox[c] + (grid.x0, grid.y0, grid.x0, grid.y0)
        assert shapely.box(x0, y0, x1, y1).contains(part)
        hull = shapely.Polygon(cc.hull[c, : cc.nhull[c]] + (grid.x0, grid.y0))
        assert hull.buffer(1e-9).contains(part)
        s = h / 8
        for a in range(8):
            for b in range(8):
                sq = shapely.box(cell.bounds[0] + b * s, cell.bounds[1] + a * s,
                                 cell.bounds[0] + (b + 1) * s, cell.bounds[1] + (a + 1) * s)
                if sq.intersection(part).area > 1e-12:
                    assert (int(cc.sub[c]) >> (a * 8 + b)) & 1, (i, j, a, b)
        for side, (lo, hi) in enumerate(cc.edges[c]):
            if lo > hi:
                continue
            xl, yb = cell.bounds[0] - grid.x0, cell.bounds[1] - grid.y0
            seg = {0: [(xl, lo), (xl, hi)], 1: [(xl + h, lo), (xl + h, hi)],
                   2: [(lo, yb), (hi, yb)], 3: [(lo, yb + h), (hi, yb + h)]}[side]
            line = shapely.LineString(np.asarray(seg) + (grid.x0, grid.y0))
            assert world.buffer(1e-9).contains(line), (i, j, side)


def test_band_does_not_depend_on_the_reach():
    """A robot standing still for 400 steps of 25,000 cells of reach (1e7 cells): the
    secure zone is its disk, and the band stays what a short run gives."""
    h = 10.0
    world = shapely.box(0, 0, 1000, 1000)
    grid = Grid.covering(world.bounds, h)
    obs = Observer(rasterize(grid, world), ObserverSettings(detection_range=300.0, intruder_speed=25_000 * h))
    a = np.array([[503.0, 497.0]])
    obs.start(0.0, a)
    truth = shapely.Point(a[0]).buffer(300.0, quad_segs=256)

    def band():
        inner = mask_to_geometry(grid, obs.secure_inner())
        assert inner.difference(truth).area <= 1e-3 * truth.area
        return truth.difference(inner).area / truth.length / h

    obs.update(1.0, a)
    short = band()
    for k in range(2, 401):
        obs.update(float(k), a)
    assert 400 * 25_000 >= 1e7
    assert band() <= short + 0.05
