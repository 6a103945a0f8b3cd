"""Benchmark: codac pavings of the static secure zone (eq. 12, figure 5a).

For 10 and 100 robots and three precisions, on a 10 km square sea with islands and
on the built-in Bay of Biscay, paves ``O ∩ ⋃ D(a_i, d)`` with
:func:`securezone.interval.pave_static` and prints the paving time, the box counts
and the inner/outer areas. The baseline, measured in the same run on the same
configurations, is plain codac algebra: ``SepPolygon`` per ring (exterior minus
holes) and an unguarded ``SepUnion`` of the disks; the ratio baseline / ours is
printed. Also times :func:`securezone.interval.footprint_cells` against the
observer's grid, and the raster observer's static case on the same world.

Run: ``python benchmarks/interval.py [--repeat K] [--quick]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import shapely

from securezone import interval as iv
from securezone.observer.static import observer_static
from securezone.world.grid import Grid

SIDE = 10_000.0  # metres
RANGE = 500.0


def world() -> shapely.Polygon:
    """A 10 km square sea with three islands (one of them with an axis-aligned coast)."""
    sea = shapely.box(0, 0, SIDE, SIDE)
    islands = [
        shapely.Point(3000, 6500).buffer(700, quad_segs=16),
        shapely.Polygon([(6000, 2000), (7800, 2600), (7000, 4200), (6200, 3500)]),
        shapely.box(7500, 7500, 8500, 8200),
    ]
    return sea.difference(shapely.union_all(islands))


def robots(geom, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` positions drawn uniformly in ``geom``."""
    x0, y0, x1, y1 = geom.bounds
    pts = shapely.points(rng.uniform((x0, y0), (x1, y1), (20 * n, 2)))
    pts = pts[shapely.contains(geom, pts)][:n]
    assert len(pts) == n
    return shapely.get_coordinates(pts)


def plain_codac(geom, pos: np.ndarray, d: float, eps: float) -> tuple[float, int, int]:
    """Baseline: SepPolygon per ring and an unguarded SepUnion (codac algebra only)."""
    c = iv.import_codac()
    with iv.codac_rounding():
        rings = [np.asarray(geom.exterior.coords)[:-1]] + [
            np.asarray(r.coords)[:-1] for r in geom.interiors
        ]
        sep_o = c.SepPolygon(c.Polygon([[float(x), float(y)] for x, y in rings[0]]))
        for r in rings[1:]:
            sep_o = sep_o & ~c.SepPolygon(c.Polygon([[float(x), float(y)] for x, y in r]))
        disks = [iv.Disk().separator(a, d) for a in pos]
        sep = sep_o & c.SepUnion(disks)
        x0, y0, x1, y1 = geom.bounds
        box = c.IntervalVector([[x0 - eps, x1 + eps], [y0 - eps, y1 + eps]])
        t = time.perf_counter()
        p = c.pave(box, sep, eps)
        dt = time.perf_counter() - t
        n_in, n_b = len(p.boxes(c.PavingInOut.inner)), len(p.boxes(c.PavingInOut.bound))
    return dt, n_in, n_b


def _table(
    label: str,
    geom,
    d: float,
    counts: tuple[int, ...],
    epss: tuple[float, ...],
    rep: int,
    baseline_eps: set[float],
    rng: np.random.Generator,
) -> None:
    print(
        f"{label}: area {geom.area / 1e6:.6g} km², {len(shapely.get_coordinates(geom))} vertices; "
        f"range d = {d:g} m"
    )
    print(
        f"{'robots':>6} {'eps m':>6} {'time s':>8} {'inner':>7} {'bound':>7} {'inner km²':>10} "
        f"{'outer km²':>10} {'plain s':>8} {'ratio':>6}"
    )
    for n in counts:
        pos = robots(geom, n, rng)
        for eps in epss:
            times, p = [], None
            for _ in range(rep):
                p = iv.pave_static(geom, pos, d, eps)
                times.append(p.elapsed_s)
            t = statistics.median(times)
            if eps in baseline_eps:
                tb = statistics.median(plain_codac(geom, pos, d, eps)[0] for _ in range(rep))
                ratio = tb / t
            else:
                tb = ratio = float("nan")
            print(
                f"{n:>6} {eps:>6g} {t:>8.3f} {p.n_inner:>7} {p.n_boundary:>7} "
                f"{p.inner_area / 1e6:>10.4f} {p.outer_area / 1e6:>10.4f} {tb:>8.3f} {ratio:>6.1f}",
                flush=True,
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--repeat", type=int, default=3, help="runs per configuration (median reported)"
    )
    ap.add_argument(
        "--quick", action="store_true", help="one run; baseline only at the coarsest eps"
    )
    ap.add_argument("--no-biscay", action="store_true", help="skip the Bay of Biscay table")
    args = ap.parse_args()
    rep = 1 if args.quick else max(1, args.repeat)
    geom = world()
    rng = np.random.default_rng(2026)
    iv.import_codac()
    epss = (RANGE / 5, RANGE / 10, RANGE / 20)
    _table(
        "square sea 10 km, 3 islands",
        geom,
        RANGE,
        (10, 100),
        epss,
        rep,
        {epss[0]} if args.quick else set(epss),
        rng,
    )
    if not args.no_biscay:
        from securezone.world.sea import builtin_world

        biscay = builtin_world("biscay").geometry
        # the plain baseline tests points against all 3,298 vertices: coarsest eps only
        _table(
            "Bay of Biscay (built-in, metric)",
            biscay,
            10_000.0,
            (10, 100),
            (4000.0, 2000.0, 1000.0),
            1 if args.quick else min(rep, 2),
            {4000.0},
            rng,
        )
    # rasterization of separator footprints on the observer's grid, and the observer
    for h in (50.0, 25.0):
        grid = Grid.covering(geom.bounds, h)
        pos = robots(geom, 100, rng)
        fps = iv.fleet_footprints(pos, RANGE)
        sec = iv.fleet_footprints(
            np.column_stack([pos, rng.uniform(-3, 3, len(pos))]), RANGE, iv.Sector(0.6)
        )
        t = time.perf_counter()
        for fp in fps:
            fp.cells(grid)
        t_disk = (time.perf_counter() - t) / len(fps)
        t = time.perf_counter()
        for fp in sec:
            fp.cells(grid)
        t_sec = (time.perf_counter() - t) / len(sec)
        observer_static(grid, geom, pos[:2], RANGE)  # warm-up (numba)
        t = time.perf_counter()
        observer_static(grid, geom, pos, RANGE)
        t_obs = time.perf_counter() - t
        print(
            f"footprint_cells, cell {h:g} m (d = {RANGE / h:g} cells): disk {t_disk * 1e3:.1f} ms, "
            f"sector {t_sec * 1e3:.1f} ms per robot; observer static case, 100 robots, "
            f"{grid.ny}x{grid.nx} cells: {t_obs:.3f} s"
        )


if __name__ == "__main__":
    main()
