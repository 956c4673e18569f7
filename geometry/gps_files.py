"""The GPS files vehicles upload, read into a ``GpsTrack``: CSV ``t,lat,lon[,alt,speed,heading]``,
GPX, NMEA 0183 (RMC and GGA sentences) and GeoJSON with times. Every reader checks what the
mapping relies on (at least two fixes, coordinates in range, times strictly increasing) and
says what is wrong in a ``GpsFormatError``."""

from __future__ import annotations

import csv
import io
import json
import xml.etree.ElementTree as ET
from array import array
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from geometry.gps_track import GpsTrack

KNOT_MPS = 1852.0 / 3600.0


class GpsFormatError(ValueError):
    """The file is not a GPS track LaneMap can read; the message says why."""


def _check(t, lat, lon) -> None:
    if len(t) < 2:
        raise GpsFormatError("a GPS track needs at least two fixes")
    if not (np.isfinite(t).all() and np.isfinite(lat).all() and np.isfinite(lon).all()):
        raise GpsFormatError("every fix needs a finite time, latitude and longitude (found NaN)")
    if not (np.all(np.abs(lat) <= 90) and np.all(np.abs(lon) <= 180)):
        raise GpsFormatError("latitude must lie in [-90, 90] and longitude in [-180, 180]")
    if not np.all(np.diff(t) > 0):
        raise GpsFormatError("fix times must be strictly increasing")


def _track(t, lat, lon, alt, speed, course) -> GpsTrack:
    cols = [np.asarray(v, dtype=float) for v in (t, lat, lon, alt, speed, course)]
    _check(*cols[:3])
    return GpsTrack(*cols)


CSV_COLUMNS = ("t", "lat", "lon", "alt", "speed", "heading")


def parse_csv(text: str) -> GpsTrack:
    """CSV with a header ``t,lat,lon[,alt,speed,heading]``, t in seconds from the first frame,
    heading the course over ground in degrees clockwise from north."""
    reader = csv.reader(io.StringIO(text))
    header = [h.strip() for h in next(reader, [])]
    if not {"t", "lat", "lon"} <= set(header):
        raise GpsFormatError("CSV GPS needs a header with at least the columns t,lat,lon")
    at = [header.index(k) if k in header else None for k in CSV_COLUMNS]
    # Column by column into flat arrays as the rows are read: a long track costs 8 bytes a
    # value, not a dict a row.
    col = [array("d") for _ in CSV_COLUMNS]
    try:
        for row in reader:
            if not row:
                continue
            for out, i in zip(col, at):
                value = row[i].strip() if i is not None and i < len(row) else ""
                out.append(float(value) if value else np.nan)
    except ValueError as err:
        raise GpsFormatError(f"CSV GPS has a value that is not a number: {err}") from None
    t, lat, lon, alt, speed, heading = (np.frombuffer(c, dtype=float) for c in col)
    return _track(t, lat, lon, alt, speed, heading)


def parse_gpx(text: str, start: datetime | None = None) -> GpsTrack:
    """GPX 1.0 or 1.1 track points; times become seconds from ``start`` (default: the first
    fix). GPX 1.0's ``speed`` and ``course`` elements are read when present."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise GpsFormatError(f"GPX is not well-formed XML: {err}") from None
    points = [el for el in root.iter() if el.tag.rsplit("}", 1)[-1] == "trkpt"]
    if not points:
        raise GpsFormatError("GPX has no track points (trkpt)")
    lat, lon, alt, speed, course, stamps = [], [], [], [], [], []
    for p in points:
        child = {c.tag.rsplit("}", 1)[-1]: c.text for c in p}
        try:
            lat.append(float(p.attrib["lat"]))
            lon.append(float(p.attrib["lon"]))
            stamps.append(datetime.fromisoformat(child["time"].replace("Z", "+00:00")))
        except (KeyError, ValueError, AttributeError):
            raise GpsFormatError("every GPX track point needs lat, lon and a time") from None
        for name, out in (("ele", alt), ("speed", speed), ("course", course)):
            try:
                out.append(float(child[name]) if child.get(name) else np.nan)
            except ValueError:
                raise GpsFormatError(f"a GPX {name} is not a number: {child[name]!r}") from None
    return _track(_elapsed(stamps, start), lat, lon, alt, speed, course)


def _elapsed(stamps: list[datetime], start: datetime | None) -> np.ndarray:
    """Seconds from ``start`` (default: the first stamp). Times without a zone are UTC, as
    GPX and RFC 7946 say; a time before the calendar's first day is refused."""
    try:
        aware = [s if s.tzinfo else s.replace(tzinfo=UTC) for s in stamps]
        origin = start or aware[0]
        origin = origin if origin.tzinfo else origin.replace(tzinfo=UTC)
        return np.array([(s - origin).total_seconds() for s in aware])
    except OverflowError:
        raise GpsFormatError("a fix time lies outside the calendar") from None


