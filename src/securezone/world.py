"""The world O: a polygon with holes (islands) in a metric frame.

A world read from lon/lat coordinates is projected with a local Lambert azimuthal
equal-area projection centred on it (pyproj), so that areas are exact and lengths
are distorted by a factor within ``[scale_min, scale_max]`` (both within a few
1e-3 of 1 for a region the size of the Bay of Biscay). The observer uses these
factors to stay on the safe side (detection range times ``scale_min``, intruder
speed times ``scale_max``).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.resources
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from pyproj import CRS, Proj, Transformer
from shapely.geometry import shape
from shapely.geometry.base import BaseGeometry

from .errors import InputError


@dataclass(frozen=True)
class Frame:
    """A local metric frame for geographic data (``None`` CRS means already metric)."""

    crs: CRS | None = None
    scale_min: float = 1.0
    scale_max: float = 1.0

    @property
    def geographic(self) -> bool:
        return self.crs is not None

    def to_metric(self, lon, lat):
        if self.crs is None:
            return np.asarray(lon, float), np.asarray(lat, float)
        t = Transformer.from_crs("EPSG:4326", self.crs, always_xy=True)
        return t.transform(np.asarray(lon, float), np.asarray(lat, float))

    def to_input(self, x, y):
        if self.crs is None:
            return np.asarray(x, float), np.asarray(y, float)
        t = Transformer.from_crs(self.crs, "EPSG:4326", always_xy=True)
        return t.transform(np.asarray(x, float), np.asarray(y, float))

    def geometry_to_metric(self, geom: BaseGeometry) -> BaseGeometry:
        if self.crs is None:
            return geom
        t = Transformer.from_crs("EPSG:4326", self.crs, always_xy=True)
        return shapely.transform(geom, lambda c: np.column_stack(t.transform(c[:, 0], c[:, 1])))

    def geometry_to_input(self, geom: BaseGeometry) -> BaseGeometry:
        if self.crs is None:
            return geom
        t = Transformer.from_crs(self.crs, "EPSG:4326", always_xy=True)
        return shapely.transform(geom, lambda c: np.column_stack(t.transform(c[:, 0], c[:, 1])))

    @classmethod
    def local_for(cls, lonlat_geom: BaseGeometry) -> Frame:
        """A Lambert azimuthal equal-area frame centred on ``lonlat_geom``.

        The scale factors are sampled on a 25 x 25 lattice over the bounding box
        and widened by 1e-4 to cover the points between samples.
        """
        lon0, lat0, lon1, lat1 = lonlat_geom.bounds
        lonc, latc = (lon0 + lon1) / 2, (lat0 + lat1) / 2
        crs = CRS.from_proj4(
            f"+proj=laea +lat_0={latc:.6f} +lon_0={lonc:.6f} +x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs"
        )
        lo, la = np.meshgrid(np.linspace(lon0, lon1, 25), np.linspace(lat0, lat1, 25))
        f = Proj(crs).get_factors(lo.ravel(), la.ravel())
        smin = float(np.min(f.tissot_semiminor)) - 1e-4
        smax = float(np.max(f.tissot_semimajor)) + 1e-4
        return cls(crs=crs, scale_min=smin, scale_max=smax)


@dataclass(frozen=True)
class World:
    """The sea O in a metric frame.

    Attributes
    ----------
    geometry
        Polygon or MultiPolygon in metres; holes are islands.
    frame
        How input coordinates map to the metric frame.
    name
        A label for outputs.
    mouth
        Optional line (metric) through which intruders may enter (open boundary).
    """

    geometry: BaseGeometry
    frame: Frame = field(default_factory=Frame)
    name: str = "world"
    mouth: BaseGeometry | None = None

    @property
    def area(self) -> float:
        return float(self.geometry.area)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return tuple(self.geometry.bounds)  # type: ignore[return-value]

    @classmethod
    def from_bbox(
        cls, xmin: float, ymin: float, xmax: float, ymax: float, name: str = "bbox"
    ) -> World:
        vals = (xmin, ymin, xmax, ymax)
        if not all(math.isfinite(v) for v in vals) or xmax <= xmin or ymax <= ymin:
            raise InputError(
                f"--bbox {xmin},{ymin},{xmax},{ymax} is not a box: "
                "give XMIN,YMIN,XMAX,YMAX with XMIN<XMAX, YMIN<YMAX"
            )
        return cls(geometry=shapely.box(xmin, ymin, xmax, ymax), name=name)

    @classmethod
    def from_geojson(cls, path: str | Path, *, geographic: bool | None = None) -> World:
        """Read the union of the (Multi)Polygons of a GeoJSON file.

        ``geographic=None`` guesses from the coordinates (all within lon/lat
        ranges) and the ``crs`` member; pass ``True`` or ``False`` to force.
        A property ``mouth`` on a LineString feature marks the open boundary.
        """
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise InputError("world file not found", str(path)) from None
        except json.JSONDecodeError as e:
            raise InputError(f"not valid JSON ({e.msg})", str(path), e.lineno) from None
        feats = (
            data.get("features", [])
            if data.get("type") == "FeatureCollection"
            else [data if data.get("type") == "Feature" else {"geometry": data}]
        )
        polys: list[BaseGeometry] = []
        mouth = None
        for k, f in enumerate(feats):
            g = f.get("geometry")
            if g is None:
                continue
            try:
                geom = shape(g)
            except Exception as e:  # noqa: BLE001 - shapely raises many kinds
                raise InputError(f"feature {k}: bad geometry ({e})", str(path)) from None
            if geom.geom_type in ("Polygon", "MultiPolygon"):
                polys.append(geom)
            elif geom.geom_type in ("LineString", "MultiLineString") and (
                f.get("properties") or {}
            ).get("mouth"):
                mouth = geom
        if not polys:
            raise InputError(
                "no Polygon or MultiPolygon feature: the world must be an area", str(path)
            )
        geom = shapely.union_all([shapely.make_valid(p) for p in polys])
        geom = (
            shapely.MultiPolygon(
                [p for p in getattr(geom, "geoms", [geom]) if p.geom_type == "Polygon"]
            )
            if geom.geom_type == "GeometryCollection"
            else geom
        )
        if geom.is_empty or geom.area == 0:
            raise InputError("the world polygon has zero area", str(path))
        if geographic is None:
            x0, y0, x1, y1 = geom.bounds
            crs_name = str((data.get("crs") or {}).get("properties", {}).get("name", ""))
            geographic = (-180 <= x0 and x1 <= 180 and -90 <= y0 and y1 <= 90) and (
                "3857" not in crs_name
            )
            if crs_name and "CRS84" not in crs_name and "4326" not in crs_name:
                geographic = False
        if geographic:
            frame = Frame.local_for(geom)
            return cls(
                geometry=frame.geometry_to_metric(geom),
                frame=frame,
                name=path.stem,
                mouth=frame.geometry_to_metric(mouth) if mouth is not None else None,
            )
        return cls(geometry=geom, name=path.stem, mouth=mouth)


# --- built-in worlds ------------------------------------------------------------------
#: Built-in worlds: name -> GeoJSON file in the package's ``data`` folder. Each file
#: records its source, licence and area in its properties; see docs/world.md.
BUILTIN_WORLDS: dict[str, str] = {
    "biscay": "biscay.geojson",
    "seto": "seto.geojson",
}


@functools.lru_cache(maxsize=8)
def builtin_world(name: str) -> World:
    """A world shipped with securezone, projected to its local metric frame.

    Parameters
    ----------
    name
        A key of :data:`BUILTIN_WORLDS`, e.g. ``"biscay"``: the sea of the Bay
        of Biscay east of the Cape Ortegal - Penmarc'h Point geodesic and south of
        48°N, islands as holes, from GSHHS high (about 176,300 km²; the paper's
        "about 220,000 km²" uses wider limits), with its mouth line.

    Returns
    -------
    World
        Metric (local Lambert azimuthal equal-area) world, with ``mouth`` set
        when the file has a ``"mouth": true`` line. Cached: the same object is
        returned for the same name (worlds are immutable).

    Raises
    ------
    InputError
        If ``name`` is not a built-in world.
    """
    try:
        filename = BUILTIN_WORLDS[name]
    except KeyError:
        raise InputError(
            f"unknown built-in world {name!r}: choose one of {', '.join(sorted(BUILTIN_WORLDS))}"
        ) from None
    resource = importlib.resources.files("securezone") / "data" / filename
    with importlib.resources.as_file(resource) as path:
        world = World.from_geojson(path, geographic=True)
    return dataclasses.replace(world, name=name)


def load_world(spec: str | Path) -> World:
    """A world from a built-in name or a GeoJSON path.

    Parameters
    ----------
    spec
        A name in :data:`BUILTIN_WORLDS` (built-in names win: write
        ``./biscay`` for a file of that name), or the path of a GeoJSON file read
        with :meth:`World.from_geojson`.

    Raises
    ------
    InputError
        If ``spec`` is neither a built-in name nor an existing file.
    """
    if isinstance(spec, str) and spec in BUILTIN_WORLDS:
        return builtin_world(spec)
    path = Path(spec)
    if not path.is_file():
        raise InputError(
            f"world {str(spec)!r} is neither a built-in world "
            f"({', '.join(sorted(BUILTIN_WORLDS))}) nor an existing GeoJSON file"
        )
    return World.from_geojson(path)
