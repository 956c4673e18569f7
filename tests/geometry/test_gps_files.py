"""NMEA 0183 and GeoJSON GPS tracks, and the format sniffing of ``parse_track``."""

import json

import numpy as np
import pytest

from geometry.gps_files import KNOT_MPS, GpsFormatError, parse_track


def sentence(body: str, checksum: int | None = None) -> str:
    x = 0
    for ch in body:
        x ^= ord(ch)
    return f"${body}*{(x if checksum is None else checksum):02X}"


RMC = "GPRMC,{t},{s},5200.{m},N,00500.000,E,19.4384,90.0,010626,,,A"
GGA = "GNGGA,{t},5200.{m},N,00500.000,E,1,08,0.9,12.5,M,47.0,M,,"


def test_nmea_joins_rmc_and_gga_by_time_and_skips_what_is_invalid():
    lines = [
        sentence(GGA.format(t="080000.00", m="000")),
        sentence(RMC.format(t="080000.00", s="A", m="000")),
        sentence(RMC.format(t="080000.50", s="V", m="027")),  # receiver says: no fix
        sentence(RMC.format(t="080000.70", s="A", m="038"), checksum=0),  # corrupted
        sentence(RMC.format(t="080001.00", s="A", m="054")),
        sentence(GGA.format(t="080001.00", m="054")),
        "not a sentence",
    ]
    track = parse_track("\n".join(lines))
    assert track.t.tolist() == [0.0, 1.0]
    assert track.lat == pytest.approx([52.0, 52.0009])
    assert track.lon == pytest.approx([5.0, 5.0])
    assert track.alt == pytest.approx([12.5, 12.5])
    assert track.speed_mps == pytest.approx([19.4384 * KNOT_MPS] * 2)
    assert track.speed_mps[0] == pytest.approx(10.0, abs=1e-3)
    assert track.course_deg.tolist() == [90.0, 90.0]


def test_nmea_southern_western_fixes_and_midnight():
    body = "GPRMC,{t},A,3352.000,S,15112.000,W,0.0,,010626,,,A"
    track = parse_track("\n".join(sentence(body.format(t=t)) for t in ("235959.5", "000000.5")))
    assert track.t.tolist() == [0.0, 1.0]
    assert track.lat[0] == pytest.approx(-(33 + 52 / 60))
    assert track.lon[0] == pytest.approx(-(151 + 12 / 60))


def test_geojson_linestring_with_coord_times_and_points_with_times():
    line = {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": [[5.0, 52.0, 3.0], [5.0, 52.001]]},
        "properties": {"coordTimes": ["2026-06-01T08:00:00Z", "2026-06-01T08:00:02.5Z"]},
    }
    track = parse_track(json.dumps(line))
    assert track.t.tolist() == [0.0, 2.5]
    assert track.lat.tolist() == [52.0, 52.001]
    assert track.alt[0] == 3.0 and np.isnan(track.alt[1])
    points = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": [5.0, 52.0 + i * 1e-4]},
                "properties": {"time": 10.0 + i, "speed": 11.0, "course": 0.0},
            }
            for i in range(3)
        ],
    }
    track = parse_track(json.dumps(points))
    assert track.t.tolist() == [0.0, 1.0, 2.0]
    assert track.speed_mps.tolist() == [11.0] * 3


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('{"type": "LineString", "coordinates": [[5, 52], [5, 53]]}', "coordTimes"),
        ('{"type": "Point", "coordinates": [5, 52]}', "properties.time"),
        ("{not json", "not valid JSON"),
        ("$GPRMC,080000,V,,,,,,,010626,,,N*00\n", "no valid RMC or GGA"),
        ("t,lat,lon\n0,52,5\n1,nan,5\n", "NaN"),
        ("t,lat,lon\n0,52,5\n1,52,190\n", "longitude"),
    ],
)
def test_bad_tracks_of_each_format_say_what_is_wrong(text, message):
    with pytest.raises(GpsFormatError, match=message):
        parse_track(text)


def test_absolute_times_count_from_the_first_frame_when_it_is_known(simulated):
    """The simulator's GPX and CSV hold the same fixes; the CSV counts from the first frame,
    the GPX in UTC: with the recording's start time they agree to the millisecond."""
    from datetime import datetime

    from geometry.gps_files import read_track

    folder = simulated.folders[0]
    start = datetime.fromisoformat(
        json.loads((folder / "gps_truth.json").read_text())["recorded_at"]
    )
    csv, gpx = read_track(folder / "gps.csv"), read_track(folder / "gps.gpx", start)
    assert csv.t[0] > 0 and np.allclose(gpx.t, csv.t, atol=1e-3)
    assert read_track(folder / "gps.gpx").t[0] == 0.0  # without it: from the first fix
