"""Compressed possible sets (issue 13): every stored plane reads back bit for bit.

The reference is ``np.packbits`` of the masks themselves (what the passes stored before
issue 13), never the planes' own output.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from securezone.observer import ObserverSettings
from securezone.observer.pipeline import run_pass, run_smoother, unpack
from securezone.observer.planes import PackedPlanes
from securezone.world.grid import Grid, rasterize
from securezone.world.sea import World


def _blocky(rng, ny, nx):
    """A possible set like a mission's: the sea ahead of a wavy front, with holes."""
    yy, xx = np.mgrid[0:ny, 0:nx]
    front = nx * rng.uniform(0.2, 0.8) + 5 * np.sin(yy / rng.uniform(3, 20))
    m = xx > front
    for _ in range(5):
        cy, cx, r = rng.uniform(0, ny), rng.uniform(0, nx), rng.uniform(2, 10)
        m &= (yy - cy) ** 2 + (xx - cx) ** 2 > r * r
    return m


@pytest.mark.parametrize("nx", [1, 7, 8, 61, 200])
def test_planes_read_back_bit_for_bit(nx):
    rng = np.random.default_rng(nx)
    ny, K = 37, 9
    masks = [rng.random((ny, nx)) < rng.uniform(0, 1) for _ in range(K // 2)]
    masks += [_blocky(rng, ny, nx) for _ in range(K - len(masks))]
    masks[0][:] = False
    planes = PackedPlanes(K, ny, nx)
    for k in rng.permutation(K):  # any order, as the backward pass writes them
        planes.store_mask(int(k), masks[k])
    ref = np.stack([np.packbits(m, axis=1) for m in masks])
    assert planes.shape == ref.shape and len(planes) == K
    for k in range(K):
        assert planes[k].dtype == np.uint8
        np.testing.assert_array_equal(planes[k], ref[k])
        np.testing.assert_array_equal(planes.mask(k), masks[k])
        np.testing.assert_array_equal(unpack(planes[k], nx), masks[k])
    np.testing.assert_array_equal(planes[-1], ref[-1])
    np.testing.assert_array_equal(np.asarray(planes), ref)
    np.testing.assert_array_equal(np.stack(list(planes)), ref)
    np.testing.assert_array_equal(planes.nonempty(), [m.any() for m in masks])
    assert planes.raw_nbytes == ref.nbytes
    # through the stored buffers (run.npz) and from an old packed array
    again = PackedPlanes.from_buffers(*planes.to_buffers(), ny, nx)
    old = PackedPlanes.from_packed(ref, nx)
    import pickle

    copied = pickle.loads(pickle.dumps(again))
    assert again.nbytes == planes.nbytes
    for k in range(K):
        np.testing.assert_array_equal(again[k], ref[k])
        np.testing.assert_array_equal(old[k], ref[k])
        np.testing.assert_array_equal(copied[k], ref[k])
    # a returned plane is a copy: writing to it does not change what is stored
    p = planes[1]
    p[:] = 0
    np.testing.assert_array_equal(planes[1], ref[1])


def test_planes_refuse_misuse():
    planes = PackedPlanes(3, 4, 10)
    planes.store_mask(0, np.ones((4, 10), bool))
    with pytest.raises(ValueError, match="never stored"):
        planes[1]
    with pytest.raises(IndexError):
        planes[3]
    with pytest.raises(TypeError):
        planes[0:2]
    with pytest.raises(ValueError, match="shape"):
        planes[2] = np.zeros((4, 1), np.uint8)
    with pytest.raises(ValueError, match="never stored"):
        planes.to_buffers()
    with pytest.raises(ValueError, match="offsets"):
        PackedPlanes.from_buffers(np.zeros(5, np.uint8), np.array([0, 3]), 4, 10)


def test_blocky_planes_compress():
    """A mission's possible sets are blocky: a 512 x 512 front compresses well over 10x."""
    rng = np.random.default_rng(0)
    planes = PackedPlanes(4, 512, 512)
    for k in range(4):
        planes.store_mask(k, _blocky(rng, 512, 512))
    assert planes.nbytes * 10 < planes.raw_nbytes


def _scene(coast: bool = False):
    if coast:  # a slanted coast, an island, a width that is no multiple of 8 cells
        geom = shapely.Polygon([(0, 0), (12_330, 0), (12_330, 5_500), (0, 7_000)],
                               holes=[shapely.Point(6_000, 3_500).buffer(700).exterior.coords])
        world = World(geometry=geom, name="coast")
    else:
        world = World.from_bbox(0, 0, 12_000, 7_000)
    grid = Grid.covering(world.bounds, 100.0)
    if coast:
        grid = Grid(x0=grid.x0, y0=grid.y0, h=grid.h, ny=grid.ny, nx=127)
    wr = rasterize(grid, world.geometry)
    times = np.arange(14) * 60.0
    pos = [np.array([[1_000.0 + 600 * k, 2_000.0], [1_000.0 + 600 * k, 5_000.0]]) for k in range(14)]
    return wr, ObserverSettings(detection_range=1_200.0, intruder_speed=1.5), times, pos


@pytest.mark.parametrize("coast", [False, True])
def test_pass_planes_are_the_packed_masks(coast):
    """The planes a pass stores (packed straight from the bounds, ``bound.possible_packed``)
    equal ``np.packbits(O & ~inner)`` of the masks the same pass returns for every sample
    (``keep``, ``bound.secure_masks``), forward and backward: what the uncompressed stack
    held before issue 13."""
    wr, s, times, pos = _scene(coast)
    if coast:
        assert wr.grid.nx % 8 != 0 and (~wr.outer).any()
    K = len(times)
    for reverse in (False, True):
        res = run_pass(wr, s, times, pos, reverse=reverse, keep=range(K), store_possible=True)
        assert isinstance(res.possible, PackedPlanes)
        for k in range(K):
            ref = np.packbits(wr.outer & ~res.kept[k][0], axis=1)
            np.testing.assert_array_equal(res.possible[k], ref)
        assert 0 < res.possible.nbytes < res.possible.raw_nbytes


def test_smoother_areas_from_the_masks():
    """The smoother's areas, combined plane by plane, equal those of the kept masks."""
    wr, s, times, pos = _scene()
    K = len(times)
    sm = run_smoother(wr, s, times, pos, keep=range(K))
    frac = wr.fraction
    for k in range(K):
        both = ~sm.forward.kept[k][0] & ~sm.backward.kept[k][0] & wr.outer
        ref = (frac.sum(dtype=np.float64) - frac[both].sum(dtype=np.float64)) * wr.grid.cell_area
        assert sm.smoothed_area[k] == ref
    last = wr.outer & (sm.forward.kept[K - 1][0] | sm.backward.kept[K - 1][0])
    np.testing.assert_array_equal(sm.smoothed_last, last)
