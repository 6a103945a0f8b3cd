"""Reading tracks and writing results, atomically.

Every output goes to a temporary name in the same folder and is renamed into place
(:func:`atomic_path`), so an interrupted or failed run never leaves a half-written
file under the final name.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import mapping
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from ..world.sea import orient_rfc7946


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it to ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=path.suffix or ".tmp", dir=path.parent
    )
    os.close(fd)
    tmp_path = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)  # mkstemp makes 0600; outputs are ordinary files
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def _probe(folder: Path, what: str, shown: Path) -> None:
    """Check that a file can be created in the existing folder ``folder`` (and remove it)."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".securezone-probe.", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        raise InputError(
            f"{what} {shown}: cannot write there ({e.strerror}): give a writable folder"
        ) from None


def _existing_ancestor(path: Path, what: str, shown: Path) -> Path:
    p = path.absolute()
    while not p.exists():
        p = p.parent
    if not p.is_dir():
        raise InputError(f"{what} {shown}: {p} is a file, not a folder: give another path")
    return p


def check_output_folder(path: str | Path, what: str = "--out") -> Path:
    """Fail before any computation if ``path`` cannot be an output folder.

    Raises :class:`InputError` (one line) when ``path`` is an existing file or lies where
    nothing can be written. Creates nothing: a refused command leaves no trace.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{what} {path} is an existing file: give a folder for the outputs")
    _probe(_existing_ancestor(path, what, path), what, path)
    return path


#: what a run folder may hold from an earlier ``observe``/``run`` (and the escape and audit
#: results that referred to that run): cleared before a new run writes, so that two runs'
#: files are never mixed; nothing else in the folder is touched
RUN_OUTPUTS = (
    "run.json", "run.npz", "summary.json", "scenario.json", "tracks.csv", "world.geojson",
    "secure_zone*.geojson", "secure_zone.png", "secure_zone.gpkg", "secure_zone.tif",
    "secure_zone.kml", "report.html", "map.png", "area.png", "frames.png", "animation.gif",
    "animation.mp4", "escape.geojson", "escape_map.png", "escape_map.json", "audit.json",
    "audit.png",
)


def clear_run_outputs(folder: str | Path) -> list[Path]:
    """Remove the files of an earlier run from ``folder`` (:data:`RUN_OUTPUTS` only).

    Called once a new run has computed its result and before it writes the first file:
    a refused or failed run leaves the earlier one intact. Returns the files removed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    gone = []
    for pattern in RUN_OUTPUTS:
        for f in folder.glob(pattern):
            if f.is_file():
                f.unlink()
                gone.append(f)
    return gone


