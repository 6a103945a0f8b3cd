"""The guaranteed observer against an independent vector-geometry oracle (issue 2).

For every scenario of ``scenarios.py`` and ``vbar·dt`` in {0.1, 0.4, 1, 3.7} cells (and
irregular times spanning 0.1-3.7 cells), at every 25th step and the last:

- the inner approximation lies inside the oracle's secure zone S (violation area
  under 0.1% of S: the oracle's inscribed arcs, see ``oracle.py``);
- it misses at most a band of 2 cells: ``area(S) - area(reported ∩ S) <= 2 h perimeter(S)``;
- the outer approximation contains S (up to the same 0.1%).

The paper's baseline is run on the same scenarios; its numbers are recorded, not
asserted, except that it must be shown *not* to be guaranteed. The 1,000-step
no-growth checks are marked ``slow``.
"""

from __future__ import annotations

import functools
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely

from oracles import harness
from oracles import observer as orc
from oracles import scenarios as sc

#: allowed violation, and allowed miss of the outer approximation, relative to area(S)
TOL = 1e-3
#: allowed missed band, in cells
BAND = 2.0

CASES = sc.default_cases()
IDS = [f"{n}-{'irregular' if c is None else c}" for n, c in CASES]


@functools.cache
def result(name: str, c: float | None) -> harness.CaseResult:
    return harness.simulate(sc.make(name, c))


def _label(r: harness.CaseResult) -> str:
    return f"{r.scenario.name} vbar*dt={r.scenario.label()} cells"


# --- the guaranteed observer -----------------------------------------------------------
@pytest.mark.parametrize(("name", "c"), CASES, ids=IDS)
def test_inner_inside_oracle(name, c, record_property):
    r = result(name, c)
    worst = max(r.snapshots.values(), key=lambda s: s.inner.violation_pct)
    print(f"{_label(r)}: worst inner violation {worst.inner.violation_pct:.4f}% at step {worst.k}")
    record_property("inner_violation_pct", worst.inner.violation_pct)
    for s in r.snapshots.values():
        ok = s.inner.violation <= TOL * s.inner.oracle_area
        assert ok, (
            f"step {s.k}: {s.inner.violation:.1f} m² reported secure outside the oracle's S "
            f"({s.inner.violation_pct:.3f}% of {s.inner.oracle_area:.0f} m²)"
        )


@pytest.mark.parametrize(("name", "c"), CASES, ids=IDS)
def test_inner_misses_at_most_two_cells(name, c, record_property):
    r = result(name, c)
    bands = {k: s.inner.band for k, s in r.snapshots.items()}
    by_step = ", ".join(f"{k}: {b:.2f}" for k, b in bands.items())
    print(f"{_label(r)}: missed band (cells) by step {by_step}")
    record_property("inner_band_cells", r.last.inner.band)
    for s in r.snapshots.values():
        ok = s.inner.missed <= BAND * s.inner.h * s.inner.perimeter
        assert ok, (
            f"step {s.k}: missed {s.inner.missed:.0f} m² = a band of {s.inner.band:.2f} cells "
            f"along {s.inner.perimeter:.0f} m of S's boundary (at most {BAND:g})"
        )


@pytest.mark.parametrize(("name", "c"), CASES, ids=IDS)
def test_outer_contains_oracle(name, c, record_property):
    r = result(name, c)
    misses = ", ".join(
        f"{k}: {100 * s.outer.missed / s.outer.oracle_area:.3f}%" for k, s in r.snapshots.items()
    )
    print(f"{_label(r)}: outer exceeds S by {r.last.outer.excess:.2f} cells; misses {misses}")
    record_property("outer_band_cells", r.last.outer.excess)
    for s in r.snapshots.values():
        ok = s.outer.missed <= TOL * s.outer.oracle_area
        assert ok, (
            f"step {s.k}: {s.outer.missed:.0f} m² of the oracle's S "
            f"({100 * s.outer.missed / s.outer.oracle_area:.2f}%) is outside the outer approx."
        )


@pytest.mark.parametrize(("name", "c"), CASES, ids=IDS)
def test_inner_within_outer(name, c):
    """Self-consistency: a guaranteed secure cell may hold truly secure points."""
    r = result(name, c)
    for s in r.snapshots.values():
        n = s.inner_not_outer
        assert n == 0, f"step {s.k}: {n} inner cells not in the outer approximation"


