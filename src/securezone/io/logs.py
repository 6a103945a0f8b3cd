"""Fleet logs in the formats robots and vessels already write, read into :class:`Tracks`.

Every reader uses the format's own, well-kept library (gpxpy, pynmea2, pyais,
rosbags, pymavlink); the CSV reader uses :mod:`csv` with a column mapping; MOOS
``.alog`` files (a plain ``TIME VAR SOURCE VALUE`` table with no Python library) are
split on whitespace. The heavy libraries live in the extra ``securezone[logs]``; a
missing one gives a one-line :class:`InputError` naming it.

Times
-----
Timestamps are UTC seconds. A log with absolute times (ISO-8601, NMEA RMC dates, AIS
receiver time stamps, ROS header stamps, MAVLink log time stamps) is re-based to its
first fix: ``Tracks.t`` are seconds since ``Tracks.epoch0`` (POSIX seconds), so the
observer never subtracts two numbers near 1.6e9. Numeric times in a CSV are taken as
given (seconds, ``epoch0 = None``).

Several fixes of one robot at one time
--------------------------------------
Real logs repeat themselves (an AIS message heard by two receivers, GGA and RMC of the
same second): for each ``(t, robot)`` the first fix read is kept and the others are
dropped (``Tracks`` keeps one row per pair, as the observer expects). The project's own
``t,robot,x,y`` CSV layout keeps :func:`securezone.io.read_tracks`' checks, which refuse
such duplicates.

Why one module of over 600 lines: one short reader per log format (CSV, GPX, NMEA,
AIS, ROS bags, MAVLink, MOOS alog) behind one ``read_logs`` and one error style; each
reader is small and they share the fix-merging and duplicate rules above.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from ..errors import InputError
from . import Tracks, read_tracks

__all__ = [
    "FORMATS",
    "ReadOptions",
    "parse_columns",
    "detect_format",
    "read_log",
    "read_logs",
]

#: Accepted values of ``--format``.
FORMATS = ("auto", "csv", "gpx", "nmea", "ais", "rosbag", "mavlink", "alog")

#: Where each format's library comes from (pip names), for the missing-extra message.
_LIBS = {"gpx": "gpxpy", "nmea": "pynmea2", "ais": "pyais", "rosbag": "rosbags", "mavlink": "pymavlink"}

#: Header guesses when no ``--columns`` mapping is given (lower case). The US
#: MarineCadastre AIS layout (``BaseDateTime,LON,LAT,MMSI,...``) is among them.
_GUESS = {
    "time": ("t", "time", "timestamp", "basedatetime", "datetime", "date_time", "utc", "time_s"),
    "robot": ("robot", "id", "mmsi", "name", "vehicle", "vessel", "track", "object_id"),
    "lon": ("lon", "longitude", "long", "lng"),
    "lat": ("lat", "latitude"),
    "x": ("x", "easting", "x_m"),
    "y": ("y", "northing", "y_m"),
}


@dataclass(frozen=True)
class ReadOptions:
    """How to read logs.

    Attributes
    ----------
    columns
        CSV column mapping ``{"time": ..., "robot": ..., "lon"/"x": ..., "lat"/"y": ...}``
        (header names, case-insensitive); ``None`` guesses from the header.
    topic
        ROS bag topics to read (``None``: every ``NavSatFix`` and ``Odometry`` topic).
    origin
        ``(lat, lon)`` of a MOOS ``.alog``'s local grid, to place ``NAV_X``/``NAV_Y``
        (and ``NODE_REPORT`` without ``LAT``/``LON``) on the globe.
    """

    columns: dict[str, str] | None = None
    topic: tuple[str, ...] | None = None
    origin: tuple[float, float] | None = None


def parse_columns(text: str | None) -> dict[str, str] | None:
    """``"time=timestamp,robot=mmsi,lon=LON,lat=LAT"`` to a mapping (``--columns``)."""
    if not text:
        return None
    out: dict[str, str] = {}
    for part in text.split(","):
        key, sep, val = part.partition("=")
        key = key.strip().lower()
        if not sep or key not in _GUESS or not val.strip():
            raise InputError(
                f"--columns {text!r}: expected KEY=COLUMN pairs with KEY among "
                "time, robot, lon, lat (or x, y), e.g. time=BaseDateTime,robot=MMSI,lon=LON,lat=LAT"
            )
        out[key] = val.strip()
    if "time" not in out or "robot" not in out:
        raise InputError(f"--columns {text!r}: give at least time=... and robot=...")
    if not ({"lon", "lat"} <= out.keys() or {"x", "y"} <= out.keys()):
        raise InputError(f"--columns {text!r}: give lon=...,lat=... (WGS 84) or x=...,y=... (metres)")
    return out


def _need(fmt: str, path: Path | None = None):
    """Import the library of ``fmt`` or say which extra to install (naming ``path``)."""
    name = _LIBS[fmt]
    module = {"pymavlink": "pymavlink.mavutil"}.get(name, name)
    try:
        return importlib.import_module(module)
    except ImportError:
        raise InputError(
            f"reading {fmt} logs needs the Python package {name}: pip install 'securezone[logs]'",
            None if path is None else str(path),
        ) from None


def detect_format(path: Path) -> str:
    """The format of ``path`` from its suffix, else from its first bytes."""
    suf = path.suffix.lower()
    by_suffix = {
        ".csv": "csv", ".txt": None, ".gpx": "gpx", ".nmea": None, ".nmea0183": "nmea",
        ".ais": "ais", ".bag": "rosbag", ".db3": "rosbag", ".mcap": "rosbag", ".tlog": "mavlink",
        ".bin": "mavlink", ".alog": "alog",
    }
    if path.is_dir() and (path / "metadata.yaml").exists():
        return "rosbag"  # a ROS 2 bag is a folder
    fmt = by_suffix.get(suf)
    if fmt:
        return fmt
    try:
        head = path.read_bytes()[:4096].decode("latin-1")
    except OSError:
        raise InputError("log file not found", str(path)) from None
    if "VDM," in head or "VDO," in head:
        return "ais"
    if re.search(r"\$..(GGA|RMC),", head):
        return "nmea"
    if "<gpx" in head:
        return "gpx"
    if head.startswith("%%") or "NODE_REPORT" in head:
        return "alog"
    return "csv"


# --- a small accumulator shared by the readers -----------------------------------
class _Rows:
    def __init__(self, path: Path):
        self.path = path
        self.t: list[float] = []
        self.robot: list[str] = []
        self.x: list[float] = []
        self.y: list[float] = []
        self.line: list[int] = []
        self.geographic: bool | None = None
        self.utc = False

    def add(self, t: float, robot: str, x: float, y: float, line: int, *, geographic: bool) -> None:
        if not (math.isfinite(t) and math.isfinite(x) and math.isfinite(y)):
            return  # a log's "no fix" record (NaN, or a library's None made float)
        if self.geographic is None:
            self.geographic = geographic
        elif self.geographic != geographic:
            raise InputError(
                "mixes lon/lat and metric positions: read the topics or files separately",
                str(self.path), line,
            )
        if geographic and not (-180 <= x <= 180 and -90 <= y <= 90):
            raise InputError(f"lon,lat {x:g},{y:g} out of range", str(self.path), line)
        self.t.append(float(t))
        self.robot.append(str(robot))
        self.x.append(float(x))
        self.y.append(float(y))
        self.line.append(int(line))

    def tracks(self) -> Tracks:
        if not self.t:
            raise InputError("no position fixes found: check --format, --topic or --columns",
                             str(self.path))
        return Tracks(
            t=np.asarray(self.t, float), robot=np.asarray(self.robot), x=np.asarray(self.x, float),
            y=np.asarray(self.y, float), geographic=bool(self.geographic), path=str(self.path),
            lines=np.asarray(self.line), epoch0=0.0 if self.utc else None,
        )


def _utc_seconds(dt: datetime) -> float:
    """POSIX seconds of ``dt`` (a naive time is UTC, as in MarineCadastre files)."""
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=UTC)
    return dt.timestamp()


# --- CSV ---------------------------------------------------------------------------
def _read_csv(path: Path, opts: ReadOptions) -> Tracks:
    """A CSV log (one function: the column mapping, time parsing and row checks share the
    line numbers the errors name)."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        try:
            header = next(reader)
        except StopIteration:
            raise InputError("empty file: expected a header row", str(path), 1) from None
        cols = [c.strip().lower() for c in header]
        if opts.columns is None and {"t", "robot"} <= set(cols) and (
            {"x", "y"} <= set(cols) or {"lon", "lat"} <= set(cols)
        ):
            plain = True
        else:
            plain = False
        if plain:
            # the project's own layout: read_tracks keeps its exact checks and messages
            f.seek(0)
            try:
                return read_tracks(path)
            except InputError as e:
                if "column t:" not in str(e):
                    raise  # only ISO-8601 times need the general reader below
            f.seek(0)
            reader = csv.reader(f)
            next(reader)
        want = dict(opts.columns or {})
        if not want:
            for key, names in _GUESS.items():
                hit = next((c for c in cols if c in names), None)
                if hit is not None:
                    want[key] = hit
            if {"lon", "lat"} <= want.keys():
                want.pop("x", None)
                want.pop("y", None)
        idx: dict[str, int] = {}
        for key, name in want.items():
            if name.lower() not in cols:
                raise InputError(
                    f"no column {name!r} for {key} in header {header!r}: "
                    "give --columns time=...,robot=...,lon=...,lat=...", str(path), 1,
                )
            idx[key] = cols.index(name.lower())
        if "time" not in idx or "robot" not in idx or not (
            {"lon", "lat"} <= idx.keys() or {"x", "y"} <= idx.keys()
        ):
            raise InputError(
                f"cannot tell the time, robot and position columns of header {header!r}: "
                "give --columns time=...,robot=...,lon=...,lat=... (or x=...,y=...)", str(path), 1,
            )
        geographic = {"lon", "lat"} <= idx.keys()
        cx, cy = (idx["lon"], idx["lat"]) if geographic else (idx["x"], idx["y"])
        rows = _Rows(path)
        iso: bool | None = None
        for row in reader:
            line = reader.line_num
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) <= max(idx.values()):
                raise InputError(f"expected {len(cols)} fields, found {len(row)}", str(path), line)
            s = row[idx["time"]].strip()
            try:
                tv, is_iso = float(s), False
            except ValueError:
                try:
                    tv, is_iso = _utc_seconds(datetime.fromisoformat(s)), True
                except ValueError:
                    raise InputError(
                        f"time {s!r} is neither seconds nor an ISO-8601 time "
                        "(e.g. 2020-06-30T00:01:07Z)", str(path), line,
                    ) from None
            if iso is None:
                iso = is_iso
            elif iso != is_iso:
                raise InputError(f"time {s!r}: the file mixes ISO-8601 times and plain seconds",
                                 str(path), line)
            vals = []
            for c in (cx, cy):
                v = row[c].strip()
                try:
                    vals.append(float(v))
                except ValueError:
                    raise InputError(f"column {header[c]!r}: {v!r} is not a number", str(path),
                                     line) from None
                if not math.isfinite(vals[-1]):
                    raise InputError(f"column {header[c]!r}: {v!r} is not a finite number", str(path), line)
            if not math.isfinite(tv):
                raise InputError(f"time {s!r} is not a finite number", str(path), line)
            r = row[idx["robot"]].strip()
            if not r:
                raise InputError(f"column {header[idx['robot']]!r} is empty", str(path), line)
            rows.add(tv, r, vals[0], vals[1], line, geographic=geographic)
        rows.utc = bool(iso)
        return rows.tracks()


