"""The paper's plain baseline: it does what the paper says (and no more)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import pytest
import shapely

from securezone.observer.baseline import (
    BaselineObserver,
    baseline_loop,
    centres_in_disks,
    ellipse_kernel,
    kernel_radius,
)
from securezone.world.grid import Grid, rasterize


@dataclass(frozen=True)
class Settings:
    detection_range: float
    intruder_speed: float
    position_error: float = 0.0


def _world():
    world = shapely.Polygon([(1.3, 0.7), (97.1, 3.3), (92.4, 61.2), (4.6, 58.9)])
    grid = Grid.covering(world.bounds, 1.5)
    return world, grid, rasterize(grid, world)


def test_kernel_radius_rounds_half_up():
    assert kernel_radius(0.49, 1.0) == 0
    assert kernel_radius(0.5, 1.0) == 1
    assert kernel_radius(2.5, 1.0) == 3
    assert kernel_radius(3.7 * 2.0, 2.0) == 4
    assert ellipse_kernel(2).sum(axis=1).tolist() == [1, 5, 5, 5, 1]


def test_centres_in_disks_brute_force():
    grid = Grid(x0=-2.0, y0=1.0, h=0.5, ny=40, nx=50)
    rng = np.random.default_rng(0)
    pos = rng.uniform([-4, -1], [24, 22], size=(6, 2))
    got = centres_in_disks(grid, pos, 3.3)
    xc, yc = grid.centers()
    d2 = (xc[None, :, None] - pos[:, 0]) ** 2 + (yc[:, None, None] - pos[:, 1]) ** 2
    assert np.array_equal(got, (d2 <= 3.3**2).any(axis=2))
    assert not centres_in_disks(grid, pos, -1.0).any()
    assert not centres_in_disks(grid, np.zeros((0, 2)), 3.0).any()


def test_class_matches_bare_loop_with_opencv_disks():
    world, grid, wr = _world()
    rng = np.random.default_rng(1)
    times = np.cumsum(rng.uniform(0.2, 3.0, 30))
    pos = [rng.uniform([0, 0], [100, 60], size=(int(rng.integers(0, 5)), 2)) for _ in times]
    wm = (wr.fraction >= 0.5).astype(np.uint8)
    obs = BaselineObserver(wr, Settings(detection_range=6.0, intruder_speed=1.1), draw="opencv")
    for k, (t, p) in enumerate(zip(times, pos, strict=True)):
        (obs.start if k == 0 else obs.update)(t, p)
    x = baseline_loop(wm, pos, times, 6.0, 1.1, grid.h, grid.x0, grid.y0)
    assert np.array_equal(obs.possible(), x.astype(bool))
    assert np.array_equal(obs.secure_inner(), wm.astype(bool) & ~x.astype(bool))
    assert obs.secure_area() == pytest.approx(wr.area_of(obs.secure_inner()))


def test_no_dilation_when_the_radius_rounds_to_zero():
    """The paper's flaw: vbar dt < h/2 leaves X frozen."""
    world, grid, wr = _world()
    obs = BaselineObserver(wr, Settings(detection_range=10.0, intruder_speed=0.7))
    obs.start(0.0, np.array([[50.0, 30.0]]))
    s0 = obs.secure_inner().copy()
    for k in range(1, 50):
        obs.update(float(k), np.zeros((0, 2)))  # vbar dt = 0.7 m < h/2 = 0.75 m
    assert np.array_equal(obs.secure_inner(), s0) and s0.sum() > 100


def test_one_step_is_dilate_and_disks():
    world, grid, wr = _world()
    wm = wr.fraction >= 0.5
    obs = BaselineObserver(wr, Settings(detection_range=9.0, intruder_speed=2.0, position_error=1.0))
    p0, p1 = np.array([[40.0, 30.0]]), np.array([[60.0, 25.0]])
    obs.start(0.0, p0)
    x0 = wm & ~centres_in_disks(grid, p0, 8.0)
    assert np.array_equal(obs.possible(), x0)
    obs.update(1.6, p1)  # vbar dt = 3.2 m = 2.13 cells -> r = 2
    grown = cv2.dilate(x0.astype(np.uint8), ellipse_kernel(2)).astype(bool)
    assert np.array_equal(obs.possible(), grown & wm & ~centres_in_disks(grid, p1, 8.0))


def test_bad_use():
    world, grid, wr = _world()
    obs = BaselineObserver(wr, Settings(detection_range=5.0, intruder_speed=1.0))
    with pytest.raises(RuntimeError):
        obs.update(1.0, np.zeros((0, 2)))
    obs.start(1.0, np.zeros((0, 2)))
    with pytest.raises(ValueError):
        obs.update(1.0, np.zeros((0, 2)))
    with pytest.raises(ValueError):
        obs.update(2.0, np.zeros((3, 3)))
    with pytest.raises(ValueError):
        baseline_loop(wr.inner.astype(np.uint8), [np.zeros((0, 2))] * 2, [0.0, 0.0], 1, 1, 1, 0, 0)