def _nmea_fields(line: str) -> list[str] | None:
    """The fields of a sentence whose checksum (when present) is right, else None."""
    body, _, checksum = line.strip().lstrip("$").partition("*")
    if checksum:
        x = 0
        for ch in body:
            x ^= ord(ch)
        try:
            if int(checksum[:2], 16) != x:
                return None
        except ValueError:
            return None
    return body.split(",")


def _nmea_angle(value: str, hemisphere: str, degree_digits: int) -> float:
    deg = float(value[:degree_digits]) + float(value[degree_digits:]) / 60.0
    return -deg if hemisphere in ("S", "W") else deg


def _nmea_seconds(value: str) -> float:
    """Seconds of the day of an ``hhmmss[.ss]`` field."""
    if len(value) < 6 or not value[:6].isdigit():
        raise ValueError(f"not a time of day: {value!r}")
    h, m, sec = int(value[:2]), int(value[2:4]), float(value[4:])
    if h > 23 or m > 59 or sec >= 61:
        raise ValueError(f"not a time of day: {value!r}")
    return h * 3600 + m * 60 + sec


def parse_nmea(text: str) -> GpsTrack:
    """NMEA 0183 from any talker (GP, GN, GL, ...): RMC gives position, speed and course,
    GGA the altitude, joined by their time of day. Fixes the receiver marks invalid (RMC
    status V, GGA quality 0) and sentences with a wrong checksum are skipped; a time of day
    more than 12 h before the previous one has crossed midnight."""
    fixes: dict[str, dict] = {}
    for line in text.splitlines():
        f = _nmea_fields(line) if line.startswith("$") else None
        if not f or len(f[0]) != 5:
            continue
        kind = f[0][2:]
        try:
            if kind == "RMC" and len(f) >= 10 and f[2] == "A":
                fix = fixes.setdefault(f[1], {})
                fix["lat"] = _nmea_angle(f[3], f[4], 2)
                fix["lon"] = _nmea_angle(f[5], f[6], 3)
                fix["speed"] = float(f[7]) * KNOT_MPS if f[7] else np.nan
                fix["course"] = float(f[8]) if f[8] else np.nan
            elif kind == "GGA" and len(f) >= 10 and f[6] not in ("", "0"):
                fix = fixes.setdefault(f[1], {})
                fix.setdefault("lat", _nmea_angle(f[2], f[3], 2))
                fix.setdefault("lon", _nmea_angle(f[4], f[5], 3))
                fix["alt"] = float(f[9]) if f[9] else np.nan
            else:
                continue
            fix["clock"] = _nmea_seconds(f[1])
        except (ValueError, IndexError):
            raise GpsFormatError(f"NMEA sentence with a malformed field: {line.strip()}") from None
    if not fixes:
        raise GpsFormatError("NMEA has no valid RMC or GGA fixes")
    t, rollover, previous = [], 0.0, None
    for fix in fixes.values():
        s = fix["clock"] + rollover
        if previous is not None and s < previous - 43200:
            rollover += 86400.0
            s += 86400.0
        t.append(s)
        previous = s
    col = {k: [fx.get(k, np.nan) for fx in fixes.values()] for k in ("lat", "lon", "alt")}
    motion = {k: [fx.get(k, np.nan) for fx in fixes.values()] for k in ("speed", "course")}
    t = np.array(t) - t[0]
    return _track(t, col["lat"], col["lon"], col["alt"], motion["speed"], motion["course"])


