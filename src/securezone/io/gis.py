"""GIS layers of a secure-zone run: GeoPackage (pyogrio), GeoTIFF (rasterio), KML (simplekml).

What is written
---------------
``secure_zone.gpkg``
    Layers ``secure_zone`` (the guaranteed inner approximation of S, eq. 3),
    ``uncertainty_band`` (outer minus inner approximation: cells that may or may not be
    secure), ``possible_set`` (O minus the inner approximation: where an undetected
    intruder may be, X of eq. 2), one feature per written sample time with
    ``t_start``/``t_end`` (UTC date-times, QGIS's Temporal Controller "separate fields"
    mode) and ``t_s`` (seconds of the run); ``tracks`` (one segment per pair of
    consecutive fixes of a robot) and ``detections`` (one detection disk of radius d per
    fix, ``t_start = t_end`` = the fix time). Geometries are in the run's metric frame
    with its CRS (the local Lambert azimuthal equal-area frame of a lon/lat run, or the
    CRS given for a metric run), so nothing is re-projected and the cells stay exact
    squares; QGIS re-projects on the fly.
``secure_zone.tif``
    Float32 bands ``inner`` (1: proven secure at the last time), ``outer`` (1: may be
    secure at the last time) and ``first_secure_s`` (the first sample time at which the
    cell was proven secure, seconds of the run; NaN: never), north up, land (cells that
    touch no sea) as nodata ``-1``, same CRS. A coastal cell's value speaks of its sea
    part only (the vector layers, clipped to O, draw the exact line).
``secure_zone.kml``
    Lon/lat polygons of the secure zone with a ``TimeSpan`` per sample time, for
    Google Earth (lon/lat runs only: KML has no other CRS).

Runs without absolute times (plain seconds) get date-times counted from
1970-01-01T00:00:00Z, so that the Temporal Controller still animates them.

All secure-zone geometry goes through :func:`zone_geometry` (metric, clipped to O) and
:func:`to_lonlat` (densified before the inverse projection), so the rules for what may
be written live in one place.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from . import atomic_path

__all__ = ["Frames", "zone_geometry", "to_lonlat", "write_gpkg", "write_geotiff", "write_kml",
           "first_secure_times", "LAYERS", "NODATA"]

#: GeoPackage layers, in the order they are written.
LAYERS = ("secure_zone", "uncertainty_band", "possible_set", "tracks", "detections")
#: GeoTIFF nodata (land).
NODATA = -1.0


@dataclass
class Frames:
    """Masks of a run at the sample times to write, and what they came from.

    Attributes
    ----------
    times
        ``(K,)`` sample times of the run (seconds since ``epoch0``).
    index
        Indices into ``times`` of the written frames (increasing; the last sample last).
    inner
        ``(F, ny, nx)`` guaranteed secure cells at each written frame.
    outer
        ``(F, ny, nx)`` outer approximation, or ``None`` where a frame has none.
    first_secure_s
        ``(ny, nx)`` first sample time each cell was proven secure (NaN: never).
    epoch0
        POSIX seconds of ``t = 0`` (``None``: relative seconds, written from 1970).
    """

    times: np.ndarray
    index: np.ndarray
    inner: list[np.ndarray]
    outer: list[np.ndarray | None]
    first_secure_s: np.ndarray
    epoch0: float | None = None
    _zones: dict = field(default_factory=dict, repr=False)

    def secure_geometry(self, f: int, grid, world) -> BaseGeometry:
        """:func:`zone_geometry` of frame ``f``'s inner mask (computed once per frame)."""
        if f not in self._zones:
            self._zones[f] = zone_geometry(grid, self.inner[f], world)
        return self._zones[f]

    def t_end(self) -> np.ndarray:
        """End of each frame's display interval: the next written frame (the last: itself)."""
        t = self.times[self.index]
        return np.append(t[1:], t[-1])