# --- GPX (gpxpy) -------------------------------------------------------------------
def _read_gpx(path: Path, opts: ReadOptions) -> Tracks:
    gpxpy = _need("gpx", path)
    try:
        gpx = gpxpy.parse(path.read_text())
    except Exception as e:  # noqa: BLE001 - gpxpy raises its own and XML errors
        raise InputError(f"not a GPX file ({e})", str(path)) from None
    rows = _Rows(path)
    rows.utc = True
    n = 0
    for k, trk in enumerate(gpx.tracks):
        name = trk.name or (path.stem if len(gpx.tracks) == 1 else f"{path.stem}-{k}")
        for seg in trk.segments:
            for p in seg.points:
                n += 1
                if p.time is None:
                    raise InputError(f"track {name!r}: point {n} has no <time>", str(path))
                rows.add(_utc_seconds(p.time), name, p.longitude, p.latitude, n, geographic=True)
    return rows.tracks()


# --- NMEA 0183 GGA / RMC (pynmea2) -----------------------------------------------
def _read_nmea(path: Path, opts: ReadOptions) -> Tracks:
    pynmea2 = _need("nmea", path)
    rows = _Rows(path)
    rows.utc = True
    date = None
    pending: list[tuple] = []  # GGA fixes before the first RMC date
    for line, text in enumerate(path.read_text(errors="replace").splitlines(), 1):
        k = text.find("$")
        if k < 0:
            continue
        try:
            msg = pynmea2.parse(text[k:].strip())
        except pynmea2.ParseError:
            continue  # other talkers' noise; only GGA/RMC matter
        st = getattr(msg, "sentence_type", "")
        # one file per robot, unless the line starts with an id field "id,$GPGGA,..."
        robot = text[:k].strip(" ,;\t") or path.stem
        if st == "RMC" and msg.status == "A" and msg.datestamp and msg.timestamp:
            date = msg.datestamp
            for gl, grobot, gts, glon, glat in pending:
                rows.add(_utc_seconds(datetime.combine(date, gts)), grobot, glon, glat, gl,
                         geographic=True)
            pending.clear()
            rows.add(_utc_seconds(datetime.combine(date, msg.timestamp)), robot, msg.longitude,
                     msg.latitude, line, geographic=True)
        elif st == "GGA" and msg.gps_qual and int(msg.gps_qual) > 0 and msg.timestamp:
            if date is None:
                pending.append((line, robot, msg.timestamp, msg.longitude, msg.latitude))
            else:
                rows.add(_utc_seconds(datetime.combine(date, msg.timestamp)), robot, msg.longitude,
                         msg.latitude, line, geographic=True)
    if pending:
        # GGA carries no date: seconds of the day (one day at most)
        rows.utc = False
        for gl, grobot, gts, glon, glat in pending:
            sec = gts.hour * 3600 + gts.minute * 60 + gts.second + gts.microsecond * 1e-6
            rows.add(sec, grobot, glon, glat, gl, geographic=True)
    return rows.tracks()


