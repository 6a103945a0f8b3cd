"""Failures (issue 14) against the independent shapely oracle (``oracle.py``).

Two lines of robots sweep a closed 12 x 4 km box eastwards, the second 3 km behind the
first. The observer gets only what :func:`securezone.fleet.failures.reported_mask` lets
through; the oracle sees exactly the reported disks (a drifting robot: disks of
``d - error_m``, what is certain of a robot known to within ``error_m``).
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from oracles import observer as orc
from securezone.fleet.failures import Failure, position_errors, reported_mask
from securezone.observer import ObserverSettings
from securezone.observer.pipeline import run_pass, unpack
from securezone.world.grid import Grid, rasterize

WX, WY = 12000.0, 4000.0
D, VBAR, DT, V, H = 1000.0, 1.0, 60.0, 5.0, 100.0
WORLD = shapely.box(0, 0, WX, WY)
YS = np.arange(0.0, WY + 1, 800.0)  # 6 robots a line, waist 2 sqrt(d² - 400²) = 1833 m
TIMES = DT * np.arange(int(3600 / DT) + 1)


def _fleet() -> np.ndarray:
    """``(K, 12, 2)``: robots 0-5 lead from x = 0, robots 6-11 follow from x = -3 km."""
    x0 = np.r_[np.zeros(len(YS)), np.full(len(YS), -3000.0)]
    y = np.r_[YS, YS]
    xs = x0[None, :] + V * TIMES[:, None]
    return np.stack([xs, np.broadcast_to(y, xs.shape)], axis=-1)


POS = _fleet()


def _observe(failures, *, with_errors=True):
    """The observer on the reported positions, with each report's error bound (a
    drifting robot: ``error_m``); ``with_errors=False`` forgets the bounds (wrong)."""
    grid = Grid.covering(WORLD.bounds, H)
    wr = rasterize(grid, WORLD)
    rep = reported_mask(failures, TIMES, POS.shape[1])
    err = position_errors(failures, TIMES, POS.shape[1])
    res = run_pass(wr, ObserverSettings(detection_range=D, intruder_speed=VBAR), TIMES,
                   [POS[k][rep[k]] for k in range(len(TIMES))], store_possible=True,
                   errors=[err[k][rep[k]] for k in range(len(TIMES))] if with_errors else None)
    return wr, rep, res


class _FailureOracle(orc.Oracle):
    """The oracle of eq. (2) with the reported disks only; drift: radius ``d - error_m``."""

    failures: tuple = ()

    def see(self, k: int, rep: np.ndarray) -> shapely.Geometry:
        t = TIMES[k]
        shrunk = {f.robot: f.error_m for f in self.failures if f.kind == "drift" and f.active(t)}
        plain = rep[k].copy()
        plain[list(shrunk)] = False
        parts = [orc.disks(POS[k][plain], self.d, self.quad_segs)]
        for i, e in shrunk.items():
            if e < self.d:
                parts.append(orc.disks(POS[k][i:i + 1], self.d - e, self.quad_segs))
        return shapely.union_all(parts)


def _oracle(failures, keep):
    """Oracle secure zones ``{k: S_k}``: the plain disks of the reported robots, and the
    ``d - error_m`` disks of the drifting ones."""
    o = _FailureOracle(WORLD, D, VBAR)
    o.failures = tuple(failures)
    rep = reported_mask(failures, TIMES, POS.shape[1])
    out = {}
    for k in range(len(TIMES)):
        seen = o.see(k, rep)
        if k == 0:
            o.X = shapely.difference(o.world, seen)
        else:
            grown = shapely.intersection(o.world, shapely.buffer(o.X, VBAR * DT, quad_segs=o.quad_segs))
            o.X = shapely.difference(grown, seen)
        if k in keep:
            out[k] = shapely.difference(o.world, o.X)
    return out


CASES = {
    "silent": [Failure(robot=i, at=900, kind="silent", **{"for": 900}) for i in (1, 2, 3, 4)],
    "stop": [Failure(robot=i, at=900, kind="stop") for i in (2, 3)],
    "drift": [Failure(robot=i, at=900, kind="drift", error_m=400, **{"for": 900}) for i in (2, 3)],
    # a drift as large as the range: that robot sees nothing certain
    "drift-blind": [Failure(robot=i, at=900, kind="drift", error_m=D, **{"for": 900}) for i in (2, 3)],
}
KEEP = [10, 15, 20, 25, 30, 40, 50, 60]


@pytest.mark.parametrize("kind", sorted(CASES))
def test_failures_never_overclaim(kind):
    """The reported secure zone stays inside the oracle's, through every failure kind."""
    fl = CASES[kind]
    wr, rep, res = _observe(fl)
    g = wr.grid
    want = _oracle(fl, set(KEEP))
    for k in KEEP:
        inner = wr.outer & ~unpack(res.possible[k], g.nx)
        c = orc.compare(inner, g.x0, g.y0, g.h, WORLD, want[k])
        assert c.violation <= 1e-3 * max(c.oracle_area, g.h ** 2), (kind, k, c.violation_pct)
    assert c.reported_area > 0.5 * WORLD.area  # not vacuous: the trailing line re-sweeps


