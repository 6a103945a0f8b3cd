"""Irregular per-robot fixes merged onto the observer's sample times are sound.

The judge is the exact shapely recursion of eq. (2) (``tests/observer/oracle.py``) run
on every fix at its own time, advanced to each observer sample time; the observer runs
on the merged samples of :func:`securezone.io.samples.merge_samples`. A control run that
delays fixes without shrinking the disks must be caught, so the test can fail.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from oracles import observer as orc
from securezone.errors import InputError
from securezone.io.samples import merge_samples
from securezone.observer import ObserverSettings
from securezone.observer.pipeline import run_pass, unpack
from securezone.world.grid import Grid, rasterize

W, H_, CELL = 3000.0, 2000.0, 50.0
D, VBAR = 300.0, 2.0


def _fleet(seed=3):
    """Three robots sweeping left to right, each logged at its own irregular times."""
    rng = np.random.default_rng(seed)
    t, r, x, y = [], [], [], []
    for i, y0 in enumerate((300.0, 800.0, 1300.0)):
        ti = np.cumsum(rng.uniform(8.0, 45.0, 40))
        ti = ti[ti < 600.0]
        t.append(ti)
        r.append(np.full(len(ti), f"r{i}"))
        x.append(100.0 + 4.5 * ti)
        y.append(y0 + 250.0 * np.sin(ti / 60.0 + i))
    return np.concatenate(t), np.concatenate(r), np.concatenate(x), np.concatenate(y)


def _oracle_at(world, t, x, y, when):
    """Exact secure zone at each time of ``when``: every fix at its own time."""
    fix_times = np.unique(t)
    events = np.union1d(fix_times, when)
    o = orc.Oracle(world, D, VBAR, mode="outer")
    out = {}
    for k, te in enumerate(events):
        sel = t == te
        pts = np.column_stack([x[sel], y[sel]])
        o.start(te, pts) if k == 0 else o.update(te, pts)
        if te in when:
            out[float(te)] = o.secure()
    return out


def _check(period, shrink=True):
    t, r, x, y = _fleet()
    world = shapely.box(0, 0, W, H_)
    grid = Grid.covering(world.bounds, CELL)
    wr = rasterize(grid, world)
    m = merge_samples(t, r, x, y, intruder_speed=VBAR, detection_range=D, sample_period=period)
    settings = ObserverSettings(
        detection_range=D, intruder_speed=VBAR, position_error=m.range_loss_m if shrink else 0.0
    )
    res = run_pass(wr, settings, m.times, m.positions, store_possible=True)
    # the oracle starts at the first fix; an observer sample before it does not exist
    check = m.times[np.linspace(len(m.times) // 3, len(m.times) - 1, 4).astype(int)]
    exact = _oracle_at(world, t, x, y, check)
    worst = 0.0
    for tk in check:
        k = int(np.flatnonzero(m.times == tk)[0])
        inner = wr.outer & ~unpack(res.possible[k], grid.nx)
        c = orc.compare(inner, grid.x0, grid.y0, grid.h, world, exact[float(tk)])
        assert c.oracle_area > 0.1 * world.area  # the fleet has proven a good part
        worst = max(worst, c.violation_pct)
    return m, worst


def test_fixes_at_their_own_times_are_sound():
    m, worst = _check(None)
    assert m.delay_max_s == 0 and m.range_loss_m == 0
    assert worst < 0.1


@pytest.mark.parametrize("period", [30.0, 60.0])
def test_delayed_fixes_with_shrunk_disks_are_sound(period):
    m, worst = _check(period)
    assert 0 < m.delay_max_s <= period and m.range_loss_m == pytest.approx(VBAR * m.delay_max_s)
    assert np.all(np.diff(m.times) >= period - 1e-9)
    assert worst < 0.1


def test_delayed_fixes_without_the_shrink_are_caught():
    _, worst = _check(60.0, shrink=False)
    assert worst > 0.1  # the oracle sees the unsound merge: the checks above can fail


def test_merge_never_moves_a_fix_earlier_and_refuses_long_periods():
    t = np.array([0.0, 0.1, 29.999999, 30.0, 30.000001, 95.0])
    m = merge_samples(
        t, np.array(list("abcdef")), t, t, intruder_speed=1.0, detection_range=100.0, sample_period=30.0
    )
    order = np.argsort(m.robot)
    assert np.all(m.t[order] >= t) and np.all(m.t[order] - t < 30.0 + 1e-9)
    with pytest.raises(InputError, match="--sample-period"):
        merge_samples(
            t, np.array(list("abcdef")), t, t, intruder_speed=1.0, detection_range=10.0, sample_period=30.0
        )
