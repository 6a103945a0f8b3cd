"""The world O: a polygon with holes (islands) in a metric frame.

A world read from lon/lat coordinates is projected with a local Lambert azimuthal
equal-area projection centred on it (pyproj), so that areas are exact and lengths
are distorted by a factor within ``[scale_min, scale_max]`` (both within a few
1e-3 of 1 for a region the size of the Bay of Biscay). The observer uses these
factors to stay on the safe side (detection range times ``scale_min``, intruder
speed times ``scale_max``).

Edges are straight in the CRS they are written in (RFC 7946: straight in lon/lat),
and a projection bends them. Every geometry crossing between the two frames is
therefore densified in its own CRS first (:data:`DENSIFY_DEG`, :data:`DENSIFY_M`),
and what is left of the bending (the chord error, measured, a few centimetres) is
taken on the safe side: the metric world is grown by it (X may start anywhere in
the true sea), and a secure zone written in lon/lat is shrunk by it and clipped to
the sea as given (:meth:`World.export`), so that the file read per RFC 7946 lies
inside what the raster proved and inside O.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.resources
import json
import math
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from pyproj import CRS, Proj, Transformer
from shapely.geometry import shape
from shapely.geometry.base import BaseGeometry

from ..errors import InputError, warn_input

#: Longest lon/lat edge (degrees) before projecting to the metric frame.
DENSIFY_DEG = 0.01
#: Longest metric edge (metres) before projecting back to lon/lat.
DENSIFY_M = 500.0
#: Decimals of lon/lat coordinates in written files (1e-7 degree is about 1 cm).
LONLAT_DECIMALS = 7
#: Degrees by which lon/lat outputs are kept inside the sea, to absorb the rounding
#: to :data:`LONLAT_DECIMALS` (at most 0.71e-7 degree per vertex) with room to spare.
ROUND_MARGIN_DEG = 3e-7


_TRANSFORMERS = threading.local()


def _transformer(src, dst) -> Transformer:
    """``Transformer.from_crs(src, dst, always_xy=True)``, made once per thread: building
    one costs tens of milliseconds, and the exports project every written frame (a
    transformer is not to be shared between threads)."""
    cache = getattr(_TRANSFORMERS, "cache", None)
    if cache is None:
        cache = _TRANSFORMERS.cache = {}
    key = (str(src), str(dst))
    t = cache.get(key)
    if t is None:
        t = cache[key] = Transformer.from_crs(src, dst, always_xy=True)
    return t


def _chord_error(coords_from: np.ndarray, coords_to: np.ndarray, fwd) -> float:
    """Largest distance (in the target CRS) between the image of a segment's points and
    the straight chord between the images of its ends, sampled at 1/4, 1/2, 3/4.

    ``coords_from``: ``(m, 2, 2)`` segment end points in the source CRS; ``fwd`` maps
    ``(x, y)`` arrays to the target CRS.
    """
    if len(coords_from) == 0:
        return 0.0
    a, b = coords_from[:, 0], coords_from[:, 1]
    pa, pb = coords_to[:, 0], coords_to[:, 1]
    worst = 0.0
    for w in (0.25, 0.5, 0.75):
        q = a + w * (b - a)
        qx, qy = fwd(q[:, 0], q[:, 1])
        c = pa + w * (pb - pa)
        # distance to the chord's line is at most the distance to its point at w
        worst = max(worst, float(np.max(np.hypot(np.asarray(qx) - c[:, 0], np.asarray(qy) - c[:, 1]))))
    return worst


def _segments(geom: BaseGeometry) -> np.ndarray:
    """All segments ``(m, 2, 2)`` of a geometry's rings and lines."""
    parts = []
    for g in shapely.get_parts(geom):
        rings = (
            [g.exterior, *g.interiors] if g.geom_type == "Polygon" else [g]
        )
        for r in rings:
            c = np.asarray(r.coords)[:, :2]
            if len(c) >= 2:
                parts.append(np.stack([c[:-1], c[1:]], axis=1))
    return np.concatenate(parts) if parts else np.zeros((0, 2, 2))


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
        t = _transformer("EPSG:4326", self.crs)
        return t.transform(np.asarray(lon, float), np.asarray(lat, float))

    def to_input(self, x, y):
        if self.crs is None:
            return np.asarray(x, float), np.asarray(y, float)
        t = _transformer(self.crs, "EPSG:4326")
        return t.transform(np.asarray(x, float), np.asarray(y, float))

    def geometry_to_metric(self, geom: BaseGeometry) -> BaseGeometry:
        """Project a lon/lat geometry, densified first (its edges are straight in lon/lat)."""
        return self.geometry_to_metric_bounded(geom)[0]

    def geometry_to_metric_bounded(self, geom: BaseGeometry) -> tuple[BaseGeometry, float]:
        """Project a lon/lat geometry densified to :data:`DENSIFY_DEG`; also return the
        chord error (metres): how far the projected edges may lie from the true ones."""
        if self.crs is None:
            return geom, 0.0
        t = _transformer("EPSG:4326", self.crs)
        dense = shapely.segmentize(geom, DENSIFY_DEG)
        out = shapely.transform(dense, lambda c: np.column_stack(t.transform(c[:, 0], c[:, 1])))
        err = _chord_error(_segments(dense), _segments(out), t.transform)
        return out, err

    def geometry_to_input(self, geom: BaseGeometry) -> BaseGeometry:
        """Project a metric geometry back to lon/lat, densified first to :data:`DENSIFY_M`.

        This keeps the shape to a few centimetres; for a secure zone, whose file must
        not claim more than was proved, use :meth:`World.export`.
        """
        return self.geometry_to_input_bounded(geom)[0]

    def geometry_to_input_bounded(self, geom: BaseGeometry) -> tuple[BaseGeometry, float]:
        """:meth:`geometry_to_input` and the chord error, in metres of the metric frame."""
        if self.crs is None:
            return geom, 0.0
        t = _transformer(self.crs, "EPSG:4326")
        back = _transformer("EPSG:4326", self.crs)
        dense = shapely.segmentize(geom, DENSIFY_M)
        out = shapely.transform(dense, lambda c: np.column_stack(t.transform(c[:, 0], c[:, 1])))
        # the lon/lat chord, mapped to metres, against the metric edge it stands for
        err = _chord_error(_segments(out), _segments(dense), back.transform)
        return out, err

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
    #: The sea as given, in the input CRS (lon/lat for a geographic world): outputs
    #: are clipped to it. ``None``: ``geometry`` itself (a metric world).
    source: BaseGeometry | None = None
    #: Metres by which ``geometry`` was grown past the projected sea to cover the
    #: chord error of the projection (0 for a metric world).
    margin_m: float = 0.0

    @classmethod
    def from_lonlat(
        cls, geom: BaseGeometry, *, name: str = "world", mouth: BaseGeometry | None = None
    ) -> World:
        """A world from a lon/lat sea (RFC 7946 edges, straight in lon/lat).

        Edges are densified in lon/lat before projection, and the metric sea is grown
        by twice the measured chord error (plus 1 mm): every point of the true sea is
        in ``geometry`` (so X may start there). The mouth is densified the same way.
        """
        frame = Frame.local_for(geom)
        metric, err = frame.geometry_to_metric_bounded(geom)
        margin = 2.0 * err + 1e-3
        grown = shapely.buffer(metric, margin, join_style="mitre", mitre_limit=5.0)
        m = None
        if mouth is not None:
            m, merr = frame.geometry_to_metric_bounded(mouth)
            margin = max(margin, 2.0 * merr + 1e-3)
        return cls(geometry=grown, frame=frame, name=name, mouth=m, source=geom, margin_m=margin)

    def export(self, secure: BaseGeometry, *, precision: int = LONLAT_DECIMALS) -> BaseGeometry:
        """A secure zone (metric) as written to files: clipped to the sea, in the input CRS.

        Only ever shrinks: in a geographic world the zone is shrunk by the back
        projection's chord error plus the rounding to ``precision`` decimals,
        densified, inverse-projected, clipped to the lon/lat sea shrunk by
        :data:`ROUND_MARGIN_DEG` and snapped to ``10**-precision`` degrees. Read
        back per RFC 7946, the result lies inside ``secure`` and inside O.
        """
        if secure.is_empty:
            return shapely.MultiPolygon()
        if not self.frame.geographic:
            return polygonal_part(
                shapely.intersection(secure, self.source if self.source is not None else self.geometry)
            )
        grid = 10.0 ** (-precision)
        # metres that a rounding of the lon/lat coordinates may move a point, with room
        round_m = 3.0 * grid * 111_320.0 * self.frame.scale_max
        # shrink by twice the inverse projection's chord error on the shrunk zone's own
        # edges, plus the rounding: guessed from the sea's chord error (the same
        # projection, the same densification), checked on the one projection made, and
        # redone larger if the zone's edges err more (each try projects once)
        shrink = self.margin_m + round_m + 1e-3
        while True:
            # mitre joins: the erosion lies inside the exact one (at a reflex vertex the
            # mitre corner, or its bevel at mitre_limit x shrink, is at least shrink from
            # the vertex) and adds no arcs, where round joins needed a chord allowance
            # and put 8 vertices on each reflex corner of a staircase zone or a coast
            inner = shapely.buffer(secure, -shrink, join_style="mitre", mitre_limit=2.0)
            if inner.is_empty:
                return shapely.MultiPolygon()
            lonlat, err = self.frame.geometry_to_input_bounded(inner)
            need = 2.0 * err + round_m + 1e-3
            if need <= shrink:
                break
            shrink = max(need, 2.0 * shrink)
        out = shapely.intersection(lonlat, self._export_sea)
        out = shapely.set_precision(out, grid)
        return polygonal_part(out)

    @functools.cached_property
    def _export_sea(self) -> BaseGeometry:
        """The lon/lat sea shrunk by :data:`ROUND_MARGIN_DEG`, that :meth:`export` clips
        to (computed once: every exported frame is clipped to it)."""
        sea = self.source if self.source is not None else self.frame.geometry_to_input(self.geometry)
        # mitre joins: inside the exact erosion and no arcs (see :meth:`export`)
        return shapely.buffer(sea, -ROUND_MARGIN_DEG, join_style="mitre", mitre_limit=2.0)

    @functools.cached_property
    def sea_inside(self) -> BaseGeometry:
        """A metric sea no larger than the true one: ``geometry`` shrunk by twice its
        margin (the true sea lies within the margin of the projected edges), for metric
        outputs that must not claim land."""
        if self.margin_m <= 0:
            return self.geometry
        # mitre joins: inside the exact erosion (round joins' chords cut into its arcs)
        # and no arcs: a third of the vertices for every zone clipped to it
        return shapely.buffer(self.geometry, -2.0 * self.margin_m, join_style="mitre", mitre_limit=2.0)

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
        bad = [k for k, p in enumerate(polys) if not p.is_valid]
        if bad:
            why = shapely.is_valid_reason(polys[bad[0]])
            warn_input(f"{len(bad)} polygon(s) not valid ({why}): repaired with shapely's "
                       "make_valid; check the sea it gives (securezone world --out)", str(path))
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
            return cls.from_lonlat(geom, name=path.stem, mouth=mouth)
        return cls(geometry=geom, name=path.stem, mouth=mouth)


def orient_rfc7946(geom: BaseGeometry) -> BaseGeometry:
    """Exterior rings counter-clockwise, holes clockwise (RFC 7946 section 3.1.6)."""
    if geom.is_empty:
        return geom
    if geom.geom_type == "Polygon":
        return shapely.geometry.polygon.orient(geom, 1.0)
    if geom.geom_type == "MultiPolygon":
        return shapely.MultiPolygon([shapely.geometry.polygon.orient(p, 1.0) for p in geom.geoms])
    return geom


def polygonal_part(geom: BaseGeometry) -> BaseGeometry:
    """The polygonal part of a geometry (an intersection may add lines and points)."""
    if geom.geom_type in ("Polygon", "MultiPolygon"):
        return geom
    polys = [g for g in shapely.get_parts(geom) if g.geom_type in ("Polygon", "MultiPolygon")]
    return shapely.union_all(polys) if polys else shapely.MultiPolygon()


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
