"""One fleet log per format, written with the format's own library, read back through
``securezone observe``: the same secure zone as the same fixes in a CSV.

Positions are multiples of 1e-4 arc-minutes (what NMEA and AIS carry exactly) and times
whole seconds, so every format holds the same fixes; MAVLink's 1e-7 degree integers
move them by at most 5 mm.
"""

from __future__ import annotations

import json
import re
import struct
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

from securezone.cli import main
from securezone.errors import InputError
from securezone.io.logs import ReadOptions, parse_columns, read_log, read_logs
from securezone.proof.run import Run

T0 = datetime(2020, 6, 30, 12, 0, 0, tzinfo=UTC).timestamp()
BBOX = "-4.60,48.30,-4.50,48.36"
ARGS = ["--bbox", BBOX, "--range", "600", "--intruder-speed", "0.5", "--no-progress", "--no-gis"]


def _fleet():
    """Two robots crossing the box at irregular, different times: (t, robot, lon, lat)."""
    rng = np.random.default_rng(7)
    rows = []
    for name, lat0, dlat in (("a", 48.312, 0.0), ("b", 48.345, -0.004)):
        t = np.cumsum(rng.integers(40, 80, 14))
        s = np.linspace(0.0, 1.0, len(t))
        lon = -4.595 + 0.09 * s
        lat = lat0 + dlat * s
        q = 600000.0  # 1e-4 arc-minute
        for tk, lo, la in zip(t, np.round(lon * q) / q, np.round(lat * q) / q, strict=True):
            rows.append((T0 + float(tk), name, float(lo), float(la)))
    return rows


ROWS = _fleet()


def _observe(paths, out: Path, capsys, *extra) -> dict:
    rc = main(["observe", *map(str, paths), *ARGS, "--out", str(out), *extra])
    assert rc == 0, capsys.readouterr().err
    s = json.loads((out / "summary.json").read_text())
    return {
        "area": np.array(s["secure_area_km2"]),
        "times": np.array(s["times_s"]),
        "possible": np.asarray(Run.load(out).possible),  # (K, ny, ceil(nx/8)) packed planes
        "summary": s,
    }


def _iso(t):
    return datetime.fromtimestamp(t, UTC).isoformat().replace("+00:00", "Z")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("csv")
    p = d / "fleet.csv"
    p.write_text(
        "time,vehicle,longitude,latitude\n"
        + "".join(f"{_iso(t)},{r},{lo!r},{la!r}\n" for t, r, lo, la in ROWS)
    )
    rc = main(["observe", str(p), *ARGS, "--out", str(d / "o")])
    assert rc == 0
    s = json.loads((d / "o" / "summary.json").read_text())
    assert s["robots"] == 2 and s["fixes"] == len(ROWS)
    assert s["secure_area_km2"][-1] > 1.0  # the fleet proves something: the comparison means something
    return {
        "area": np.array(s["secure_area_km2"]),
        "times": np.array(s["times_s"]),
        "possible": np.asarray(Run.load(d / "o").possible),
    }


def _same(got, ref):
    np.testing.assert_allclose(got["times"], ref["times"], atol=1e-6)
    assert np.array_equal(got["possible"], ref["possible"])
    np.testing.assert_allclose(got["area"], ref["area"], rtol=1e-12)


def _dm(v: float, pos: str, neg: str, width: int) -> tuple[str, str]:
    a = abs(v)
    deg = int(a)
    return f"{deg:0{width}d}{(a - deg) * 60:07.4f}", pos if v >= 0 else neg


def test_gpx(tmp_path, capsys, reference):
    import gpxpy.gpx

    g = gpxpy.gpx.GPX()
    for name in ("a", "b"):
        trk = gpxpy.gpx.GPXTrack(name=name)
        seg = gpxpy.gpx.GPXTrackSegment()
        trk.segments.append(seg)
        g.tracks.append(trk)
        for t, r, lo, la in ROWS:
            if r == name:
                seg.points.append(gpxpy.gpx.GPXTrackPoint(la, lo, time=datetime.fromtimestamp(t, UTC)))
    p = tmp_path / "fleet.gpx"
    p.write_text(g.to_xml(version="1.1"))
    _same(_observe([p], tmp_path / "o", capsys), reference)


