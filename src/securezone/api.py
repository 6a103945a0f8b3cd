"""The Python API in three lines: load tracks, run the observer, save a GeoPackage.

>>> from securezone.api import read_logs, observe            # doctest: +SKIP
>>> run = observe(read_logs(["alpha.gpx", "bravo.nmea"]), range_m=600, intruder_speed=0.5,
...               bbox=(-4.60, 48.30, -4.50, 48.36))          # doctest: +SKIP
>>> run.save_gpkg("secure_zone.gpkg")                        # doctest: +SKIP

``observe`` is the computation of ``securezone observe`` (eq. 2 over the merged fixes,
:mod:`securezone.io.samples`); the ``save_*`` methods write the same files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely

from .errors import InputError
from .io import Tracks
from .io.logs import ReadOptions, read_logs

__all__ = ["read_logs", "ReadOptions", "observe", "ObserveRun"]


@dataclass
class ObserveRun:
    """The observer's result over logged tracks (metric frame of ``world``)."""

    world: object
    raster: object
    tracks: Tracks
    samples: object
    result: object  # pipeline.PassResult, possible sets stored
    range_m: float
    frame_index: np.ndarray  # samples whose outer approximation was kept

    @property
    def times_s(self) -> np.ndarray:
        return self.samples.times

    @property
    def secure_area_km2(self) -> np.ndarray:
        """Guaranteed secure area at each sample time."""
        return self.result.secure_area / 1e6

    def frames(self):
        from .io.exports import frames_from_pass

        return frames_from_pass(self.result, self.raster, self.frame_index, self.tracks.epoch0)

    def _crs(self) -> str | None:
        crs = self.world.frame.crs
        return crs.to_wkt() if crs is not None else None

    def save_gpkg(self, path: str | Path) -> None:
        """``secure_zone.gpkg`` (:func:`securezone.io.gis.write_gpkg`)."""
        from .io.gis import write_gpkg

        s = self.samples
        write_gpkg(path, grid=self.raster.grid, world=self.world, frames=self.frames(), crs_wkt=self._crs(),
                   fix_t=s.t, fix_robot=s.robot, fix_x=s.x, fix_y=s.y, detection_range_m=self.range_m)

    def save_geotiff(self, path: str | Path) -> None:
        """``secure_zone.tif`` (:func:`securezone.io.gis.write_geotiff`)."""
        from .io.gis import write_geotiff

        f = self.frames()
        outer = f.outer[-1] if f.outer[-1] is not None else f.inner[-1]
        write_geotiff(path, grid=self.raster.grid, world_raster=self.raster, inner=f.inner[-1], outer=outer,
                      first_secure_s=f.first_secure_s, crs_wkt=self._crs(), epoch0=self.tracks.epoch0)


def observe(tracks: Tracks, *, range_m: float, intruder_speed: float, world: str | None = None,
            bbox: tuple[float, float, float, float] | None = None, cell: float | None = None,
            position_error: float = 0.0, sample_period: float | None = None,
            occlusion: bool = True) -> ObserveRun:
    """Run the guaranteed observer (eq. 2) on ``tracks``.

    Parameters
    ----------
    tracks
        From :func:`read_logs`.
    range_m, intruder_speed
        Detection range ``d`` (m) and intruder speed bound ``vbar`` (m/s).
    world, bbox
        A world (GeoJSON path or built-in name) or a box in the tracks' coordinates.
    cell
        Cell size (m); default ``max(d / 5, sqrt(area / 4e6))``.
    position_error
        Bound on each fix's position error (m).
    sample_period
        ``None``: every fix at its own time; else the safe-side merge of
        :func:`securezone.io.samples.merge_samples`.
    occlusion
        Land (and the world's boundary) blocks detection, as in ``securezone observe``;
        ``False``: the paper's plain disks.
    """
    from .io.samples import merge_samples
    from .observer import ObserverSettings
    from .observer.pipeline import run_pass
    from .observer.visibility import occlusion_of
    from .world.grid import Grid, rasterize
    from .world.sea import World, load_world

    if (world is None) == (bbox is None):
        raise InputError("give either world or bbox")
    if world is not None:
        w = load_world(world)
    elif tracks.geographic:
        w = World.from_lonlat(shapely.box(*bbox), name="bbox")
    else:
        w = World.from_bbox(*bbox)
    if tracks.geographic != w.frame.geographic:
        raise InputError("the tracks and the world are not in the same frame (lon/lat or metres)")
    mx, my = w.frame.to_metric(tracks.x, tracks.y)
    s = merge_samples(tracks.t, tracks.robot, mx, my, intruder_speed=intruder_speed,
                      detection_range=range_m, sample_period=sample_period)
    if cell is None:
        cell = float(f"{max(range_m / 5.0, math.sqrt(w.area / 4e6)):.2g}")
    grid = Grid.covering(w.bounds, cell)
    wr = rasterize(grid, w.geometry)
    settings = ObserverSettings(range=range_m, intruder_speed=intruder_speed,
                                position_error=position_error + s.range_loss_m,
                                scale_min=w.frame.scale_min, scale_max=w.frame.scale_max,
                                occlusion=occlusion_of(w, range_m, grid.h, occlusion))
    from .io.exports import frame_indices

    idx = frame_indices(len(s.times), grid.ny * grid.nx)
    res = run_pass(wr, settings, s.times, s.positions, store_possible=True, keep=idx.tolist())
    return ObserveRun(world=w, raster=wr, tracks=tracks, samples=s, result=res, range_m=range_m,
                      frame_index=idx)

