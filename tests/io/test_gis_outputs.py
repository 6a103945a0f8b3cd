"""GIS layers and the report of ``securezone observe``, opened back with the reading
libraries (pyogrio, rasterio, lxml for KML) and a headless Chromium.

The secure-zone geometry is checked against what the run stored for escape and audit
(``run.npz``: the possible sets) and against the world: nothing written as secure lies
outside O, and the layers' times are the run's sample times.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest
import shapely
from pyproj import CRS
from test_logs_roundtrip import BBOX, ROWS, _iso

from securezone.cli import main
from securezone.io.gis import LAYERS, NODATA
from securezone.proof.run import Run

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def lonlat_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("gis")
    p = d / "fleet.csv"
    p.write_text("time,robot,lon,lat\n" + "".join(f"{_iso(t)},{r},{lo!r},{la!r}\n" for t, r, lo, la in ROWS))
    out = d / "o"
    rc = main(
        [
            "observe",
            str(p),
            "--bbox",
            BBOX,
            "--range",
            "600",
            "--intruder-speed",
            "0.5",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert rc == 0
    return out


def _inner_at(out: Path, k: int) -> tuple[np.ndarray, dict]:
    run = json.loads((out / "run.json").read_text())
    z = np.load(out / "run.npz")
    g = run["grid"]
    possible = np.unpackbits(Run.load(out).possible[k], axis=-1, count=g["nx"]).astype(bool)
    world = shapely.from_wkb(z["world_wkb"].tobytes())
    return possible, {"grid": g, "world": world, "crs": run["crs"], "times": z["times"]}


def test_gpkg_layers_crs_bounds_and_times(lonlat_run):
    import pyogrio
    import pyogrio.raw

    out = lonlat_run
    s = json.loads((out / "summary.json").read_text())
    path = out / "secure_zone.gpkg"
    assert [name for name, _ in pyogrio.list_layers(path)] == list(LAYERS)
    _, rec = _inner_at(out, -1)
    world = rec["world"]
    for layer in LAYERS:
        info = pyogrio.read_info(path, layer=layer)
        assert CRS.from_user_input(info["crs"]).equals(CRS.from_wkt(rec["crs"])), layer
        assert {"t_start", "t_end", "t_s"} <= set(info["fields"]), layer
        assert info["dtypes"][list(info["fields"]).index("t_start")].startswith("datetime64"), layer
    meta, _, geom, fields = pyogrio.raw.read(path, layer="secure_zone")
    names = list(meta["fields"])
    t_s = fields[names.index("t_s")]
    np.testing.assert_allclose(t_s, s["times_s"])  # 28 samples: every one is a feature
    t_start = fields[names.index("t_start")].astype("datetime64[ms]")
    t_end = fields[names.index("t_end")].astype("datetime64[ms]")
    first = datetime.fromtimestamp(s["time_origin_posix_s"] + s["times_s"][0], UTC).replace(tzinfo=None)
    assert t_start[0] == np.datetime64(first, "ms")
    assert np.all(t_end[:-1] == t_start[1:]) and np.all(t_end >= t_start)
    # stored as UTC (GeoPackage text with Z), which QGIS reads without a local-time shift
    _, _, _, as_text = pyogrio.raw.read(path, layer="secure_zone", datetime_as_string=True)
    assert all(v.endswith("Z") for v in as_text[names.index("t_start")])
    assert s["time_origin_posix_s"] == min(t for t, *_ in ROWS)
    zones = shapely.from_wkb(geom)
    # never more than O, and the area of the guaranteed cells at every time
    for k, z in enumerate(zones):
        assert shapely.difference(z, world).area < 1e-6 * max(z.area, 1.0)
        # the layer is kept inside the true sea (World.sea_inside): never more than proved,
        # and less only by the projection's margin along the coast
        assert z.area / 1e6 <= s["secure_area_km2"][k] * (1 + 1e-9) + 1e-9
        assert z.area / 1e6 >= s["secure_area_km2"][k] * (1 - 1e-3) - 1e-9
    # the last feature is the secure zone that escape and audit read from run.npz
    possible, rec = _inner_at(out, -1)
    g = rec["grid"]
    cx = g["x0"] + (np.arange(g["nx"]) + 0.5) * g["h"]
    cy = g["y0"] + (np.arange(g["ny"]) + 0.5) * g["h"]
    X, Y = np.meshgrid(cx, cy)
    inside = shapely.contains_xy(zones[-1], X, Y)
    assert inside.any() and not (inside & possible).any()
    # the other layers: bounds inside the world box, one detection per fix
    ext = world.bounds
    for layer in ("possible_set", "tracks"):
        b = pyogrio.read_info(path, layer=layer, force_total_bounds=True)["total_bounds"]
        assert b[0] >= ext[0] - 1 and b[1] >= ext[1] - 1 and b[2] <= ext[2] + 1 and b[3] <= ext[3] + 1
    assert pyogrio.read_info(path, layer="detections")["features"] == len(ROWS)
    assert pyogrio.read_info(path, layer="tracks")["features"] == len(ROWS) - 2


def test_geotiff_bands_crs_and_land_nodata(lonlat_run):
    import rasterio

    out = lonlat_run
    s = json.loads((out / "summary.json").read_text())
    possible, rec = _inner_at(out, -1)
    g = rec["grid"]
    with rasterio.open(out / "secure_zone.tif") as ds:
        assert ds.count == 3 and ds.descriptions == ("inner", "outer", "first_secure_s")
        assert CRS.from_user_input(ds.crs.to_wkt()).equals(CRS.from_wkt(rec["crs"]))
        assert ds.nodata == NODATA and ds.res == (g["h"], g["h"])
        assert ds.bounds.left == pytest.approx(g["x0"]) and ds.bounds.bottom == pytest.approx(g["y0"])
        inner, outer, first = (ds.read(k)[::-1] for k in (1, 2, 3))
    sea = inner != NODATA
    assert np.array_equal(inner == 1, sea & ~possible)  # the possible set of run.npz, complemented
    assert np.all((inner == 1) <= (outer == 1))
    assert (inner[sea] == 1).sum() * g["h"] ** 2 / 1e6 == pytest.approx(s["secure_area_km2"][-1], rel=0.05)
    # first proven secure: a sample time, not after the last, set where the cell is secure now
    ok = ~np.isnan(first) & sea
    assert np.isin(first[ok], np.asarray(s["times_s"], np.float32)).all()
    assert np.all(ok[inner == 1])
    # land: cells of the covering grid that touch no sea are nodata in every band
    world = rec["world"]
    cx = g["x0"] + (np.arange(g["nx"]) + 0.5) * g["h"]
    cy = g["y0"] + (np.arange(g["ny"]) + 0.5) * g["h"]
    X, Y = np.meshgrid(cx, cy)
    far = ~shapely.intersects_xy(world.buffer(g["h"]), X, Y)
    assert far.any() and np.all(inner[far] == NODATA) and np.all(first[far] == NODATA)


def test_kml_has_timespans(lonlat_run):
    from lxml import etree

    doc = etree.parse(str(lonlat_run / "secure_zone.kml"))
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    begins = doc.findall(".//k:TimeSpan/k:begin", ns)
    assert begins and begins[0].text.endswith("Z")
    lon = [float(c.split(",")[0]) for e in doc.findall(".//k:coordinates", ns) for c in e.text.split()]
    assert -4.61 < min(lon) and max(lon) < -4.49
    # the last time's polygons, back in the metric frame: inside O, and the summary's area
    from pyproj import Transformer

    _, rec = _inner_at(lonlat_run, -1)
    to_m = Transformer.from_crs("EPSG:4326", CRS.from_wkt(rec["crs"]), always_xy=True)
    last = doc.findall(".//k:Folder", ns)[-1]
    polys = []
    for pm in last.findall(".//k:Polygon", ns):
        rings = [
            [tuple(map(float, c.split(",")[:2])) for c in r.text.split()]
            for r in pm.findall(".//k:coordinates", ns)
        ]
        polys.append(shapely.Polygon(rings[0], rings[1:]))
    g = shapely.transform(
        shapely.union_all(polys), lambda c: np.column_stack(to_m.transform(c[:, 0], c[:, 1]))
    )
    s = json.loads((lonlat_run / "summary.json").read_text())
    # World.export shrinks lon/lat zones by the inverse projection's error (centimetres)
    assert s["secure_area_km2"][-1] * (1 - 1e-3) <= g.area / 1e6 <= s["secure_area_km2"][-1] * (1 + 1e-4)
    assert shapely.difference(g, rec["world"]).area < 1e-6 * g.area


def _observe_patrol(out, crs: str) -> int:
    """`securezone observe` of the example patrol on a metric box, with ``--crs``."""
    return main(["observe", str(ROOT / "examples" / "patrol.csv"), "--range", "900",
                 "--intruder-speed", "1", "--bbox", "0,0,20000,8000", "--crs", crs,
                 "--out", str(out), "--no-progress"])


def test_metric_run_carries_the_given_crs(tmp_path, capsys):
    import pyogrio
    import rasterio

    out = tmp_path / "m"
    rc = _observe_patrol(out, "EPSG:32630")
    assert rc == 0, capsys.readouterr().err
    with rasterio.open(out / "secure_zone.tif") as ds:
        assert ds.crs.to_epsg() == 32630
    assert (
        CRS.from_user_input(pyogrio.read_info(out / "secure_zone.gpkg", layer="secure_zone")["crs"]).to_epsg()
        == 32630
    )
    assert not (out / "secure_zone.kml").exists()  # KML is lon/lat only
    assert _observe_patrol(tmp_path / "x", "EPSG:nope") == 2
    assert not (tmp_path / "x").exists()


def test_report_is_self_contained(lonlat_run):
    page = (lonlat_run / "report.html").read_text()
    # no external script, style sheet, image or frame: plotly's JavaScript is inline
    assert not re.search(r"<(script|link|img|iframe)[^>]*(src|href)\s*=", page)
    assert page.count("<script") >= 2
    assert "securezone-map" in page and "securezone-area" in page and "intruder_speed_mps" in page


_HOOK = """<script>window.__errors=[];
window.addEventListener('error',function(e){__errors.push(String(e.message))});
var _ce=console.error;
console.error=function(){__errors.push(Array.from(arguments).join(' '));_ce.apply(console,arguments)};
/* headless Chromium under a virtual time budget schedules animation frames erratically:
   frames on a timer, as a display would give them */
