"""Ground-truth files beside each segment: calibration, poses and the world's lane map."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from geometry.openlane import openlane_extrinsic_from_ego
from sim.lane_truth import line_points
from sim.trajectory import Trajectory
from sim.vehicle import Vehicle
from sim.world import World

MAP_SPACING = 2.0  # m between the vertices of the map's line strings


def write_json(path: Path, data) -> None:
    # Compact output: json's C encoder only runs without indentation, and it is 10x faster.
    path.write_text(json.dumps(data, sort_keys=True, separators=(",", ":")) + "\n")


def calibration_json(vehicle: Vehicle, fps: float) -> dict:
    cam = vehicle.camera
    return {
        "intrinsic": cam.K.tolist(),
        "width": cam.width,
        "height": cam.height,
        "fps": fps,
        "device_id": vehicle.device_id,
        "camera_height_m": vehicle.height_m,
        "pitch_deg": vehicle.pitch_deg,
        "roll_deg": vehicle.roll_deg,
        "yaw_deg": vehicle.yaw_deg,
        "extrinsic": openlane_extrinsic_from_ego(
            vehicle.T_ego_from_cam, vehicle.forward_offset_m
        ).tolist(),
        "T_ego_from_cam": vehicle.T_ego_from_cam.tolist(),
        "distortion": list(vehicle.distortion),
    }


def poses_json(world: World, trajectory: Trajectory, vehicle: Vehicle, times: np.ndarray) -> dict:
    frames = []
    ego_geo = world.enu.geodetic_from_enu(trajectory.at(times)[0])
    for k, time_s in enumerate(times):
        T_ego = trajectory.T_enu_from_ego(float(time_s))
        T_cam = T_ego @ vehicle.T_ego_from_cam
        cam_geo = world.enu.geodetic_from_enu(T_cam[:3, 3])[0]
        frames.append(
            {
                "frame": k,
                "t": float(time_s),
                "station_m": trajectory.station_at(float(time_s)),
                "T_enu_from_ego": T_ego.tolist(),
                "T_enu_from_cam": T_cam.tolist(),
                "ego_lat": ego_geo[k, 0],
                "ego_lon": ego_geo[k, 1],
                "ego_h": ego_geo[k, 2],
                "cam_lat": cam_geo[0],
                "cam_lon": cam_geo[1],
                "cam_h": cam_geo[2],
            }
        )
    return {
        "enu_origin": {"lat": world.enu.lat_deg, "lon": world.enu.lon_deg, "h": world.enu.h},
        "direction": trajectory.direction,
        "frames": frames,
    }


def map_geojson(world: World) -> dict:
    """Every line of the road as a WGS84 LineString (lon, lat, h), RFC 7946."""
    s = np.arange(0.0, world.centreline.length, MAP_SPACING)
    features = []
    for line in world.section.lines():
        geo = world.enu.geodetic_from_enu(line_points(world, line, s))
        features.append(
            {
                "type": "Feature",
                "geometry": {
                    "type": "LineString",
                    "coordinates": np.round(geo[:, [1, 0, 2]], 8).tolist(),
                },
                "properties": {
                    "lane_id": line.line_id,
                    "category": line.category,
                    "direction": "increasing_station",
                    "kind": "road_edge" if not line.stripes else "marking",
                    "dashed": line.dashed,
                    "offset_m": line.t,
                },
            }
        )
    return {"type": "FeatureCollection", "features": features}