@pytest.mark.parametrize(("name", "c"), CASES, ids=IDS)
def test_reported_areas_match_the_masks(name, c):
    """``secure_area()`` and ``secure_area_outer()`` are the areas of O ∩ their cells."""
    r = result(name, c)
    for s in r.snapshots.values():
        assert s.secure_area == pytest.approx(s.inner.reported_area, rel=1e-6, abs=1e-6)
        assert s.secure_area_outer == pytest.approx(s.outer.reported_area, rel=1e-6, abs=1e-6)
        assert s.baseline_area == pytest.approx(s.baseline.reported_area, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("name", ["static", "line", "ring", "chain", "irregular"])
def test_rasterization_is_exact_on_the_scenarios(name):
    """The observer's world raster (``securezone.world.grid.rasterize``) checked cell by cell."""
    from securezone.world.grid import Grid, rasterize

    s = sc.make(name, 1.0)
    grid = Grid.covering(s.world.bounds, s.h)
    wr = rasterize(grid, s.world)
    ii, jj = np.mgrid[0 : grid.ny, 0 : grid.nx]
    h = grid.h
    x, y = grid.x0 + jj * h, grid.y0 + ii * h
    boxes = shapely.box(x, y, x + h, y + h)
    assert np.array_equal(wr.inner, shapely.covers(s.world, boxes))
    assert np.array_equal(wr.outer, shapely.intersects(s.world, boxes))
    frac = shapely.area(shapely.intersection(boxes, s.world)) / h**2
    assert np.abs(frac - wr.fraction).max() < 1e-6


# --- the paper's baseline -------------------------------------------------------------
@pytest.mark.parametrize(("name", "c"), CASES, ids=IDS)
def test_baseline_is_measured(name, c, record_property):
    """The oracle catches the paper's plain recipe (not guaranteed) claiming area that is not
    secure, on every scenario, where the guaranteed observer claims none: the oracle can fail."""
    r = result(name, c)
    b, g = r.last.baseline, r.last.inner
    print(
        f"{_label(r)}: baseline violation {b.violation_pct:.3f}% band {b.band:.2f} cells | "
        f"guaranteed violation {g.violation_pct:.4f}% band {g.band:.2f} cells"
    )
    record_property("baseline_violation_pct", b.violation_pct)
    record_property("baseline_band_cells", b.band)
    assert b.violation_pct > 0.1, "the oracle no longer sees the baseline's violations"
    assert g.violation_pct < 1e-9  # GEOS rounding only


@pytest.mark.parametrize(
    ("name", "c", "why"),
    [
        ("static", 1.0, "cells whose centre is in a disk are counted as seen"),
        ("line", 0.4, "round(vbar dt / h) = 0: X is never dilated"),
        ("ring", 3.7, "pixels as points and an elliptic kernel of 4 cells for 3.7"),
    ],
)
def test_baseline_is_not_guaranteed(name, c, why):
    """The paper's plain recipe reports secure cells where an intruder can be."""
    b = result(name, c).last.baseline
    print(f"{name} vbar*dt={c}: baseline violation {b.violation_pct:.2f}% ({why})")
    assert b.violation > TOL * b.oracle_area


# --- no growth of the band ----------------------------------------------------------------
#: periodic motions for the no-growth check: (name, vbar·dt, pairs of steps in phase)
LONG = [
    ("ring", 0.4, ((99, 999), (149, 949))),
    ("ring", 1.0, ((99, 999), (149, 949))),
    ("wiper", 1.0, ((99, 999), (149, 949))),
    # a barrier only 1.24x faster than vbar, sweeping back and forth (period 200)
    ("shuttle", 1.0, ((199, 999), (99, 899))),
]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "c", "pairs"), LONG, ids=[f"{n}-{c}" for n, c, _ in LONG])
def test_band_does_not_grow(name, c, pairs):
    """Band at step 100 (or 200) vs step 1,000, at the same phase of a periodic motion.

    The ring is also compared at its smallest (steps 150 and 950), where the band is
    widest; the shuttle also half-way through its sweep (steps 100 and 900).
    """
    steps = sorted({k for pair in pairs for k in pair})
    r = harness.simulate(sc.make(name, c, steps=1000), checkpoints=steps)
    for early, late in pairs:
        s0, s1 = r.snapshots[early], r.snapshots[late]
        print(
            f"{_label(r)}: band {s0.inner.band:.2f} cells at step {early + 1}, "
            f"{s1.inner.band:.2f} at step {late + 1}; violation {s1.inner.violation_pct:.4f}%"
        )
        ok_v = s1.inner.violation <= TOL * s1.inner.oracle_area
        assert ok_v, f"violation {s1.inner.violation_pct:.4f}% at step {late + 1}"
        ok_g = s1.inner.band <= s0.inner.band + 0.1
        assert ok_g, f"band grew from {s0.inner.band:.2f} to {s1.inner.band:.2f} cells"
        ok_b = s1.inner.band <= BAND
        assert ok_b, f"band {s1.inner.band:.2f} cells at step {late + 1} (at most {BAND:g})"


