"""A segment's trajectory in the world: relative camera motions chained into ego poses in
an odometry frame (the first frame's ego frame), laid over the GPS track in a local ENU frame
(``geometry.trajectory_alignment``), and lane points carried from each frame's ego frame to
WGS84."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.geodesy import LocalENU
from geometry.gps_track import GpsTrack, moving_average
from geometry.trajectory_alignment import Alignment, align_to_gps
from geometry.transforms import rot_z, se3_inverse, transform_points


def chain_motions(T_next_from_cam: np.ndarray, T_ego_from_cam: np.ndarray) -> np.ndarray:
    """``T_odom_from_ego (N + 1, 4, 4)`` from ``N`` relative motions ``T_next_from_cam``
    (each frame's camera points in the next frame's camera), odom = the first ego frame."""
    T_cam_from_ego = se3_inverse(T_ego_from_cam)
    poses = [np.eye(4)]
    for T in np.asarray(T_next_from_cam, dtype=float):
        T_ego_next_from_ego = T_ego_from_cam @ T @ T_cam_from_ego
        poses.append(poses[-1] @ se3_inverse(T_ego_next_from_ego))
    return np.stack(poses)


#: Positions are averaged over this long before a heading or distance is taken from them.
POSITION_WINDOW_S = 2.0


def gps_steps(track: GpsTrack, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(turn, distance)`` between consecutive times ``t``: rad turned left and metres
    driven, from the receiver's course and speed where the track has them, else from its
    positions averaged over ``POSITION_WINDOW_S`` (each heading is taken afresh from the
    positions, so its noise does not add up along the segment); nan outside the track."""
    t = np.asarray(t, dtype=float)
    turn = track.turned(t[:-1], t[1:])
    has_speed = bool(np.isfinite(track.speed_mps).all())
    dist = track.travelled(t[:-1], t[1:]) if has_speed else None
    if np.isfinite(turn).any() and dist is not None:
        return turn, dist
    enu = track.enu(LocalENU(float(track.lat[0]), float(track.lon[0]), 0.0))[:, :2]
    smooth = np.stack([moving_average(track.t, enu[:, i], POSITION_WINDOW_S) for i in range(2)], 1)
    inside = (t >= track.t[0]) & (t <= track.t[-1])
    xy = np.stack([np.interp(t, track.t, smooth[:, i]) for i in range(2)], 1)
    step = np.diff(xy, axis=0)
    if dist is None:
        dist = np.where(inside[:-1] & inside[1:], np.linalg.norm(step, axis=1), np.nan)
    if not np.isfinite(turn).any():
        ahead = np.gradient(xy, t, axis=0)
        heading = np.unwrap(np.arctan2(ahead[:, 1], ahead[:, 0]))  # left (anticlockwise) +
        slow = np.linalg.norm(ahead, axis=1) < 2.0  # below walking-plus pace: no heading
        turn = np.diff(heading)
        turn[~(inside[:-1] & inside[1:]) | slow[:-1] | slow[1:]] = np.nan
    return turn, dist


@dataclass(frozen=True)
class WorldTrajectory:
    enu: LocalENU  # anchored at the segment's first GPS fix
    T_enu_from_ego: np.ndarray  # (N, 4, 4) per frame
    alignment: Alignment


def place_on_gps(t: np.ndarray, T_odom_from_ego: np.ndarray, track: GpsTrack) -> WorldTrajectory:
    """The poses at times ``t`` (seconds from the first frame) in ENU: rotated about the
    vertical, scaled horizontally and shifted onto the fixes, robustly (outlying fixes and the
    receiver's slow bias move the whole trajectory at most, never bend it). Where the track
    has no altitudes, heights stay those of the odometry from the first fix's ellipsoid."""
    alt = np.where(np.isfinite(track.alt), track.alt, 0.0)
    enu = LocalENU(float(track.lat[0]), float(track.lon[0]), float(alt[0]))
    gps = enu.enu_from_geodetic(track.lat, track.lon, alt)
    odom_xyz = T_odom_from_ego[:, :3, 3]
    if not np.isfinite(track.alt).all():
        gps[:, 2] = np.interp(track.t, t, odom_xyz[:, 2])
    fit = align_to_gps(t, odom_xyz, track.t, gps)
    # The scale corrects the odometry's distances only; the lanes seen from each pose are
    # metric already, so each pose is turned rigidly and put at its scaled, shifted position.
    T = np.array(T_odom_from_ego, dtype=float)
    T[:, :3, :3] = rot_z(fit.yaw_rad) @ T[:, :3, :3]
    T[:, :3, 3] = fit.apply(odom_xyz)
    return WorldTrajectory(enu, T, fit)


def geodetic_lane(trajectory: WorldTrajectory, frame: int, points_ego: np.ndarray) -> np.ndarray:
    """``(n, 3)`` longitude, latitude (degrees), ellipsoidal height (m) of a lane's ego-frame
    points seen in ``frame``."""
    enu = transform_points(trajectory.T_enu_from_ego[frame], points_ego)
    lat_lon_h = trajectory.enu.geodetic_from_enu(enu)
    return lat_lon_h[:, [1, 0, 2]]
