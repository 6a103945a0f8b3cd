"""The built-in biscay world, the GSHHS reader and ``securezone world``.

Areas are checked with two independent measures: the geodesic area of the lon/lat
polygon on the WGS 84 ellipsoid (pyproj.Geod) and the planar area in the world's
own Lambert azimuthal equal-area frame.
"""

from __future__ import annotations

import importlib.resources
import json
import struct

import numpy as np
import pytest
import shapely
from pyproj import Geod
from shapely.geometry import shape

from securezone.cli import main
from securezone.errors import InputError
from securezone.world import coastlines as gshhs
from securezone.world.sea import BUILTIN_WORLDS, World, builtin_world, load_world

GEOD = Geod(ellps="WGS84")
ORTEGAL = (-(7 + 52 / 60), 43 + 46 / 60)
PENMARCH = (-(4 + 22 / 60), 47 + 48 / 60)
BISCAY_KM2 = 176_300.0

needs_gshhs = pytest.mark.skipif(
    "i" not in gshhs.available_resolutions(),
    reason="needs the world extra: pip install 'securezone[world]'",
)


def _biscay_features() -> list[dict]:
    res = importlib.resources.files("securezone") / "data" / "biscay.geojson"
    return json.loads(res.read_text())["features"]


def _sea_and_mouth():
    feats = _biscay_features()
    sea = [shape(f["geometry"]) for f in feats if f["geometry"]["type"].endswith("Polygon")]
    mouth = [shape(f["geometry"]) for f in feats if (f.get("properties") or {}).get("mouth")]
    assert len(sea) == 1 and len(mouth) == 1
    return sea[0], mouth[0]


def _ring_ccw(coords) -> bool:
    return shapely.LinearRing(coords).is_ccw


# --- the built-in world -------------------------------------------------------------------
def test_biscay_geodesic_area():
    sea, _ = _sea_and_mouth()
    area, _ = GEOD.geometry_area_perimeter(sea)  # RFC 7946 winding: positive
    assert area > 0
    assert abs(area / 1e6 - BISCAY_KM2) < 0.01 * BISCAY_KM2


def test_biscay_metric_area_matches_geodesic():
    w = builtin_world("biscay")
    assert w.frame.geographic and w.name == "biscay"
    assert abs(w.area / 1e6 - BISCAY_KM2) < 0.01 * BISCAY_KM2
    sea, _ = _sea_and_mouth()
    geodesic = abs(GEOD.geometry_area_perimeter(sea)[0])
    assert abs(w.area - geodesic) < 1e-4 * geodesic  # equal-area frame: same area
    assert 0.999 < w.frame.scale_min <= 1 <= w.frame.scale_max < 1.001


def test_biscay_valid_with_islands_as_holes():
    sea, _ = _sea_and_mouth()
    assert sea.geom_type == "Polygon" and sea.is_valid
    assert len(sea.interiors) > 100  # GSHHS high: 141 islands
    w = builtin_world("biscay")
    assert w.geometry.is_valid and gshhs.count_holes(w.geometry) == len(sea.interiors)
    # RFC 7946: exterior counter-clockwise, holes clockwise
    assert _ring_ccw(sea.exterior.coords)
    assert not any(_ring_ccw(r.coords) for r in sea.interiors)
    # an island is a hole: Belle-Île (47.33N 3.18W) is not sea, the water beside it is
    assert not sea.covers(shapely.Point(-3.18, 47.33))
    assert sea.covers(shapely.Point(-3.0, 47.2))
    # a point on land (Bordeaux) and one outside the mouth (west of Ortegal) are out
    assert not sea.covers(shapely.Point(-0.58, 44.84))
    assert not sea.covers(shapely.Point(-9.0, 44.5))


