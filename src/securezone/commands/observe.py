"""``securezone observe``: the guaranteed secure zone from logged robot tracks (eq. 2).

The computation is :func:`securezone.mission.observe.observe`; this module parses the
options, reads the logs and writes the outputs (:func:`~securezone.mission.observe.write_observation`).
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from ..io import check_output_folder
from ..io.logs import ReadOptions, parse_columns, read_logs
from ..mission.observe import check_crs, observe, write_observation
from ..units import format_area
from ._args import parse_bbox, parse_floats

__all__ = ["register", "observe_tracks"]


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
    """``securezone observe`` as a function: read the logs, observe, write ``out``.

    ``tracks_path`` is one log or several (one fleet); ``log_format``, ``columns``,
    ``topic`` and ``origin`` say how to read them (:mod:`securezone.io.logs`); the rest
    is :func:`securezone.mission.observe.observe`. Returns ``out/summary.json``'s dict.
    """
    t_start = time.perf_counter()
    check_output_folder(out)
    check_crs(crs)
    paths = [Path(p) for p in (tracks_path if isinstance(tracks_path, list | tuple) else [tracks_path])]
    opts = ReadOptions(
        columns=parse_columns(columns),
        topic=tuple(topic) if topic else None,
        origin=parse_floats(origin, 2, "--origin", "LAT,LON") if origin else None,
    )
    tracks = read_logs(paths, log_format, opts)
    obs = observe(tracks, range_m=range_m, intruder_speed=intruder_speed, world=world_spec,
                  bbox=parse_bbox(bbox) if bbox else None, cell=cell,
                  position_error=position_error, sample_period=sample_period,
                  open_boundary=open_boundary, occlusion=occlusion, at=at or [], frames=gis,
                  progress=progress)
    return write_observation(obs, out, png=png, gis=gis, crs=crs, sources=paths,
                             sample_period=sample_period, started=t_start)


def register(app: typer.Typer) -> None:
    """Add ``securezone observe`` (long: typer reads the options from the signature)."""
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

        Long because typer reads the options from the signature: the option list
        is the length.
        """
        s = observe_tracks(
            tracks, range_m=range_m, intruder_speed=intruder_speed, out=out, world_spec=world,
            bbox=bbox, cell=cell, position_error=position_error, at=at, progress=progress,
            open_boundary=open_boundary, log_format=log_format, columns=columns, topic=topic,
            origin=origin, sample_period=sample_period, crs=crs, gis=gis, occlusion=occlusion)
        typer.echo(
            f"secure zone at t={s['times_s'][-1]:g} s: {format_area(s['secure_area_km2'][-1] * 1e6)} "
            f"guaranteed, {format_area(s['secure_area_outer_km2'][-1] * 1e6)} at most, of "
            f"{format_area(s['world_area_km2'] * 1e6)} "
            f"({s['samples']} samples, {s['elapsed_s']:.1f} s) -> {out}"
        )
