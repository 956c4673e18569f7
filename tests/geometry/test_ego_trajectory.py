"""The GPS's share of a segment's trajectory: turns and distances between frames from the
receiver's course and speed, or, where a file has neither, from its averaged positions; both
follow the true drive round the corner."""

from __future__ import annotations

import json

import numpy as np
import pytest

from geometry.ego_trajectory import gps_steps
from geometry.gps_files import read_track
from geometry.gps_track import GpsTrack


@pytest.fixture
def drive(corner):
    poses = json.loads((corner / "poses.json").read_text())["frames"]
    t = np.array([f["t"] for f in poses])[::2]
    T = np.array([f["T_enu_from_ego"] for f in poses])[::2]
    heading = np.unwrap(np.arctan2(T[:, 1, 1], T[:, 0, 1]))  # the ego y axis: forward
    distance = np.linalg.norm(np.diff(T[:, :2, 3], axis=0), axis=1)
    return read_track(corner / "gps.csv"), t, heading, distance


def test_with_course_and_speed_the_steps_are_the_receivers(drive):
    track, t, heading, distance = drive
    turn, dist = gps_steps(track, t)
    assert np.allclose(turn, track.turned(t[:-1], t[1:]), equal_nan=True)
    ok = np.isfinite(turn)
    assert ok.mean() > 0.8
    # 1.43 of 1.51 rad measured: the course's 1 s average is cut short at the track's ends,
    # which fall in the corner
    assert np.sum(turn[ok]) == pytest.approx(np.sum(np.diff(heading)[ok]), abs=0.1)
    assert dist.sum() == pytest.approx(distance.sum(), rel=0.03)


def test_from_positions_alone_the_corner_and_its_length_come_out(drive):
    """A hard case: 40 m round a tight corner at 7 m/s with 0.5 m of receiver noise and
    multipath jumps, where two seconds of averaging cut the corner (measured: 1.26 of the
    1.51 rad turned, 34 of 42 m; on a 60 s drive 3.28 of 3.49 rad and 644 of 651 m)."""
    track, t, heading, distance = drive
    nan = np.full_like(track.t, np.nan)
    bare = GpsTrack(track.t, track.lat, track.lon, track.alt, nan, nan)
    turn, dist = gps_steps(bare, t)
    ok = np.isfinite(turn) & np.isfinite(dist)
    assert ok.mean() > 0.7
    true_turn = np.diff(heading)
    assert np.sum(turn[ok]) == pytest.approx(np.sum(true_turn[ok]), abs=0.35)
    assert np.abs(np.cumsum(turn[ok] - true_turn[ok])).max() < 0.5
    assert np.sum(dist[ok]) == pytest.approx(np.sum(distance[ok]), rel=0.25)