def test_biscay_mouth_line():
    sea, mouth = _sea_and_mouth()
    (lon0, lat0), (lon1, lat1) = mouth.coords[0], mouth.coords[-1]
    d0 = GEOD.inv(lon0, lat0, *ORTEGAL)[2]
    d1 = GEOD.inv(lon1, lat1, *PENMARCH)[2]
    assert d0 < 2000 and d1 < 2000
    # it lies on the geodesic Ortegal-Penmarc'h and on the sea's boundary
    geo = gshhs.geodesic_points(ORTEGAL, PENMARCH, spacing_m=1000.0)
    w = builtin_world("biscay")
    line_m = w.frame.geometry_to_metric(shapely.LineString(geo))
    assert w.mouth is not None
    assert shapely.distance(line_m, shapely.points(w.mouth.coords)).max() < 1
    assert shapely.distance(w.geometry.boundary, shapely.points(w.mouth.coords)).max() < 1
    assert 0.95 * 523e3 < w.mouth.length < 1.01 * 523e3


def test_biscay_properties_and_licence():
    props = _biscay_features()[0]["properties"]
    assert props["licence"] == "LGPL-3.0-or-later"
    assert "GSHHG" in props["source"] and props["resolution"] in gshhs.RESOLUTIONS
    assert abs(props["area_km2"] - BISCAY_KM2) < 0.01 * BISCAY_KM2
    lic = importlib.resources.files("securezone") / "data" / props["licence_file"]
    text = lic.read_text()
    assert "LGPL-3.0-or-later" in text and "GNU LESSER GENERAL PUBLIC LICENSE" in text


def test_load_world():
    assert "biscay" in BUILTIN_WORLDS
    assert load_world("biscay") is builtin_world("biscay")
    with pytest.raises(InputError, match="neither a built-in world"):
        load_world("atlantis")
    with pytest.raises(InputError, match="unknown built-in world"):
        builtin_world("atlantis")


def test_load_world_from_path(tmp_path):
    p = tmp_path / "square.geojson"
    p.write_text(json.dumps({"type": "Polygon", "coordinates": [[[0, 0], [1000, 0], [1000, 500],
                                                                   [0, 500], [0, 0]]]}))
    w = load_world(str(p))
    assert w.area == pytest.approx(500_000) and w.name == "square"


# --- World.from_geojson errors ---------------------------------------------------------------
def test_from_geojson_bad_json(tmp_path):
    p = tmp_path / "bad.geojson"
    p.write_text('{"type": "FeatureCollection",\n "features": [\n  {oops}\n]}')
    with pytest.raises(InputError) as e:
        World.from_geojson(p)
    assert e.value.path == str(p) and e.value.line == 3 and "not valid JSON" in str(e.value)


def test_from_geojson_no_polygon(tmp_path):
    p = tmp_path / "line.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"mouth": True},
         "geometry": {"type": "LineString", "coordinates": [[0, 0], [1, 1]]}}]}))
    with pytest.raises(InputError, match="no Polygon or MultiPolygon") as e:
        World.from_geojson(p)
    assert str(p) in str(e.value)


def test_from_geojson_missing(tmp_path):
    with pytest.raises(InputError, match="not found"):
        World.from_geojson(tmp_path / "nope.geojson")


# --- the GSHHS reader on synthetic files ----------------------------------------------------
ISLAND = [(-1.0, 50.0), (1.0, 50.0), (1.0, 51.0), (-1.0, 51.0), (-1.0, 50.0)]  # crosses 0°
LAKE = [(-0.5, 50.25), (0.5, 50.25), (0.5, 50.75), (-0.5, 50.75), (-0.5, 50.25)]
FAR = [(100.0, -10.0), (101.0, -10.0), (101.0, -9.0), (100.0, -10.0)]


