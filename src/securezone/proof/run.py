"""What a run keeps on disk, so that ``escape`` and ``audit`` can check it later.

A run folder holds ``run.json`` (settings, grid, frame, file names) and ``run.npz``:

- ``times`` (K,), ``pos_t``, ``pos_x``, ``pos_y`` (metric frame), ``pos_robot``: every
  detection used;
- ``possible_planes`` (uint8) and ``possible_offsets`` (K + 1,) int64: the forward
  possible set (cells that may hold an undetected intruder, the complement of the
  guaranteed secure zone within O), one bit per cell, ``np.packbits`` along rows, each
  sample's plane stored on its own (its 64 x 64-cell tiles classed empty, full or
  stored, zlib over the classes and the stored tiles; planes of format ``/2`` runs, one
  zlib stream each, are kept as they are) and end to end
  (:class:`~securezone.observer.planes.PackedPlanes`);
- ``possible_backward_planes`` and ``possible_backward_offsets``, when the smoother ran;
- ``world_wkb``: the world polygon (metric frame) as WKB.

Runs of format ``securezone-run/2`` stored each plane as one zlib stream; runs of format
``securezone-run/1`` (before issue 13) stored the same planes
uncompressed, as ``possible`` and ``possible_backward`` (K, ny, ceil(nx/8)) uint8 arrays;
:meth:`Run.load` reads all three formats, and ``run.possible[k]`` is the same packed
plane either way.

Escape and audit read this record. A run too large to store its possible sets is run
again through the observer (:class:`PossibleSets`): the proof tools sit downstream of
the observer and may call it, never its private names.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from pyproj import CRS

from ..errors import InputError
from ..io import atomic_path, write_json
from ..observer.pipeline import run_pass, unpack
from ..observer.planes import PackedPlanes
from ..observer.visibility import world_settings
from ..world.grid import Grid, WorldRaster, rasterize
from ..world.sea import Frame, World

FORMAT = "securezone-run/3"
#: formats :meth:`Run.load` reads (``/1``: uncompressed packed possible sets; ``/2``: each
#: plane one zlib stream, before its tiles were classified)
READABLE_FORMATS = ("securezone-run/1", "securezone-run/2", FORMAT)

#: the two stored sets: attribute of :class:`Run` -> key prefix in ``run.npz``
_SETS = ("possible", "possible_backward")


def _planes_arrays(name: str, planes, nx: int) -> dict[str, np.ndarray]:
    """The ``run.npz`` arrays of one stored set (compressed planes end to end + offsets)."""
    if not isinstance(planes, PackedPlanes):  # a packed array (in-memory callers, old runs)
        planes = PackedPlanes.from_packed(planes, nx)
    data, offsets = planes.to_buffers()
    return {f"{name}_planes": data, f"{name}_offsets": offsets}


def _load_planes(z, name: str, ny: int, nx: int, path: Path):
    """One stored set from ``run.npz``: compressed planes (format /2), the packed array of
    format /1, or None."""
    if f"{name}_planes" in z:
        if f"{name}_offsets" not in z:
            raise InputError(f"{name}_planes without {name}_offsets: the run record is damaged; "
                             "run the mission or observe command again", str(path))
        try:
            return PackedPlanes.from_buffers(z[f"{name}_planes"], z[f"{name}_offsets"], ny, nx)
        except ValueError as e:
            raise InputError(f"{name}: {e}: the run record is damaged; run the mission or "
                             "observe command again", str(path)) from None
    return z[name] if name in z else None


@dataclass
class Run:
    """A run: what the observer was given and what it proved (see the module docstring).

    Attributes
    ----------
    path
        The folder it was loaded from or saved to (None while only in memory).
    world, grid
        O in its metric frame, and the raster.
    detection_range, intruder_speed, position_error
        ``d``, ``vbar`` and the robots' position error bound (m, m/s, m).
    times
        (K,) sample times (s).
    pos_t, pos_x, pos_y, pos_robot
        Every detection used: time, metric position, robot name.
    possible, possible_backward
        Forward / backward possible sets: ``possible[k]`` is sample k's
        ``(ny, ceil(nx/8))`` packed plane; a :class:`~securezone.observer.planes.PackedPlanes`
        (or, from a format /1 run or an in-memory caller, the packed array), or None
        (large runs keep only the tracks: :class:`PossibleSets` recomputes them).
    meta
        Everything else ``run.json`` holds (``open_boundary``, ``occlusion``, ``smoothed``...).
    """

    world: World
    grid: Grid
    detection_range: float
    intruder_speed: float
    position_error: float
    times: np.ndarray
    pos_t: np.ndarray
    pos_x: np.ndarray
    pos_y: np.ndarray
    pos_robot: np.ndarray
    possible: PackedPlanes | np.ndarray | None = None
    possible_backward: PackedPlanes | np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    path: Path | None = None

    def positions_at(self, k: int) -> np.ndarray:
        """(m, 2) positions detected at sample ``k``."""
        sel = self.pos_t == self.times[k]
        return np.column_stack([self.pos_x[sel], self.pos_y[sel]])

    def possible_mask(self, k: int, *, smoothed: bool = False) -> np.ndarray:
        """The stored possible set at ``k`` (forward, or forward ∩ backward)."""
        m = unpack(self.possible[k], self.grid.nx)
        if smoothed and self.possible_backward is not None:
            m &= unpack(self.possible_backward[k], self.grid.nx)
        return m

    def save(self, folder: str | Path, *, extra: dict | None = None) -> Run:
        """Write ``run.npz`` and ``run.json`` atomically into ``folder``; return the run."""
        folder = Path(folder)
        world = self.world
        arrays = dict(
            times=np.asarray(self.times, float),
            pos_t=np.asarray(self.pos_t, float),
            pos_x=np.asarray(self.pos_x, float),
            pos_y=np.asarray(self.pos_y, float),
            pos_robot=np.asarray(self.pos_robot).astype(str),
            world_wkb=np.frombuffer(shapely.to_wkb(world.geometry), dtype=np.uint8),
        )
        for name in _SETS:
            planes = getattr(self, name)
            if planes is not None:
                arrays.update(_planes_arrays(name, planes, self.grid.nx))
        if world.mouth is not None:
            arrays["mouth_wkb"] = np.frombuffer(shapely.to_wkb(world.mouth), dtype=np.uint8)
        if world.source is not None:  # the sea as given (lon/lat): outputs are clipped to it
            arrays["source_wkb"] = np.frombuffer(shapely.to_wkb(world.source), dtype=np.uint8)
        with atomic_path(folder / "run.npz") as tmp:
            with open(tmp, "wb") as f:
                np.savez_compressed(f, **arrays)
        g = self.grid
        meta = dict(self.meta)
        meta.update({
            "format": FORMAT,
            "world_name": world.name,
            "crs": world.frame.crs.to_wkt() if world.frame.crs is not None else None,
            "scale_min": world.frame.scale_min,
            "scale_max": world.frame.scale_max,
            "world_margin_m": world.margin_m,
            "grid": {"x0": g.x0, "y0": g.y0, "h": g.h, "ny": g.ny, "nx": g.nx},
            "range": self.detection_range,
            "intruder_speed": self.intruder_speed,
            "position_error": self.position_error,
            "smoothed": self.possible_backward is not None,
        })
        meta.update(extra or {})
        write_json(folder / "run.json", meta)
        self.meta, self.path = meta, folder
        return self

    @classmethod
    def load(cls, folder: str | Path) -> Run:
        """Read a run folder written by ``securezone observe`` or ``securezone run``."""
        folder = Path(folder)
        jp, npzp = folder / "run.json", folder / "run.npz"
        if not jp.exists() or not npzp.exists():
            raise InputError(
                "not a securezone run folder (no run.json/run.npz): give the --out folder of "
                "'securezone observe' or 'securezone run'",
                str(folder),
            )
        meta = json.loads(jp.read_text())
        if meta.get("format") not in READABLE_FORMATS:
            raise InputError(f"unknown run format {meta.get('format')!r}", str(jp))
        z = np.load(npzp)
        geom = shapely.from_wkb(z["world_wkb"].tobytes())
        mouth = shapely.from_wkb(z["mouth_wkb"].tobytes()) if "mouth_wkb" in z else None
        source = shapely.from_wkb(z["source_wkb"].tobytes()) if "source_wkb" in z else None
        crs = CRS.from_wkt(meta["crs"]) if meta.get("crs") else None
        frame = Frame(
            crs=crs, scale_min=meta.get("scale_min", 1.0), scale_max=meta.get("scale_max", 1.0)
        )
        g = meta["grid"]
        return cls(
            path=folder,
            world=World(geometry=geom, frame=frame, name=meta.get("world_name", "world"), mouth=mouth,
                        source=source, margin_m=float(meta.get("world_margin_m", 0.0))),
            grid=Grid(x0=g["x0"], y0=g["y0"], h=g["h"], ny=g["ny"], nx=g["nx"]),
            detection_range=meta["range"],
            intruder_speed=meta["intruder_speed"],
            position_error=meta.get("position_error", 0.0),
            times=z["times"],
            pos_t=z["pos_t"],
            pos_x=z["pos_x"],
            pos_y=z["pos_y"],
            pos_robot=z["pos_robot"],
            possible=_load_planes(z, "possible", g["ny"], g["nx"], npzp),
            possible_backward=_load_planes(z, "possible_backward", g["ny"], g["nx"], npzp),
            meta=meta,
        )


def positions_by_time(times: np.ndarray, pos_t, pos_x, pos_y) -> list[np.ndarray]:
    """Group detection rows by sample time.

    Parameters
    ----------
    times
        The run's sample times.
    pos_t, pos_x, pos_y
        One row per detection (time, metric position), in any order.

    Returns
    -------
    list of numpy.ndarray
        One ``(n_k, 2)`` array of robot positions per sample time.
    """
    pos_t = np.asarray(pos_t, float)
    order = np.argsort(pos_t, kind="stable")
    st = pos_t[order]
    xy = np.column_stack([np.asarray(pos_x, float)[order], np.asarray(pos_y, float)[order]])
    lo = np.searchsorted(st, times, side="left")
    hi = np.searchsorted(st, times, side="right")
    return [xy[a:b] for a, b in zip(lo, hi, strict=True)]


# =====================================================================================
# Run folders: possible sets (stored or recomputed)
# =====================================================================================
def observer_settings(run):
    """The :class:`~securezone.observer.ObserverSettings` a stored run was made with."""
    open_b = bool(run.meta.get("open_boundary", False))
    # runs made before line-of-sight footprints (issue 17) used plain disks
    occl = bool(run.meta.get("occlusion", False))
    return world_settings(run.world, run.grid.h, detection_range=run.detection_range,
                          intruder_speed=run.intruder_speed, position_error=run.position_error,
                          open_boundary=open_b, occlusion=occl)


class PossibleSets:
    """The possible sets of a run at every sample: stored ones, or recomputed.

    Runs too large to store their sets (``possible`` is None in run.npz) are run
    again through :func:`securezone.observer.pipeline.run_pass` (forward, and backward when
    the run was smoothed).

    Parameters
    ----------
    run
        A :class:`~securezone.proof.run.Run`.
    raster
        O on the run's grid (rasterized again if not given).
    smoothed
        Use forward ∩ backward when the run has the backward sets (default: when the
        run was smoothed).
    """

    def __init__(self, run, raster: WorldRaster | None = None, *, smoothed: bool | None = None):
        self.run = run
        self.nx = run.grid.nx
        self.raster = raster if raster is not None else rasterize(run.grid, run.world.geometry)
        fwd, bwd = run.possible, run.possible_backward
        want_bwd = bool(run.meta.get("smoothed", bwd is not None)) if smoothed is None else smoothed
        if fwd is None or (want_bwd and bwd is None and run.meta.get("smoothed")):
            s = observer_settings(run)
            pos = positions_by_time(run.times, run.pos_t, run.pos_x, run.pos_y)
            if fwd is None:
                fwd = run_pass(self.raster, s, run.times, pos, store_possible=True).possible
            if want_bwd and bwd is None:
                bwd = run_pass(self.raster, s, run.times, pos, reverse=True,
                               store_possible=True).possible
        self.forward = fwd
        self.backward = bwd if want_bwd else None
        self.smoothed = self.backward is not None

    def __len__(self) -> int:
        return len(self.forward)

    def mask(self, k: int, *, smoothed: bool | None = None) -> np.ndarray:
        """Cells that may hold an undetected intruder at sample ``k`` (bool grid)."""
        m = unpack(self.forward[k], self.nx)
        if (self.smoothed if smoothed is None else smoothed) and self.backward is not None:
            m &= unpack(self.backward[k], self.nx)
        return m

    def secure(self, k: int, *, smoothed: bool | None = None) -> np.ndarray:
        """The reported (guaranteed) secure zone at ``k``: cells of O not possible."""
        return self.raster.outer & ~self.mask(k, smoothed=smoothed)
