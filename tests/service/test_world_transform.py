"""The lane worker's world transform: a simulated drive's motions chained into a trajectory,
laid over its noisy GPS, carry the frames' ground-truth lanes onto the world's ground-truth
map within the GPS receiver's error (its slow bias plus twice its noise)."""

from __future__ import annotations

import json

import numpy as np

from geometry.ego_trajectory import chain_motions, geodetic_lane, place_on_gps
from geometry.geodesy import LocalENU
from geometry.gps_files import read_track
from geometry.polyline import point_to_polyline_distance
from geometry.transforms import se3_inverse
from model.openlane_files import read_ground_truth


def test_ground_truth_lanes_land_on_the_map_within_the_gps_error(corner):
    poses = json.loads((corner / "poses.json").read_text())
    truth = json.loads((corner / "gps_truth.json").read_text())
    cal = json.loads((corner / "calibration.json").read_text())
    T_ego_from_cam = np.array(cal["T_ego_from_cam"])
    T_enu = np.array([f["T_enu_from_ego"] for f in poses["frames"]])
    t = np.array([f["t"] for f in poses["frames"]])
    T_world_cam = T_enu @ T_ego_from_cam
    motions = [se3_inverse(T_world_cam[i + 1]) @ T_world_cam[i] for i in range(len(t) - 1)]
    world = place_on_gps(
        t, chain_motions(np.array(motions), T_ego_from_cam), read_track(corner / "gps.csv")
    )

    o = poses["enu_origin"]
    world_enu = LocalENU(o["lat"], o["lon"], o["h"])
    map_lines = []
    for f in json.loads((corner.parents[1] / "map.geojson").read_text())["features"]:
        c = np.array(f["geometry"]["coordinates"])
        map_lines.append(world_enu.enu_from_geodetic(c[:, 1], c[:, 0], c[:, 2]))
    errors, heights = [], []
    for frame in range(0, len(t), 10):
        _, lanes = read_ground_truth(corner / "lanes" / f"{frame:06d}.json")
        for lane in lanes:
            near = lane.points[lane.points[:, 1] < 30.0]  # what a detector sees well
            if len(near) < 2:
                continue
            lon_lat_h = geodetic_lane(world, frame, near)
            p = world_enu.enu_from_geodetic(lon_lat_h[:, 1], lon_lat_h[:, 0], lon_lat_h[:, 2])
            d = np.min([point_to_polyline_distance(p[:, :2], m[:, :2]) for m in map_lines], 0)
            errors.append(d)
            exact = transform_to_truth(T_enu[frame], near)
            heights.append(np.abs(p[:, 2] - exact[:, 2]))
    errors, heights = np.concatenate(errors), np.concatenate(heights)
    r = truth["receiver"]
    assert len(errors) > 100
    assert errors.max() < r["bias_amplitude_m"] + 2 * r["horizontal_sigma_m"], errors.max()
    assert np.median(heights) < r["vertical_bias_m"] + 2 * r["vertical_sigma_m"]


def transform_to_truth(T_enu_from_ego: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ T_enu_from_ego[:3, :3].T + T_enu_from_ego[:3, 3]