def frame_indices(n_times: int, cells: int, *, max_frames: int = 100,
                  max_bytes: float = 2e8) -> np.ndarray:
    """Which sample indices to write: all when few, else evenly spaced with the last one.

    Each frame keeps two boolean masks, so their number is capped by ``max_bytes``.
    """
    cap = int(max(2, min(max_frames, max_bytes // max(2 * cells, 1))))
    if n_times <= cap:
        return np.arange(n_times)
    return np.unique(np.round(np.linspace(0, n_times - 1, cap)).astype(int))


def first_secure_times(times: np.ndarray, inner_masks) -> np.ndarray:
    """Per cell, the first of ``times`` whose mask (an iterable, same order) is True."""
    first = None
    for t, m in zip(times, inner_masks, strict=True):
        if first is None:
            first = np.full(m.shape, np.nan, np.float64)
        new = m & np.isnan(first)
        first[new] = t
    return first


def zone_geometry(grid, mask: np.ndarray, world) -> BaseGeometry:
    """The cells of ``mask`` as one metric geometry, clipped to the world O.

    Clipping only removes area: land is never written as secure sea.
    """
    from ..world.grid import mask_to_geometry

    g = mask_to_geometry(grid, np.asarray(mask, bool))
    if g.is_empty:
        return g
    from ..world.sea import polygonal_part

    # an intersection may add lines and points where cells touch the coast: drop them
    return polygonal_part(shapely.intersection(g, world.sea_inside))


def to_lonlat(geom: BaseGeometry, frame, max_segment_m: float) -> BaseGeometry:
    """Metric geometry to lon/lat, densified first so long edges follow the projection."""
    if frame.crs is None or geom.is_empty:
        return geom
    return frame.geometry_to_input(shapely.segmentize(geom, max_segment_m))


def _datetimes(t: np.ndarray, epoch0: float | None) -> np.ndarray:
    ms = np.round((np.asarray(t, float) + (epoch0 or 0.0)) * 1000.0).astype("int64")
    return ms.astype("datetime64[ms]")


def _polys(geoms: Sequence[BaseGeometry]) -> np.ndarray:
    """MultiPolygon WKB for every geometry (empty ones stay empty MultiPolygons)."""
    out = []
    for g in geoms:
        if g.is_empty:
            g = shapely.MultiPolygon()
        elif g.geom_type == "Polygon":
            g = shapely.MultiPolygon([g])
        elif g.geom_type == "GeometryCollection":
            g = shapely.MultiPolygon([p for p in g.geoms if p.geom_type == "Polygon"]
                                     + [q for p in g.geoms if p.geom_type == "MultiPolygon"
                                        for q in p.geoms])
        out.append(shapely.to_wkb(g))
    return np.array(out, dtype=object)


def write_gpkg(path: str | Path, *, grid, world, frames: Frames, crs_wkt: str | None,
               fix_t: np.ndarray, fix_robot: np.ndarray, fix_x: np.ndarray, fix_y: np.ndarray,
               detection_range_m: float, max_detections: int = 20000) -> None:
    """Write ``secure_zone.gpkg`` (see the module docstring) atomically.

    Parameters
    ----------
    grid, world
        The run's grid and world (metric).
    frames
        Masks to write.
    crs_wkt
        CRS of the metric frame (``None``: unknown, written without one).
    fix_t, fix_robot, fix_x, fix_y
        Every detection used by the observer (metric frame).
    detection_range_m
        Radius of the detection disks layer.
    max_detections
        Above this many fixes, the ``detections`` layer holds only the fixes at the
        written frames' times (a week-long mission has hundreds of thousands).
    """
    import pyogrio.raw

    ts = frames.times[frames.index]
    te = frames.t_end()
    sec, band, poss = [], [], []
    for f, (inner, outer) in enumerate(zip(frames.inner, frames.outer, strict=True)):
        sec.append(frames.secure_geometry(f, grid, world))
        band.append(zone_geometry(grid, outer & ~inner, world) if outer is not None
                    else shapely.MultiPolygon())
        poss.append(shapely.difference(world.geometry, sec[-1]))
    common = {
        "t_s": np.asarray(ts, float),
        "t_start": _datetimes(ts, frames.epoch0),
        "t_end": _datetimes(te, frames.epoch0),
    }
    layers: list[tuple[str, np.ndarray, dict, str]] = [
        ("secure_zone", _polys(sec), {**common, "area_km2": np.array([g.area / 1e6 for g in sec]),
                                      "approximation": np.array(["inner (guaranteed)"] * len(sec),
                                                                dtype=object)}, "MultiPolygon"),
        ("uncertainty_band", _polys(band), {**common, "area_km2": np.array([g.area / 1e6 for g in band]),
                                            "has_outer": np.array([o is not None for o in frames.outer])},
         "MultiPolygon"),
        ("possible_set", _polys(poss), {**common, "area_km2": np.array([g.area / 1e6 for g in poss])},
         "MultiPolygon"),
    ]
    # tracks: consecutive fixes of each robot joined by a segment
    fix_t = np.asarray(fix_t, float)
    fix_robot = np.asarray(fix_robot).astype(str)
    order = np.lexsort((fix_t, fix_robot))
    r, t, x, y = fix_robot[order], fix_t[order], np.asarray(fix_x)[order], np.asarray(fix_y)[order]
    same = r[1:] == r[:-1]
    a = np.flatnonzero(same)
    segs = shapely.linestrings(np.stack([np.column_stack([x[a], y[a]]),
                                         np.column_stack([x[a + 1], y[a + 1]])], axis=1))
    layers.append(("tracks", np.array(shapely.to_wkb(segs), dtype=object).reshape(-1),
                   {"robot": r[a].astype(object), "t_s": t[a], "t_start": _datetimes(t[a], frames.epoch0),
                    "t_end": _datetimes(t[a + 1], frames.epoch0)}, "LineString"))
    if len(t) > max_detections:
        sel = np.isin(t, ts)
        r, t, x, y = r[sel], t[sel], x[sel], y[sel]
    disks = shapely.buffer(shapely.points(np.column_stack([x, y])), detection_range_m, quad_segs=16)
    layers.append(("detections", np.array(shapely.to_wkb(disks), dtype=object).reshape(-1),
                   {"robot": r.astype(object), "t_s": t, "t_start": _datetimes(t, frames.epoch0),
                    "t_end": _datetimes(t, frames.epoch0), "x": x, "y": y}, "Polygon"))
    with atomic_path(path) as tmp, warnings.catch_warnings():
        # a metric run without --crs has none to write: that is said in summary.json
        warnings.filterwarnings("ignore", message=".*crs.* was not provided")
        tmp.unlink()  # GDAL refuses to open mkstemp's empty file as a GeoPackage
        for k, (name, geom, fields, gtype) in enumerate(layers):
            names = list(fields)
            # date-times are UTC: GDAL's time-zone flag 100 means GMT (RFC 56)
            tz = {n: np.full(len(geom), 100, np.int32) for n in names
                  if np.asarray(fields[n]).dtype.kind == "M"}
            pyogrio.raw.write(
                tmp, geom, [np.asarray(fields[n]) for n in names], names, layer=name, driver="GPKG",
                crs=crs_wkt, geometry_type=gtype, append=k > 0, promote_to_multi=False,
                gdal_tz_offsets=tz,
            )


def write_geotiff(path: str | Path, *, grid, world_raster, inner: np.ndarray, outer: np.ndarray,
                  first_secure_s: np.ndarray, crs_wkt: str | None, epoch0: float | None = None) -> None:
    """Write ``secure_zone.tif``: bands inner, outer, first_secure_s; land as nodata."""
    import rasterio
    from affine import Affine

    land = ~np.asarray(world_raster.outer, bool)
    bands = []
    for b in (inner.astype(np.float32), outer.astype(np.float32), first_secure_s.astype(np.float32)):
        b = b.copy()
        b[land] = NODATA
        bands.append(b[::-1])  # row 0 of the grid is its south edge; GeoTIFF rows go down
    transform = Affine(grid.h, 0.0, grid.x0, 0.0, -grid.h, grid.y0 + grid.ny * grid.h)
    with atomic_path(path) as tmp:
        with rasterio.open(tmp, "w", driver="GTiff", height=grid.ny, width=grid.nx, count=3,
                           dtype="float32", crs=crs_wkt, transform=transform, nodata=NODATA,
                           compress="deflate") as dst:
            for k, b in enumerate(bands, 1):
                dst.write(b, k)
            for k, d in enumerate(("inner: 1 = proven secure at the last sample time",
                                   "outer: 1 = may be secure at the last sample time",
                                   "first_secure_s: first sample time proven secure (s; NaN never)"), 1):
                dst.set_band_description(k, d.split(":")[0])
                dst.update_tags(k, description=d)
            dst.update_tags(epoch0_posix_s="" if epoch0 is None else f"{epoch0:.3f}",
                            software="securezone")


def write_kml(path: str | Path, *, grid, world, frames: Frames, max_segment_m: float,
              max_frames: int = 50) -> None:
    """Lon/lat secure zones with a ``TimeSpan`` each (lon/lat runs only).

    At most ``max_frames`` evenly spaced frames (the last one kept): Google Earth slows
    down on tens of megabytes of polygons.
    """
    import simplekml

    kml = simplekml.Kml(name="securezone: guaranteed secure zone")
    n = len(frames.index)
    shown = np.unique(np.round(np.linspace(0, n - 1, min(max_frames, n))).astype(int))
    t_all = frames.times[frames.index]
    ts = t_all[shown]
    te = np.append(ts[1:], ts[-1])
    iso = [str(v) + "Z" for v in _datetimes(ts, frames.epoch0)]
    iso_end = [str(v) + "Z" for v in _datetimes(te, frames.epoch0)]
    for k, f in enumerate(shown):
        # lon/lat: World.export shrinks for the inverse projection and clips to the sea
        g = world.export(frames.secure_geometry(int(f), grid, world))
        folder = kml.newfolder(name=f"t = {ts[k]:g} s")
        for p in getattr(g, "geoms", [g]) if not g.is_empty else []:
            if p.geom_type != "Polygon":
                continue
            poly = folder.newpolygon(name=f"secure t={ts[k]:g}s",
                                     outerboundaryis=list(p.exterior.coords),
                                     innerboundaryis=[list(r.coords) for r in p.interiors])
            poly.timespan.begin = iso[k]
            poly.timespan.end = iso_end[k]
            poly.style.polystyle.color = simplekml.Color.changealphaint(110, simplekml.Color.magenta)
            poly.style.linestyle.width = 0
    with atomic_path(path) as tmp:
        kml.save(str(tmp))