def test_native_reader(tmp_path):
    p = tmp_path / "gshhs_t.b"
    gshhs.write_native(p, [(1, ISLAND), (2, LAKE), (1, FAR)])
    raw = p.read_bytes()
    # big-endian header of 11 int32, level in flag & 255, points in micro-degrees, x in [0, 360)
    pid, n, flag, west, east, south, north, *_ = struct.unpack_from(">11i", raw, 0)
    assert (pid, n, flag & 255, south, north) == (0, 5, 1, 50_000_000, 51_000_000)
    assert struct.unpack_from(">2i", raw, 44) == (359_000_000, 50_000_000)
    polys = gshhs.read_gshhs(p)
    assert [q.level for q in polys] == [1, 2, 1]
    np.testing.assert_allclose(polys[0].lonlat, ISLAND, atol=1e-9)  # back to [-180, 180)
    np.testing.assert_allclose(polys[2].lonlat, FAR, atol=1e-9)
    assert [q.level for q in gshhs.read_gshhs(p, bbox=(-5, 45, 5, 55))] == [1, 2]
    assert [q.id for q in gshhs.read_gshhs(p, levels=[1])] == ["0", "2"]
    # a ring around the South Pole (Antarctica in the native files) is closed through it
    gshhs.write_native(tmp_path / "pole.b", [(5, [(0, -70), (90, -70), (180, -70), (270, -70)])])
    (ant,) = gshhs.read_gshhs(tmp_path / "pole.b")
    ring = shapely.Polygon(ant.lonlat)
    assert ant.level == 5 and ring.is_valid and ant.bounds == (0.0, -90.0, 360.0, -70.0)
    land = gshhs.land_geometry((-180, -89, 180, -60), source=tmp_path / "pole.b")
    assert land.area == pytest.approx(360 * 19)
    (tmp_path / "short.b").write_bytes(raw[:60])
    with pytest.raises(InputError, match="not a native GSHHS"):
        gshhs.read_gshhs(tmp_path / "short.b")


def test_basemap_reader(tmp_path):
    dat, meta = tmp_path / "gshhs_t.dat", tmp_path / "gshhsmeta_t.dat"
    blobs, lines, off = [], [], 0
    for k, (level, ring) in enumerate([(1, ISLAND), (2, LAKE)]):
        b = np.asarray(ring, "<f4").tobytes()
        lat = [y for _, y in ring]
        lines.append(f"{level} 1234.5 {len(ring)} {min(lat):.5f} {max(lat):.5f} {off} {len(b)} {k}")
        blobs.append(b)
        off += len(b)
    dat.write_bytes(b"".join(blobs))
    meta.write_text("\n".join(lines) + "\n")
    polys = gshhs.read_gshhs(dat)  # finds gshhsmeta_t.dat next to it
    assert [(q.id, q.level, q.area_km2) for q in polys] == [("0", 1, 1234.5), ("1", 2, 1234.5)]
    np.testing.assert_allclose(polys[1].lonlat, LAKE, atol=1e-6)
    assert gshhs.read_gshhs(dat, bbox=(10, 10, 20, 20)) == []
    meta.write_text(lines[0].replace(" 40 0", " 400 0") + "\n")
    with pytest.raises(InputError, match="do not fit"):
        gshhs.read_gshhs(dat)


def test_sea_polygon_synthetic(tmp_path):
    p = tmp_path / "gshhs_t.b"
    gshhs.write_native(p, [(1, ISLAND), (2, LAKE), (1, FAR)])
    box = (-2.0, 49.0, 2.0, 52.0)
    sea = gshhs.sea_polygon(box, source=p)
    assert sea.is_valid and gshhs.count_holes(sea) == 1  # the island; its lake is not sea
    assert sea.area == pytest.approx(12.0 - 2.0)
    assert not sea.covers(shapely.Point(0.0, 50.5))  # in the lake: land side
    with pytest.raises(InputError, match="all land"):
        gshhs.sea_polygon((-0.9, 50.1, 0.9, 50.2), source=p)