def test_nmea_one_file_per_robot(tmp_path, capsys, reference):
    import pynmea2

    paths = []
    for name in ("a", "b"):
        lines = ["$GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00*74"]  # noise
        for t, r, lo, la in ROWS:
            if r != name:
                continue
            dt = datetime.fromtimestamp(t, UTC)
            hms = dt.strftime("%H%M%S.00")
            lat, ns = _dm(la, "N", "S", 2)
            lon, ew = _dm(lo, "E", "W", 3)
            lines.append(
                str(
                    pynmea2.RMC(
                        "GP",
                        "RMC",
                        (hms, "A", lat, ns, lon, ew, "3.0", "90.0", dt.strftime("%d%m%y"), "", "", "A"),
                    )
                )
            )
            lines.append(
                str(
                    pynmea2.GGA(
                        "GP", "GGA", (hms, lat, ns, lon, ew, "1", "08", "0.9", "0.0", "M", "0.0", "M", "", "")
                    )
                )
            )
        p = tmp_path / f"{name}.nmea"
        p.write_text("\n".join(lines) + "\n")
        paths.append(p)
    _same(_observe(paths, tmp_path / "o", capsys, "--format", "nmea"), reference)


def test_ais_receiver_time_stamps(tmp_path, capsys, reference):
    from pyais import encode_dict
    from pyais.messages import TagBlock

    lines = []
    for t, r, lo, la in ROWS:
        mmsi = {"a": 227000001, "b": 227000002}[r]
        msg = encode_dict(
            {"msg_type": 1, "mmsi": mmsi, "lon": lo, "lat": la}, radio_channel="A", talker_id="AI"
        )[0]
        tag = TagBlock.create(receiver_timestamp=str(int(t)), source_station="rcv1").decode()
        lines.append(f"\\{tag}\\{msg}")
    p = tmp_path / "feed.txt"
    p.write_text("\n".join(lines) + "\n")
    got = _observe([p], tmp_path / "o", capsys)
    assert got["summary"]["robots"] == 2
    _same(got, reference)
    tr = read_log(p)
    assert set(tr.robot) == {"227000001", "227000002"}