def check_output_file(path: str | Path, what: str = "--out") -> Path:
    """Fail before any computation if ``path`` cannot be written as a file."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{what} {path} is a folder: give a file name (e.g. {path / 'out.geojson'})")
    _probe(_existing_ancestor(path.parent, what, path), what, path)
    return path


def write_text(path: str | Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_json(path: str | Path, obj) -> None:
    write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def feature_collection(features: list[tuple[BaseGeometry, dict]]) -> dict:
    return {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "properties": props, "geometry": mapping(orient_rfc7946(g))}
            for g, props in features
        ],
    }


def write_geojson(
    path: str | Path, features: list[tuple[BaseGeometry, dict]], *, decimals: int | None = None
) -> None:
    """Write features as a GeoJSON FeatureCollection (RFC 7946 ring orientation).

    ``decimals`` rounds every coordinate (7 for lon/lat: about 1 cm); a secure zone must
    already have been shrunk for that rounding (:meth:`securezone.world.sea.World.export`).
    """
    if decimals is not None:
        features = [
            (shapely.transform(g, lambda c: np.round(c, decimals)), props) for g, props in features
        ]
    write_json(path, feature_collection(features))


def write_secure_zone(path: str | Path, world, features: list[tuple[BaseGeometry, dict]]) -> None:
    """Write secure zones (metric geometries) as GeoJSON in the world's input CRS.

    Each geometry goes through :meth:`securezone.world.sea.World.export`: clipped to O and,
    in lon/lat, shrunk so that the file read per RFC 7946 claims nothing that was not
    proved; lon/lat coordinates get 7 decimals.
    """
    from ..world.sea import LONLAT_DECIMALS

    decimals = LONLAT_DECIMALS if world.frame.geographic else None
    write_geojson(path, [(world.export(g), props) for g, props in features], decimals=decimals)


# --- tracks ---------------------------------------------------------------------
@dataclass(frozen=True)
class Tracks:
    """Logged robot positions.

    Attributes
    ----------
    t, robot, x, y
        One entry per CSV row, in file order; ``x, y`` are metres, or lon/lat when
        ``geographic``.
    geographic
        True when the file had ``lon,lat`` columns (WGS 84).
    path
        The file read.
    epoch0
        POSIX seconds of ``t = 0`` when the log had absolute (UTC) times, else ``None``.
    """

    t: np.ndarray
    robot: np.ndarray
    x: np.ndarray
    y: np.ndarray
    geographic: bool
    path: str = "<memory>"
    lines: np.ndarray | None = None
    epoch0: float | None = None

    @property
    def times(self) -> np.ndarray:
        """Sample times: the sorted distinct values of ``t``."""
        return np.unique(self.t)

    def positions_by_time(self, x=None, y=None) -> list[np.ndarray]:
        """For each sample time, the ``(n_k, 2)`` positions of the robots sampled then."""
        x = self.x if x is None else x
        y = self.y if y is None else y
        times, inv = np.unique(self.t, return_inverse=True)
        order = np.argsort(inv, kind="stable")
        counts = np.bincount(inv, minlength=len(times))
        pts = np.column_stack([x, y])[order]
        return np.split(pts, np.cumsum(counts)[:-1])


def read_tracks(path: str | Path) -> Tracks:
    """Read a tracks CSV with columns ``t,robot,x,y`` or ``t,robot,lon,lat``.

    Raises :class:`InputError` naming the file and line for a missing column, a
    non-numeric, NaN or infinite value, a duplicate (t, robot) or an empty file.

    One function because every check names the file and line of the row at fault: the checks are the length.
    """
    path = Path(path)
    name = str(path)
    try:
        f = open(path, newline="")
    except FileNotFoundError:
        raise InputError("tracks file not found", name) from None
    with f:
        reader = csv.reader(f)
        try:
            header = next(reader)
        except StopIteration:
            raise InputError(
                "empty file: expected a header t,robot,x,y or t,robot,lon,lat", name, 1
            ) from None
        cols = [c.strip().lower() for c in header]
        if "t" not in cols or "robot" not in cols:
            raise InputError(
                f"header {header!r} lacks column 't' or 'robot' (expected t,robot,x,y)", name, 1
            )
        if "x" in cols and "y" in cols:
            geographic, cx, cy = False, cols.index("x"), cols.index("y")
        elif "lon" in cols and "lat" in cols:
            geographic, cx, cy = True, cols.index("lon"), cols.index("lat")
        else:
            raise InputError(
                f"header {header!r} needs columns x,y (metres) or lon,lat (WGS 84)", name, 1
            )
        ct, cr = cols.index("t"), cols.index("robot")
        ts, rs, xs, ys, ls = [], [], [], [], []
        for row in reader:
            line = reader.line_num
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) < len(cols):
                raise InputError(f"expected {len(cols)} fields, found {len(row)}", name, line)
            vals = []
            for c, label in ((ct, "t"), (cx, cols[cx]), (cy, cols[cy])):
                s = row[c].strip()
                try:
                    v = float(s)
                except ValueError:
                    raise InputError(f"column {label}: {s!r} is not a number", name, line) from None
                if not math.isfinite(v):
                    raise InputError(f"column {label}: {s!r} is not a finite number", name, line)
                vals.append(v)
            if geographic and not (-180 <= vals[1] <= 180 and -90 <= vals[2] <= 90):
                raise InputError(f"lon,lat {vals[1]},{vals[2]} out of range", name, line)
            r = row[cr].strip()
            if not r:
                raise InputError("column robot is empty", name, line)
            ts.append(vals[0])
            rs.append(r)
            xs.append(vals[1])
            ys.append(vals[2])
            ls.append(line)
    if not ts:
        raise InputError("no data rows after the header", name, 2)
    t = np.asarray(ts)
    robot = np.asarray(rs)
    lines = np.asarray(ls)
    # duplicate (t, robot) pairs are ambiguous: refuse them
    key = np.rec.fromarrays([t, robot])
    _, first, counts = np.unique(key, return_index=True, return_counts=True)
    if (counts > 1).any():
        dup = first[np.argmax(counts > 1)]
        later = np.flatnonzero((t == t[dup]) & (robot == robot[dup]))[1]
        raise InputError(
            f"robot {robot[dup]} has two rows at t={t[dup]:g} (first on line {lines[dup]})",
            name,
            int(lines[later]),
        )
    return Tracks(
        t=t,
        robot=robot,
        x=np.asarray(xs),
        y=np.asarray(ys),
        geographic=geographic,
        path=name,
        lines=lines,
    )


def write_tracks(path: str | Path, t, robot, x, y, *, geographic: bool) -> None:
    """Write ``t,robot,x,y`` (or ``t,robot,lon,lat``) atomically, sorted by time then robot."""
    t = np.asarray(t, float)
    order = np.lexsort((np.asarray(robot), t))
    cols = "lon,lat" if geographic else "x,y"
    fmt = "{:.7f}" if geographic else "{:.3f}"
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="") as f:
            f.write(f"t,robot,{cols}\n")
            for k in order:
                # times as the shortest text that reads back to the same float (epoch
                # seconds need 10+ digits; %g would merge samples)
                f.write(f"{float(t[k])!r},{robot[k]},{fmt.format(x[k])},{fmt.format(y[k])}\n")


def paving_geojson(paving, world=None) -> dict:
    """GeoJSON FeatureCollection (RFC 7946) of a paving's inner boxes (a proved secure zone).

    With a ``world`` the zone goes through :meth:`securezone.world.World.export` (clipped to
    the sea, back to lon/lat on the safe side); without one, metric coordinates as given.
    """
    g = paving.inner_geometry()
    if world is not None:
        g = world.export(g)
    props = {
        "what": f"inner paving of the {paving.what}",
        "eps": paving.eps,
        "inner_area_m2": paving.inner_area,
        "outer_area_m2": paving.outer_area,
        "inner_boxes": paving.n_inner,
        "boundary_boxes": paving.n_boundary,
    }
    return feature_collection([(g, props)])