window.requestAnimationFrame=function(cb){return setTimeout(function(){cb(performance.now())},16)};
window.cancelAnimationFrame=function(id){clearTimeout(id)};
</script>"""
_DRIVE = """<script>
setTimeout(function(){
 var out={errors:window.__errors}, gd, img, tries=0;
 try{
  gd=document.getElementById('securezone-map');
  img=function(){var i=gd.querySelector('.hm image');return i?i.getAttribute('href'):null};
  out.before=img(); out.title0=gd.layout.title.text;
  gd.on('plotly_animatingframe',function(e){out.frame=e.name});
  var rail=gd.querySelector('.slider-rail-touch-rect'); var b=rail.getBoundingClientRect();
  var x=b.right-2, y=(b.top+b.bottom)/2;  /* a click at the right end of the slider */
  rail.dispatchEvent(new MouseEvent('mousedown',{bubbles:true,clientX:x,clientY:y,view:window,buttons:1}));
  gd.dispatchEvent(new MouseEvent('mouseup',{bubbles:true,clientX:x,clientY:y,view:window}));
 }catch(e){out.errors.push('driver: '+e)}
 var done=function(){
  try{ var a=img(); out.title1=gd.layout.title.text; out.changed=out.before!==a;
       out.after=!!a; out.before=!!out.before;
       out.resources=performance.getEntriesByType('resource').map(function(e){return e.name});
  }catch(e){out.errors.push('driver: '+e)}
  var pre=document.createElement('pre');pre.id='sz-result';pre.textContent=JSON.stringify(out);
  document.body.appendChild(pre);
 };
 var poll=function(){ if((out.frame && img()!==out.before) || ++tries>100){setTimeout(done,200)}
                      else{setTimeout(poll,100)} };
 poll();
},1000);
</script>"""


@pytest.mark.browser
@pytest.mark.skipif(shutil.which("chromium") is None, reason="needs chromium (apt-get install chromium)")
def test_report_in_headless_chromium(lonlat_run, tmp_path):
    """The page loads with no console error and the slider changes the drawn time."""
    page = (lonlat_run / "report.html").read_text()
    page = page.replace("<head>", "<head>" + _HOOK, 1).replace("</body>", _DRIVE + "</body>", 1)
    probe = tmp_path / "probe.html"
    probe.write_text(page)
    r = subprocess.run(
        # every network request goes to a dead proxy; the page lists what it tried to fetch
        [
            "chromium",
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-begin-frame-control",
            "--proxy-server=127.0.0.1:9",
            "--proxy-bypass-list=<-loopback>",
            "--virtual-time-budget=20000",
            "--dump-dom",
            probe.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    m = re.search(r'<pre id="sz-result">(.*?)</pre>', r.stdout)
    assert m, r.stderr[-2000:]
    res = json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    s = json.loads((lonlat_run / "summary.json").read_text())
    last = f"{s['times_s'][-1]:g}"
    assert res["errors"] == [], res
    assert res["resources"] == []  # nothing fetched, not even a failed request
    assert res["title0"].startswith(f"t = {s['times_s'][0]:g} s")
    assert res.get("frame") == last, res
    assert res["title1"].startswith(f"t = {last} s")
    assert res["before"] and res["after"] and res["changed"]


def test_python_api_three_lines(lonlat_run, tmp_path):
    """README's three lines give the CLI's secure zone."""
    import pyogrio.raw

    from securezone.api import observe, read_logs

    run = observe(
        read_logs([lonlat_run.parent / "fleet.csv"]),
        range_m=600,
        intruder_speed=0.5,
        bbox=tuple(map(float, BBOX.split(","))),
    )
    run.save_gpkg(tmp_path / "secure_zone.gpkg")
    s = json.loads((lonlat_run / "summary.json").read_text())
    np.testing.assert_allclose(run.secure_area_km2, s["secure_area_km2"], rtol=1e-12)
    _, _, geom, _ = pyogrio.raw.read(tmp_path / "secure_zone.gpkg", layer="secure_zone")
    a = shapely.from_wkb(geom[-1]).area / 1e6  # inside the true sea: at most what was proved
    assert s["secure_area_km2"][-1] * (1 - 1e-3) <= a <= s["secure_area_km2"][-1] * (1 + 1e-9)
