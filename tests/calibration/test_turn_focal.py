"""The flow model of ``calibration.turn_focal`` on exact synthetic correspondences, and the
per-pair focal lengths it gives on a simulator drive round a corner (real video, real tracks,
the receiver's noisy course)."""

import itertools
import json

import numpy as np
import pytest

from calibration.turn_focal import (
    _matching_focal,
    focal_from_turns,
    focus_of_expansion,
    pair_yaw,
    vertical_axis,
)
from geometry.camera import PinholeCamera
from geometry.frame_pairs import pair_offset
from geometry.gps_files import read_track
from geometry.transforms import so3_exp
from model.inference import read_frames, track_features

CAMERA = PinholeCamera(400.0, 400.0, 240.0, 160.0, 480, 320)
PITCH = np.radians(3.0)  # looking down: the direction of travel is above the image centre


def scene_pair(yaw: float, forward_m: float = 1.2, noise_px: float = 0.1, seed: int = 0):
    """Target and source pixels of random points 4-60 m ahead, the camera turning left by
    ``yaw`` while it drives ``forward_m`` along the chord of the turn."""
    rng = np.random.default_rng(seed)
    uv = rng.uniform([10, 10], [470, 310], (300, 2))
    points = CAMERA.backproject(uv, rng.uniform(4.0, 60.0, 300))
    travel = np.array([0.0, -np.sin(PITCH), np.cos(PITCH)])
    foe = CAMERA.project(travel[None])[0][0]
    axis = vertical_axis(CAMERA, foe)
    chord = so3_exp(0.5 * yaw * axis) @ travel
    in_source = (points - forward_m * chord) @ so3_exp(yaw * axis)  # R^T (X - p), row-wise
    source, _ = CAMERA.project(in_source)
    target, _ = CAMERA.project(points)
    keep = CAMERA.in_image(source)
    noise = rng.normal(0.0, noise_px, (2, keep.sum(), 2))
    return target[keep] + noise[0], source[keep] + noise[1], foe


def test_focus_of_expansion_of_straight_driving():
    target, source, foe = scene_pair(0.0)
    assert np.linalg.norm(focus_of_expansion(target, source) - foe) < 1.0


@pytest.mark.parametrize("yaw", [0.03, -0.05, 0.08])
def test_pair_yaw_is_the_turn_at_the_true_focal_length_and_scales_with_it(yaw):
    target, source, foe = scene_pair(yaw)
    assert pair_yaw(target, source, CAMERA, foe) == pytest.approx(yaw, rel=0.01)
    # Only f * yaw moves the image: at a focal length 25 % long the image turns 1/1.25 as far.
    long = PinholeCamera(500.0, 500.0, 240.0, 160.0, 480, 320)
    assert pair_yaw(target, source, long, foe) == pytest.approx(yaw / 1.25, rel=0.05)


def test_matching_focal_interpolates_where_the_image_turned_as_far_as_the_gps():
    grid = np.array([200.0, 400.0, 800.0])
    image_turn = np.array([[0.08, 0.04, 0.02], [0.08, 0.04, 0.02], [0.08, 0.04, 0.02]])
    found = _matching_focal(grid, image_turn, np.array([0.04, -0.0283, 0.5]))
    assert found[0] == pytest.approx(400.0)
    assert found[1] == pytest.approx(400.0 * 2**0.5, rel=0.01)  # log-interpolated
    assert np.isnan(found[2])  # beyond the grid: not made up


def test_per_pair_focal_lengths_round_a_simulated_corner(corner):
    truth = json.loads((corner / "calibration.json").read_text())
    f_true = truth["intrinsic"][0][0]
    frames, fps = read_frames(corner / "video.mp4")
    gps = read_track(corner / "gps.csv")
    k = pair_offset(fps)
    chain = np.arange(0, len(frames), k)
    tracks = [track_features(frames[a], frames[b]) for a, b in itertools.pairwise(chain)]
    t0 = np.arange(len(frames) - k) / fps
    w, h = truth["width"], truth["height"]
    found = focal_from_turns(tracks, chain / fps, t0, t0 + k / fps, gps, w, h, (w / 2, h / 2))
    turning = np.abs(gps.turned(t0, t0 + k / fps)) >= 0.03
    errors = np.abs(found.f_hat[turning] / f_true - 1.0)
    assert turning.sum() >= 20 and np.isfinite(errors).mean() > 0.9
    assert np.nanmedian(errors) < 0.06


def test_road_features_that_track_short_do_not_shrink_the_turn():
    # Measured on the simulator's hills: the road's features near the car track a few per
    # cent short of their true flow. Fitted on all features, a 10 % shortfall below the horizon
    # made the yaw 8 % short; the far features alone give the turn.
    yaw = 0.06
    target, source, foe = scene_pair(yaw)
    near = target[:, 1] > foe[1] + 0.05 * CAMERA.height
    source[near] = target[near] + 0.9 * (source[near] - target[near])
    assert pair_yaw(target, source, CAMERA, foe) == pytest.approx(yaw, rel=0.01)
