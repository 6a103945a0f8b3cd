"""securezone.interval (codac): separators, pavings, rasterization and the static cross-check.

The oracles are independent of the code under test: exact cell/disk geometry in
numpy, shapely polygons of the sector (inscribed and circumscribed), and shapely
areas of the world and the disks.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import shapely

from securezone import interval as iv  # noqa: E402

# import codac through securezone first: a bare `import codac` leaves the whole test
# session rounding upward (codac 2.1.2 sets the FPU mode at import)
iv.have_codac()
codac = pytest.importorskip("codac")
from securezone.errors import InputError  # noqa: E402
from securezone.mission.static import cross_check, static_case  # noqa: E402
from securezone.observer.static import observer_static, raster_static  # noqa: E402
from securezone.world.grid import Grid  # noqa: E402

pytestmark = pytest.mark.interval


@pytest.fixture(autouse=True)
def _round_to_nearest_after_each_test():
    """securezone.interval must never leave the process rounding upward."""
    yield
    assert (1 / 3).hex() == "0x1.5555555555555p-2", "rounding mode leaked out of codac"


def _place(grid: Grid, i0: int, j0: int, a: np.ndarray) -> np.ndarray:
    out = np.zeros(grid.shape, dtype=bool)
    out[i0 : i0 + a.shape[0], j0 : j0 + a.shape[1]] = a
    return out


def _exact_disk(grid: Grid, a, d):
    """Farthest-corner and nearest-point distances of every cell to ``a``."""
    jj, ii = np.meshgrid(np.arange(grid.nx), np.arange(grid.ny))
    x0 = grid.x0 + jj * grid.h
    x1 = x0 + grid.h
    y0 = grid.y0 + ii * grid.h
    y1 = y0 + grid.h
    far = np.hypot(
        np.maximum(abs(x0 - a[0]), abs(x1 - a[0])), np.maximum(abs(y0 - a[1]), abs(y1 - a[1]))
    )
    near = np.hypot(
        np.maximum(np.maximum(x0 - a[0], a[0] - x1), 0),
        np.maximum(np.maximum(y0 - a[1], a[1] - y1), 0),
    )
    return far, near


def disk_matches_exact(grid: Grid, a, d, tol: float) -> tuple[int, int]:
    """Mismatches (inside, touch) between the separator raster and exact geometry.

    Cells whose farthest corner (for inside) or nearest point (for touch) is within
    ``tol`` of ``d`` are boundary-equality cases and are not compared.
    """
    i0, j0, ins, tch = iv.Disk().at(a, d).cells(grid)
    assert not (ins & ~tch).any(), "inside must imply touch"
    inside, touch = _place(grid, i0, j0, ins), _place(grid, i0, j0, tch)
    far, near = _exact_disk(grid, a, d)
    bad_in = (inside != (far <= d)) & (abs(far - d) > tol)
    bad_t = (touch != (near <= d)) & (abs(near - d) > tol)
    return int(bad_in.sum()), int(bad_t.sum())


# --- rasterization ------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(4))
def test_disk_rasterization_equals_exact_geometry(seed):
    rng = np.random.default_rng(seed)
    grid = Grid(x0=-7.3, y0=12.1, h=0.7, ny=90, nx=110)
    for _ in range(6):
        a = rng.uniform([grid.x0 - 5, grid.y0 - 5], [grid.x0 + 82, grid.y0 + 68])
        d = float(rng.uniform(0.2, 25))
        assert disk_matches_exact(grid, a, d, tol=1e-6 * grid.h) == (0, 0)


def test_disk_rasterization_boundary_equality_cases():
    # centres on grid corners and radii through cell corners: equality cases
    grid = Grid(x0=0.0, y0=0.0, h=1.0, ny=40, nx=40)
    for a, d in [
        ((10.0, 12.0), 5.0),
        ((20.0, 20.0), math.hypot(3, 4)),
        ((0.5, 0.5), 3.0),
        ((39.0, 1.0), 2.0),
    ]:
        assert disk_matches_exact(grid, a, d, tol=1e-9) == (0, 0)


def test_disk_outside_grid_and_tiny():
    grid = Grid(x0=0.0, y0=0.0, h=1.0, ny=10, nx=10)
    i0, j0, ins, tch = iv.Disk().at((50.0, 50.0), 3.0).cells(grid)
    assert ins.size == 0 and tch.size == 0
    i0, j0, ins, tch = iv.Disk().at((5.5, 5.5), 0.1).cells(grid)
    assert (i0, j0) == (5, 5) and tch.shape == (1, 1) and tch.all() and not ins.any()


def _sector_oracle(sec: iv.Sector, pose, d, grid: Grid):
    inner = sec.polygon(pose, d, segments=4096)  # inside the true sector
    outer = sec.polygon(pose, d, segments=4096, outer=True)  # holds the true sector
    jj, ii = np.meshgrid(np.arange(grid.nx), np.arange(grid.ny))
    boxes = shapely.box(
        grid.x0 + jj * grid.h,
        grid.y0 + ii * grid.h,
        grid.x0 + (jj + 1) * grid.h,
        grid.y0 + (ii + 1) * grid.h,
    )
    shapely.prepare(inner)
    shapely.prepare(outer)
    return boxes, inner, outer


@pytest.mark.parametrize("half_angle", [0.15, 0.6, math.pi / 2, 2.0, 2.9, 3.13, math.pi])
def test_sector_cells_inside_sector_and_misses_within_one_cell(half_angle):
    rng = np.random.default_rng(int(half_angle * 1000))
    grid = Grid(x0=0.0, y0=0.0, h=1.0, ny=70, nx=70)
    for _ in range(3):
        pose = (*rng.uniform(20, 50, 2), rng.uniform(-math.pi, math.pi))
        d = float(rng.uniform(6, 25))
        sec = iv.Sector(half_angle)
        i0, j0, ins, tch = sec.at(pose, d).cells(grid)
        inside, touch = _place(grid, i0, j0, ins), _place(grid, i0, j0, tch)
        boxes, inner, outer = _sector_oracle(sec, pose, d, grid)
        # every cell reported inside lies inside the sector
        assert shapely.contains(outer, boxes[inside]).all()
        # every cell meeting the sector is reported as touching
        assert not (shapely.intersects(inner, boxes) & ~touch).any()
        # cells wholly inside but not reported are within one cell of the boundary
        missed = shapely.contains(inner, boxes) & ~inside
        if missed.any():
            dist = shapely.distance(boxes[missed], inner.boundary)
            assert dist.max() <= grid.h + 1e-9


def test_sector_with_fixed_heading_and_errors():
    sec = iv.Sector(0.5, heading=0.0)
    grid = Grid(x0=0.0, y0=0.0, h=1.0, ny=30, nx=30)
    i0, j0, ins, _ = sec.at((5.0, 15.0), 10.0).cells(grid)
    ii, jj = np.nonzero(ins)
    assert ((jj + j0) >= 5).all()  # facing +x
    with pytest.raises(InputError):
        iv.Sector(0.0)
    with pytest.raises(InputError):
        iv.Sector(4.0)
    with pytest.raises(InputError):
        iv.Sector(0.5).at((1.0, 2.0), 3.0)  # no heading anywhere


def test_range_field_cells_are_sound():
    # the range shrinks with y: d(x) = d (1 - 0.5 y / 40)
    a, d = np.array([20.0, 20.0]), 15.0
    fp = iv.RangeField(lambda x, y: 1 - 0.5 * y / 40.0, factor_max=1.0)
    grid = Grid(x0=0.0, y0=0.0, h=1.0, ny=40, nx=40)
    i0, j0, ins, tch = fp.at(a, d).cells(grid)
    inside, touch = _place(grid, i0, j0, ins), _place(grid, i0, j0, tch)
    assert inside.sum() > 100
    s = np.linspace(0, 1, 9)
    for i, j in zip(*np.nonzero(inside), strict=True):
        x = grid.x0 + (j + s[:, None]) * grid.h
        y = grid.y0 + (i + s[None, :]) * grid.h
        assert (np.hypot(x - a[0], y - a[1]) <= d * (1 - 0.5 * y / 40.0) + 1e-9).all()
    # a point seen in a cell not reported as touching would be a violation
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 40, (20000, 2))
    seen = np.hypot(p[:, 0] - a[0], p[:, 1] - a[1]) <= d * (1 - 0.5 * p[:, 1] / 40.0)
    ci, cj = grid.cell_of(p[seen, 0], p[seen, 1])
    assert touch[ci, cj].all()


def test_inverse_footprint_is_the_disk_of_eq11():
    g = lambda x, y, a: codac.sqrt(codac.sqr(x - float(a[0])) + codac.sqr(y - float(a[1])))  # noqa: E731
    grid = Grid(x0=0.0, y0=0.0, h=1.0, ny=30, nx=30)
    _, _, ins_g, tch_g = iv.InverseFootprint(g).at((14.3, 15.6), 8.0).cells(grid)
    _, _, ins_d, tch_d = iv.Disk().at((14.3, 15.6), 8.0).cells(grid)
    assert (tch_g == tch_d).all()
    # sqrt is not differentiable at the centre: at most the centre cell is lost
    assert ins_d.sum() - ins_g.sum() in (0, 1) and not (ins_g & ~ins_d).any()


def test_separator_footprint_protocol_and_pickle():
    fp = iv.Disk().at((5.0, 5.0), 2.0)
    grid = Grid(x0=0.0, y0=0.0, h=1.0, ny=10, nx=10)
    a = fp.cells(grid)
    fp2 = pickle.loads(pickle.dumps(fp))
    b = fp2.cells(grid)
    assert a[:2] == b[:2] and (a[2] == b[2]).all() and (a[3] == b[3]).all()
    # a hand-made separator and no bounding box: the whole grid is searched
    x = codac.VectorVar(2)
    sf = iv.SeparatorFootprint(
        lambda: codac.SepInverse(
            codac.AnalyticFunction([x], x[0] + x[1]), codac.Interval(-codac.oo, 4.0)
        )
    )
    i0, j0, ins, tch = sf.cells(grid)
    inside = _place(grid, i0, j0, ins)
    jj, ii = np.meshgrid(np.arange(10), np.arange(10))
    far = ii + jj + 2  # x + y at the cell's upper-right corner
    assert (inside[far < 4]).all() and not inside[far > 4].any()  # far == 4: equality case
    assert len(iv.fleet_footprints(np.array([[1.0, 1.0], [5.0, 5.0]]), 2.0)) == 2


def _observer(world_geom, h, d):
    from securezone.observer.bound import Observer, ObserverSettings
    from securezone.world.grid import rasterize

    grid = Grid.covering(world_geom.bounds, h)
    return Observer(
        rasterize(grid, world_geom), ObserverSettings(detection_range=d, intruder_speed=0.0)
    ), grid


def test_observer_with_separator_disk_footprints():
    """Disks as separator footprints: sound, and at most one cell ring behind the disk path."""
    world = shapely.box(0, 0, 120, 100)
    pos = np.array([[30.3, 40.2], [60.1, 55.7], [66.0, 50.0]])
    d = 12.0
    obs_fp, grid = _observer(world, 1.0, d)
    obs_fp.start(0.0, np.zeros((0, 2)), footprints=iv.fleet_footprints(pos, d))
    obs_disk, _ = _observer(world, 1.0, d)
    obs_disk.start(0.0, pos)
    fin, fout = obs_fp.secure_inner(), obs_fp.secure_outer()
    din = obs_disk.secure_inner()
    assert fin.sum() > 0.7 * din.sum()
    assert not (fin & ~din).any()
    far_min = np.min([_exact_disk(grid, a, d)[0] for a in pos], axis=0)
    near_min = np.min([_exact_disk(grid, a, d)[1] for a in pos], axis=0)
    assert (far_min[fin] <= d).all()  # every reported cell is wholly seen
    assert not (
        (near_min <= d) & obs_fp.model.world.outer & ~fout
    ).any()  # outer holds every seen cell
    lost = din & ~fin  # only the ring of seen cells next to unseen ones
    from scipy import ndimage

    seen = far_min <= d
    ring = seen & ndimage.binary_dilation(~seen, structure=np.ones((3, 3), bool))
    assert not (lost & ~ring).any()


def test_observer_with_sector_footprints():
    world = shapely.box(0, 0, 100, 100)
    poses = np.array([[30.0, 30.0, 0.4], [70.0, 60.0, 2.2], [50.0, 80.0, -1.9]])
    d, sec = 20.0, iv.Sector(0.6)
    obs, grid = _observer(world, 1.0, d)
    obs.start(0.0, np.zeros((0, 2)), footprints=iv.fleet_footprints(poses, d, sec))
    inner, outer = obs.secure_inner(), obs.secure_outer()
    assert inner.sum() > 0
    truth_out = shapely.union_all([sec.polygon(q, d, segments=4096, outer=True) for q in poses])
    truth_in = shapely.union_all([sec.polygon(q, d, segments=4096) for q in poses])
    jj, ii = np.meshgrid(np.arange(grid.nx), np.arange(grid.ny))
    boxes = shapely.box(
        grid.x0 + jj * grid.h,
        grid.y0 + ii * grid.h,
        grid.x0 + (jj + 1) * grid.h,
        grid.y0 + (ii + 1) * grid.h,
    )
    assert shapely.contains(truth_out, boxes[inner]).all()
    assert not (shapely.intersects(truth_in, boxes) & obs.model.world.outer & ~outer).any()


# --- separators of O and eq. (12) ---------------------------------------------------------
def test_world_separator_boxes_touching_an_edge():
    square = shapely.box(0, 0, 10, 10)
    s = iv.sep_world(square)
    with iv.codac_rounding():
        x = codac.IntervalVector([[10, 10.05], [5, 5.05]])  # outside, touching x = 10
        bp = s.separate(x)
        raw = codac.SepPolygon(codac.Polygon([[0, 0], [10, 0], [10, 10], [0, 10]])).separate(x)
        ours_ok = bp.outer[0].diam() == 0 and bp.inner == x  # only the face may be inside
        # codac 2.1.2's own SepPolygon claims the box inside (see securezone.interval)
        raw_claims_inside = raw.inner[0].diam() == 0 and raw.outer == x
    assert ours_ok
    print("codac SepPolygon misclassifies the box:", raw_claims_inside)
    holed = square.difference(shapely.box(3, 3, 6, 6))
    p = iv.pave(iv.sep_world(holed), (-1, -1, 11, 11), 0.1, within=holed)
    assert p.inner_geometry().difference(holed).area < 1e-9
    assert holed.difference(p.outer_geometry()).area < 1e-9
    assert p.inner_area <= holed.area <= p.outer_area + 1e-9


def test_world_separator_multipolygon_with_islands():
    world = shapely.MultiPolygon(
        [
            shapely.Point(0, 0).buffer(10, quad_segs=16).difference(shapely.box(-2, -3, 3, 2)),
            shapely.Polygon([(15, -5), (25, -4), (20, 6)]),
        ]
    )
    p = iv.pave(iv.sep_world(world), (-11, -11, 26, 11), 0.2, within=world)
    assert p.inner_geometry().difference(world).area < 1e-9
    assert world.difference(p.outer_geometry()).area < 1e-9
    assert world.area - p.inner_area < 0.05 * world.area


def test_eq12_and_its_complement():
    world = shapely.box(0, 0, 50, 40).difference(shapely.Point(30, 20).buffer(5))
    robots = np.array([[10.0, 10.0], [20.0, 30.0], [40.0, 10.0]])
    d = 7.0
    px = iv.pave(iv.sep_intruder(world, robots, d), (-1, -1, 51, 41), 0.5, within=world)
    ps = iv.pave_static(world, robots, d, 0.5)
    disks = shapely.union_all([shapely.Point(*a).buffer(d, quad_segs=512) for a in robots])
    x_true = world.difference(disks)  # eq. (12), up to the polygonized arcs
    s_true = world.intersection(disks)
    for p, truth in ((px, x_true), (ps, s_true)):
        slack = 1e-3 * truth.area
        assert p.inner_geometry().difference(truth.buffer(0.01)).area < 1e-9
        assert truth.difference(p.outer_geometry()).area < slack
        assert p.inner_area <= truth.area + slack and truth.area <= p.outer_area + slack
    # the two inner pavings are disjoint and together miss only the boundary band
    assert px.inner_geometry().intersection(ps.inner_geometry()).area < 1e-9
    assert px.inner_area + ps.inner_area > world.area - px.boundary_area - ps.boundary_area - 1e-6


def test_pave_static_sector_footprint_and_outputs(tmp_path):
    world = shapely.box(0, 0, 60, 60)
    poses = np.array([[20.0, 20.0, 0.3], [40.0, 35.0, 2.5]])
    sec = iv.Sector(0.7)
    p = iv.pave_static(world, poses, 15.0, 0.5, footprint=sec)
    truth = shapely.union_all([sec.polygon(q, 15.0, segments=4096, outer=True) for q in poses])
    assert p.inner_geometry().difference(truth).area < 1e-9
    from securezone.io import paving_geojson
    from securezone.viz.interval import save_paving_png

    save_paving_png(tmp_path / "p.png", p)
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    gj = paving_geojson(p)
    assert gj["type"] == "FeatureCollection"
    assert shapely.geometry.shape(gj["features"][0]["geometry"]).area == pytest.approx(p.inner_area)


def test_rounding_mode_is_restored():
    third = (1 / 3).hex()
    iv.pave_static(shapely.box(0, 0, 10, 10), [[5.0, 5.0]], 3.0, 0.5)
    assert (1 / 3).hex() == third == "0x1.5555555555555p-2"
    with iv.codac_rounding():
        y = codac.Interval(1) / codac.Interval(3)
        lo, hi = y.lb(), y.ub()
    assert lo < hi and lo <= 1 / 3 <= hi  # a true enclosure of 1/3: codac ran rounding upward


def test_bad_input():
    with pytest.raises(InputError):
        iv.pave_static(shapely.box(0, 0, 1, 1), [[0.5, 0.5]], -1.0, 0.1)
    with pytest.raises(InputError):
        iv.pave_static(shapely.box(0, 0, 1, 1), [[0.5, 0.5]], 1.0, 0.0)
    with pytest.raises(InputError):
        iv.pave_static(shapely.box(0, 0, 1, 1), [[0.5, np.nan]], 1.0, 0.1)
    with pytest.raises(InputError):
        iv.sep_world(shapely.LineString([(0, 0), (1, 1)]))


# --- the static cross-check -------------------------------------------------------------
CONFIGS = [  # (seed, robots, range, cell, eps): 2 to 100 robots, coarser eps on big fleets
    (11, 2, 150.0, 10.0, 2.5),
    (12, 7, 120.0, 10.0, 4.0),
    (13, 20, 100.0, 10.0, 5.0),
    (14, 50, 80.0, 10.0, 8.0),
    (15, 100, 60.0, 12.0, 10.0),
]


def _random_world(rng):
    outer = shapely.Polygon([(0, 0), (1000, 0), (1000, 700), (600, 1000), (0, 1000)])
    islands = [
        shapely.Point(*rng.uniform(200, 800, 2)).buffer(rng.uniform(30, 80), quad_segs=6)
        for _ in range(3)
    ]
    return outer.difference(shapely.union_all(islands))


@pytest.mark.parametrize("raster", ["observer", "exact"])
@pytest.mark.parametrize(("seed", "n", "d", "cell", "eps"), CONFIGS)
def test_static_cross_check_random(seed, n, d, cell, eps, raster):
    rng = np.random.default_rng(seed)
    world = _random_world(rng)
    pts = shapely.points(rng.uniform(0, 1000, (6 * n, 2)))
    pts = pts[shapely.contains(world, pts)][:n]
    positions = shapely.get_coordinates(pts)
    assert len(positions) == n
    check = static_case(world, positions, d, cell, eps, raster=raster).check
    assert check.ok, check.as_dict()
    # the true secure area lies between the inner and outer bounds of both methods
    truth = world.intersection(
        shapely.union_all([shapely.Point(*a).buffer(d, quad_segs=256) for a in positions])
    )
    for lo, hi in (
        (check.raster_inner, check.raster_outer),
        (check.codac_inner, check.codac_outer),
    ):
        assert lo <= truth.area * (1 + 1e-3) and truth.area <= hi * (1 + 1e-3)


def test_cross_check_detects_a_wrong_paving():
    world = shapely.box(0, 0, 200, 200)
    positions = np.array([[50.0, 50.0], [150.0, 120.0]])
    grid = Grid.covering(world.bounds, 5.0)
    wrong = iv.pave_static(world, positions, 50.0, 2.0)  # codac with a larger range
    for raster in (
        raster_static(grid, world, positions, 40.0),
        observer_static(grid, world, positions, 40.0),
    ):
        check = cross_check(raster, wrong, world)
        assert not check.ok and check.raster_outside_codac == 0 and check.codac_outside_raster > 100


def test_static_command(tmp_path):
    import json

    from securezone.cli import main

    rng = np.random.default_rng(5)
    lines = ["t,robot,x,y"]
    for t in (0, 10):
        for r in range(6):
            x, y = rng.uniform(0, 500, 2)
            lines.append(f"{t},r{r},{x:.2f},{y:.2f}")
    tracks = tmp_path / "tracks.csv"
    tracks.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    rc = main(
        [
            "static",
            str(tracks),
            "--at",
            "10",
            "--range",
            "60",
            "--bbox",
            "0,0,500,500",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    summary = json.loads((out / "static.json").read_text())
    assert summary["disagreement"]["ok"] and summary["robots"] == 6
    assert (out / "static.png").stat().st_size > 1000
    bad = tmp_path / "bad"
    assert (
        main(
            [
                "static",
                str(tracks),
                "--at",
                "3",
                "--range",
                "60",
                "--bbox",
                "0,0,500,500",
                "--out",
                str(bad),
            ]
        )
        == 2
    )
    assert (
        main(
            [
                "static",
                str(tracks),
                "--at",
                "10",
                "--range",
                "-1",
                "--bbox",
                "0,0,500,500",
                "--out",
                str(bad),
            ]
        )
        == 2
    )
    assert main(["static", str(tracks), "--at", "10", "--range", "60", "--out", str(bad)]) == 2
    assert not bad.exists()
