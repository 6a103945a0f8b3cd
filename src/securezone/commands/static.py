"""``securezone static``: the static secure zone of figure 5a, raster against codac.

At one sample time ``T`` the set where an undetected intruder may be is equation
(12), ``X = O ∩ ⋂_i complement(D(a_i, d))``, and the secure zone is its complement.
Two independent methods compute it:

- the raster: by default the guaranteed observer after one ``Observer.start(T,
  positions)`` (:func:`securezone.observer.static.observer_static`), or (``--raster exact``) exact cell/disk
  geometry on the exact inner and outer rasters of O (:func:`securezone.observer.static.raster_static`);
- codac (:func:`securezone.interval.pave_static`): separators and a paving.

Both are guaranteed, so the raster's inner secure zone must lie inside codac's outer
paving and codac's inner paving inside the raster's outer approximation. The
command prints both areas and the disagreement (the area that breaks either
containment) and writes ``DIR/static.png`` and ``DIR/static.json``; it exits 1 if the
cross-check fails.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..errors import InputError
from ..io import check_output_folder, read_tracks, write_json
from ..mission.static import CrossCheck, positions_at, static_case
from ..units import format_area
from ..viz.static import draw_static
from ..world.sea import World, load_world
from ._args import parse_bbox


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
    check_output_folder(out)
    if (world_path is None) == (bbox is None):
        raise InputError("give exactly one of --world FILE.geojson or --bbox XMIN,YMIN,XMAX,YMAX")
    world = (load_world(str(world_path)) if world_path is not None
             else World.from_bbox(*parse_bbox(bbox)))
    positions = positions_at(read_tracks(tracks_path), at, world)
    case = static_case(world, positions, d, cell, eps, raster=raster, occlusion=occlusion, t=at)
    check, geom, d_eff = case.check, world.geometry, case.range_used_m
    out = Path(out)
    draw_static(out / "static.png", case.raster, case.paving, geom, positions, d_eff, at, check)
    write_json(out / "static.json", case.summary(at, d, geom.area, occlusion))
    grid = case.raster.world.grid
    echo(f"static secure zone at t={at:g}: {len(positions)} robots, range {d_eff:g} m, "
         f"world {format_area(geom.area)}")
    echo(f"  raster ({raster}, cell {grid.h:g} m): inner {format_area(check.raster_inner)}, "
         f"outer {format_area(check.raster_outer)}")
    echo(f"  codac  (eps {case.eps_m:g} m):  inner {format_area(check.codac_inner)}, "
         f"outer {format_area(check.codac_outer)} ({case.paving.n_inner} inner + "
         f"{case.paving.n_boundary} boundary boxes, {case.paving.elapsed_s:.2f} s)")
    echo(f"  disagreement: raster inner outside codac outer {format_area(check.raster_outside_codac)}, "
         f"codac inner outside raster outer {format_area(check.codac_outside_raster)} -> "
         + ("OK" if check.ok else "CROSS-CHECK FAILED"))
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
            typer.Option("--world", help="World O: GeoJSON (Multi)Polygon, holes are islands, or a "
                         "built-in name (biscay, seto)."),
        ] = None,
        bbox: Annotated[
            str | None,
            typer.Option("--bbox", help="World O as a rectangle XMIN,YMIN,XMAX,YMAX (metres)."),
        ] = None,
        cell: Annotated[
            float | None,
            typer.Option("--cell", help="Raster cell size in metres (default: range/5, at most ~4M "
                         "cells, as observe)."),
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
