"""Exact rasterization of the world (inner and outer rasters) against shapely."""

import numpy as np
import pytest
import shapely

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


def test_grid_too_large_for_memory_is_refused_with_a_size():
    with pytest.raises(InputError, match="GiB"):
        Grid.covering((0, 0, 1e9, 1e9), 1.0)