@pytest.mark.parametrize("version", [1, 2])
def test_rosbag_navsatfix(tmp_path, capsys, reference, version):
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if version == 1 else Stores.ROS2_HUMBLE)
    Fix = store.types["sensor_msgs/msg/NavSatFix"]
    Status = store.types["sensor_msgs/msg/NavSatStatus"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    path = tmp_path / ("fleet.bag" if version == 1 else "fleet_bag")
    if version == 1:
        from rosbags.rosbag1 import Writer

        writer = Writer(path)
    else:
        from rosbags.rosbag2 import Writer

        writer = Writer(path, version=9)
    with writer:
        conns = {r: writer.add_connection(f"/{r}/fix", Fix.__msgtype__, typestore=store) for r in "ab"}
        other = writer.add_connection("/a/odom_not_read", "std_msgs/msg/String", typestore=store)
        for k, (t, r, lo, la) in enumerate(sorted(ROWS)):
            sec = int(t)
            msg = Fix(
                header=Header(stamp=Time(sec=sec, nanosec=0), frame_id="gps")
                if version == 2
                else Header(seq=k, stamp=Time(sec=sec, nanosec=0), frame_id="gps"),
                status=Status(status=0, service=1),
                latitude=la,
                longitude=lo,
                altitude=0.0,
                position_covariance=np.zeros(9),
                position_covariance_type=0,
            )
            raw = (
                store.serialize_ros1(msg, Fix.__msgtype__)
                if version == 1
                else store.serialize_cdr(msg, Fix.__msgtype__)
            )
            writer.write(conns[r], sec * 10**9 + 5, raw)
        String = store.types["std_msgs/msg/String"]
        s = String(data="x")
        writer.write(
            other,
            int(T0) * 10**9,
            store.serialize_ros1(s, String.__msgtype__)
            if version == 1
            else store.serialize_cdr(s, String.__msgtype__),
        )
    _same(_observe([path], tmp_path / "o", capsys, "--format", "rosbag"), reference)
    only_a = read_log(path, "rosbag", ReadOptions(topic=("/a/fix",)))
    assert set(only_a.robot) == {"a"}


def test_mavlink_tlog(tmp_path, capsys, reference):
    from pymavlink.dialects.v20 import common as mavlink2

    p = tmp_path / "fleet.tlog"
    with open(p, "wb") as f:
        for t, r, lo, la in sorted(ROWS):
            mav = mavlink2.MAVLink(None, srcSystem={"a": 1, "b": 2}[r], srcComponent=1)
            msg = mavlink2.MAVLink_global_position_int_message(
                int((t - T0) * 1000), int(round(la * 1e7)), int(round(lo * 1e7)), 0, 0, 0, 0, 0, 0
            )
            f.write(struct.pack(">Q", int(round(t * 1e6))) + msg.pack(mav))
            hb = mavlink2.MAVLink_heartbeat_message(1, 0, 0, 0, 0, 3)  # other traffic
            f.write(struct.pack(">Q", int(round(t * 1e6))) + hb.pack(mav))
    got = _observe([p], tmp_path / "o", capsys)
    assert set(read_log(p).robot) == {"sys1", "sys2"}
    _same(got, reference)


def test_moos_alog_node_report(tmp_path, capsys, reference):
    # the .alog format has no Python library: it is a whitespace table, written as such
    lines = ["%% LOGFILE  fleet.alog", f"%% LOGSTART  {T0:.2f}", "%% (some header)", ""]
    for t, r, lo, la in sorted(ROWS):
        lines.append(
            f"{t - T0:<12.3f} NODE_REPORT  pNodeReporter  NAME={r},X=0,Y=0,LAT={la!r},LON={lo!r},"
            "SPD=1.5,HDG=90,TYPE=kayak"
        )
        lines.append(f"{t - T0:<12.3f} DESIRED_SPEED  pHelmIvP  1.5")
    p = tmp_path / "fleet.alog"
    p.write_text("\n".join(lines) + "\n")
    _same(_observe([p], tmp_path / "o", capsys), reference)


def test_moos_alog_nav_xy_metric(tmp_path):
    lines = [
        "%% LOGSTART  1000.0",
        "1.0 NAV_X uSimMarine 10.5",
        "1.0 NAV_Y uSimMarine -3.0",
        "2.5 NAV_X uSimMarine 12.0",
        "2.5 NAV_Y uSimMarine -2.0",
    ]
    p = tmp_path / "nav.alog"
    p.write_text("\n".join(lines) + "\n")
    tr = read_logs([p])
    assert not tr.geographic and tr.epoch0 == 1001.0
    np.testing.assert_allclose(tr.t, [0.0, 1.5])
    np.testing.assert_allclose(np.column_stack([tr.x, tr.y]), [[10.5, -3.0], [12.0, -2.0]])
    with_origin = read_logs([p], options=ReadOptions(origin=(48.3, -4.5)))
    assert with_origin.geographic and abs(with_origin.y[0] - 48.3) < 1e-3


def test_marinecadastre_layout_guessed_and_mapped(tmp_path):
    p = tmp_path / "ais.csv"
    p.write_text(
        "BaseDateTime,LON,LAT,MMSI,SOG\n2020-06-30T00:00:00,-74.0,40.5,1,0\n"
        "2020-06-30T00:01:07,-74.01,40.51,1,0\n2020-06-30T00:01:07,-74.0,40.6,2,0\n"
    )
    guessed = read_logs([p])
    mapped = read_logs(
        [p], options=ReadOptions(columns=parse_columns("time=BaseDateTime,robot=MMSI,lon=LON,lat=LAT"))
    )
    for tr in (guessed, mapped):
        assert tr.geographic and tr.epoch0 == datetime(2020, 6, 30, tzinfo=UTC).timestamp()
        np.testing.assert_allclose(tr.t, [0, 67, 67])
        assert list(tr.robot) == ["1", "1", "2"]


def test_epoch_seconds_and_bad_inputs(tmp_path):
    p = tmp_path / "e.csv"
    p.write_text("stamp,id,x,y\n1593475200.5,r1,10,20\n1593475260,r1,11,21\n")
    tr = read_logs([p], options=ReadOptions(columns=parse_columns("time=stamp,robot=id,x=x,y=y")))
    assert tr.epoch0 is None and not tr.geographic  # numbers are seconds, taken as given
    np.testing.assert_allclose(tr.t, [1593475200.5, 1593475260])
    bad = tmp_path / "bad.csv"
    bad.write_text("time,robot,lon,lat\n2020-06-30T00:00:00,a,1,2\nyesterday,a,1,2\n")
    with pytest.raises(InputError, match=r"bad.csv:3: time 'yesterday' is neither"):
        read_logs([bad])
    with pytest.raises(InputError, match="--columns"):
        parse_columns("when=t")
    with pytest.raises(InputError, match="--format"):
        read_log(p, "kml")


def test_missing_library_names_the_extra(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "gpxpy", None)  # "import gpxpy" now raises ImportError
    p = tmp_path / "x.gpx"
    p.write_text("<gpx></gpx>")
    with pytest.raises(InputError, match=r"securezone\[logs\]"):
        read_log(p)


def test_several_files_merge_into_one_fleet(tmp_path, capsys, reference):
    for name in ("a", "b"):
        (tmp_path / f"{name}.csv").write_text(
            "time,robot,lon,lat\n"
            + "".join(f"{_iso(t)},{r},{lo!r},{la!r}\n" for t, r, lo, la in ROWS if r == name)
        )
    _same(_observe([tmp_path / "a.csv", tmp_path / "b.csv"], tmp_path / "o", capsys), reference)


def test_rosbag_odometry_metric_and_nmea_id_field(tmp_path, capsys):
    """Odometry topics are metric tracks; an NMEA line may carry the robot's id before ``$``."""
    import pynmea2
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    Odom = T["nav_msgs/msg/Odometry"]
    fixes = [
        (10 + 7 * k + 3 * i, f"auv{i}", 200.0 + 60.0 * k, 300.0 + 700.0 * i)
        for k in range(20)
        for i in (0, 1)
    ]
    bag = tmp_path / "odom_bag"
    with Writer(bag, version=9) as w:
        conns = {
            r: w.add_connection(f"/{r}/odom", Odom.__msgtype__, typestore=store) for r in ("auv0", "auv1")
        }
        for t, r, x, y in sorted(fixes):
            stamp = T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=0)
            pose = T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=0, y=0, z=0, w=1),
                ),
                covariance=np.zeros(36),
            )
            tw = T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](
                    linear=T["geometry_msgs/msg/Vector3"](x=0, y=0, z=0),
                    angular=T["geometry_msgs/msg/Vector3"](x=0, y=0, z=0),
                ),
                covariance=np.zeros(36),
            )
            msg = Odom(
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="odom"),
                child_frame_id="base",
                pose=pose,
                twist=tw,
            )
            w.write(conns[r], int(t) * 10**9, store.serialize_cdr(msg, Odom.__msgtype__))
    csvp = tmp_path / "odom.csv"
    csvp.write_text("t,robot,x,y\n" + "".join(f"{t - 10},{r},{x!r},{y!r}\n" for t, r, x, y in fixes))
    args = [
        "--bbox",
        "0,0,2000,1500",
        "--range",
        "250",
        "--intruder-speed",
        "0.5",
        "--no-progress",
        "--no-gis",
    ]
    assert main(["observe", str(bag), *args, "--out", str(tmp_path / "b")]) == 0
    assert main(["observe", str(csvp), *args, "--out", str(tmp_path / "c")]) == 0
    a, b = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("b", "c"))
    assert a["time_origin_posix_s"] == 10.0 and b["time_origin_posix_s"] is None
    np.testing.assert_allclose(a["times_s"], b["times_s"])
    np.testing.assert_allclose(a["secure_area_km2"], b["secure_area_km2"], rtol=1e-12)
    assert a["secure_area_km2"][-1] > 0.2
    # NMEA: one file, the robot named before each sentence
    lines = []
    for t, r, lo, la in ROWS:
        dt = datetime.fromtimestamp(t, UTC)
        lat, ns = _dm(la, "N", "S", 2)
        lon, ew = _dm(lo, "E", "W", 3)
        lines.append(
            f"{r},"
            + str(
                pynmea2.RMC(
                    "GP",
                    "RMC",
                    (
                        dt.strftime("%H%M%S.00"),
                        "A",
                        lat,
                        ns,
                        lon,
                        ew,
                        "3.0",
                        "90.0",
                        dt.strftime("%d%m%y"),
                        "",
                        "",
                        "A",
                    ),
                )
            )
        )
    p = tmp_path / "fleet.nmea"
    p.write_text("\n".join(lines) + "\n")
    tr = read_log(p)
    assert sorted(set(tr.robot)) == ["a", "b"] and len(tr.t) == len(ROWS)
    np.testing.assert_allclose(np.sort(tr.t), np.sort([r[0] for r in ROWS]))


