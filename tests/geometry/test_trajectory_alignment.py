"""Odometry laid over GPS: a simulated drive's true trajectory, moved into an arbitrary
odometry frame with a scale error, comes back onto the world's ground truth within the
receiver's noise and bias, whatever the outliers."""

import json

import numpy as np
import pytest

from geometry.geodesy import LocalENU
from geometry.gps_files import read_track
from geometry.trajectory_alignment import align_to_gps


def odometry_frame(xyz: np.ndarray, yaw: float, scale: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return (xyz - [40.0, -25.0, 3.0]) @ R * scale  # R.T applied, then scaled horizontally


def test_the_corner_drive_lands_on_its_ground_truth_within_the_gps_error(corner):
    poses = json.loads((corner / "poses.json").read_text())
    truth = json.loads((corner / "gps_truth.json").read_text())
    t = np.array([f["t"] for f in poses["frames"]])
    true_xyz = np.array([np.array(f["T_enu_from_ego"])[:3, 3] for f in poses["frames"]])
    odom = odometry_frame(true_xyz, 1.1, 1.0)
    odom[:, 2] = true_xyz[:, 2] - 3.0
    odom[:, :2] *= 1.04  # the odometry's metric scale is 4 % off
    origin = poses["enu_origin"]
    track = read_track(corner / "gps.csv")
    gps = track.enu(LocalENU(origin["lat"], origin["lon"], origin["h"]))
    fit = align_to_gps(t, odom, track.t, gps)
    err = np.linalg.norm(fit.apply(odom)[:, :2] - true_xyz[:, :2], axis=1)
    receiver = truth["receiver"]
    allowed = receiver["bias_amplitude_m"] + 2 * receiver["horizontal_sigma_m"]
    assert err.max() < allowed, (err.max(), allowed)
    assert fit.scale == pytest.approx(1 / 1.04, rel=0.03)


def test_outliers_do_not_bend_or_drag_the_fit():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 40.0, 401)
    angle = t / 40.0 * 1.2  # a 1.2 rad bend of radius 300 m
    true_xyz = np.stack([300 * np.sin(angle), 300 * (1 - np.cos(angle)), 0.02 * t], 1)
    odom = odometry_frame(true_xyz, -0.6, 0.97)
    gps_t = np.arange(0.5, 40.0, 1.0)
    gps = np.stack([np.interp(gps_t, t, true_xyz[:, i]) for i in range(3)], 1)
    gps += rng.normal(0.0, 1.0, gps.shape)
    jumps = rng.choice(len(gps_t), 6, replace=False)
    gps[jumps, :2] += rng.choice([-1, 1], (6, 2)) * rng.uniform(25, 60, (6, 2))
    fit = align_to_gps(t, odom, gps_t, gps)
    assert not fit.inliers[jumps].any() and fit.inliers.sum() == len(gps_t) - 6
    err = np.linalg.norm(fit.apply(odom)[:, :2] - true_xyz[:, :2], axis=1)
    assert err.max() < 1.0  # 1 m of noise per fix, averaged over 34 fixes
    assert fit.rms_m == pytest.approx(np.sqrt(2), rel=0.35)


def test_a_standing_vehicle_cannot_be_aligned():
    t = np.linspace(0, 5, 6)
    with pytest.raises(ValueError, match="less than a metre"):
        align_to_gps(t, np.zeros((6, 3)), t, np.ones((6, 3)))
