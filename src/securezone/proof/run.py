"""What a run keeps on disk, so that ``escape`` and ``audit`` can check it later.

A run folder holds ``run.json`` (settings, grid, frame, file names) and ``run.npz``:

- ``times`` (K,), ``pos_t``, ``pos_x``, ``pos_y`` (metric frame), ``pos_robot``: every
  detection used;
- ``possible`` (K, ny, ceil(nx/8)) uint8: the forward possible set (cells that may
  hold an undetected intruder, the complement of the guaranteed secure zone within O),
  one bit per cell, ``np.packbits`` along rows;
- ``possible_backward`` (same shape), when the smoother ran;
- ``world_wkb``: the world polygon (metric frame) as WKB.

Escape and audit read this record; they never reach into the observer.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
from pyproj import CRS

from ..errors import InputError
from ..io import atomic_path, write_json
from ..world.grid import Grid
from ..world.sea import Frame, World

FORMAT = "securezone-run/1"


@dataclass
class RunRecord:
    """A stored run (see the module docstring)."""

    path: Path
    world: World
    grid: Grid
    range: float
    intruder_speed: float
    position_error: float
    times: np.ndarray
    pos_t: np.ndarray
    pos_x: np.ndarray
    pos_y: np.ndarray
    pos_robot: np.ndarray
    possible: np.ndarray | None
    possible_backward: np.ndarray | None
    meta: dict

    def positions_at(self, k: int) -> np.ndarray:
        sel = self.pos_t == self.times[k]
        return np.column_stack([self.pos_x[sel], self.pos_y[sel]])

    def possible_mask(self, k: int, *, smoothed: bool = False) -> np.ndarray:
        m = np.unpackbits(self.possible[k], axis=-1, count=self.grid.nx).astype(bool)
        if smoothed and self.possible_backward is not None:
            m &= np.unpackbits(self.possible_backward[k], axis=-1, count=self.grid.nx).astype(bool)
        return m

    def backward_mask(self, k: int) -> np.ndarray | None:
        if self.possible_backward is None:
            return None
        return np.unpackbits(self.possible_backward[k], axis=-1, count=self.grid.nx).astype(bool)


def save_run(
    folder: str | Path,
    *,
    world: World,
    grid: Grid,
    range: float,
    intruder_speed: float,
    position_error: float,
    times: np.ndarray,
    pos_t: np.ndarray,
    pos_x: np.ndarray,
    pos_y: np.ndarray,
    pos_robot: np.ndarray,
    possible: np.ndarray | None,
    possible_backward: np.ndarray | None = None,
    extra: dict | None = None,
) -> None:
    """Write ``run.npz`` and ``run.json`` atomically into ``folder``."""
    folder = Path(folder)
    arrays = dict(
        times=np.asarray(times, float),
        pos_t=np.asarray(pos_t, float),
        pos_x=np.asarray(pos_x, float),
        pos_y=np.asarray(pos_y, float),
        pos_robot=np.asarray(pos_robot).astype(str),
        world_wkb=np.frombuffer(shapely.to_wkb(world.geometry), dtype=np.uint8),
    )
    if possible is not None:  # large runs keep only the tracks: readers recompute
        arrays["possible"] = possible
    if possible_backward is not None:
        arrays["possible_backward"] = possible_backward
    if world.mouth is not None:
        arrays["mouth_wkb"] = np.frombuffer(shapely.to_wkb(world.mouth), dtype=np.uint8)
    if world.source is not None:  # the sea as given (lon/lat): outputs are clipped to it
        arrays["source_wkb"] = np.frombuffer(shapely.to_wkb(world.source), dtype=np.uint8)
    with atomic_path(folder / "run.npz") as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
    meta = {
        "format": FORMAT,
        "world_name": world.name,
        "crs": world.frame.crs.to_wkt() if world.frame.crs is not None else None,
        "scale_min": world.frame.scale_min,
        "scale_max": world.frame.scale_max,
        "world_margin_m": world.margin_m,
        "grid": {"x0": grid.x0, "y0": grid.y0, "h": grid.h, "ny": grid.ny, "nx": grid.nx},
        "range": range,
        "intruder_speed": intruder_speed,
        "position_error": position_error,
        "smoothed": possible_backward is not None,
    }
    meta.update(extra or {})
    write_json(folder / "run.json", meta)


def load_run(folder: str | Path) -> RunRecord:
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
    if meta.get("format") != FORMAT:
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
    return RunRecord(
        path=folder,
        world=World(geometry=geom, frame=frame, name=meta.get("world_name", "world"), mouth=mouth,
                    source=source, margin_m=float(meta.get("world_margin_m", 0.0))),
        grid=Grid(x0=g["x0"], y0=g["y0"], h=g["h"], ny=g["ny"], nx=g["nx"]),
        range=meta["range"],
        intruder_speed=meta["intruder_speed"],
        position_error=meta.get("position_error", 0.0),
        times=z["times"],
        pos_t=z["pos_t"],
        pos_x=z["pos_x"],
        pos_y=z["pos_y"],
        pos_robot=z["pos_robot"],
        possible=z["possible"] if "possible" in z else None,
        possible_backward=z["possible_backward"] if "possible_backward" in z else None,
        meta=meta,
    )
