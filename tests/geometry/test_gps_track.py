import numpy as np
import pytest

from geometry.geodesy import LocalENU
from geometry.gps_files import GpsFormatError, parse_csv, parse_gpx, read_track
from geometry.gps_track import GpsTrack

CSV = "t,lat,lon,alt,speed,heading\n0.0,52.0,5.0,10,10.0,0\n1.0,52.00009,5.0,10,10.0,0\n"
GPX = """<?xml version="1.0"?><gpx version="1.0" xmlns="http://www.topografix.com/GPX/1/0">
<trk><trkseg>
<trkpt lat="52.0" lon="5.0"><ele>10</ele><time>2026-06-01T08:00:00Z</time></trkpt>
<trkpt lat="52.00009" lon="5.0"><ele>11</ele><time>2026-06-01T08:00:01.500Z</time></trkpt>
</trkseg></trk></gpx>"""


def _circling(courses_deg, speeds):
    rows = "".join(
        f"{t}.0,52.0,5.0,0,{v},{c}\n" for t, (c, v) in enumerate(zip(courses_deg, speeds))
    )
    return parse_csv("t,lat,lon,alt,speed,heading\n" + rows)


def test_turns_come_from_the_course_across_north_and_right_turns_are_negative():
    # Turning left through north at 10 deg/s: course 20, 10, 0, 350, 340.
    track = _circling([20, 10, 0, 350, 340], [8.0] * 5)
    np.testing.assert_allclose(
        track.turned(np.array([0.0, 1.5]), np.array([4.0, 1.6])), np.radians([40.0, 1.0])
    )
    right = _circling([340, 350, 0, 10, 20], [8.0] * 5)
    assert right.turned(np.array([0.0]), np.array([4.0]))[0] == pytest.approx(-np.radians(40))
    # Outside the track, or at walking pace where the course means little: unknown.
    slow = _circling([20, 10, 0, 350, 340], [8.0, 8.0, 1.0, 8.0, 8.0])
    assert np.isnan(track.turned(np.array([3.5]), np.array([4.5]))).all()
    assert np.isnan(slow.turned(np.array([1.5]), np.array([1.6]))).all()
    assert np.isfinite(slow.turned(np.array([3.1]), np.array([3.2]))).all()
    # A file without courses (this GPX) gives no turns at all.
    assert np.isnan(parse_gpx(GPX).turned(np.array([0.0]), np.array([1.0]))).all()


def test_csv_and_distance_from_speed():
    track = parse_csv(CSV)
    assert track.t.tolist() == [0.0, 1.0] and track.speed_mps.tolist() == [10.0, 10.0]
    enu = LocalENU(52.0, 5.0, 0.0)
    np.testing.assert_allclose(track.travelled(np.array([0.2]), np.array([0.5]), enu), [3.0])


def test_gpx_times_and_distance_from_positions():
    track = parse_gpx(GPX)
    assert track.t.tolist() == [0.0, 1.5] and track.alt.tolist() == [10.0, 11.0]
    enu = LocalENU(52.0, 5.0, 0.0)
    # No speeds in this file: the distance comes from the positions (0.00009 deg = 10.0 m).
    assert track.travelled(np.array([0.0]), np.array([1.5]), enu)[0] == pytest.approx(10.0, 0.01)


@pytest.mark.parametrize(
    "text, message",
    [
        ("a,b\n1,2\n", "t,lat,lon"),
        ("t,lat,lon\n0,52,5\n", "at least two"),
        ("t,lat,lon\n0,95,5\n1,52,5\n", "latitude"),
        ("t,lat,lon\n1,52,5\n0,52,5\n", "increasing"),
        ("t,lat,lon\n0,x,5\n1,52,5\n", "not a number"),
        ("<gpx><trk>", "well-formed"),
        ("<gpx></gpx>", "no track points"),
    ],
)
def test_bad_tracks_say_what_is_wrong(text, message):
    with pytest.raises(GpsFormatError, match=message):
        parse_gpx(text) if text.startswith("<") else parse_csv(text)


def test_read_track_reads_the_simulator_files(simulated):
    folder = simulated.folders[0]
    a, b = read_track(folder / "gps.csv"), read_track(folder / "gps.gpx")
    np.testing.assert_allclose(a.lat, b.lat)
    np.testing.assert_allclose(np.diff(a.t), np.diff(b.t), atol=1e-3)
    np.testing.assert_allclose(a.course_deg, b.course_deg)
    assert np.isfinite(a.course_deg).all()


def test_a_heading_seen_through_the_course_smoothing_turns_as_the_course_does():
    t = np.arange(0.0, 10.0, 0.5)
    course = 90.0 - 4.0 * np.maximum(t - 3.0, 0.0)  # straight, then turning left at 4 deg/s
    track = GpsTrack(t, 52.0 + 0 * t, 4.9 + 0 * t, 0 * t, 10.0 + 0 * t, course)
    frames = np.arange(0.0, 9.6, 0.1)
    heading = np.interp(frames, t, np.radians(90.0 - course))  # left positive, video-rate
    t0 = np.arange(0.0, 9.0, 0.1)
    assert np.allclose(track.turned_from(frames, heading, t0, t0 + 0.1), track.turned(t0, t0 + 0.1))
    # A heading that does not reach a fix's window gives nan there, not a made-up turn.
    assert np.isnan(track.turned_from(frames[:50], heading[:50], t0, t0 + 0.1)[-1])
