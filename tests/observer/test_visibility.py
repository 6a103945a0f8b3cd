"""Line-of-sight footprints (issue 17) against an independent shapely oracle.

The judge is ``los_oracle.py``: the visible part of each detection disk is the disk minus
the shadow polygons of *every* edge of the world's boundary, built in vector geometry
without any code of securezone. Checked:

- footprint level, on a convex island, a thin peninsula (narrower than a cell), a ria
  behind a cape, an archipelago of small islands and random star-shaped lands: no cell
  counted seen has any point of O inside a shadow (the shadows are exact polygons, so
  the only tolerance is 1e-3 m² of GEOS noise), and every cell that the oracle would
  call seen but the code does not touches a shadow (the missed cells lie at the shadow
  edges);
- observer level, the whole recursion of eq. (2) with line-of-sight footprints against
  the oracle's: no violation at any checked step, a missed band of at most 2 cells, the
  outer approximation contains the oracle's secure zone;
- the plain disks (``occlusion=None``) *do* violate the line-of-sight oracle on these
  worlds, so the checks above can fail.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import shapely
from scipy import ndimage

from oracles import line_of_sight as lo
from oracles import observer as orc
from securezone.observer import Observer, ObserverSettings
from securezone.observer.visibility import _edt, occlusion_for, seen_cells
from securezone.world.grid import Grid, rasterize

H = 50.0  # cell (m)
D = 600.0  # detection range (m): 12 cells
VBAR = 1.0
DT = 25.0  # vbar dt = half a cell
STEPS = 41
TOL = 1e-3  # allowed violation / area(S) (the oracle's inscribed arcs, see oracle.py)
BAND = 2.0
#: GEOS noise on shadow intersections (the shadows are exact polygons: a real violation
#: is a sliver of a cell, h² = 2,500 m²)
VIOL_M2 = 1e-3


def _window(grid: Grid, a, d):
    m = int(math.ceil(d / grid.h)) + 2
    ci = int(math.floor((a[1] - grid.y0) / grid.h))
    cj = int(math.floor((a[0] - grid.x0) / grid.h))
    return ci - m, cj - m, 2 * m + 1


def _seen(world, grid, a, d, err=0.0):
    """Cells counted seen from ``a`` (the kernel's mask), their window origin, and boxes."""
    occ = occlusion_for(world, d, grid.h)
    c = occ.coast
    i0, j0, n = _window(grid, a, d)
    c.estamp[-1] += 1
    vis = seen_cells(a[0], a[1], d, err, grid.x0, grid.y0, grid.h, i0, j0, n, n,
                     *c.args(), c.estamp, int(c.estamp[-1]))
    ii, jj = np.mgrid[0:n, 0:n]
    xl = grid.x0 + (j0 + jj) * grid.h
    yb = grid.y0 + (i0 + ii) * grid.h
    far = np.hypot(np.maximum(abs(xl - a[0]), abs(xl + grid.h - a[0])),
                   np.maximum(abs(yb - a[1]), abs(yb + grid.h - a[1])))
    boxes = shapely.box(xl, yb, xl + grid.h, yb + grid.h)
    return vis & (far <= d), far, boxes


def _footprint_check(world, points, d=D, h=H):
    """Violation area (m²), hidden cells, missed cells and the worst missed-cell distance
    (cells) to the shadows, over robot ``points``."""
    grid = Grid.covering(world.bounds, h)
    edges = lo.edges(world)
    viol = 0.0
    hidden_total = 0
    missed = 0
    worst = 0.0
    for a in points:
        seen, far, boxes = _seen(world, grid, a, d)
        sh = lo.shadows(edges, a, d)
        part = shapely.intersection(boxes, world)
        inter = shapely.area(part)
        hid = np.zeros(seen.shape, bool)
        cand = np.nonzero(shapely.intersects(boxes, sh) & (inter > 0))
        for k in zip(*cand, strict=True):
            hid[k] = shapely.intersection(part[k], sh).area > 0
        viol += sum(shapely.intersection(part[k], sh).area for k in zip(*np.nonzero(seen & hid), strict=True))
        hidden_total += int(np.count_nonzero(hid & (far <= d)))
        miss = (far <= d) & (inter > 0) & ~hid & ~seen
        missed += int(np.count_nonzero(miss))
        if miss.any():
            worst = max(worst, float(shapely.distance(boxes[miss], sh).max() / h))
    return viol, hidden_total, missed, worst


def _sea_points(world, n, seed):
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = world.bounds
    p = rng.uniform([x0 + 100, y0 + 100], [x1 - 100, y1 - 100], size=(4 * n, 2))
    return p[shapely.contains_xy(world, p[:, 0], p[:, 1])][:n]


@pytest.mark.parametrize("name", lo.WORLDS)
def test_footprint_never_sees_into_a_shadow(name):
    w = lo.world(name)
    viol, hidden, missed, worst = _footprint_check(w, _sea_points(w, 30, 1))
    assert hidden > 0, "the test world hides nothing: the check could not fail"
    assert viol <= VIOL_M2, f"{viol:.3g} m² of cells counted seen lie in a shadow"
    assert worst <= 2.0, f"a missed cell lies {worst:.2f} cells from every shadow"
    print(f"{name}: {hidden} hidden cells, {missed} missed, all touching a shadow")


def _star(rng, c, r0, n):
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    rad = r0 * rng.uniform(0.15, 1.0, n)
    return shapely.Polygon(np.c_[c[0] + rad * np.cos(ang), c[1] + rad * np.sin(ang)]).buffer(0)


@pytest.mark.parametrize("seed", range(4))
def test_footprint_random_lands(seed):
    """Lands nobody drew: concave stars, spikes thinner than a cell, a jagged outer coast."""
    rng = np.random.default_rng(100 + seed)
    sea = shapely.Polygon(np.c_[[0, 3000, 3000, 1800, 1500, 1200, 0], [0, 0, 2000, 2000, 1300, 2000, 2000]])
    lands = [_star(rng, rng.uniform([500, 400], [2500, 1600]), rng.uniform(80, 400), int(rng.integers(5, 14)))
             for _ in range(int(rng.integers(2, 6)))]
    w = shapely.difference(sea, shapely.union_all(lands))
    viol, hidden, _, worst = _footprint_check(w, _sea_points(w, 12, seed))
    assert hidden > 0
    assert viol <= VIOL_M2, f"{viol:.3g} m² counted seen inside a shadow"
    assert worst <= 2.0


@pytest.mark.parametrize("name", ["ria", "archipelago", "peninsula"])
def test_position_error_sees_from_every_possible_position(name):
    """With a position error E a seen cell must be seen from every point of D(a, E):
    checked against the oracle's shadows from 24 points on the error circle and the
    centre, for robots anywhere (near the coast too, where some positions are on land)."""
    w = lo.world(name)
    grid = Grid.covering(w.bounds, H)
    edges = lo.edges(w)
    err = 40.0
    rng = np.random.default_rng(3)
    pts = _sea_points(w, 8, 3)
    # and robots right at the coast: within E of it
    b = shapely.get_coordinates(shapely.boundary(w))
    pts = np.vstack([pts, b[rng.choice(len(b), 4)] + rng.uniform(-err, err, (4, 2))])
    nseen = 0
    for a in pts:
        seen, _, boxes = _seen(w, grid, a, D - err, err)
        nseen += int(seen.sum())
        ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        alts = np.vstack([a, a + err * np.c_[np.cos(ang), np.sin(ang)]])
        sh = shapely.union_all([lo.shadows(edges, q, D) for q in alts])
        bad = shapely.intersection(shapely.intersection(shapely.union_all(boxes[seen]), w), sh).area
        assert bad <= VIOL_M2, f"robot at {a}: {bad:.3g} m² seen but hidden from a possible position"
    assert nseen > 0


def test_robot_over_land_sees_nothing():
    w = lo.world("island")
    grid = Grid.covering(w.bounds, H)
    seen, _, boxes = _seen(w, grid, np.array([1500.0, 1000.0]), D)
    assert shapely.intersection(shapely.union_all(boxes[seen]), w).area == 0.0


def test_convex_world_needs_no_occlusion():
    assert occlusion_for(shapely.box(0, 0, 10, 10), 5.0, 1.0) is None
    assert occlusion_for(lo.world("island"), D, H) is not None
    assert occlusion_for(lo.world("island"), D, H, enabled=False) is None


def test_edt_is_exact():
    rng = np.random.default_rng(0)
    for shape in [(7, 9), (30, 30), (1, 5)]:
        m = rng.random(shape) < 0.08
        m[0, 0] = True
        want = ndimage.distance_transform_edt(~m) ** 2
        np.testing.assert_allclose(_edt(m), want, atol=1e-9)


# --- the observer over whole runs -------------------------------------------------------
@functools.cache
def _run(name: str, occlusion: bool):
    w = lo.world(name)
    grid = Grid.covering(w.bounds, H)
    wr = rasterize(grid, w)
    t, pos = lo.tracks(name, STEPS, DT)
    st = ObserverSettings(detection_range=D, intruder_speed=VBAR, occlusion=occlusion_for(w, D, H, occlusion))
    obs = Observer(wr, st)
    ora = lo.LineOfSightOracle(w, D, VBAR)
    out = []
    for k in range(STEPS):
        (obs.start if k == 0 else obs.update)(t[k], pos[k])
        (ora.start if k == 0 else ora.update)(t[k], pos[k])
        if k % 10 == 0 or k == STEPS - 1:
            sec = ora.secure()
            inner = orc.compare(obs.secure_inner(), grid.x0, grid.y0, H, w, sec)
            outer_cells = orc.cells_to_geometry(obs.secure_outer(), grid.x0, grid.y0, H)
            outer_miss = shapely.difference(sec, outer_cells).area
            out.append((k, inner, outer_miss))
    return out


@pytest.mark.parametrize("name", lo.WORLDS)
def test_observer_inside_line_of_sight_oracle(name):
    for k, c, outer_miss in _run(name, True):
        assert c.violation <= TOL * c.oracle_area, (
            f"step {k}: {c.violation:.1f} m² reported secure outside the oracle's S ({c.violation_pct:.3f}%)"
        )
        assert c.missed <= BAND * H * c.perimeter, f"step {k}: missed band {c.band:.2f} cells"
        assert outer_miss <= TOL * c.oracle_area, (
            f"step {k}: the outer approximation misses {outer_miss:.0f} m²"
        )
    print(f"{name}: missed band by step " + ", ".join(f"{k}: {c.band:.2f}" for k, c, _ in _run(name, True)))


@pytest.mark.parametrize("name", ["peninsula", "ria", "archipelago"])
def test_plain_disks_see_through_land(name):
    """Without occlusion the observer claims cells no sensor could cover: the oracle catches it."""
    worst = max(c.violation_pct for _, c, _ in _run(name, False))
    assert worst > 1.0, f"plain disks only {worst:.3f}% outside the line-of-sight S"


def test_far_from_land_keeps_the_disk_path():
    w = lo.world("island")
    grid = Grid.covering(w.bounds, H)
    wr = rasterize(grid, w)
    pos = [np.array([[300.0, 300.0], [2700.0, 1700.0]]) + [[5.0 * k, 0.0], [0.0, -5.0 * k]] for k in range(6)]
    E = []
    for occ in (occlusion_for(w, D, H), None):
        obs = Observer(wr, ObserverSettings(detection_range=D, intruder_speed=VBAR, occlusion=occ))
        for k, p in enumerate(pos):
            (obs.start if k == 0 else obs.update)(DT * k, p)
        E.append(obs.secure_inner())
    np.testing.assert_array_equal(E[0], E[1])


# --- securezone static: codac's SepVisible against the raster's shadow wedges -----------
@pytest.mark.parametrize(("name", "raster"), [("island", "observer"), ("peninsula", "observer"),
                                              ("ria", "exact"), ("archipelago", "observer")])
def test_static_codac_and_raster_agree_with_occlusion(name, raster):
    pytest.importorskip("codac")
    from securezone.mission.static import static_case

    w = lo.world(name)
    _, pos = lo.tracks(name, STEPS, DT)
    case = static_case(w, pos[20], D, H, 2 * H, raster=raster, occlusion=True)
    paving, chk = case.paving, case.check
    assert chk.ok, chk.as_dict()
    assert chk.raster_inner > 0.5 * chk.codac_inner  # both sides see something
    if name == "archipelago":
        # the plain disks' raster claims area that codac's line of sight proves hidden:
        # the cross-check would catch a raster that ignores land
        plain = static_case(w, pos[20], D, H, 2 * H, raster=raster, occlusion=False).raster
        from securezone.mission.static import cross_check

        assert not cross_check(plain, paving, w).ok


# --- the commands --------------------------------------------------------------------------
def test_observe_uses_line_of_sight_by_default(tmp_path):
    """``securezone observe`` on a world with land: occlusion on, and ``--no-occlusion``
    gives the paper's disks (larger, and not guaranteed here); summary.json and run.json say which."""
    import json

    from securezone.cli import main
    from securezone.io import write_tracks
    from securezone.proof.run import Run, observer_settings

    w = lo.world("peninsula")
    wpath = tmp_path / "peninsula.geojson"
    wpath.write_text(json.dumps({"type": "Feature", "properties": {},
                                 "geometry": shapely.geometry.mapping(w)}))
    t, pos = lo.tracks("peninsula", 11, DT)
    p = np.vstack(pos)
    n = len(pos[0])
    tr = tmp_path / "t.csv"
    write_tracks(tr, np.repeat(t, n), np.tile(["a", "b"], len(t)), p[:, 0], p[:, 1], geographic=False)
    area = {}
    for flag in ("--occlusion", "--no-occlusion"):
        out = tmp_path / flag
        rc = main(["observe", str(tr), "--range", str(D), "--intruder-speed", "1", "--world", str(wpath),
                   "--cell", str(H), "--out", str(out), "--no-progress", "--no-gis", flag])
        assert rc in (0, None)
        s = json.loads((out / "summary.json").read_text())
        assert s["occlusion"] is (flag == "--occlusion")
        assert (observer_settings(Run.load(out)).occlusion is not None) is (flag == "--occlusion")
        area[flag] = s["secure_area_km2"][-1]
    assert area["--occlusion"] < area["--no-occlusion"]


def test_scenario_key_occlusion(tmp_path):
    from securezone.errors import InputError
    from securezone.mission.scenario import Scenario, load_scenario

    assert Scenario().occlusion is True
    (tmp_path / "a.yaml").write_text("name: t\nworld: biscay\nocclusion: false\n")
    assert load_scenario(tmp_path / "a.yaml").occlusion is False
    (tmp_path / "b.yaml").write_text("name: t\nworld: biscay\nocclusion: maybe\n")
    with pytest.raises(InputError, match="b.yaml:3"):
        load_scenario(tmp_path / "b.yaml")
    # the union of the footprints is opt-in, and reaches the observer's settings
    from securezone.mission.runner import observer_settings
    from securezone.world.sea import load_world

    (tmp_path / "c.yaml").write_text("name: t\nworld: biscay\noccluion_typo: 1\n")
    with pytest.raises(InputError):
        load_scenario(tmp_path / "c.yaml")
    (tmp_path / "d.yaml").write_text("name: t\nworld: biscay\nocclusion_union: true\n")
    sc = load_scenario(tmp_path / "d.yaml")
    world = load_world(sc.world_spec())
    grid = Grid.covering(world.bounds, 5000.0)
    assert observer_settings(sc, world, grid).union_geometry is True
    assert observer_settings(Scenario(), world, grid).union_geometry is False


def test_grown_sea_is_not_used_for_obstacles():
    """A world whose sea was grown to hold the true sea (issue 10's lon/lat margin) must
    not thin its land for occlusion: the edges come from a sea inside the true one."""
    from types import SimpleNamespace

    from securezone.observer.visibility import occlusion_of

    true_sea = lo.world("peninsula")
    err = 2.0
    frame = SimpleNamespace(geometry_to_metric_bounded=lambda g: (g, err))
    grown = shapely.buffer(true_sea, 2 * err + 1e-3, join_style="mitre")
    world = SimpleNamespace(geometry=grown, source=true_sea, margin_m=2 * err + 1e-3, frame=frame)
    c = occlusion_of(world, D, H).coast
    ends = shapely.points(np.c_[np.r_[c.px, c.qx], np.r_[c.py, c.qy]])
    # every edge end lies inside the true sea, about 2 err from its coast: the land the
    # obstacles bound holds the true land
    assert shapely.contains(true_sea.buffer(-1.9 * err), ends).all()
    plain = SimpleNamespace(geometry=true_sea, frame=SimpleNamespace())
    assert occlusion_of(plain, D, H).coast.n_edges == len(lo.edges(true_sea))


def test_observer_with_position_error_inside_oracle():
    """With a position error the reported zone must hold for every true position, the
    reported one included: inside the line-of-sight oracle run on the reported tracks."""
    w = lo.world("ria")
    grid = Grid.covering(w.bounds, H)
    t, pos = lo.tracks("ria", 21, DT)
    st = ObserverSettings(detection_range=D, intruder_speed=VBAR, position_error=30.0,
                          occlusion=occlusion_for(w, D, H))
    obs = Observer(rasterize(grid, w), st)
    ora = lo.LineOfSightOracle(w, D, VBAR)
    for k in range(len(t)):
        (obs.start if k == 0 else obs.update)(t[k], pos[k])
        (ora.start if k == 0 else ora.update)(t[k], pos[k])
    c = orc.compare(obs.secure_inner(), grid.x0, grid.y0, H, w, ora.secure())
    assert c.violation <= TOL * c.oracle_area
    # 78% of S here with E = 30 m, against 98% without position error (docs/visibility.md)
    assert c.reported_area > 0.6 * c.oracle_area


def test_shared_coast_stamps_never_collide():
    """A Coast used by seen_cells callers and by the observer in turn gives the same
    footprints as a fresh one (a reused edge stamp would skip edges: unsound)."""
    w = lo.world("archipelago")
    grid = Grid.covering(w.bounds, H)
    wr = rasterize(grid, w)
    t, pos = lo.tracks("archipelago", 6, DT)
    shared = occlusion_for(w, D, H)
    masks = []
    for occ in (shared, occlusion_for(w, D, H)):
        obs = Observer(wr, ObserverSettings(detection_range=D, intruder_speed=VBAR, occlusion=occ))
        for k in range(len(t)):
            if occ is shared:  # an outside caller stamps the same edges between steps
                c = occ.coast
                i0, j0, n = _window(grid, pos[k][0], D)
                c.estamp[-1] += 1
                seen_cells(pos[k][0][0], pos[k][0][1], D, 0.0, grid.x0, grid.y0, H, i0, j0, n, n,
                           *c.args(), c.estamp, int(c.estamp[-1]))
            (obs.start if k == 0 else obs.update)(t[k], pos[k])
        masks.append(obs.secure_inner())
    np.testing.assert_array_equal(masks[0], masks[1])


def _archipelago_barrier(samples: int, every: int):
    """The 12-robot barrier of ``benchmarks/occlusion.py`` through 30 islands (250 m cells,
    d = 1.5 km, vbar dt = 60 m = 0.24 cell) against the continuous line-of-sight oracle:
    ``(sample, comparison)`` every ``every`` samples up to ``samples - 1``."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import occlusion as bench

    world, times, pos = bench.archipelago()
    h = 250.0
    grid = Grid.covering(world.bounds, h)
    obs = Observer(rasterize(grid, world), ObserverSettings(detection_range=1500.0, intruder_speed=1.0,
                                                           occlusion=occlusion_for(world, 1500.0, h)))
    ora = lo.LineOfSightOracle(world, 1500.0, 1.0)
    out = []
    for k in range(samples):
        (obs.start if k == 0 else obs.update)(times[k], pos[k])
        (ora.start if k == 0 else ora.update)(times[k], pos[k])
        if k % every == 0 or k == samples - 1:
            out.append((k, orc.compare(obs.secure_inner(), grid.x0, grid.y0, h, world, ora.secure())))
    return out


#: cells: the archipelago barrier's missed band must stay under this at every check
ARCH_BAND = 1.0


def _assert_band_bounded(checks, limit):
    for k, c in checks:
        assert c.violation <= TOL * c.oracle_area, (
            f"sample {k}: {c.violation_pct:.3f}% outside the oracle's S")
        assert c.band <= limit, f"sample {k}: missed band {c.band:.2f} cells"
    half = len(checks) // 2
    first = max(c.band for _, c in checks[:half])
    last = max(c.band for _, c in checks[half:])
    assert last <= first + 0.1, f"the missed band grows with the steps: {first:.2f} then {last:.2f} cells"


def test_archipelago_barrier_band_stays_bounded():
    """Where a partly hidden coastal cell once kept X for the whole cell, X hopped a cell
    a step along the islands' coasts behind the barrier: the version of the first
    line-of-sight footprints (5109bb7) missed 0.19, 0.46, 2.20 cells of the oracle's S at
    samples 60, 100, 150 (4.59 at 200, 14.7 at 349). Now: no violation, and the band
    stays under a cell and does not grow (0.27 at sample 20, 0.16 at 150, measured)."""
    checks = _archipelago_barrier(151, 25)
    _assert_band_bounded(checks, ARCH_BAND)
    print("archipelago band by sample: " + ", ".join(f"{k}: {c.band:.2f}" for k, c in checks))


@pytest.mark.slow
def test_archipelago_barrier_against_oracle():
    """The whole sweep (350 samples): no violation of the continuous line-of-sight oracle
    and a missed band under a cell at every 25th sample (0.13 at sample 200, 0.00 at the
    end, where the oracle's and the raster's S are both the whole sea: docs/visibility.md)."""
    checks = _archipelago_barrier(350, 25)
    _assert_band_bounded(checks, ARCH_BAND)
    assert checks[-1][1].reported_area >= 0.99 * checks[-1][1].oracle_area


def _back_and_forth(name: str, legs: int, every: int):
    """The world's tracks driven back and forth ``legs`` times against the oracle with
    X regularized (``regular=True``: no zero-width spikes, whose growth the sub-squares
    would otherwise be blamed for); ``(sample, comparison)`` every ``every`` samples."""
    w = lo.world(name)
    grid = Grid.covering(w.bounds, H)
    seq = lo.back_and_forth(name, STEPS, DT, legs)
    obs = Observer(rasterize(grid, w), ObserverSettings(detection_range=D, intruder_speed=VBAR,
                                                        occlusion=occlusion_for(w, D, H)))
    ora = lo.LineOfSightOracle(w, D, VBAR, regular=True)
    checks = []
    for k, p in enumerate(seq):
        (obs.start if k == 0 else obs.update)(k * DT, p)
        (ora.start if k == 0 else ora.update)(k * DT, p)
        if k % every == 0 or k == len(seq) - 1:
            checks.append((k, orc.compare(obs.secure_inner(), grid.x0, grid.y0, H, w, ora.secure())))
    print(f"{name}: band by sample " + ", ".join(f"{k}: {c.band:.2f}" for k, c in checks))
    return checks


#: m²: what the regularized oracle may see of GEOS noise and inscribed arcs (measured at
#: most 0.03 m² on the four worlds); a sub-square wrongly freed shows as tens of m²
STRICT_M2 = 1.0


def test_partly_hidden_sub_squares_on_the_ria():
    """Behind the cape of the ria the cells that the shadows cut keep X only in the
    sub-squares an intruder can reach (docs/visibility.md "Sub-squares of partly hidden
    cells"): against the oracle, no violation beyond noise at any tenth sample, and the
    band stays under 0.45 cells (0.34 at samples 40 and 80 with the sub-squares, 0.66
    without them, measured)."""
    for k, c in _back_and_forth("ria", 2, 10):
        assert c.violation <= STRICT_M2, f"sample {k}: {c.violation:.2f} m² outside the oracle's S"
        assert c.band <= 0.45, f"sample {k}: missed band {c.band:.2f} cells"


@pytest.mark.slow
@pytest.mark.parametrize("name", lo.WORLDS)
def test_band_bounded_over_long_runs(name):
    """The tracks of the four worlds driven back and forth five times (201 samples): no
    violation beyond noise of the regularized oracle, and the missed band stays under a
    cell without growing."""
    checks = _back_and_forth(name, 5, 10)
    for k, c in checks:
        assert c.violation <= STRICT_M2, f"sample {k}: {c.violation:.2f} m² outside the oracle's S"
    _assert_band_bounded(checks, 1.0)


@pytest.mark.parametrize("seed", range(4))
def test_sub_squares_random_lands(seed):
    """The observer with the sub-squares on the random star lands of
    ``test_footprint_random_lands`` (concave, spikes thinner than a cell), three robots on
    straight legs between random sea points, 80 samples: no violation of the regularized
    oracle beyond noise at any fifth sample (at most 0.06 m², measured; the same with and
    without the sub-squares)."""
    rng = np.random.default_rng(100 + seed)
    sea = shapely.Polygon(np.c_[[0, 3000, 3000, 1800, 1500, 1200, 0], [0, 0, 2000, 2000, 1300, 2000, 2000]])
    lands = [_star(rng, rng.uniform([500, 400], [2500, 1600]), rng.uniform(80, 400), int(rng.integers(5, 14)))
             for _ in range(int(rng.integers(2, 6)))]
    w = shapely.difference(sea, shapely.union_all(lands))
    w = max(shapely.get_parts(w), key=lambda g: g.area)
    grid = Grid.covering(w.bounds, H)
    pts = []
    while len(pts) < 18:
        p = rng.uniform([100, 100], [2900, 1900])
        if shapely.contains_xy(w, *p):
            pts.append(p)
    legs = np.array(pts).reshape(3, 6, 2)
    steps = 80
    s = np.linspace(0, 5, steps)
    obs = Observer(rasterize(grid, w), ObserverSettings(detection_range=D, intruder_speed=VBAR,
                                                        occlusion=occlusion_for(w, D, H)))
    ora = lo.LineOfSightOracle(w, D, VBAR, regular=True)
    for k in range(steps):
        i = min(int(s[k]), 4)
        p = legs[:, i] * (1 - (s[k] - i)) + legs[:, i + 1] * (s[k] - i)
        (obs.start if k == 0 else obs.update)(k * DT, p)
        (ora.start if k == 0 else ora.update)(k * DT, p)
        if k % 5 == 0 or k == steps - 1:
            c = orc.compare(obs.secure_inner(), grid.x0, grid.y0, H, w, ora.secure())
            assert c.violation <= STRICT_M2, f"sample {k}: {c.violation:.2f} m² outside the oracle's S"


def _islet_run(seed: int, union: bool, steps: int = 40):
    """A thin bar of land (a breakwater, a sandbank: narrower than a sub-square, at a
    random angle) and a random star islet, two robots drifting along either side of the
    bar and one circling the islet: the observer and the regularized oracle."""
    rng = np.random.default_rng(300 + seed)
    c = np.array([1500.0, 1000.0])
    ang = rng.uniform(0, np.pi)
    u = np.array([np.cos(ang), np.sin(ang)])
    n = np.array([-u[1], u[0]])
    half = rng.uniform(80, 200)
    bar = shapely.LineString([c - half * u, c + half * u]).buffer(rng.uniform(1.0, 2.5), cap_style="flat")
    islet = _star(rng, c + np.array([800.0, 400.0]), rng.uniform(8, 30), int(rng.integers(5, 12)))
    w = shapely.difference(shapely.box(0, 0, 3000, 2000), shapely.union_all([bar, islet]))
    grid = Grid.covering(w.bounds, H)
    st = ObserverSettings(detection_range=D, intruder_speed=VBAR, occlusion=occlusion_for(w, D, H),
                          union_geometry=union)
    obs = Observer(rasterize(grid, w), st)
    ora = lo.LineOfSightOracle(w, D, VBAR, regular=True)
    off = rng.uniform(200, 350, 2)
    out = []
    for k in range(steps):
        slide = (k / steps - 0.5) * 0.5 * half
        q = c + slide * u
        p = np.vstack([q + off[0] * n, q - off[1] * n,
                       c + np.array([800.0, 400.0]) + 300 * np.array([np.cos(0.1 * k), np.sin(0.1 * k)])])
        (obs.start if k == 0 else obs.update)(k * DT, p)
        (ora.start if k == 0 else ora.update)(k * DT, p)
        if k % 5 == 0 or k == steps - 1:
            out.append((k, orc.compare(obs.secure_inner(), grid.x0, grid.y0, H, w, ora.secure())))
    return out


@pytest.mark.parametrize("seed", range(3))
def test_robots_that_see_thin_land_together_clear_it(seed):
    """Land thinner than a sub-square seen from both sides at once: no robot sees the
    sub-squares that hold it whole (each robot's far side is hidden), but every point of
    them is seen by one robot or the other (``union_geometry``,
    :func:`securezone.observer.visibility.union_raise`). Against the regularized oracle:
    no violation beyond noise at any fifth sample, with and without the union; with it
    the raster keeps more of the oracle's S at the end."""
    on = _islet_run(seed, True)
    off = _islet_run(seed, False)
    for k, c in on + off:
        assert c.violation <= STRICT_M2, f"sample {k}: {c.violation:.2f} m² outside the oracle's S"
    last_on, last_off = on[-1][1], off[-1][1]
    assert last_on.reported_area > last_off.reported_area
    assert last_on.missed < last_off.missed
    print(f"seed {seed}: reported {last_off.reported_area:.0f} -> {last_on.reported_area:.0f} m² "
          f"of {last_on.oracle_area:.0f}; band {last_off.band:.2f} -> {last_on.band:.2f} cells")