def _seconds(stamps: list, start: datetime | None = None) -> np.ndarray:
    """ISO 8601 strings (as seconds from ``start``, default the first) or numbers (seconds
    from the first)."""
    try:
        if all(isinstance(s, (int, float)) for s in stamps):
            t = np.array(stamps, dtype=float)
            return t - t[0]
        parsed = [datetime.fromisoformat(str(s).replace("Z", "+00:00")) for s in stamps]
        return _elapsed(parsed, start)
    except (TypeError, ValueError):
        raise GpsFormatError("GeoJSON times must be ISO 8601 strings or seconds") from None


def parse_geojson(text: str, start: datetime | None = None) -> GpsTrack:
    """A LineString (or a Feature or FeatureCollection holding one) whose properties carry one
    time per vertex (``coordTimes`` or ``times``), or Point features each with a ``time``
    (and optionally ``speed`` m/s and ``course``). Coordinates are [lon, lat(, alt)]. ISO
    times become seconds from ``start`` (default: the first fix)."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise GpsFormatError(f"GeoJSON is not valid JSON: {err}") from None
    features = doc.get("features", [doc]) if isinstance(doc, dict) else []
    if not isinstance(features, list):
        raise GpsFormatError("a GeoJSON FeatureCollection's features must be a list")
    features = [
        ft if ft.get("type") == "Feature" else {"geometry": ft, "properties": {}}
        for ft in features
        if isinstance(ft, dict)
    ]
    coords, stamps, speed, course = [], [], [], []
    for ft in features:
        geom, props = ft.get("geometry") or {}, ft.get("properties") or {}
        if not isinstance(geom, dict) or not isinstance(props, dict):
            raise GpsFormatError("a GeoJSON Feature's geometry and properties must be objects")
        if geom.get("type") == "LineString":
            times = props.get("coordTimes", props.get("times"))
            vertices = geom.get("coordinates")
            if (
                not isinstance(vertices, list)
                or not isinstance(times, list)
                or len(times) != len(vertices)
            ):
                raise GpsFormatError(
                    "a GeoJSON LineString needs properties.coordTimes (or times), one time "
                    "per vertex"
                )
            coords += geom["coordinates"]
            stamps += times
            speed += [np.nan] * len(times)
            course += [np.nan] * len(times)
        elif geom.get("type") == "Point":
            if "time" not in props:
                raise GpsFormatError("every GeoJSON Point needs properties.time")
            coords.append(geom.get("coordinates"))
            stamps.append(props["time"])
            speed.append(props.get("speed", np.nan))
            course.append(props.get("course", props.get("heading", np.nan)))
    if not coords:
        raise GpsFormatError("GeoJSON holds no LineString or Point with times")
    try:
        xyz = [(float(c[0]), float(c[1]), float(c[2]) if len(c) > 2 else np.nan) for c in coords]
        speed, course = [float(v) for v in speed], [float(v) for v in course]
    except (TypeError, ValueError, IndexError):
        raise GpsFormatError(
            "GeoJSON coordinates must be [lon, lat] or [lon, lat, alt] numbers"
        ) from None
    lon, lat, alt = zip(*xyz)
    return _track(_seconds(stamps, start), lat, lon, alt, speed, course)


def parse_track(text: str, start: datetime | None = None) -> GpsTrack:
    """Any of the four formats, told apart by how the text starts. ``start``, the first
    frame's time where known, anchors the absolute times of GPX and GeoJSON (NMEA's and the
    CSV's count from their first fix)."""
    head = text.lstrip()
    if head.startswith("<"):
        return parse_gpx(text, start)
    if head.startswith("{") or head.startswith("["):
        return parse_geojson(text, start)
    if head.startswith("$"):
        return parse_nmea(text)
    return parse_csv(text)


def read_track(path: Path, start: datetime | None = None) -> GpsTrack:
    try:
        text = Path(path).read_text()
    except UnicodeDecodeError:  # the message names no server path
        raise GpsFormatError("the GPS track is not UTF-8 text") from None
    return parse_track(text, start)
