"""``securezone static``: the static secure zone of figure 5a, raster against codac.

At one sample time ``T`` the set where an undetected intruder may be is equation
(12), ``X = O ∩ ⋂_i complement(D(a_i, d))``, and the secure zone is its complement.
Two independent methods compute it:

- the raster: by default the guaranteed observer after one ``Observer.start(T,
  positions)`` (:func:`observer_static`), or (``--raster exact``) exact cell/disk
  geometry on the exact inner and outer rasters of O (:func:`raster_static`);
- codac (:func:`securezone.interval.pave_static`): separators and a paving.

Both are guaranteed, so the raster's inner secure zone must lie inside codac's outer
paving and codac's inner paving inside the raster's outer approximation. The
command prints both areas and the disagreement (the area that breaks either
containment) and writes ``DIR/static.png`` and ``DIR/static.json``; it exits 1 if the
cross-check fails.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import shapely
import typer
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from ..world.grid import Grid, WorldRaster, mask_to_geometry, rasterize
from ._args import parse_bbox

#: Relative tolerance of the containment checks (floating-point noise in GEOS).
CHECK_RTOL = 1e-9


# --- the raster side ------------------------------------------------------------------
def disk_cells(
    grid: Grid, centers: np.ndarray, d: float, *, chunk: int = 64
) -> tuple[np.ndarray, np.ndarray]:
    """Cells wholly inside some disk ``D(a_i, d)`` and cells that touch some disk.

    Exact cell geometry on the safe side: a cell is inside when its farthest corner
    is within ``d`` (with a relative 1e-12 margin inwards), and touches when its
    nearest point is within ``d`` (margin outwards). Vectorized over robots in
    chunks of ``chunk`` robots.

    Returns
    -------
    inside, touch
        Boolean masks of ``grid.shape``.
    """
    inside = np.zeros(grid.shape, dtype=bool)
    touch = np.zeros(grid.shape, dtype=bool)
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    if not len(centers):
        return inside, touch
    h = grid.h
    w = int(math.ceil(d / h)) + 2
    off = np.arange(-w, w + 1)
    d2_in = d * d * (1 - 1e-12)
    d2_out = d * d * (1 + 1e-12)
    for k in range(0, len(centers), chunk):
        a = centers[k : k + chunk]
        ic, jc = grid.cell_of(a[:, 0], a[:, 1])
        ii = ic[:, None, None] + off[None, :, None]  # (n, 2w+1, 1)
        jj = jc[:, None, None] + off[None, None, :]  # (n, 1, 2w+1)
        x0 = grid.x0 + jj * h
        x1 = x0 + h
        y0 = grid.y0 + ii * h
        y1 = y0 + h
        ax = a[:, 0, None, None]
        ay = a[:, 1, None, None]
        fx = np.maximum(np.abs(x0 - ax), np.abs(x1 - ax))
        fy = np.maximum(np.abs(y0 - ay), np.abs(y1 - ay))
        nx_ = np.maximum(np.maximum(x0 - ax, ax - x1), 0.0)
        ny_ = np.maximum(np.maximum(y0 - ay, ay - y1), 0.0)
        far2 = fx * fx + fy * fy
        near2 = nx_ * nx_ + ny_ * ny_
        ii, jj = np.broadcast_arrays(ii, jj)
        ok = (ii >= 0) & (ii < grid.ny) & (jj >= 0) & (jj < grid.nx)
        m_in = ok & (far2 <= d2_in)
        m_t = ok & (near2 <= d2_out)
        inside[ii[m_in], jj[m_in]] = True
        touch[ii[m_t], jj[m_t]] = True
    return inside, touch


@dataclass(frozen=True)
class RasterStatic:
    """The raster static secure zone (figure 5a) on a grid.

    Attributes
    ----------
    world
        The exact inner/outer rasters of O.
    secure_inner
        Cells proved secure: not touching O, or wholly inside a detection disk.
    secure_outer
        Cells that may hold a secure point: not wholly inside O, or touching a disk.
    """

    world: WorldRaster
    secure_inner: np.ndarray
    secure_outer: np.ndarray

    @property
    def inner_area(self) -> float:
        """Area of O covered by the inner secure cells (m²)."""
        return self.world.area_of(self.secure_inner)

    @property
    def outer_area(self) -> float:
        """Area of O covered by the outer secure cells (m²)."""
        return self.world.area_of(self.secure_outer)


def raster_static(
    grid: Grid, world_geom: BaseGeometry, positions: np.ndarray, d: float, *, occlusion: bool = False
) -> RasterStatic:
    """The static case by exact cell geometry: complement of equation (12) on ``grid``.

    ``X`` outer = outer raster of O minus the cells wholly inside a disk; ``X`` inner
    = inner raster of O minus the cells touching a disk; the secure zone's inner and
    outer approximations are their complements. A reference for
    :func:`observer_static`, independent of the observer's code.
    """
    wr = rasterize(grid, world_geom)
    inside, touch = disk_cells(grid, positions, d)
    if occlusion:  # land blocks detection: a cell must also be wholly visible (issue 17)
        inside = _visible_cells(grid, world_geom, positions, d)
    return RasterStatic(world=wr, secure_inner=~wr.outer | inside, secure_outer=~wr.inner | touch)


def _visible_cells(grid: Grid, world_geom: BaseGeometry, positions: np.ndarray, d: float) -> np.ndarray:
    """Cells wholly inside some disk and wholly visible from its centre (shadow wedges)."""
    from ..observer.visibility import Coast, seen_cells

    coast = Coast.from_geometry(world_geom, max(d, 16 * grid.h))
    out = np.zeros(grid.shape, bool)
    h = grid.h
    m = int(math.ceil(d / h)) + 2
    n = 2 * m + 1
    ii, jj = np.mgrid[0:n, 0:n]
    for a in np.asarray(positions, float).reshape(-1, 2):
        ic, jc = grid.cell_of(np.array([a[0]]), np.array([a[1]]))
        i0, j0 = int(ic[0]) - m, int(jc[0]) - m
        coast.estamp[-1] += 1
        vis = seen_cells(a[0], a[1], d, 0.0, grid.x0, grid.y0, h, i0, j0, n, n, *coast.args(),
                         coast.estamp, int(coast.estamp[-1]))
        xl = grid.x0 + (j0 + jj) * h
        yb = grid.y0 + (i0 + ii) * h
        fx = np.maximum(np.abs(xl - a[0]), np.abs(xl + h - a[0]))
        fy = np.maximum(np.abs(yb - a[1]), np.abs(yb + h - a[1]))
        vis &= fx * fx + fy * fy <= d * d * (1 - 1e-12)
        gi, gj = i0 + ii, j0 + jj
        ok = vis & (gi >= 0) & (gi < grid.ny) & (gj >= 0) & (gj < grid.nx)
        out[gi[ok], gj[ok]] = True
    return out


def observer_static(
    grid: Grid,
    world_geom: BaseGeometry,
    positions: np.ndarray,
    d: float,
    *,
    t: float = 0.0,
    scale_min: float = 1.0,
    scale_max: float = 1.0,
    footprints: list | None = None,
    occlusion: bool = False,
) -> RasterStatic:
    """The static case from the guaranteed raster observer: one ``Observer.start(t, positions)``.

    After its first sample the observer holds ``X(t0) = O`` minus what is seen at
    ``t0``, the set of equation (12); its ``secure_inner``/``secure_outer`` are the
    inner and outer approximations of the static secure zone (cells of O).
    """
    from ..observer.bound import Observer, ObserverSettings
    from ..observer.visibility import occlusion_for

    wr = rasterize(grid, world_geom)
    settings = ObserverSettings(
        range=d, intruder_speed=0.0, scale_min=scale_min, scale_max=scale_max,
        occlusion=occlusion_for(world_geom, d, grid.h, occlusion),
    )
    obs = Observer(wr, settings)
    obs.start(t, positions, footprints=footprints)
    return RasterStatic(world=wr, secure_inner=obs.secure_inner(), secure_outer=obs.secure_outer())


# --- the cross-check ------------------------------------------------------------------
@dataclass(frozen=True)
class CrossCheck:
    """Raster against codac on the static secure zone in O.

    ``raster_outside_codac`` is the area of the raster's inner secure zone (in O)
    outside codac's outer paving; ``codac_outside_raster`` the area of codac's inner
    paving outside the raster's outer approximation. Both must be zero (up to
    ``tolerance``).
    """

    raster_inner: float
    raster_outer: float
    codac_inner: float
    codac_outer: float
    raster_outside_codac: float
    codac_outside_raster: float
    tolerance: float

    @property
    def ok(self) -> bool:
        return (
            self.raster_outside_codac <= self.tolerance
            and self.codac_outside_raster <= self.tolerance
        )

    def as_dict(self) -> dict:
        return {
            "raster_inner_area_m2": self.raster_inner,
            "raster_outer_area_m2": self.raster_outer,
            "codac_inner_area_m2": self.codac_inner,
            "codac_outer_area_m2": self.codac_outer,
            "raster_inner_outside_codac_outer_m2": self.raster_outside_codac,
            "codac_inner_outside_raster_outer_m2": self.codac_outside_raster,
            "tolerance_m2": self.tolerance,
            "ok": self.ok,
        }


def cross_check(raster: RasterStatic, paving, world_geom: BaseGeometry) -> CrossCheck:
    """Check raster inner ⊆ codac outer and codac inner ⊆ raster outer (exact geometry)."""
    grid = raster.world.grid
    r_in = shapely.intersection(mask_to_geometry(grid, raster.secure_inner), world_geom)
    r_out = mask_to_geometry(grid, raster.secure_outer)
    c_in = paving.inner_geometry()
    c_out = paving.outer_geometry()
    v1 = float(shapely.difference(r_in, c_out).area) if not r_in.is_empty else 0.0
    v2 = float(shapely.difference(c_in, r_out).area) if not c_in.is_empty else 0.0
    return CrossCheck(
        raster_inner=raster.inner_area,
        raster_outer=raster.outer_area,
        codac_inner=paving.inner_area,
        codac_outer=paving.outer_area,
        raster_outside_codac=v1,
        codac_outside_raster=v2,
        tolerance=CHECK_RTOL * max(float(world_geom.area), 1.0),
    )


RASTERS = ("observer", "exact")


def static_case(
    world_geom: BaseGeometry,
    positions: np.ndarray,
    d: float,
    cell: float,
    eps: float,
    raster: str = "observer",
    occlusion: bool = False,
):
    """Raster (``"observer"`` or ``"exact"``), codac paving and their cross-check.

    With ``occlusion`` both sides use line-of-sight footprints (land blocks detection):
    the raster its shadow wedges, codac its ``SepVisible`` (:class:`interval.LineOfSight`).
    """
    from .. import interval

    grid = Grid.covering(world_geom.bounds, cell)
    rs = _raster(raster, grid, world_geom, positions, d, occlusion=occlusion)
    fp = interval.LineOfSight(world_geom) if occlusion else None
    paving = interval.pave_static(world_geom, positions, d, eps, fp)
    return rs, paving, cross_check(rs, paving, world_geom)


def _raster(
    kind: str, grid: Grid, world_geom: BaseGeometry, positions: np.ndarray, d: float, **kw
) -> RasterStatic:
    if kind == "observer":
        return observer_static(grid, world_geom, positions, d, **kw)
    if kind == "exact":
        return raster_static(grid, world_geom, positions, d, occlusion=kw.get("occlusion", False))
    raise InputError(f"--raster {kind!r}: choose one of {', '.join(RASTERS)}")


# --- drawing ----------------------------------------------------------------------------
def _draw(
    path: Path,
    raster: RasterStatic,
    paving,
    world_geom: BaseGeometry,
    positions: np.ndarray,
    d: float,
    t: float,
    check: CrossCheck,
) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure

    from ..interval import draw_paving
    from ..io import atomic_path

    grid = raster.world.grid
    fig = Figure(figsize=(13, 6.5))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2, sharex=True, sharey=True)
    # raster: 0 outside O, 1 X (blue), 2 band (yellow), 3 inner secure in O (magenta)
    img = np.zeros(grid.shape, dtype=np.int8)
    img[raster.world.outer] = 1
    img[raster.world.outer & raster.secure_outer] = 2
    img[raster.world.outer & raster.secure_inner] = 3
    cmap = ListedColormap(["white", "#8fb8e8", "#ffe14d", "#e040e0"])
    ax1.imshow(
        img, origin="lower", extent=grid.extent, cmap=cmap, vmin=0, vmax=3, interpolation="nearest"
    )
    ax1.set_title(
        f"raster, cell {grid.h:g} m: inner {check.raster_inner:.4g} m², "
        f"outer {check.raster_outer:.4g} m²",
        fontsize=9,
    )
    draw_paving(ax2, paving)
    ax2.set_title(
        f"codac, eps {paving.eps:g} m: inner {check.codac_inner:.4g} m², "
        f"outer {check.codac_outer:.4g} m²",
        fontsize=9,
    )
    for ax in (ax1, ax2):
        ax.plot(positions[:, 0], positions[:, 1], "k.", ms=3)
        for poly in getattr(world_geom, "geoms", [world_geom]):
            for ring in [poly.exterior, *poly.interiors]:
                xy = np.asarray(ring.coords)
                ax.plot(xy[:, 0], xy[:, 1], "k-", lw=0.5)
        ax.set_aspect("equal")
    x0, y0, x1, y1 = world_geom.bounds
    ax1.set_xlim(x0 - d * 0.05, x1 + d * 0.05)
    ax1.set_ylim(y0 - d * 0.05, y1 + d * 0.05)
    verdict = "OK" if check.ok else "FAILED"
    fig.suptitle(
        f"Static secure zone at t={t:g} (eq. 12, figure 5a), range {d:g} m, "
        f"{len(positions)} robots; cross-check {verdict}",
        fontsize=10,
    )
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=130, bbox_inches="tight", format="png")


# --- the command ----------------------------------------------------------------------------
def _positions_at(tracks, t: float, world) -> np.ndarray:
    from ..io.sampling import sample_index

    times = tracks.times
    k = sample_index(times, t, tracks.path)
    rows = np.flatnonzero(tracks.t == times[k])
    x, y = tracks.x[rows], tracks.y[rows]
    if tracks.geographic:
        if not world.frame.geographic:
            raise InputError(
                "the tracks are lon/lat but the world is metric: give --world as a lon/lat GeoJSON",
                tracks.path,
            )
        x, y = world.frame.to_metric(x, y)
    elif world.frame.geographic:
        raise InputError("the tracks are metric (x,y) but the world file is lon/lat", tracks.path)
    pos = np.column_stack([np.asarray(x, float), np.asarray(y, float)])
    x0, y0, x1, y1 = world.bounds
    out = (pos[:, 0] < x0) | (pos[:, 0] > x1) | (pos[:, 1] < y0) | (pos[:, 1] > y1)
    if out.any():
        r = rows[int(np.argmax(out))]
        line = int(tracks.lines[r]) if tracks.lines is not None else None
        raise InputError(
            f"robot {tracks.robot[r]} at t={times[k]:g} is outside the world's bounding box "
            f"{tuple(round(v, 3) for v in world.bounds)}",
            tracks.path,
            line,
        )
    return pos


def run_static(
    tracks_path: Path,
    at: float,
    d: float,
    out: Path,
    *,
    world_path: Path | None = None,
    bbox: str | None = None,
    cell: float | None = None,
    eps: float | None = None,
    raster: str = "observer",
    occlusion: bool = True,
    echo=print,
) -> CrossCheck:
    """The ``securezone static`` command as a function (see the module docstring)."""
    from .. import interval
    from ..io import check_output_folder, read_tracks, write_json
    from ..world.sea import World

    check_output_folder(out)

    if not (math.isfinite(d) and d > 0):
        raise InputError(f"--range must be a positive number of metres, got {d:g}")
    if (world_path is None) == (bbox is None):
        raise InputError("give exactly one of --world FILE.geojson or --bbox XMIN,YMIN,XMAX,YMAX")
    world = (
        World.from_geojson(world_path)
        if world_path is not None
        else World.from_bbox(*parse_bbox(bbox))
    )
    tracks = read_tracks(tracks_path)
    positions = _positions_at(tracks, at, world)
    d_eff = d * world.frame.scale_min  # a geodesic disk holds the metric disk of this radius
    cell = d / 10 if cell is None else float(cell)
    eps = cell if eps is None else float(eps)
    if not (math.isfinite(eps) and eps > 0):
        raise InputError(f"--eps must be a positive number of metres, got {eps:g}")
    if not interval.have_codac():
        interval._codac()  # raises CodacMissingError with the install command
    geom = world.geometry
    perim = float(geom.length) + len(positions) * 2 * math.pi * d_eff
    if perim / eps > 2e6:
        raise InputError(
            f"--eps {eps:g} m would need about {perim / eps:.2g} boundary boxes; use --eps "
            f"{perim / 2e6:.3g} or more"
        )
    if raster not in RASTERS:
        raise InputError(f"--raster {raster!r}: choose one of {', '.join(RASTERS)}")
    t0 = time.perf_counter()
    grid = Grid.covering(geom.bounds, cell)
    if raster == "observer":
        rs = observer_static(
            grid,
            geom,
            positions,
            d,
            t=at,
            scale_min=world.frame.scale_min,
            scale_max=world.frame.scale_max,
            occlusion=occlusion,
        )
    else:
        rs = raster_static(grid, geom, positions, d_eff, occlusion=occlusion)
    t_raster = time.perf_counter() - t0
    # land blocks detection on both sides (issue 17): codac's SepVisible, the raster's wedges
    fp = interval.LineOfSight(geom) if occlusion else None
    paving = interval.pave_static(geom, positions, d_eff, eps, fp)
    check = cross_check(rs, paving, geom)

    out = Path(out)
    _draw(out / "static.png", rs, paving, geom, positions, d_eff, at, check)
    summary = {
        "time": float(at),
        "robots": int(len(positions)),
        "range_m": float(d),
        "range_used_m": float(d_eff),
        "world_area_m2": float(geom.area),
        "cell_m": float(grid.h),
        "eps_m": float(eps),
        "occlusion": bool(occlusion),
        "raster": {
            "method": raster,
            "inner_area_m2": check.raster_inner,
            "outer_area_m2": check.raster_outer,
            "grid": [int(grid.ny), int(grid.nx)],
            "elapsed_s": t_raster,
        },
        "codac": {
            "inner_area_m2": check.codac_inner,
            "outer_area_m2": check.codac_outer,
            "inner_boxes": paving.n_inner,
            "boundary_boxes": paving.n_boundary,
            "elapsed_s": paving.elapsed_s,
        },
        "disagreement": {
            "raster_inner_outside_codac_outer_m2": check.raster_outside_codac,
            "codac_inner_outside_raster_outer_m2": check.codac_outside_raster,
            "tolerance_m2": check.tolerance,
            "ok": check.ok,
        },
        "gap": {
            "codac_inner_minus_raster_inner_m2": check.codac_inner - check.raster_inner,
            "raster_outer_minus_codac_outer_m2": check.raster_outer - check.codac_outer,
        },
    }
    write_json(out / "static.json", summary)
    echo(
        f"static secure zone at t={at:g}: {len(positions)} robots, range {d_eff:g} m, "
        f"world {geom.area:.6g} m²"
    )
    echo(
        f"  raster ({raster}, cell {grid.h:g} m): inner {check.raster_inner:.6g} m², "
        f"outer {check.raster_outer:.6g} m²"
    )
    echo(
        f"  codac  (eps {eps:g} m):  inner {check.codac_inner:.6g} m², "
        f"outer {check.codac_outer:.6g} m² ({paving.n_inner} inner + {paving.n_boundary} "
        f"boundary boxes, {paving.elapsed_s:.2f} s)"
    )
    echo(
        f"  disagreement: raster inner outside codac outer {check.raster_outside_codac:.3g} m², "
        f"codac inner outside raster outer {check.codac_outside_raster:.3g} m² -> "
        + ("OK" if check.ok else "CROSS-CHECK FAILED")
    )
    return check


def register(app: typer.Typer) -> None:
    """Add ``securezone static`` to ``app``."""

    @app.command("static")
    def static(
        tracks: Annotated[
            Path, typer.Argument(help="Tracks CSV: t,robot,x,y (metres) or t,robot,lon,lat.")
        ],
        at: Annotated[float, typer.Option("--at", help="Sample time T of the static case.")],
        range_: Annotated[float, typer.Option("--range", help="Detection range d (metres).")],
        out: Annotated[
            Path, typer.Option("--out", help="Output folder (static.png, static.json).")
        ],
        world: Annotated[
            Path | None,
            typer.Option("--world", help="World O: GeoJSON (Multi)Polygon, holes are islands."),
        ] = None,
        bbox: Annotated[
            str | None,
            typer.Option("--bbox", help="World O as a rectangle XMIN,YMIN,XMAX,YMAX (metres)."),
        ] = None,
        cell: Annotated[
            float | None,
            typer.Option("--cell", help="Raster cell size in metres (default: range/10)."),
        ] = None,
        eps: Annotated[
            float | None,
            typer.Option("--eps", help="codac paving precision in metres (default: --cell)."),
        ] = None,
        raster: Annotated[
            str,
            typer.Option(
                "--raster",
                help="Raster side: 'observer' (the guaranteed observer's first sample) or 'exact' "
                "(exact cell/disk geometry).",
            ),
        ] = "observer",
        occlusion: Annotated[
            bool,
            typer.Option(
                "--occlusion/--no-occlusion",
                help="Land blocks detection (line of sight, both sides; the default); "
                "--no-occlusion: the paper's plain disks.",
            ),
        ] = True,
    ) -> None:
        """Cross-check the static secure zone (eq. 12, figure 5a) at time T: raster vs codac.

        The raster's inner secure zone must lie inside codac's outer paving, and
        codac's inner paving inside the raster's outer approximation. Prints both
        areas and the disagreement; writes DIR/static.png and DIR/static.json.
        Needs the interval extra: pip install 'securezone\\[interval]'.
        """
        check = run_static(
            tracks,
            at,
            range_,
            out,
            world_path=world,
            bbox=bbox,
            cell=cell,
            eps=eps,
            raster=raster,
            occlusion=occlusion,
            echo=typer.echo,
        )
        if not check.ok:
            raise typer.Exit(1)
