"""Compressed possible sets (issue 13): every stored plane reads back bit for bit.

The reference is ``np.packbits`` of the masks themselves (what the passes stored before
issue 13), never the planes' own output.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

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


@settings(max_examples=60, deadline=None)
@given(ny=st.integers(1, 150), nx=st.integers(1, 200), seed=st.integers(0, 2**31 - 1))
def test_tiled_planes_read_back_bit_for_bit(ny, nx, seed):
    """Tiles of every class (no bit, every bit, stored) at every edge size: the grid's
    last tile row and column cut anywhere, the row's last byte padded by np.packbits."""
    rng = np.random.default_rng(seed)
    m = rng.random((ny, nx)) < 0.5
    for _ in range(rng.integers(0, 4)):  # whole blocks set or cleared, across tile borders
        i0, j0 = rng.integers(0, ny), rng.integers(0, nx)
        m[i0:i0 + rng.integers(1, 130), j0:j0 + rng.integers(1, 130)] = rng.random() < 0.5
    if rng.random() < 0.2:
        m[:] = rng.random() < 0.5
    planes = PackedPlanes(1, ny, nx)
    planes.store_mask(0, m)
    np.testing.assert_array_equal(planes[0], np.packbits(m, axis=1))
    np.testing.assert_array_equal(planes.mask(0), m)


def test_tiled_planes_keep_only_the_mixed_tiles():
    """A plane of whole 64 x 64 tiles set or clear (a front along tile borders) stores one
    class byte a tile, however large: what zlib is given does not grow with the cells."""
    from securezone.observer import planes as P

    m = np.zeros((640, 1280), bool)
    m[:, 640:] = True  # 10 x 20 tiles: 10 x 10 FULL, 10 x 10 EMPTY
    m[70, 5] = True  # one STORED tile
    planes = PackedPlanes(1, 640, 1280)
    planes.store_mask(0, m)
    chunk = bytes(planes._chunks[0])
    assert chunk[0] == P.TILED
    import zlib

    raw = zlib.decompress(chunk[1:])
    assert len(raw) == 8 + 10 * 20 + P.TILE_ROWS * P.TILE_BYTES  # the shape, the classes, one tile
    assert sorted(set(raw[8:208])) == [P.EMPTY, P.FULL, P.STORED]
    np.testing.assert_array_equal(planes.mask(0), m)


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
    # a tiled plane read on a grid of another size is refused, not misread
    one = PackedPlanes(1, 4, 10)
    one.store_mask(0, np.ones((4, 10), bool))
    data, offsets = one.to_buffers()
    for ny, nx in ((4, 17), (70, 10), (3, 10)):
        with pytest.raises(ValueError, match="does not fit"):
            PackedPlanes.from_buffers(data, offsets, ny, nx)[0]
    import zlib

    bad = data.copy()
    bad[-1] ^= 1  # damaged: zlib's check fails
    with pytest.raises(zlib.error):
        PackedPlanes.from_buffers(bad, offsets, 4, 10)[0]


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


def test_packed_tiles_settled_by_their_statistics():
    """``bound.possible_packed`` copies the tiles its statistics settle (none secure: the
    sea's bits; all secure: zeros) and tests the others cell by cell: against
    ``np.packbits(O & ~inner)`` of the masks at every sample of a sweep in which tiles of
    all three kinds occur, on a coast with an island and a width no multiple of 8."""
    from securezone.observer.bound import Observer, possible_packed, secure_masks

    geom = shapely.Polygon([(0, 0), (26_300, 0), (26_300, 12_000), (0, 14_500)],
                           holes=[shapely.Point(17_000, 6_000).buffer(900).exterior.coords])
    wr = rasterize(Grid.covering(geom.bounds, 100.0), geom)
    assert wr.grid.nx % 8 != 0
    obs = Observer(wr, ObserverSettings(detection_range=1_000.0, intruder_speed=0.5))
    ys = np.arange(300.0, 14_500.0, 1_200.0)
    kinds = set()
    for k in range(60):
        x = 200.0 + 450.0 * k
        pts = np.column_stack([np.full(len(ys), x), ys])
        st_ = obs.update(60.0 * k, pts)
        packed = possible_packed(obs.model, st_)
        ref = np.packbits(wr.outer & ~secure_masks(obs.model, st_)[0], axis=1)
        np.testing.assert_array_equal(packed, ref)
        live = obs.model.n_outer > 0
        none = live & (st_.tile_inner_max <= st_.inner_reach)
        every = live & ~none & (st_.tile_inner_min > st_.inner_reach)
        kinds |= {"none"} if none.any() else set()
        kinds |= {"every"} if every.any() else set()
        kinds |= {"mixed"} if (live & ~none & ~every).any() else set()
    assert kinds == {"none", "every", "mixed"}
