"""Run the guaranteed observer, the paper's baseline and the oracle side by side.

Used by ``test_oracle.py`` and ``benchmarks/accuracy.py``. The oracle (``oracle.py``)
is the judge; this module only steps the three together and measures the cell
masks of the observers against the oracle's secure zone at chosen steps.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import shapely

from securezone.observer import Observer, ObserverSettings
from securezone.observer.baseline import BaselineObserver
from securezone.world.grid import Grid, rasterize

from . import observer as orc
from .scenarios import Scenario


@dataclass(frozen=True)
class Snapshot:
    """Measurements at one step ``k`` (areas in m², bands in cells)."""

    k: int
    inner: orc.Comparison
    outer: orc.Comparison
    baseline: orc.Comparison
    inner_not_outer: int  #: cells reported by the inner but not by the outer approximation
    secure_area: float  #: ``Observer.secure_area()``
    secure_area_outer: float  #: ``Observer.secure_area_outer()``
    baseline_area: float  #: ``BaselineObserver.secure_area()``


@dataclass
class CaseResult:
    """Snapshots of one scenario run, and the seconds each implementation took."""

    scenario: Scenario
    grid: Grid
    snapshots: dict[int, Snapshot] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def last(self) -> Snapshot:
        return self.snapshots[max(self.snapshots)]


def centre_mask(grid: Grid, world) -> np.ndarray:
    """Cells whose centre lies in the closed world (the baseline's picture of O)."""
    xc, yc = grid.centers()
    return shapely.intersects_xy(world, xc[None, :], yc[:, None])


def simulate(scenario: Scenario, checkpoints: Iterable[int] | None = None) -> CaseResult:
    """Step oracle, observer and baseline over the scenario; measure at ``checkpoints``.

    ``checkpoints`` are step indices (negative counts from the end); default: every
    25th step and the last.
    """
    s = scenario
    n = s.steps
    if checkpoints is None:
        checkpoints = list(range(0, n, 25)) + [n - 1]
    want = {k % n for k in checkpoints}
    grid = Grid.covering(s.world.bounds, s.h)
    wr = rasterize(grid, s.world)
    settings = ObserverSettings(detection_range=s.d, intruder_speed=s.vbar, position_error=0.0)
    oracle = orc.Oracle(s.world, s.d, s.vbar)
    obs = Observer(wr, settings)
    base = BaselineObserver(wr, settings, world_mask=centre_mask(grid, s.world))
    res = CaseResult(s, grid)
    secs = {"oracle": 0.0, "observer": 0.0, "baseline": 0.0}
    impls = (("oracle", oracle), ("observer", obs), ("baseline", base))
    for k, (t, p) in enumerate(zip(s.times, s.positions, strict=True)):
        for key, impl in impls:
            t0 = time.perf_counter()
            if k == 0:
                impl.start(t, p)
            else:
                impl.update(t, p)
            secs[key] += time.perf_counter() - t0
        if k in want:
            sec = oracle.secure()
            inner, outer = obs.secure_inner(), obs.secure_outer()
            g = grid

            def cmp(mask, sec=sec, g=g):
                return orc.compare(mask, g.x0, g.y0, g.h, s.world, sec)

            res.snapshots[k] = Snapshot(
                k=k,
                inner=cmp(inner),
                outer=cmp(outer),
                baseline=cmp(base.secure_inner()),
                inner_not_outer=int(np.count_nonzero(inner & ~outer)),
                secure_area=obs.secure_area(),
                secure_area_outer=obs.secure_area_outer(),
                baseline_area=base.secure_area(),
            )
    res.seconds = secs
    return res
