"""Traversals for fusion without rendering: a simulated vehicle's drive, its GPS receiver (whose
bias wanders as ``sim.gps`` makes it), the lanes a detector with ``sim.detector_model``'s noise
sees at the lane worker's two frames a second, placed in the world as the lane worker places
them (odometry from the receiver's course and speed, laid over its fixes by
``geometry.ego_trajectory.place_on_gps``) and tracked through the frames as the worker tracks
them (``fusion.lane_tracking``). Shared by ``fusion_quality.py`` and ``map_scale.py``."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from fusion.lane_tracking import track_lanes
from fusion.types import FrameLane, Traversal
from geometry.ego_trajectory import gps_steps, place_on_gps
from geometry.gps_track import GpsTrack
from geometry.transforms import rot_z, transform_points
from sim.detector_model import DetectorNoise, SimulatedDetector
from sim.lane_truth import line_points
from sim.recorder import SegmentPlan, segment_gps
from sim.world import World

DETECTED_FPS = 2.0  # the lane worker's rate


@dataclass(frozen=True)
class DriveTruth:
    """What the benchmark knows and fusion does not: the true ego origins (ENU)."""

    segment_id: str
    true_path: np.ndarray  # (F, 3)
    placed_path: np.ndarray  # (F, 3) where the worker's placement put them


def receiver_track(world: World, plan: SegmentPlan, draw: int = 0) -> GpsTrack:
    """The segment's GPS fixes as the service reads them from its upload; ``draw`` > 0: the
    same receiver on the same drive with its bias, noise and outliers drawn anew."""
    if draw:
        plan = replace(plan, noise_seed=plan.noise_seed + 7919 * draw)
    g = segment_gps(world, plan)
    return GpsTrack(g.time, g.lat, g.lon, g.alt, g.speed_mps, g.heading_deg)


def gps_odometry(t: np.ndarray, track: GpsTrack) -> np.ndarray:
    """``T_odom_from_ego (F, 4, 4)``: straight-ahead steps turned and scaled by the receiver's
    course and speed (the lane worker's chain with the pose network's direction of travel
    taken as straight ahead)."""
    turn, dist = gps_steps(track, t)
    typical = float(np.nanmedian(dist)) if np.isfinite(dist).any() else 0.0
    turn, dist = np.nan_to_num(turn), np.where(np.isfinite(dist), dist, typical)
    poses = [np.eye(4)]
    for a, d in zip(turn, dist):
        step = np.eye(4)
        step[:3, :3] = rot_z(a)
        step[:3, 3] = [-np.sin(a / 2) * d, np.cos(a / 2) * d, 0.0]  # along the chord
        poses.append(poses[-1] @ step)
    return np.stack(poses)


def simulated_traversal(
    world: World,
    plan: SegmentPlan,
    noise: DetectorNoise,
    seed: int,
    contributor: int = 1,
    tracked: bool = True,
    true_poses: bool = False,
    gps_draw: int = 0,
    removed: frozenset[int] = frozenset(),
) -> tuple[Traversal, DriveTruth]:
    """One segment's traversal as fusion receives it, in ``world.enu`` (each vehicle its own
    contributor in the benchmarks); ``true_poses``: placed at the simulator's poses instead
    (what fusion could do with perfect positioning); ``gps_draw``: see ``receiver_track``;
    ``removed``: lines repainted away before this drive (``sim.detector_model``)."""
    duration = float(plan.times[-1])
    t = np.arange(0.0, duration + 1e-9, 1.0 / DETECTED_FPS)
    traj = plan.trajectory
    detector = SimulatedDetector(world, noise, traj.direction, seed, removed)
    seen = [detector.frame(traj.T_enu_from_ego(ti), traj.station_at(ti)) for ti in t]
    track = receiver_track(world, plan, gps_draw)
    placed = place_on_gps(t, gps_odometry(t, track), track)

    def to_world(points_seg_enu: np.ndarray) -> np.ndarray:
        lat_lon_h = placed.enu.geodetic_from_enu(points_seg_enu)
        return world.enu.enu_from_geodetic(lat_lon_h[:, 0], lat_lon_h[:, 1], lat_lon_h[:, 2])

    T = placed.T_enu_from_ego
    if true_poses:
        T = np.stack([traj.T_enu_from_ego(ti) for ti in t])
        to_world = lambda p: p  # noqa: E731 -- already in the world's frame
    lanes = [
        FrameLane(to_world(transform_points(T[f], ln.points)), ln.category, ln.score, f)
        for f, found in enumerate(seen)
        for ln in found
    ]
    path = to_world(T[:, :3, 3])
    if tracked:
        lanes = [r.lane for r in track_lanes(lanes, path)]
    trav = Traversal(
        segment_id=plan.segment_id,
        contributor_id=contributor,
        device_id=plan.vehicle.device_id,
        seen_at=plan.recorded_at,
        weight=1.0,
        lanes=tuple(lanes),
        path=path,
    )
    true_path = traj.at(t)[0]
    return trav, DriveTruth(plan.segment_id, true_path, path)


def true_lines(world: World, margin_m: float = 0.0) -> list[np.ndarray]:
    """Every true line of the world's road, ENU ``(n, 3)`` every metre."""
    s = np.arange(margin_m, world.centreline.length - margin_m, 1.0)
    return [line_points(world, line, s) for line in world.section.lines()]