# --- AIS (pyais), receiver time stamps ----------------------------------------
_ISO_PREFIX = re.compile(r"^\s*(\d{4}-\d\d-\d\d[T ][\d:.]+(?:Z|[+-]\d\d:?\d\d)?)[\s,;]+")


def _read_ais(path: Path, opts: ReadOptions) -> Tracks:
    """AIVDM/AIVDO position reports (types 1-3, 18, 19, 27), one robot per MMSI.

    The time of each report is its receiver's: an NMEA 4.10 tag block ``\\c:POSIX``
    or an ISO-8601 time at the start of the line. Reports without one are refused
    (AIS messages carry only the second of the minute).
    """
    _need("ais", path)
    from pyais import decode

    rows = _Rows(path)
    rows.utc = True
    for line, text in enumerate(path.read_text(errors="replace").splitlines(), 1):
        text = text.strip()
        if "VDM," not in text and "VDO," not in text:
            continue
        t = None
        m = _ISO_PREFIX.match(text)
        if m:
            t = _utc_seconds(datetime.fromisoformat(m.group(1)))
            text = text[m.end():]
        if text.startswith("\\"):
            tag = text[1:].split("\\", 1)[0].split("*")[0]
            for field in tag.split(","):
                if field.startswith("c:"):
                    v = float(field[2:])
                    t = v / 1000.0 if v > 1e11 else v  # some receivers write milliseconds
        sentence = text[text.find("!"):] if "!" in text else text
        fields = sentence.split(",")
        # position reports fit one sentence: fragments of longer messages are skipped
        if len(fields) < 7 or fields[1] != "1":
            continue
        try:
            msg = decode(sentence)
        except Exception:  # noqa: BLE001 - a corrupt payload is noise in a real feed
            continue
        if msg.msg_type not in (1, 2, 3, 18, 19, 27):
            continue
        if t is None:
            raise InputError(
                "AIS report without a receiver time stamp: prefix lines with \\c:POSIX_SECONDS*hh\\ "
                "tag blocks or an ISO-8601 time", str(path), line,
            )
        lon, lat = msg.lon, msg.lat
        if lon is None or lat is None or abs(lon) > 180 or abs(lat) > 90:
            continue  # 181/91: "not available"
        rows.add(t, str(msg.mmsi), float(lon), float(lat), line, geographic=True)
    return rows.tracks()


