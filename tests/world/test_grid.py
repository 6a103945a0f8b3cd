"""Exact rasterization of the world (inner and outer rasters) against shapely."""

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from securezone.errors import InputError
from securezone.world.grid import Grid, boundary_cells, mask_to_geometry, rasterize


def _random_polygon(rng, n=40, hole=True):
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    rad = 300 + 150 * rng.random(n)
    shell = np.column_stack([500 + rad * np.cos(ang), 500 + rad * np.sin(ang)])
    holes = []
    if hole:
        a = np.linspace(0, 2 * np.pi, 7, endpoint=False)
        holes = [np.column_stack([480 + 60 * np.cos(a), 470 + 45 * np.sin(a)])]
    return shapely.Polygon(shell, holes)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("h", [7.3, 25.0])
def test_inner_outer_rasters_are_exact(seed, h):
    poly = _random_polygon(np.random.default_rng(seed))
    grid = Grid.covering(poly.bounds, h)
    wr = rasterize(grid, poly)
    ii, jj = np.mgrid[0 : grid.ny, 0 : grid.nx]
    boxes = shapely.box(
        grid.x0 + jj * h, grid.y0 + ii * h, grid.x0 + (jj + 1) * h, grid.y0 + (ii + 1) * h
    )
    inside = shapely.covers(poly, boxes)
    touches = shapely.intersects(poly, boxes)
    area = shapely.area(shapely.intersection(boxes, poly))
    # inner: only cells wholly in O; outer: every cell with area in O
    assert not (wr.inner & ~inside).any()
    assert not ((area > 0) & ~wr.outer).any()
    assert not (wr.outer & ~touches).any()
    # exact away from the boundary: the inner raster misses only cells that meet it
    assert ((inside & ~wr.inner) <= boundary_cells(grid, poly)).all()
    np.testing.assert_allclose(wr.fraction * h * h, area, atol=1e-6 * h * h)
    assert wr.area == pytest.approx(poly.area, rel=1e-9)


def test_edges_on_grid_lines_do_not_lose_cells():
    world = shapely.box(0, 0, 100, 50)
    grid = Grid.covering(world.bounds, 10.0)
    wr = rasterize(grid, world)
    assert wr.inner.sum() == 50 and wr.outer.sum() == 50


def test_mask_to_geometry_is_the_exact_union_of_cells():
    rng = np.random.default_rng(3)
    grid = Grid(x0=-5.0, y0=2.0, h=3.0, ny=30, nx=40)
    mask = rng.random(grid.shape) < 0.45
    geom = mask_to_geometry(grid, mask)
    assert geom.is_valid
    assert geom.area == pytest.approx(mask.sum() * 9.0)
    xc, yc = grid.centers()
    X, Y = np.meshgrid(xc, yc)
    np.testing.assert_array_equal(shapely.contains_xy(geom, X, Y), mask)


@settings(max_examples=60, deadline=None)
@given(ny=st.integers(1, 25), nx=st.integers(1, 25), p=st.floats(0.0, 1.0),
       seed=st.integers(0, 2**32 - 1), diagonal=st.booleans())
def test_traced_outline_is_the_union_of_cells(ny, nx, p, seed, diagonal):
    """The traced outline (GDAL's polygonize) and GEOS's union of the squares are the
    same point set, valid, on random masks: sparse and dense, holes, and (``diagonal``)
    checkerboard patches where cells touch only at corners."""
    from securezone.world.grid import union_of_cells

    rng = np.random.default_rng(seed)
    grid = Grid(x0=float(rng.uniform(-1e6, 1e6)), y0=float(rng.uniform(-1e6, 1e6)),
                h=float(rng.choice([0.3, 1.0, 250.0, 1000.0])), ny=ny, nx=nx)
    mask = rng.random((ny, nx)) < p
    if diagonal:
        ii, jj = np.indices((ny, nx))
        mask ^= ((ii + jj) % 2 == 0) & (rng.random((ny, nx)) < 0.5)
    traced = mask_to_geometry(grid, mask)
    runs = union_of_cells(grid, mask)
    assert traced.is_valid
    assert traced.area == pytest.approx(mask.sum() * grid.h**2, rel=1e-9, abs=1e-9)
    assert shapely.symmetric_difference(traced, runs).area <= 1e-9 * grid.h**2 * max(mask.sum(), 1)
    xc, yc = grid.centers()
    X, Y = np.meshgrid(xc, yc)
    np.testing.assert_array_equal(shapely.contains_xy(traced, X, Y), mask)


def test_grid_too_large_for_memory_is_refused_with_a_size():
    with pytest.raises(InputError, match="GiB"):
        Grid.covering((0, 0, 1e9, 1e9), 1.0)


def test_an_invalid_traced_outline_falls_back_to_the_union(monkeypatch):
    """Should GDAL's tracing give an invalid polygon, the squares' union is returned."""
    import rasterio.features

    bowtie = {"type": "Polygon", "coordinates": [[(0, 0), (2, 2), (2, 0), (0, 2), (0, 0)]]}
    monkeypatch.setattr(rasterio.features, "shapes", lambda *a, **k: iter([(bowtie, 1)]))
    grid = Grid(x0=0.0, y0=0.0, h=1.0, ny=2, nx=2)
    mask = np.array([[True, False], [True, True]])
    geom = mask_to_geometry(grid, mask)
    assert geom.is_valid and geom.area == pytest.approx(3.0)
