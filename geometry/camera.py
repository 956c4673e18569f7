"""The pinhole camera: intrinsics, projection, back-projection and the camera mount.

Pixel coordinates follow the image frame of ``geometry.frames``: the origin is the top-left
corner of the top-left pixel, so that pixel (i, j) has its centre at (u, v) = (j + 0.5, i + 0.5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.frames import R_EGO_FROM_LEVEL_CAM
from geometry.transforms import rot_x, rot_y, rot_z, se3


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of a pinhole camera; ``width``/``height`` are the image size in pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @property
    def K(self) -> np.ndarray:
        """The 3x3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_K(cls, K: np.ndarray, width: int, height: int) -> PinholeCamera:
        K = np.asarray(K, dtype=float)
        return cls(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), width, height)

    def scaled(self, sx: float, sy: float | None = None) -> PinholeCamera:
        """The same camera after resizing the image by ``sx`` (and ``sy``, default ``sx``)."""
        sy = sx if sy is None else sy
        return PinholeCamera(
            self.fx * sx,
            self.fy * sy,
            self.cx * sx,
            self.cy * sy,
            round(self.width * sx),
            round(self.height * sy),
        )

    def resized(self, width: int, height: int) -> PinholeCamera:
        """The same camera after resizing the image to ``width`` x ``height`` pixels."""
        sx, sy = width / self.width, height / self.height
        return PinholeCamera(self.fx * sx, self.fy * sy, self.cx * sx, self.cy * sy, width, height)

    def cropped(self, left: int, top: int, width: int, height: int) -> PinholeCamera:
        """The camera of the sub-image whose top-left pixel was (``left``, ``top``)."""
        return PinholeCamera(self.fx, self.fy, self.cx - left, self.cy - top, width, height)

    def project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project ``(N, 3)`` camera-frame points; returns ``uv (N, 2)`` pixels and ``depth (N,)``.

        Points at or behind the optical centre get ``nan`` pixel coordinates.
        """
        pts = np.asarray(points_cam, dtype=float)
        z = pts[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(z > 0, self.fx * pts[:, 0] / z + self.cx, np.nan)
            v = np.where(z > 0, self.fy * pts[:, 1] / z + self.cy, np.nan)
        return np.stack([u, v], axis=1), z

    def backproject(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Camera-frame points ``(N, 3)`` of pixels ``uv (N, 2)`` at z-depth ``depth (N,)``."""
        uv = np.asarray(uv, dtype=float)
        d = np.asarray(depth, dtype=float)
        x = (uv[:, 0] - self.cx) / self.fx * d
        y = (uv[:, 1] - self.cy) / self.fy * d
        return np.stack([x, y, d], axis=1)

    def rays(self) -> np.ndarray:
        """Camera-frame rays ``(H, W, 3)`` through every pixel centre, with z = 1."""
        u = np.arange(self.width) + 0.5
        v = np.arange(self.height) + 0.5
        uu, vv = np.meshgrid(u, v)
        return np.stack(
            [(uu - self.cx) / self.fx, (vv - self.cy) / self.fy, np.ones_like(uu)], axis=-1
        )

    def in_image(self, uv: np.ndarray) -> np.ndarray:
        """Mask of pixel coordinates that lie inside the image."""
        u, v = uv[:, 0], uv[:, 1]
        return (u >= 0) & (u < self.width) & (v >= 0) & (v < self.height)


def projection_image_from_ego(K: np.ndarray, T_cam_from_ego: np.ndarray) -> np.ndarray:
    """``P_image_from_ego = K @ T_cam_from_ego[:3]`` (3x4)."""
    return np.asarray(K, dtype=float) @ np.asarray(T_cam_from_ego, dtype=float)[:3, :]


def project_with(P: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project ``(N, 3)`` points with a 3x4 projection; returns ``uv (N, 2)`` and depth ``(N,)``."""
    pts = np.asarray(points, dtype=float)
    h = pts @ P[:, :3].T + P[:, 3]
    z = h[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.where(z[:, None] > 0, h[:, :2] / z[:, None], np.nan)
    return uv, z


def mount_rotation(pitch: float, roll: float, yaw: float) -> np.ndarray:
    """``R_ego_from_cam`` of a camera mounted with the given angles (radians).

    - ``pitch`` > 0 tilts the optical axis down towards the road;
    - ``roll`` turns the camera about its optical axis, > 0 lowering its right side;
    - ``yaw`` > 0 turns the optical axis to the left (counter-clockwise seen from above).
    """
    return rot_z(yaw) @ rot_x(-pitch) @ rot_y(roll) @ R_EGO_FROM_LEVEL_CAM


def mount_transform(height: float, pitch: float, roll: float, yaw: float) -> np.ndarray:
    """``T_ego_from_cam``: the camera ``height`` metres above the ego origin, see
    :func:`mount_rotation` for the angles."""
    return se3(mount_rotation(pitch, roll, yaw), [0.0, 0.0, height])