# --- ROS 1 / ROS 2 bags (rosbags) -----------------------------------------------
def _read_rosbag(path: Path, opts: ReadOptions) -> Tracks:
    """``sensor_msgs/NavSatFix`` (lon/lat) and ``nav_msgs/Odometry`` (metres) topics.

    The robot is the topic's first namespace (``/alpha/fix`` -> ``alpha``), or the
    topic itself; the time is the message's header stamp.
    """
    _need("rosbag", path)
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    rows = _Rows(path)
    rows.utc = True
    want_types = {"sensor_msgs/msg/NavSatFix", "nav_msgs/msg/Odometry"}
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as e:  # noqa: BLE001 - rosbags has many error classes
        raise InputError(f"not a ROS bag ({e})", str(path)) from None
    try:
        conns = [c for c in reader.connections if c.msgtype in want_types]
        if opts.topic:
            conns = [c for c in conns if c.topic in opts.topic]
        if not conns:
            topics = ", ".join(sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections}))
            raise InputError(f"no NavSatFix or Odometry topic{' among --topic' if opts.topic else ''}: "
                             f"the bag has {topics or 'no topics'}", str(path))
        for n, (conn, _stamp, raw) in enumerate(reader.messages(connections=conns), 1):
            msg = reader.deserialize(raw, conn.msgtype)
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            parts = [p for p in conn.topic.split("/") if p]
            robot = parts[0] if len(parts) > 1 else conn.topic
            if conn.msgtype.endswith("NavSatFix"):
                if msg.status.status < 0:  # STATUS_NO_FIX
                    continue
                rows.add(t, robot, msg.longitude, msg.latitude, n, geographic=True)
            else:
                p = msg.pose.pose.position
                rows.add(t, robot, p.x, p.y, n, geographic=False)
    finally:
        reader.close()
    return rows.tracks()


