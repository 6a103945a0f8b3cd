"""``securezone observe``: the guaranteed secure zone from logged robot tracks (eq. 2)."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import typer

from ..errors import InputError
from ..io.sampling import sample_index
from ._args import parse_bbox, parse_floats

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
    tracks_path: Path | list[Path],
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
    log_format: str = "auto",
    columns: str | None = None,
    topic: list[str] | None = None,
    origin: str | None = None,
    sample_period: float | None = None,
    crs: str | None = None,
    gis: bool = True,
    occlusion: bool = True,
) -> dict:
    """Run the guaranteed observer on logged tracks and write the outputs into ``out``.

    ``tracks_path`` is one log or several (one fleet); ``log_format``, ``columns``,
    ``topic`` and ``origin`` say how to read them (:mod:`securezone.io.logs`);
    ``sample_period`` merges irregular fixes onto regular sample times on the safe
    side (:mod:`securezone.io.samples`); ``crs`` names the CRS of metric tracks for the
    GIS layers; ``gis`` writes the GeoPackage, GeoTIFF, KML and report.

    Returns the summary written to ``out/summary.json``.
    """
    import shapely

    from ..io import check_output_folder, write_json, write_secure_zone
    from ..io.logs import ReadOptions, parse_columns, read_logs
    from ..io.samples import merge_samples
    from ..observer import ObserverSettings
    from ..observer.pipeline import run_pass
    from ..observer.visibility import occlusion_of
    from ..proof.run import Run
    from ..world.grid import Grid, mask_to_geometry, rasterize
    from ..world.sea import World, load_world

    t_start = time.perf_counter()
    if not (math.isfinite(range_m) and range_m > 0):
        raise InputError(f"--range must be a positive number of metres, got {range_m!r}")
    if not (math.isfinite(intruder_speed) and intruder_speed >= 0):
        raise InputError(f"--intruder-speed must be >= 0 m/s, got {intruder_speed!r}")
    if not (math.isfinite(position_error) and 0 <= position_error):
        raise InputError(f"--position-error must be >= 0 m, got {position_error!r}")
    if world_spec and bbox:
        raise InputError("give either --world or --bbox, not both")
    check_output_folder(out)
    paths = [Path(p) for p in (tracks_path if isinstance(tracks_path, list | tuple) else [tracks_path])]
    opts = ReadOptions(
        columns=parse_columns(columns),
        topic=tuple(topic) if topic else None,
        origin=parse_floats(origin, 2, "--origin", "LAT,LON") if origin else None,
    )
    tracks = read_logs(paths, log_format, opts)
    tracks_path = Path(tracks.path)
    crs_wkt = None
    if crs:
        from pyproj import CRS
        from pyproj.exceptions import CRSError

        try:
            crs_wkt = CRS.from_user_input(crs).to_wkt()
        except CRSError:
            raise InputError(f"--crs {crs!r} is not a CRS pyproj knows (e.g. EPSG:32630)") from None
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
            if not (-180 <= x0 < x1 <= 180 and -90 <= y0 < y1 <= 90):
                raise InputError(
                    f"--bbox {bbox} is not a lon/lat box but the tracks are in lon/lat: give "
                    "LONMIN,LATMIN,LONMAX,LATMAX in degrees (or tracks in metres)",
                    str(tracks_path),
                )
            world = World.from_lonlat(shapely.box(x0, y0, x1, y1), name="bbox")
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
    merged = merge_samples(tracks.t, tracks.robot, mx, my, intruder_speed=intruder_speed,
                           detection_range=range_m, sample_period=sample_period)
    times = merged.times
    # a delayed fix sees a disk shrunk by vbar x delay: the observer's position error
    effective_error = position_error + merged.range_loss_m
    # --- --at times must be sample times
    at = at or []
    at_idx: dict[str, int] = {}
    for a in at:
        at_idx[a] = sample_index(times, a, tracks.path)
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
        position_error=effective_error,
        scale_min=frame.scale_min,
        scale_max=frame.scale_max,
        open_boundary=world.mouth if open_boundary else None,
        open_boundary_margin=world.margin_m,
        # land blocks detection (issue 17); None for a convex world or --no-occlusion
        occlusion=occlusion_of(world, range_m, grid.h, occlusion),
    )
    positions = merged.positions
    if frame.geographic:
        crs_wkt = frame.crs.to_wkt()
    from ..io.exports import frame_indices

    frames_idx = frame_indices(len(times), grid.ny * grid.nx) if gis else np.array([], int)
    cb, close = _progress(len(times), "observe", progress)
    small = grid.ny * grid.nx * len(times) <= 4e9  # packed possible sets under ~500 MB
    try:
        res = run_pass(
            wr,
            settings,
            times,
            positions,
            keep=sorted(set(at_idx.values()) | set(int(k) for k in frames_idx)),
            store_possible=small,
            progress=cb,
        )
    finally:
        close()
    # --- outputs (inputs are all checked by now)
    out.mkdir(parents=True, exist_ok=True)

    def _cells(mask):
        return mask_to_geometry(grid, mask)

    props = {
        "time": float(times[-1]),
        "approximation": "inner (guaranteed)",
        "cell_m": grid.h,
        "range_m": range_m,
        "intruder_speed_mps": intruder_speed,
    }
    # S is part of O: the secure cells, clipped to the sea (World.export)
    write_secure_zone(out / "secure_zone.geojson", world, [(_cells(res.inner), props)])
    for a, k in at_idx.items():
        write_secure_zone(
            out / f"secure_zone_t{a}.geojson",
            world,
            [(_cells(res.kept[k][0]), {**props, "time": float(times[k])})],
        )
    Run(world=world,
        grid=grid,
        detection_range=range_m,
        intruder_speed=intruder_speed,
        position_error=effective_error,
        times=times,
        pos_t=merged.t,
        pos_x=merged.x,
        pos_y=merged.y,
        pos_robot=merged.robot,
        possible=res.possible,
    ).save(out, extra={"source": str(tracks_path), "command": "observe",
                       "open_boundary": bool(open_boundary),
                       "sample_period_s": sample_period, "time_origin_posix_s": tracks.epoch0,
                       "occlusion": settings.occlusion is not None})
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
    from ..io.exports import frames_from_pass, summary_common, write_zone_outputs

    summary = summary_common(
        times=times, secure_area_m2=res.secure_area, secure_area_outer_m2=res.secure_area_outer,
        world_area_m2=wr.area, cell_m=grid.h, grid_shape=grid.shape, range_m=range_m,
        intruder_speed_mps=intruder_speed, position_error_m=position_error, open_boundary=open_boundary,
        epoch0=tracks.epoch0,
    )
    summary.update({
        "command": "observe",
        "source": [str(p) for p in paths],
        "robots": int(len(np.unique(tracks.robot))),
        "fixes": int(len(tracks.t)),
        "sample_period_s": sample_period,
        "fix_delay_max_s": float(merged.delay_max_s),
        "range_loss_m": float(merged.range_loss_m),
        "crs": "local LAEA of the world (see secure_zone.gpkg)" if frame.geographic else crs,
        "occlusion": settings.occlusion is not None,
    })
    if gis:
        frames = frames_from_pass(res, wr, frames_idx, tracks.epoch0)
        params = {k: summary[k] for k in ("range_m", "intruder_speed_mps", "position_error_m", "cell_m",
                                          "open_boundary", "robots", "fixes", "sample_period_s",
                                          "range_loss_m", "time_origin_posix_s", "source")}
        summary["gis_outputs"] = write_zone_outputs(
            out, world=world, world_raster=wr, frames=frames, fix_t=merged.t, fix_robot=merged.robot,
            fix_x=merged.x, fix_y=merged.y, detection_range_m=range_m, summary=summary, params=params,
            title=f"securezone observe: {tracks_path.name}", positions_at=lambda k: positions[k],
            crs_wkt=crs_wkt,
        )
    summary["observer_s"] = float(res.elapsed_s)
    summary["elapsed_s"] = float(time.perf_counter() - t_start)
    write_json(out / "summary.json", summary)
    return summary


def register(app: typer.Typer) -> None:
    @app.command("observe")
    def observe(
        tracks: list[Path] = typer.Argument(
            ...,
            help="Logs, one fleet: CSV (t,robot,x,y / t,robot,lon,lat, ISO-8601 or seconds, or any "
            "header with --columns), GPX, NMEA, AIS, ROS bags, MAVLink .tlog, MOOS .alog.",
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
            None,
            "--at",
            help="Also write secure_zone_t<T>.geojson at sample time T (repeatable; seconds since the "
            "first fix for logs with absolute times, see time_origin_posix_s in summary.json).",
        ),
        progress: bool | None = typer.Option(
            None, "--progress/--no-progress", help="Progress bar (default: on a terminal)."
        ),
        open_boundary: bool = typer.Option(
            False, "--open-boundary", help="Intruders may enter through the world's mouth line at any time."
        ),
        log_format: str = typer.Option(
            "auto", "--format", help="auto|csv|gpx|nmea|ais|rosbag|mavlink|alog (auto: suffix, then content)."
        ),
        columns: str | None = typer.Option(
            None, "--columns", help="CSV columns, e.g. time=BaseDateTime,robot=MMSI,lon=LON,lat=LAT."
        ),
        topic: list[str] | None = typer.Option(
            None, "--topic", help="ROS bag topic (NavSatFix or Odometry) to read (repeatable; default all)."
        ),
        origin: str | None = typer.Option(
            None, "--origin", help="LAT,LON of a MOOS alog's local X/Y grid (LatOrigin, LongOrigin)."
        ),
        sample_period: float | None = typer.Option(
            None,
            "--sample-period",
            help="Observer sample period (s); each fix is used at the next sample with its disk "
            "shrunk by intruder speed x delay. Default: every fix at its own time.",
        ),
        crs: str | None = typer.Option(
            None, "--crs", help="CRS of metric (x,y) tracks for the GIS layers, e.g. EPSG:32630."
        ),
        gis: bool = typer.Option(
            True, "--gis/--no-gis", help="Write secure_zone.gpkg, secure_zone.tif, .kml and report.html."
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
        secure_zone.png, secure_zone.gpkg/.tif/.kml, report.html and run.json/run.npz
        (for 'securezone escape' and 'audit').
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
            log_format=log_format,
            columns=columns,
            topic=topic,
            origin=origin,
            sample_period=sample_period,
            crs=crs,
            gis=gis,
            occlusion=occlusion,
        )
        typer.echo(
            f"secure zone at t={s['times_s'][-1]:g} s: {s['secure_area_km2'][-1]:.6g} km² guaranteed, "
            f"{s['secure_area_outer_km2'][-1]:.6g} km² at most, of {s['world_area_km2']:.6g} km² "
            f"({s['samples']} samples, {s['elapsed_s']:.1f} s) -> {out}"
        )