def test_cli_errors_are_one_line_exit_2_and_write_nothing(tmp_path, capsys, monkeypatch):
    import sys

    gpx = tmp_path / "x.gpx"
    gpx.write_text("<gpx></gpx>")
    monkeypatch.setitem(sys.modules, "gpxpy", None)
    cases = [
        (
            [str(gpx)],
            r"x\.gpx: reading gpx logs needs the Python package gpxpy: pip install 'securezone\[logs\]'",
        ),
        ([str(gpx), "--format", "kml"], r"--format 'kml'"),
        ([str(gpx), "--columns", "when=t"], r"--columns 'when=t'"),
        ([str(gpx), "--sample-period", "5000"], r"no position fixes|needs the Python package"),
    ]
    for k, (args, msg) in enumerate(cases):
        out = tmp_path / f"o{k}"
        rc = main(["observe", *args, *ARGS, "--out", str(out)])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and len(err.splitlines()) == 1, err
        assert re.search(msg, err), err
        assert not out.exists()


def test_ais_repeats_from_two_receivers_are_one_fix(tmp_path):
    from pyais import encode_dict
    from pyais.messages import TagBlock

    msg = encode_dict({"msg_type": 18, "mmsi": 227000009, "lon": -4.55, "lat": 48.33}, talker_id="AI")[0]
    lines = [
        f"\\{TagBlock.create(receiver_timestamp=str(int(T0)), source_station=s).decode()}\\{msg}"
        for s in ("rcv1", "rcv2")
    ]
    lines.append(f"2020-06-30T12:00:30Z {msg}")  # a receiver writing ISO times instead
    lines.append(msg)  # no time at all: refused, not guessed
    p = tmp_path / "two.ais"
    p.write_text("\n".join(lines[:3]) + "\n")
    tr = read_logs([p])
    np.testing.assert_allclose(tr.t, [0.0, 30.0])
    assert tr.epoch0 == T0 and set(tr.robot) == {"227000009"}
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"two.ais:4: AIS report without a receiver time stamp"):
        read_logs([p])


def test_sample_period_through_the_cli(tmp_path, capsys):
    p = tmp_path / "fleet.csv"
    p.write_text("time,robot,lon,lat\n" + "".join(f"{_iso(t)},{r},{lo!r},{la!r}\n" for t, r, lo, la in ROWS))
    got = _observe([p], tmp_path / "o", capsys, "--sample-period", "60")
    s = got["summary"]
    span = max(r[0] for r in ROWS) - min(r[0] for r in ROWS)
    assert s["sample_period_s"] == 60 and 0 < s["fix_delay_max_s"] < 60
    assert s["range_loss_m"] == pytest.approx(0.5 * s["fix_delay_max_s"])
    assert s["samples"] <= span // 60 + 2 and np.all(np.diff(s["times_s"]) >= 60 - 1e-9)
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run["position_error"] == pytest.approx(s["range_loss_m"])  # escape and audit see the shrink
    assert main(["observe", str(p), *ARGS, "--out", str(tmp_path / "x"), "--sample-period", "1200"]) == 2
    assert "--sample-period 1200 s" in capsys.readouterr().err