# --- MAVLink telemetry logs (pymavlink) -------------------------------------
def _read_mavlink(path: Path, opts: ReadOptions) -> Tracks:
    """``GLOBAL_POSITION_INT`` messages of a ``.tlog``; one robot per system id."""
    mavutil = _need("mavlink", path)
    try:
        mlog = mavutil.mavlink_connection(str(path), robust_parsing=True)
    except Exception as e:  # noqa: BLE001
        raise InputError(f"not a MAVLink log ({e})", str(path)) from None
    rows = _Rows(path)
    rows.utc = True
    n = 0
    try:
        while True:
            msg = mlog.recv_match(type="GLOBAL_POSITION_INT", blocking=False)
            if msg is None:
                break
            n += 1
            t = float(getattr(msg, "_timestamp", math.nan))  # the log's own time stamp
            rows.add(t, f"sys{msg.get_srcSystem()}", msg.lon * 1e-7, msg.lat * 1e-7, n,
                     geographic=True)
    finally:
        mlog.close()
    return rows.tracks()


# --- MOOS-IvP .alog ------------------------------------------------------------
def _read_alog(path: Path, opts: ReadOptions) -> Tracks:
    """``NODE_REPORT`` lines (``NAME=..,X=..,Y=..,LAT=..,LON=..``), else ``NAV_X``/``NAV_Y``.

    Times are ``%% LOGSTART`` plus the log's first column. Local ``X``/``Y`` (metres)
    are placed on the globe with ``origin`` (the community's ``LatOrigin``,
    ``LongOrigin``, an azimuthal equidistant projection centred there); without an
    origin they stay metric.
    """
    rows = _Rows(path)
    start = None
    nav: dict[tuple[str, float], dict[str, float]] = {}
    nav_line: dict[tuple[str, float], int] = {}
    to_lonlat = None
    if opts.origin is not None:
        from pyproj import Transformer

        lat0, lon0 = opts.origin
        to_lonlat = Transformer.from_crs(
            f"+proj=aeqd +lat_0={lat0} +lon_0={lon0} +ellps=WGS84 +units=m", "EPSG:4326",
            always_xy=True,
        ).transform

    def put(t, robot, x, y, line, lonlat):
        if lonlat is not None:
            rows.add(t, robot, lonlat[0], lonlat[1], line, geographic=True)
        elif to_lonlat is not None:
            lon, lat = to_lonlat(x, y)
            rows.add(t, robot, lon, lat, line, geographic=True)
        else:
            rows.add(t, robot, x, y, line, geographic=False)

    for line, text in enumerate(path.read_text(errors="replace").splitlines(), 1):
        if text.startswith("%%"):
            f = text[2:].split()
            if len(f) >= 2 and f[0] == "LOGSTART":
                start = float(f[1])
            continue
        f = text.split(None, 3)
        if len(f) < 4:
            continue
        try:
            t = float(f[0])
        except ValueError:
            continue
        var, src, val = f[1], f[2], f[3].strip()
        if var == "NODE_REPORT" or var == "NODE_REPORT_LOCAL":
            kv = dict(p.split("=", 1) for p in val.split(",") if "=" in p)
            name = kv.get("NAME", src)
            try:
                if "LAT" in kv and "LON" in kv:
                    put(t, name, 0, 0, line, (float(kv["LON"]), float(kv["LAT"])))
                elif "X" in kv and "Y" in kv:
                    put(t, name, float(kv["X"]), float(kv["Y"]), line, None)
            except ValueError:
                raise InputError(f"NODE_REPORT with a non-numeric position: {val!r}", str(path),
                                 line) from None
        elif var in ("NAV_X", "NAV_Y"):
            key = (src, t)
            try:
                nav.setdefault(key, {})[var] = float(val)
            except ValueError:
                raise InputError(f"{var} {val!r} is not a number", str(path), line) from None
            nav_line.setdefault(key, line)
    if not rows.t:
        for (src, t), v in nav.items():
            if "NAV_X" in v and "NAV_Y" in v:
                put(t, src, v["NAV_X"], v["NAV_Y"], nav_line[(src, t)], None)
    if start is not None:
        rows.t = [start + t for t in rows.t]
        rows.utc = True
    return rows.tracks()