# --- the oracle itself ------------------------------------------------------------------
def test_oracle_static_robot_is_its_disk():
    s = sc.static(1.0, steps=12)
    disk = shapely.intersection(s.world, orc.disks(s.positions[0], s.d, 32))
    for k, sec in orc.run(s.world, s.times, s.positions, s.d, s.vbar, keep=range(12)).items():
        assert shapely.symmetric_difference(sec, disk).area < 1e-9 * disk.area, k


def test_oracle_front_moves_at_vbar():
    """No robot after t0: S is the disk shrinking at exactly vbar."""
    world = shapely.box(-100, -100, 100, 100)
    d, vbar = 40.0, 3.0
    times = np.array([0.0, 1.0, 2.5, 4.0, 7.0])
    pos = [np.array([[0.3, -0.2]])] + [np.zeros((0, 2))] * 4
    got = orc.run(world, times, pos, d, vbar, quad_segs=64, keep=range(5))
    for k, t in enumerate(times):
        expect = math.pi * (d - vbar * t) ** 2
        assert got[k].area == pytest.approx(expect, rel=2e-3), k


def test_oracle_modes_bracket_plain():
    s = sc.ring(1.0, steps=30)
    areas = {}
    secs = {}
    for mode in ("inner", "plain", "outer"):
        secs[mode] = orc.run(s.world, s.times, s.positions, s.d, s.vbar, mode=mode)[29]
        areas[mode] = secs[mode].area
    assert areas["inner"] < areas["plain"] < areas["outer"]
    assert shapely.difference(secs["inner"], secs["outer"]).area < 1e-9 * areas["plain"]
    # the arcs' bias is small: well under the 0.1% tolerance of the tests
    assert (areas["outer"] - areas["inner"]) / areas["plain"] < 1e-3


def test_circumscribed_arcs_contain_the_circles():
    fine = shapely.Point(0, 0).buffer(10.0, quad_segs=2048)
    assert orc.disks(np.zeros((1, 2)), 10.0 * orc.circumscribe(32), 32).contains(fine)
    sq = shapely.Polygon([(0, 0), (7, 1), (8, 9), (-1, 5)])
    fine = sq.buffer(3.0, quad_segs=2048)
    assert sq.buffer(3.0 * orc.circumscribe(32, joins=True), quad_segs=32).contains(fine)
    assert not sq.buffer(3.0, quad_segs=32).contains(fine)  # plain arcs are inscribed


def test_cells_to_geometry_matches_grid_module():
    """The oracle's own cell polygons equal ``securezone.world.grid.mask_to_geometry``."""
    from securezone.world.grid import Grid, mask_to_geometry

    rng = np.random.default_rng(3)
    grid = Grid(x0=-3.7, y0=12.1, h=0.7, ny=37, nx=53)
    for p in (0.05, 0.5, 0.95):
        mask = rng.random(grid.shape) < p
        mine = orc.cells_to_geometry(mask, grid.x0, grid.y0, grid.h)
        theirs = mask_to_geometry(grid, mask)
        assert mine.area == pytest.approx(mask.sum() * grid.h**2, rel=1e-9)
        assert shapely.symmetric_difference(mine, theirs).area < 1e-9 * mine.area


def test_oracle_imports_nothing_from_securezone():
    here = Path(__file__).resolve().parents[1]
    code = (
        f"import sys; sys.path.insert(0, {str(here)!r}); from oracles import observer; "
        "bad = [m for m in sys.modules if m.startswith('securezone')]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
