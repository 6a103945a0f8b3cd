"""A Run survives save and load unchanged (lon/lat and metric worlds, with and without sets)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from securezone.errors import InputError
from securezone.observer import ObserverSettings
from securezone.observer.pipeline import run_pass
from securezone.proof.run import PossibleSets, Run
from securezone.world.grid import Grid, rasterize
from securezone.world.sea import World


def _run(world: World, store: bool) -> Run:
    grid = Grid.covering(world.bounds, 200.0)
    wr = rasterize(grid, world.geometry)
    x0, y0, x1, y1 = world.bounds
    times = np.arange(6) * 60.0
    pos = [np.array([[x0 + (x1 - x0) * (0.2 + 0.1 * k), (y0 + y1) / 2]]) for k in range(6)]
    s = ObserverSettings(detection_range=900.0, intruder_speed=1.0)
    res = run_pass(wr, s, times, pos, store_possible=True)
    return Run(world=world, grid=grid, detection_range=900.0, intruder_speed=1.0,
               position_error=0.0, times=times, pos_t=times, pos_x=np.array([p[0, 0] for p in pos]),
               pos_y=np.array([p[0, 1] for p in pos]), pos_robot=np.array(["a"] * 6),
               possible=res.possible if store else None, meta={"command": "test"})


@pytest.mark.parametrize("geographic", [False, True])
@pytest.mark.parametrize("store", [True, False])
def test_save_load_roundtrip(tmp_path, geographic, store):
    if geographic:
        world = World.from_lonlat(shapely.box(-4.6, 48.3, -4.5, 48.36), name="box")
    else:
        world = World.from_bbox(0, 0, 8000, 5000)
    run = _run(world, store)
    run.save(tmp_path, extra={"open_boundary": False})
    back = Run.load(tmp_path)
    assert back.path == tmp_path and back.meta["command"] == "test"
    assert back.grid == run.grid and back.detection_range == run.detection_range
    assert back.world.geometry.equals_exact(run.world.geometry, 0.0)
    assert back.world.frame.geographic == geographic
    for name in ("times", "pos_t", "pos_x", "pos_y", "pos_robot"):
        np.testing.assert_array_equal(getattr(back, name), getattr(run, name))
    sets = PossibleSets(back)  # recomputed by the observer when the run kept only the tracks
    ref = PossibleSets(_run(world, True))
    for k in range(len(run.times)):
        np.testing.assert_array_equal(sets.mask(k), ref.mask(k))
    assert sets.mask(0).shape == run.grid.shape
    assert sets.secure(5).sum() > sets.secure(0).sum() > 0  # the robot swept something


def test_load_refuses_what_is_not_a_run(tmp_path):
    with pytest.raises(InputError, match="not a securezone run folder"):
        Run.load(tmp_path)