_READERS = {
    "csv": _read_csv, "gpx": _read_gpx, "nmea": _read_nmea, "ais": _read_ais,
    "rosbag": _read_rosbag, "mavlink": _read_mavlink, "alog": _read_alog,
}


def _dedupe(tr: Tracks) -> Tracks:
    """One fix per (t, robot): the first one read (see the module docstring)."""
    key = np.rec.fromarrays([tr.t, tr.robot])
    _, first = np.unique(key, return_index=True)
    if len(first) == len(tr.t):
        return tr
    keep = np.sort(first)
    return dataclasses.replace(
        tr, t=tr.t[keep], robot=tr.robot[keep], x=tr.x[keep], y=tr.y[keep],
        lines=None if tr.lines is None else tr.lines[keep],
    )


def read_log(path: str | Path, fmt: str = "auto", options: ReadOptions | None = None) -> Tracks:
    """Read one log file (or a ROS 2 bag folder) into :class:`Tracks`.

    Parameters
    ----------
    path
        The log.
    fmt
        One of :data:`FORMATS`; ``"auto"`` guesses from the suffix and the first bytes.
    options
        Column mapping, ROS topics, MOOS origin.

    Raises
    ------
    InputError
        Unknown format, missing library (naming ``securezone[logs]``), bad records.
    """
    path = Path(path)
    options = options or ReadOptions()
    if fmt not in FORMATS:
        raise InputError(f"--format {fmt!r}: choose one of {', '.join(FORMATS)}")
    if not path.exists():
        raise InputError("log file not found", str(path))
    if fmt == "auto":
        fmt = detect_format(path)
    return _dedupe(_READERS[fmt](path, options))


def read_logs(paths: Sequence[str | Path] | Iterable[str | Path], fmt: str = "auto",
              options: ReadOptions | None = None) -> Tracks:
    """Read several logs into one fleet (robots keep their names; the same name in two
    files is the same robot).

    Absolute times are re-based to the earliest fix of all files (``Tracks.epoch0``);
    files with absolute times cannot be mixed with files of relative seconds.
    """
    parts = [read_log(p, fmt, options) for p in paths]
    if not parts:
        raise InputError("no log file given")
    geo = {p.geographic for p in parts}
    if len(geo) > 1:
        raise InputError("some logs are in lon/lat and others in metres: convert them to one frame")
    utc = {p.epoch0 is not None for p in parts}
    if len(utc) > 1:
        names = ", ".join(p.path for p in parts if p.epoch0 is None)
        raise InputError(f"{names}: relative seconds cannot be merged with logs of absolute times")
    t = np.concatenate([p.t + (p.epoch0 or 0.0) for p in parts])
    epoch0 = None
    if parts[0].epoch0 is not None:
        epoch0 = float(math.floor(t.min()))
        t = t - epoch0
    lines = np.concatenate([p.lines if p.lines is not None else np.zeros(len(p.t), int) for p in parts])
    merged = Tracks(
        t=t, robot=np.concatenate([p.robot for p in parts]).astype(str),
        x=np.concatenate([p.x for p in parts]), y=np.concatenate([p.y for p in parts]),
        geographic=parts[0].geographic, path=parts[0].path if len(parts) == 1 else
        ",".join(p.path for p in parts), lines=lines, epoch0=epoch0,
    )
    return _dedupe(merged)
