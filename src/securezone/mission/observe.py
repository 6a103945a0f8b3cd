"""The observe use case: the guaranteed secure zone from logged robot tracks (eq. 2).

:func:`observe` turns tracks (:mod:`securezone.io.logs`) into an :class:`Observation`:
the world in the tracks' frame, the raster, the safe-side samples
(:mod:`securezone.io.samples`) and one observer pass with the possible sets stored.
:func:`write_observation` writes what ``securezone observe`` writes; the Python API
(:mod:`securezone.api`) and the command share both.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely

from ..errors import InputError
from ..io import Tracks, clear_run_outputs, write_json, write_secure_zone
from ..io.exports import frame_indices, frames_from_pass, summary_common, write_zone_outputs
from ..io.samples import merge_samples
from ..io.sampling import sample_index
from ..observer import ObserverSettings
from ..observer.pipeline import PassResult, run_pass
from ..observer.visibility import world_settings
from ..progress import Progress
from ..proof.run import Run
from ..world.grid import Grid, WorldRaster, default_cell, mask_to_geometry, rasterize
from ..world.sea import World, load_world

__all__ = ["Observation", "check_crs", "observe", "world_for_tracks", "write_observation"]

#: possible sets are stored up to this many cell-samples: 5 GB packed, held compressed
#: plane by plane (``observer/planes.py``: 11-47x on the Biscay missions, so about
#: 100-450 MB; a sample's plane is at most its packed size)
STORE_POSSIBLE_MAX_CELL_SAMPLES = 4e10
def world_for_tracks(tracks: Tracks, world: str | World | None = None,
                     bbox: Sequence[float] | None = None) -> World:
    """The world of an observation, in the tracks' frame (lon/lat or metric).

    ``world`` is a :class:`World`, a GeoJSON path or a built-in name; ``bbox`` a box in
    the tracks' coordinates (degrees for lon/lat tracks). Exactly one of them.
    """
    if world is not None and bbox is not None:
        raise InputError("give either --world or --bbox, not both")
    if world is not None:
        w = world if isinstance(world, World) else load_world(world)
        if tracks.geographic != w.frame.geographic:
            raise InputError(
                f"the tracks are in {'lon/lat' if tracks.geographic else 'metres'} but the world "
                f"{w.name} is in {'lon/lat' if w.frame.geographic else 'metres'}: use the same frame",
                str(tracks.path))
        return w
    if bbox is None:
        raise InputError("give the world: --world FILE.geojson (or a built-in name such as biscay) "
                         "or --bbox")
    x0, y0, x1, y1 = (float(v) for v in bbox)
    if not tracks.geographic:
        return World.from_bbox(x0, y0, x1, y1)
    if not (-180 <= x0 < x1 <= 180 and -90 <= y0 < y1 <= 90):
        raise InputError(
            f"--bbox {','.join(f'{v:g}' for v in bbox)} is not a lon/lat box but the tracks are in "
            "lon/lat: give LONMIN,LATMIN,LONMAX,LATMAX in degrees (or tracks in metres)",
            str(tracks.path))
    return World.from_lonlat(shapely.box(x0, y0, x1, y1), name="bbox")


@dataclass
class Observation:
    """The observer's result over logged tracks (metric frame of ``world``).

    Attributes
    ----------
    world, raster
        O and its raster.
    tracks, samples
        The tracks as read and the safe-side samples the observer was given.
    settings
        The observer's settings (range, speed, position error incl. the samples' delay).
    result
        The forward pass (possible sets stored when they fit).
    frame_index
        Samples whose outer approximation was kept (the GIS layers' frames).
    at_index
        The ``at`` times asked for, and their sample indices.
    """

    world: World
    raster: WorldRaster
    tracks: Tracks
    samples: object
    settings: ObserverSettings
    result: PassResult
    position_error_m: float
    open_boundary: bool
    frame_index: np.ndarray
    at_index: dict[str, int] = field(default_factory=dict)
    metric_xy: tuple[np.ndarray, np.ndarray] = field(repr=False, default=None)

    @property
    def range_m(self) -> float:
        return float(self.settings.detection_range)

    @property
    def intruder_speed_mps(self) -> float:
        return float(self.settings.intruder_speed)

    @property
    def times_s(self) -> np.ndarray:
        return self.samples.times

    @property
    def secure_area_km2(self) -> np.ndarray:
        """Guaranteed secure area at each sample time."""
        return self.result.secure_area / 1e6

    def frames(self):
        """The GIS layers' frames (:func:`securezone.io.exports.frames_from_pass`)."""
        return frames_from_pass(self.result, self.raster, self.frame_index, self.tracks.epoch0)

    def crs_wkt(self) -> str | None:
        crs = self.world.frame.crs
        return crs.to_wkt() if crs is not None else None

    def run(self, **meta) -> Run:
        """The :class:`~securezone.proof.run.Run` that ``escape`` and ``audit`` read."""
        s = self.samples
        return Run(world=self.world, grid=self.raster.grid, detection_range=self.range_m,
                   intruder_speed=self.intruder_speed_mps,
                   position_error=float(self.settings.position_error), times=s.times,
                   pos_t=s.t, pos_x=s.x, pos_y=s.y, pos_robot=s.robot,
                   possible=self.result.possible,
                   meta={"command": "observe", "open_boundary": bool(self.open_boundary),
                         "time_origin_posix_s": self.tracks.epoch0,
                         "occlusion": self.settings.occlusion is not None, **meta})

    def save_gpkg(self, path: str | Path) -> None:
        """``secure_zone.gpkg`` (:func:`securezone.io.gis.write_gpkg`)."""
        from ..io.gis import write_gpkg

        s = self.samples
        write_gpkg(path, grid=self.raster.grid, world=self.world, frames=self.frames(),
                   crs_wkt=self.crs_wkt(), fix_t=s.t, fix_robot=s.robot, fix_x=s.x, fix_y=s.y,
                   detection_range_m=self.range_m)

    def save_geotiff(self, path: str | Path) -> None:
        """``secure_zone.tif`` (:func:`securezone.io.gis.write_geotiff`)."""
        from ..io.gis import write_geotiff

        f = self.frames()
        outer = f.outer[-1] if f.outer[-1] is not None else f.inner[-1]
        write_geotiff(path, grid=self.raster.grid, world_raster=self.raster, inner=f.inner[-1],
                      outer=outer, first_secure_s=f.first_secure_s, crs_wkt=self.crs_wkt(),
                      epoch0=self.tracks.epoch0)


def observe(tracks: Tracks, *, range_m: float, intruder_speed: float,
            world: str | World | None = None, bbox: Sequence[float] | None = None,
            cell: float | None = None, position_error: float = 0.0,
            sample_period: float | None = None, open_boundary: bool = False,
            occlusion: bool = True, at: Sequence[str | float] = (), frames: bool = True,
            progress: bool | Callable | None = None) -> Observation:
    """Run the guaranteed observer (eq. 2) on ``tracks``.

    Parameters
    ----------
    tracks
        From :func:`securezone.io.logs.read_logs`.
    range_m, intruder_speed
        Detection range ``d`` (m) and intruder speed bound ``vbar`` (m/s).
    world, bbox
        The world (:class:`World`, GeoJSON path or built-in name) or a box in the tracks'
        coordinates (:func:`world_for_tracks`).
    cell
        Cell side (m); default :func:`securezone.world.grid.default_cell`.
    position_error
        Bound on each fix's position error (m).
    sample_period
        ``None``: every fix at its own time; else the safe-side merge of
        :func:`securezone.io.samples.merge_samples` (a delayed fix's disk shrinks by
        ``vbar`` times the delay: added to the position error).
    open_boundary
        Intruders may enter through the world's mouth line at every step.
    occlusion
        Land blocks detection (line of sight); ``False``: the paper's plain disks.
    at
        Sample times whose inner and outer masks are kept (``result.kept``,
        :attr:`Observation.at_index`): each must be a sample time
        (:func:`securezone.io.sampling.sample_index`), checked before the pass runs.
    frames
        Keep the GIS layers' frames too (:func:`securezone.io.exports.frame_indices`).
    progress
        A :class:`~securezone.progress.Progress` report (``None``: a bar on a terminal, a
        line every few seconds otherwise; ``False``: none), or a callable
        ``progress(k, t, secured_fraction)`` called after each sample.

    Long because each input is checked, with its own one-line error, before the pass runs.
    """
    if not (math.isfinite(range_m) and range_m > 0):
        raise InputError(f"--range must be a positive number of metres, got {range_m!r}")
    if not (math.isfinite(intruder_speed) and intruder_speed >= 0):
        raise InputError(f"--intruder-speed must be >= 0 m/s, got {intruder_speed!r}")
    if not (math.isfinite(position_error) and 0 <= position_error):
        raise InputError(f"--position-error must be >= 0 m, got {position_error!r}")
    w = world_for_tracks(tracks, world, bbox)
    if open_boundary and w.mouth is None:
        raise InputError("--open-boundary needs a world with a mouth line (a LineString feature "
                         "with property mouth: true, as in the built-in biscay)")
    mx, my = (np.asarray(v, float) for v in w.frame.to_metric(tracks.x, tracks.y))
    wx0, wy0, wx1, wy1 = w.bounds
    slack = 1e-6 * max(wx1 - wx0, wy1 - wy0, 1.0)
    bad = (mx < wx0 - slack) | (mx > wx1 + slack) | (my < wy0 - slack) | (my > wy1 + slack)
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(
            f"robot {tracks.robot[k]} at ({tracks.x[k]:g}, {tracks.y[k]:g}) is outside the world's "
            "bounding box: check the columns' order and units, or the world",
            tracks.path, int(tracks.lines[k]) if tracks.lines is not None else None)
    s = merge_samples(tracks.t, tracks.robot, mx, my, intruder_speed=intruder_speed,
                      detection_range=range_m, sample_period=sample_period)
    grid = Grid.covering(w.bounds, default_cell(range_m, w.area) if cell is None else float(cell))
    wr = rasterize(grid, w.geometry)
    # a delayed fix sees a disk shrunk by vbar x delay: the samples' range loss
    settings = world_settings(w, grid.h, detection_range=range_m, intruder_speed=intruder_speed,
                              position_error=position_error + s.range_loss_m,
                              open_boundary=open_boundary, occlusion=occlusion)
    idx = frame_indices(len(s.times), grid.ny * grid.nx) if frames else np.array([], int)
    at_index = {str(a): sample_index(s.times, a, tracks.path) for a in at}
    store = grid.ny * grid.nx * len(s.times) <= STORE_POSSIBLE_MAX_CELL_SAMPLES
    bar = None
    if not callable(progress):
        bar = Progress(len(s.times), "observe", progress)
        progress = bar.callback(lambda k, t, f: f"t={t:g} s, secured {100 * f:.1f}%")
    try:
        res = run_pass(wr, settings, s.times, s.positions,
                       keep=sorted(set(at_index.values()) | set(int(k) for k in idx)),
                       store_possible=store, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    return Observation(world=w, raster=wr, tracks=tracks, samples=s, settings=settings,
                       result=res, position_error_m=float(position_error),
                       open_boundary=bool(open_boundary), frame_index=idx, at_index=at_index,
                       metric_xy=(mx, my))


def write_observation(obs: Observation, out: Path, *, png: bool = True, gis: bool = True,
                      crs: str | None = None,
                      sources: Sequence[str | Path] = (), sample_period: float | None = None,
                      started: float | None = None) -> dict:
    """Write what ``securezone observe`` writes into ``out``; return ``summary.json``'s dict."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    clear_run_outputs(out)  # never mix two runs' files
    w, wr, res, s, tracks = obs.world, obs.raster, obs.result, obs.samples, obs.tracks
    grid, times = wr.grid, s.times
    props = {"time": float(times[-1]), "approximation": "inner (guaranteed)", "cell_m": grid.h,
             "range_m": obs.range_m, "intruder_speed_mps": obs.intruder_speed_mps}
    # S is part of O: the secure cells, clipped to the sea (World.export)
    write_secure_zone(out / "secure_zone.geojson", w, [(mask_to_geometry(grid, res.inner), props)])
    for a, k in obs.at_index.items():
        zone = mask_to_geometry(grid, res.kept[k][0])
        write_secure_zone(out / f"secure_zone_t{a}.geojson", w,
                          [(zone, {**props, "time": float(times[k])})])
    obs.run(source=str(tracks.path), sample_period_s=sample_period).save(out)
    if png:
        from ..viz.maps import save_secure_zone_png

        mx, my = obs.metric_xy
        tr = [np.column_stack([mx[tracks.robot == r], my[tracks.robot == r]])[
              np.argsort(tracks.t[tracks.robot == r])] for r in np.unique(tracks.robot)]
        save_secure_zone_png(
            out / "secure_zone.png", wr, res.inner, res.outer, tracks=tr,
            last_positions=s.positions[-1],
            title=f"secure zone at t = {times[-1]:g} s: {res.secure_area[-1] / 1e6:.4g} km² "
                  f"(outer {res.secure_area_outer[-1] / 1e6:.4g} km²)")
    summary = summary_common(
        times=times, secure_area_m2=res.secure_area, secure_area_outer_m2=res.secure_area_outer,
        world_area_m2=wr.area, cell_m=grid.h, grid_shape=grid.shape, range_m=obs.range_m,
        intruder_speed_mps=obs.intruder_speed_mps, position_error_m=obs.position_error_m,
        open_boundary=obs.open_boundary, epoch0=tracks.epoch0)
    summary.update({
        "command": "observe",
        "source": [str(p) for p in sources],
        "robots": int(len(np.unique(tracks.robot))),
        "fixes": int(len(tracks.t)),
        "sample_period_s": sample_period,
        "fix_delay_max_s": float(s.delay_max_s),
        "range_loss_m": float(s.range_loss_m),
        "crs": "local LAEA of the world (see secure_zone.gpkg)" if w.frame.geographic else crs,
        "occlusion": obs.settings.occlusion is not None,
    })
    if gis:
        crs_wkt = obs.crs_wkt() if w.frame.geographic else check_crs(crs)
        params = {k: summary[k] for k in ("range_m", "intruder_speed_mps", "position_error_m",
                                          "cell_m", "open_boundary", "robots", "fixes",
                                          "sample_period_s", "range_loss_m",
                                          "time_origin_posix_s", "source")}
        summary["gis_outputs"] = write_zone_outputs(
            out, world=w, world_raster=wr, frames=obs.frames(), fix_t=s.t, fix_robot=s.robot,
            fix_x=s.x, fix_y=s.y, detection_range_m=obs.range_m, summary=summary, params=params,
            title=f"securezone observe: {Path(tracks.path).name}",
            positions_at=lambda k: s.positions[k], crs_wkt=crs_wkt)
    summary["observer_s"] = float(res.elapsed_s)
    summary["elapsed_s"] = float(time.perf_counter() - (started if started is not None else
                                                         time.perf_counter()))
    write_json(out / "summary.json", summary)
    return summary


def check_crs(crs: str | None) -> str | None:
    """``--crs`` as WKT, or a one-line error naming a CRS pyproj knows."""
    if not crs:
        return None
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    try:
        return CRS.from_user_input(crs).to_wkt()
    except CRSError:
        raise InputError(f"--crs {crs!r} is not a CRS pyproj knows (e.g. EPSG:32630)") from None
