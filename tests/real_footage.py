"""Real footage as an upload: KITTI odometry sequence 06 (``../shared/data/kitti-odometry-06``,
its README) turned into what the service accepts, an H.264/MP4 video and a GPS CSV.

The GPS is made from the surveyed camera poses: the camera's path is laid on the ground plane
(its z forward to the north, x right to the east, -y up) about an arbitrary geodetic anchor,
and each fix gets the frame's time, the speed (m/s) and the course over ground (degrees
clockwise from north) of the path. The returned dict is the true camera, for comparing a
calibration with.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from geometry.geodesy import LocalENU
from sim.video import VideoWriter

ANCHOR = (49.0, 8.4, 115.0)  # lat, lon (degrees), ellipsoidal height (m): Karlsruhe
CAMERA_HEIGHT_M = 1.65


def read_projection(path: Path) -> np.ndarray:
    """The first 3x4 projection matrix (P0, the left grayscale camera) of the calibration."""
    return np.array(path.read_text().split()[:12], dtype=float).reshape(3, 4)


def read_poses(path: Path) -> np.ndarray:
    """Per frame the 3x4 ``[R|t]`` of the camera in frame 0's camera frame, ``(N, 3, 4)``."""
    return np.loadtxt(path, ndmin=2).reshape(-1, 3, 4)


def ground_track(poses: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, ...]:
    """ENU positions ``(N, 3)`` (m) of the camera, its ground speed (m/s) and its course over
    ground (degrees clockwise from north), both from the path's central differences."""
    x, y, z = poses[:, :, 3].T
    enu = np.stack([x, z, -y], 1)
    east, north = (np.gradient(enu[:, i], times) for i in range(2))
    speed = np.hypot(east, north)
    course = np.mod(np.degrees(np.arctan2(east, north)), 360.0)
    return enu, speed, course


def write_gps_csv(path: Path, times: np.ndarray, enu: np.ndarray, speed, course) -> None:
    """The CSV ``geometry.gps_files.parse_csv`` reads: ``t,lat,lon,alt,speed,heading``."""
    geo = LocalENU(*ANCHOR).geodetic_from_enu(enu)
    rows = ["t,lat,lon,alt,speed,heading"]
    for t, (lat, lon, alt), v, c in zip(times, geo, speed, course):
        rows.append(f"{t:.3f},{lat:.9f},{lon:.9f},{alt:.3f},{v:.3f},{c:.3f}")
    path.write_text("\n".join(rows) + "\n")


def kitti_upload(src: Path, out: Path) -> tuple[Path, Path, dict]:
    """``src``, the KITTI folder, as ``out/video.mp4`` (the grayscale frames as three equal
    channels, at the sequence's mean frame rate), ``out/gps.csv`` and the true camera."""
    src, out = Path(src), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    images = sorted((src / "image_0").glob("*.png"))
    times = np.loadtxt(src / "times.txt", ndmin=1)[: len(images)]
    times = times - times[0]
    poses = read_poses(src / "poses.txt")[: len(images)]
    if not len(images) == len(times) == len(poses) >= 2:
        raise ValueError(f"{src}: {len(images)} images, {len(times)} times, {len(poses)} poses")
    first = cv2.imread(str(images[0]), cv2.IMREAD_GRAYSCALE)
    height, width = first.shape
    fps = (len(times) - 1) / float(times[-1])
    video = out / "video.mp4"
    with VideoWriter(video, width, height, fps) as writer:
        for path in images:
            gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            writer.write(np.repeat(gray[:, :, None], 3, axis=2))
    gps = out / "gps.csv"
    write_gps_csv(gps, times, *ground_track(poses, times))
    P = read_projection(src / "calib_P0_P1.txt")
    camera = {
        "fx": float(P[0, 0]),
        "fy": float(P[1, 1]),
        "cx": float(P[0, 2]),
        "cy": float(P[1, 2]),
        "width": int(width),
        "height": int(height),
        "camera_height_m": CAMERA_HEIGHT_M,
    }
    return video, gps, camera
