"""``securezone observe``: the guaranteed secure zone from logged robot tracks (eq. 2)."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import typer

from ..errors import InputError
from ._args import parse_bbox

__all__ = ["register", "observe_tracks", "parse_bbox"]


def _progress(total: int, label: str, enabled: bool | None):
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=label, unit="step", file=sys.stderr, leave=False)

    def cb(k, t, frac):
        bar.set_postfix_str(f"t={t:g} s, secured {100 * frac:.1f}%", refresh=False)
        bar.update(1)

    return cb, bar.close


def observe_tracks(
    tracks_path: Path,
    *,
    range_m: float,
    intruder_speed: float,
    out: Path,
    world_spec: str | None = None,
    bbox: str | None = None,
    cell: float | None = None,
    position_error: float = 0.0,
    at: list[str] | None = None,
    progress: bool | None = None,
    png: bool = True,
    open_boundary: bool = False,
    occlusion: bool = True,
) -> dict:
    """Run the guaranteed observer on a tracks CSV and write the outputs into ``out``.

    Returns the summary written to ``out/summary.json``.
    """
    import shapely

    from ..grid import Grid, mask_to_geometry, rasterize
    from ..io import read_tracks, write_geojson, write_json
    from ..observer import ObserverSettings
    from ..observer.visibility import occlusion_of
    from ..pipeline import run_pass
    from ..runstore import save_run
    from ..world import World, load_world

    t_start = time.perf_counter()
    if not (math.isfinite(range_m) and range_m > 0):
        raise InputError(f"--range must be a positive number of metres, got {range_m!r}")
    if not (math.isfinite(intruder_speed) and intruder_speed >= 0):
        raise InputError(f"--intruder-speed must be >= 0 m/s, got {intruder_speed!r}")
    if not (math.isfinite(position_error) and 0 <= position_error):
        raise InputError(f"--position-error must be >= 0 m, got {position_error!r}")
    if world_spec and bbox:
        raise InputError("give either --world or --bbox, not both")
    tracks = read_tracks(tracks_path)
    # --- the world, in the frame of the tracks
    if world_spec:
        world = load_world(world_spec)
        if tracks.geographic != world.frame.geographic:
            raise InputError(
                f"the tracks are in {'lon/lat' if tracks.geographic else 'metres'} but the world "
                f"{world_spec} is in {'lon/lat' if world.frame.geographic else 'metres'}: use the same frame",
                str(tracks_path),
            )
    elif bbox:
        x0, y0, x1, y1 = parse_bbox(bbox)
        if tracks.geographic:
            from ..world import Frame

            box = shapely.box(x0, y0, x1, y1)
            frame = Frame.local_for(box)
            world = World(geometry=frame.geometry_to_metric(box.segmentize(0.05)), frame=frame, name="bbox")
        else:
            world = World.from_bbox(x0, y0, x1, y1)
    else:
        raise InputError("give the world: --world FILE.geojson (or a built-in name such as biscay) or --bbox")
    if open_boundary and world.mouth is None:
        raise InputError(
            "--open-boundary needs a world with a mouth line (a LineString feature with "
            "property mouth: true, as in the built-in biscay)"
        )
    frame = world.frame
    mx, my = frame.to_metric(tracks.x, tracks.y)
    mx, my = np.asarray(mx, float), np.asarray(my, float)
    wx0, wy0, wx1, wy1 = world.bounds
    slack = 1e-6 * max(wx1 - wx0, wy1 - wy0, 1.0)
    bad = (mx < wx0 - slack) | (mx > wx1 + slack) | (my < wy0 - slack) | (my > wy1 + slack)
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(
            f"robot {tracks.robot[k]} at ({tracks.x[k]:g}, {tracks.y[k]:g}) is outside the world's "
            "bounding box: check the columns' order and units, or the world",
            tracks.path,
            int(tracks.lines[k]),
        )
    times = tracks.times
    # --- --at times must be sample times
    at = at or []
    at_idx: dict[str, int] = {}
    for a in at:
        try:
            ta = float(a)
        except ValueError:
            raise InputError(f"--at {a!r} is not a number") from None
        hit = np.flatnonzero(np.isclose(times, ta, rtol=0, atol=1e-9 * max(1.0, abs(ta))))
        if not len(hit):
            raise InputError(
                f"--at {a}: not a sample time of {tracks.path} (it has {len(times)} from "
                f"{times[0]:g} to {times[-1]:g})"
            )
        at_idx[a] = int(hit[0])
    # --- grid
    if cell is None:
        area = world.area
        cell = max(range_m / 5.0, math.sqrt(area / 4e6))
        cell = float(f"{cell:.2g}")
    grid = Grid.covering(world.bounds, cell)
    wr = rasterize(grid, world.geometry)
    settings = ObserverSettings(
        range=range_m,
        intruder_speed=intruder_speed,
        position_error=position_error,
        scale_min=frame.scale_min,
        scale_max=frame.scale_max,
        open_boundary=world.mouth if open_boundary else None,
        # land blocks detection (issue 17); None for a convex world or --no-occlusion
        occlusion=occlusion_of(world, range_m, grid.h, occlusion),
    )
    positions = tracks.positions_by_time(mx, my)
    cb, close = _progress(len(times), "observe", progress)
    small = grid.ny * grid.nx * len(times) <= 4e9  # packed possible sets under ~500 MB
    try:
        res = run_pass(
            wr,
            settings,
            times,
            positions,
            keep=sorted(set(at_idx.values())),
            store_possible=small,
            progress=cb,
        )
    finally:
        close()
    # --- outputs (inputs are all checked by now)
    out.mkdir(parents=True, exist_ok=True)

    def _geo(mask):
        # S is part of O: the secure cells, clipped to the world polygon
        g = shapely.intersection(mask_to_geometry(grid, mask), world.geometry)
        return frame.geometry_to_input(g) if frame.geographic else g

    props = {
        "time": float(times[-1]),
        "approximation": "inner (guaranteed)",
        "cell_m": grid.h,
        "range_m": range_m,
        "intruder_speed_mps": intruder_speed,
    }
    write_geojson(out / "secure_zone.geojson", [(_geo(res.inner), props)])
    for a, k in at_idx.items():
        write_geojson(
            out / f"secure_zone_t{a}.geojson",
            [(_geo(res.kept[k][0]), {**props, "time": float(times[k])})],
        )
    order = np.argsort(tracks.t, kind="stable")
    save_run(
        out,
        world=world,
        grid=grid,
        range=range_m,
        intruder_speed=intruder_speed,
        position_error=position_error,
        times=times,
        pos_t=tracks.t[order],
        pos_x=mx[order],
        pos_y=my[order],
        pos_robot=tracks.robot[order],
        possible=res.possible,
        extra={"source": str(tracks_path), "command": "observe", "open_boundary": bool(open_boundary),
               "occlusion": settings.occlusion is not None},
    )
    if png:
        from ..viz.maps import save_secure_zone_png

        tr = [
            np.column_stack([mx[tracks.robot == r], my[tracks.robot == r]])[
                np.argsort(tracks.t[tracks.robot == r])
            ]
            for r in np.unique(tracks.robot)
        ]
        last = positions[-1]
        save_secure_zone_png(
            out / "secure_zone.png",
            wr,
            res.inner,
            res.outer,
            tracks=tr,
            last_positions=last,
            title=f"secure zone at t = {times[-1]:g} s: {res.secure_area[-1] / 1e6:.4g} km² "
            f"(outer {res.secure_area_outer[-1] / 1e6:.4g} km²)",
        )
    summary = {
        "times": [float(t) for t in times],
        "secure_area": [float(a) for a in res.secure_area],
        "secure_area_outer": [float(a) for a in res.secure_area_outer],
        "world_area": float(wr.area),
        "cell": float(grid.h),
        "steps": int(len(times)),
        "elapsed_s": float(time.perf_counter() - t_start),
        "observer_s": float(res.elapsed_s),
        "grid": [int(grid.ny), int(grid.nx)],
        "occlusion": settings.occlusion is not None,
    }
    write_json(out / "summary.json", summary)
    return summary


def register(app: typer.Typer) -> None:
    @app.command("observe")
    def observe(
        tracks: Path = typer.Argument(
            ..., help="CSV with header t,robot,x,y (metres) or t,robot,lon,lat (WGS 84)."
        ),
        range_m: float = typer.Option(..., "--range", help="Detection range d of each robot (metres)."),
        intruder_speed: float = typer.Option(
            ..., "--intruder-speed", help="Maximum intruder speed vbar (m/s)."
        ),
        out: Path = typer.Option(..., "--out", help="Output folder."),
        world: str | None = typer.Option(
            None,
            "--world",
            help="World polygon (GeoJSON, holes = islands), or a built-in name (biscay).",
        ),
        bbox: str | None = typer.Option(
            None,
            "--bbox",
            help="Rectangular world XMIN,YMIN,XMAX,YMAX (metres, or lon/lat for lon/lat tracks).",
        ),
        cell: float | None = typer.Option(
            None, "--cell", help="Cell size (metres); default: range/5, at most ~4M cells."
        ),
        position_error: float = typer.Option(
            0.0, "--position-error", help="Bound on each robot's position error (metres)."
        ),
        at: list[str] | None = typer.Option(
            None, "--at", help="Also write secure_zone_t<T>.geojson at sample time T (repeatable)."
        ),
        progress: bool | None = typer.Option(
            None, "--progress/--no-progress", help="Progress bar (default: on a terminal)."
        ),
        open_boundary: bool = typer.Option(
            False, "--open-boundary", help="Intruders may enter through the world's mouth line at any time."
        ),
        occlusion: bool = typer.Option(
            True, "--occlusion/--no-occlusion",
            help="Land blocks detection (line of sight, the default); "
            "--no-occlusion: the paper's plain disks.",
        ),
    ) -> None:
        """Prove where no undetected intruder can be, from logged robot positions.

        At each sample time the robots with a row then see the part of a disk of radius
        --range that land does not hide (the whole disk with --no-occlusion); an
        intruder moves at most --intruder-speed inside the world. Writes summary.json,
        secure_zone.geojson (the guaranteed inner approximation at the last time),
        secure_zone.png and run.json/run.npz (for 'securezone escape' and 'audit').
        """
        s = observe_tracks(
            tracks,
            range_m=range_m,
            intruder_speed=intruder_speed,
            out=out,
            world_spec=world,
            bbox=bbox,
            cell=cell,
            position_error=position_error,
            at=at,
            progress=progress,
            open_boundary=open_boundary,
            occlusion=occlusion,
        )
        typer.echo(
            f"secure zone at t={s['times'][-1]:g} s: {s['secure_area'][-1] / 1e6:.6g} km² guaranteed, "
            f"{s['secure_area_outer'][-1] / 1e6:.6g} km² at most, of {s['world_area'] / 1e6:.6g} km² "
            f"({s['steps']} samples, {s['elapsed_s']:.1f} s) -> {out}"
        )
