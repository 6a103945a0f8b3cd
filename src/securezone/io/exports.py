"""The GIS layers and the report of a run, shared by ``securezone observe`` and ``run``.

One call writes ``secure_zone.gpkg``, ``secure_zone.tif``, ``secure_zone.kml`` (lon/lat
runs) and ``report.html`` (see :mod:`securezone.io.gis` and :mod:`securezone.io.report`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from .gis import Frames, first_secure_times, frame_indices

__all__ = ["frames_from_pass", "write_zone_outputs", "frame_indices", "summary_common"]


def frames_from_pass(res, world_raster, index: Sequence[int], epoch0: float | None) -> Frames:
    """Frames at ``index`` from a :class:`securezone.observer.pipeline.PassResult`.

    The inner masks come from ``res.kept`` or, failing that, from the stored possible
    sets (``inner = O's cells minus X``); the outer masks from ``res.kept`` (``None``
    where a frame was not kept). The first-secure time of each cell reads every
    sample's possible set when they were stored, else only the written frames (later
    then, never earlier: on the safe side).
    """
    from ..observer.pipeline import unpack

    nx = world_raster.grid.nx
    sea = np.asarray(world_raster.outer, bool)

    def inner_at(k: int) -> np.ndarray:
        if k in res.kept:
            return res.kept[k][0]
        return sea & ~unpack(res.possible[k], nx)

    index = np.asarray(sorted(set(int(k) for k in index)), int)
    inner = [inner_at(int(k)) for k in index]
    outer = [res.kept[int(k)][1] if int(k) in res.kept else None for k in index]
    if res.possible is not None:
        first = first_secure_times(res.times, (sea & ~unpack(p, nx) for p in res.possible))
    else:
        first = first_secure_times(res.times[index], inner)
    return Frames(times=np.asarray(res.times, float), index=index, inner=inner, outer=outer,
                  first_secure_s=first, epoch0=epoch0)


def write_zone_outputs(out: Path, *, world, world_raster, frames: Frames, fix_t, fix_robot, fix_x, fix_y,
                       detection_range_m: float, summary: dict, params: dict, title: str,
                       positions_at: Callable[[int], np.ndarray], crs_wkt: str | None) -> list[str]:
    """Write the GeoPackage, GeoTIFF, KML (lon/lat runs) and report; return the file names."""
    import time

    from .gis import write_geotiff, write_gpkg, write_kml
    from .report import write_report

    t0 = time.perf_counter()

    grid = world_raster.grid
    names = ["secure_zone.gpkg", "secure_zone.tif", "report.html"]
    write_gpkg(out / "secure_zone.gpkg", grid=grid, world=world, frames=frames, crs_wkt=crs_wkt,
               fix_t=fix_t, fix_robot=fix_robot, fix_x=fix_x, fix_y=fix_y,
               detection_range_m=detection_range_m)
    last_outer = frames.outer[-1] if frames.outer[-1] is not None else frames.inner[-1]
    write_geotiff(out / "secure_zone.tif", grid=grid, world_raster=world_raster, inner=frames.inner[-1],
                  outer=last_outer, first_secure_s=frames.first_secure_s, crs_wkt=crs_wkt,
                  epoch0=frames.epoch0)
    if world.frame.geographic:
        write_kml(out / "secure_zone.kml", grid=grid, world=world, frames=frames, max_segment_m=grid.h)
        names.append("secure_zone.kml")
    write_report(out / "report.html", grid=grid, world_raster=world_raster, frames=frames,
                 positions_at=positions_at, summary=summary, params=params, title=title)
    summary["gis_outputs_s"] = time.perf_counter() - t0
    return names


def summary_common(*, times, secure_area_m2, secure_area_outer_m2, world_area_m2: float, cell_m: float,
                   grid_shape, range_m: float, intruder_speed_mps: float, position_error_m: float,
                   open_boundary: bool, epoch0: float | None) -> dict:
    """The keys that ``summary.json`` of ``run`` and ``observe`` share (units in the names)."""
    area = np.asarray(secure_area_m2, float)
    outer = np.asarray(secure_area_outer_m2, float)
    return {
        "world_area_km2": float(world_area_m2) / 1e6,
        "range_m": float(range_m),
        "intruder_speed_mps": float(intruder_speed_mps),
        "position_error_m": float(position_error_m),
        "cell_m": float(cell_m),
        "open_boundary": bool(open_boundary),
        "time_origin_posix_s": None if epoch0 is None else float(epoch0),
        "times_s": [float(t) for t in times],
        "secure_area_km2": [float(a) / 1e6 for a in area],
        "secure_area_outer_km2": [float(a) / 1e6 for a in outer],
        "secured_fraction_final": float(area[-1] / world_area_m2) if world_area_m2 > 0 else 0.0,
        "secured_fraction_outer_final": float(outer[-1] / world_area_m2) if world_area_m2 > 0 else 0.0,
        "samples": int(len(area)),
        "grid": [int(grid_shape[0]), int(grid_shape[1])],
    }