def test_the_oracle_check_can_fail():
    """Feeding the silent robots' true positions to the observer overclaims against the
    oracle of what was reported: the check above is not vacuous."""
    fl = CASES["silent"]
    wr, _, res = _observe([])
    g = wr.grid
    want = _oracle(fl, {30})
    inner = wr.outer & ~unpack(res.possible[30], g.nx)
    c = orc.compare(inner, g.x0, g.y0, g.h, WORLD, want[30])
    assert c.violation > 0.01 * c.oracle_area


def test_silent_span_shrinks_where_an_intruder_could_pass_and_grows_back():
    """Four of the lead line's six robots go silent for 15 min: X flows back through the
    gap into what was proven secure before (cells lost = the oracle's loss, up to one cell
    along its rim); once the trailing line has passed, everything is secure again."""
    fl = CASES["silent"]
    wr, _, res = _observe(fl)
    g = wr.grid
    want = _oracle(fl, {14, 20, 40})

    def secure(k):
        return wr.outer & ~unpack(res.possible[k], g.nx)

    s14 = secure(14)  # t = 840 s, before the silence starts at 900 s
    lost = s14 & ~secure(20)
    lost_g = shapely.intersection(orc.cells_to_geometry(lost, g.x0, g.y0, g.h), WORLD)
    oracle_lost = shapely.difference(want[14], want[20])
    assert oracle_lost.area > 0.3e6 and lost_g.area > 0.3e6  # it really shrinks
    rim = g.h * oracle_lost.length  # one cell along the lost region's boundary
    # lost where the oracle still says secure, and lost by the oracle but not here
    assert shapely.intersection(lost_g, want[20]).area <= rim
    assert shapely.difference(oracle_lost, orc.cells_to_geometry(lost, g.x0, g.y0, g.h)).area <= rim
    # grows back: the trailing line re-sweeps the leak
    s40 = secure(40)
    assert not (s14 & ~s40).any()
    assert wr.area_of(s40) >= 0.99 * wr.area


def test_a_drifting_robot_observes_a_shrunk_disk():
    """Drift keeps the robot's ``d - error_m`` disk: between the zone of dropped reports
    (a blind drift) and the zone of the exact positions, strictly; forgetting the error
    bound (full disks around the drifting robots) overclaims against the oracle."""
    g = None
    areas = {}
    for kind in ("drift", "drift-blind"):
        wr, _, res = _observe(CASES[kind])
        g = wr.grid
        areas[kind] = res.secure_area[25]
    wr, _, exact = _observe([])
    assert areas["drift-blind"] < areas["drift"] < exact.secure_area[25]
    # the shrunk disks seal more than nothing: at least a few cells
    assert areas["drift"] - areas["drift-blind"] > 10 * g.h ** 2
    want = _oracle(CASES["drift"], {25})
    wr, _, wrong = _observe(CASES["drift"], with_errors=False)
    inner = wr.outer & ~unpack(wrong.possible[25], g.nx)
    c = orc.compare(inner, g.x0, g.y0, g.h, WORLD, want[25])
    assert c.violation > 1e-3 * c.oracle_area