def test_close_sea_keeps_the_bay(tmp_path):
    # a U-shaped coast: the bay is x in [1, 2], y in [1, 3]; a notch in the east arm
    # (open to the east) is crossed by the line's extension and must not be kept
    u = [(0, 0), (3, 0), (3, 2.3), (2.4, 2.3), (2.4, 2.7), (3, 2.7), (3, 3), (2, 3), (2, 1),
         (1, 1), (1, 3), (0, 3), (0, 0)]
    islet = [(1.4, 1.4), (1.6, 1.4), (1.6, 1.6), (1.4, 1.6), (1.4, 1.4)]
    p = tmp_path / "gshhs_u.b"
    gshhs.write_native(p, [(1, u), (1, islet)])
    close = (1.0, 2.5, 2.0, 2.5)
    bay = gshhs.sea_polygon((0.5, 0.5, 3.5, 3.2), close, source=p)
    assert bay.geom_type == "Polygon" and bay.is_valid and len(bay.interiors) == 1
    x0, y0, x1, y1 = bay.bounds
    assert (x0, y0, x1) == pytest.approx((1, 1, 2)) and 2.5 <= y1 < 2.501  # geodesic bulge
    assert bay.area == pytest.approx(1.5 - 0.04, rel=1e-3)
    mouth = gshhs.mouth_line(bay, close)
    assert mouth is not None
    assert np.allclose(np.asarray(mouth.coords)[[0, -1]][:, 0].tolist(), [1, 2]) or np.allclose(
        np.asarray(mouth.coords)[[-1, 0]][:, 0].tolist(), [1, 2])
    with pytest.raises(InputError, match="centre lies on the line"):
        gshhs.sea_polygon((0.5, 0.5, 2.5, 4.5), (1.5, 0.5, 1.5, 4.5), source=p)
    with pytest.raises(InputError, match="does not cross the box"):
        gshhs.sea_polygon((0.5, 0.5, 3.5, 3.2), (10, 20, 11, 21), source=p)


def test_geodesic_points_end_at_the_capes():
    xy = gshhs.geodesic_points(ORTEGAL, PENMARCH, spacing_m=5000.0, extend_m=20_000.0)
    steps = GEOD.inv(xy[:-1, 0], xy[:-1, 1], xy[1:, 0], xy[1:, 1])[2]
    assert steps.max() <= 5000.0 + 1e-6
    assert np.isclose(xy, ORTEGAL).all(axis=1).any() and np.isclose(xy, PENMARCH).all(axis=1).any()


# --- securezone world -------------------------------------------------------------------------
@needs_gshhs
def test_cli_world_channel_islands(tmp_path, capsys):
    out = tmp_path / "ci.geojson"
    rc = main(["world", "--bbox", "-2.8,49.1,-1.9,49.8", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    data = json.loads(out.read_text())
    sea = shape(data["features"][0]["geometry"])
    assert sea.is_valid and gshhs.count_holes(sea) >= 3  # Jersey, Guernsey, Alderney, Sark...
    assert not sea.covers(shapely.Point(-2.13, 49.21))  # Jersey
    assert sea.covers(shapely.Point(-2.4, 49.35))
    props = data["features"][0]["properties"]
    assert props["licence"] == "LGPL-3.0-or-later" and props["resolution"] == "i"
    assert abs(GEOD.geometry_area_perimeter(sea)[0] / 1e6 - props["area_km2"]) < 1e-2
    assert "islands" in capsys.readouterr().out


@needs_gshhs
def test_cli_world_close_writes_mouth(tmp_path):
    # the Rade de Brest closed across the Goulet
    out = tmp_path / "rade.geojson"
    rc = main(["world", "--bbox", "-4.75,48.2,-4.1,48.5", "--close", "-4.56,48.32,-4.56,48.36",
               "--resolution", "i", "--out", str(out)])
    assert rc == 0
    feats = json.loads(out.read_text())["features"]
    sea = shape(feats[0]["geometry"])
    # one polygon: the meridian's extension also cuts the Bay of Douarnenez, which is dropped
    assert sea.geom_type == "Polygon" and sea.is_valid
    assert sea.bounds[0] == pytest.approx(-4.56) and sea.bounds[1] > 48.21  # not the box edge
    w = World.from_geojson(out)
    assert w.mouth is not None and 1500 < w.mouth.length < 2500  # the Goulet: about 2 km
    assert 100e6 < w.area < 250e6
    assert feats[1]["properties"]["mouth"] is True


def test_cli_world_errors(tmp_path, capsys, monkeypatch):
    out = tmp_path / "x.geojson"
    assert main(["world", "--bbox", "1,2,3", "--out", str(out)]) == 2
    assert main(["world", "--bbox", "5,2,1,3", "--out", str(out)]) == 2
    assert main(["world", "--bbox", "1,2,3,4", "-r", "z", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(e.startswith("securezone: error:") for e in err)
    # without the data package: one line naming the extra
    monkeypatch.setattr(gshhs.importlib.util, "find_spec", lambda name: None)
    assert main(["world", "--bbox", "1,2,3,4", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'securezone[world]'" in err[0]
    assert not out.exists()
