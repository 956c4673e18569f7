"""SO(3) and SE(3): rotations, rigid transforms and their conversions.

Rotations are 3x3 matrices acting on column vectors; transforms are 4x4 homogeneous matrices
named ``T_dst_from_src``. Point arrays are ``(N, 3)``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def rot_x(angle: float) -> np.ndarray:
    """Rotation by ``angle`` radians about the x axis (right-hand rule)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    """Rotation by ``angle`` radians about the y axis (right-hand rule)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    """Rotation by ``angle`` radians about the z axis (right-hand rule)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def so3_exp(axis_angle: np.ndarray) -> np.ndarray:
    """Rotation matrix of an axis-angle vector (direction = axis, norm = angle in radians);
    ``(N, 3)`` gives ``(N, 3, 3)``. One vector takes Rodrigues' formula directly (scipy's
    general path costs tens of microseconds a call, which the calibration's inner loops feel)."""
    w = np.asarray(axis_angle, dtype=float)
    if w.shape != (3,):
        return Rotation.from_rotvec(w).as_matrix()
    angle = float(np.sqrt(w @ w))
    if angle < 1e-12:
        return np.eye(3)
    x, y, z = w / angle
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def so3_log(R: np.ndarray) -> np.ndarray:
    """Axis-angle vector of a rotation matrix; the angle lies in [0, pi]."""
    return Rotation.from_matrix(np.asarray(R, dtype=float)).as_rotvec()


def rotation_from_euler_zyx(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """``Rz(yaw) @ Ry(pitch) @ Rx(roll)``: intrinsic z-y'-x'' Euler angles in radians."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def euler_zyx_from_rotation(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`rotation_from_euler_zyx`: ``(yaw, pitch, roll)`` in radians."""
    yaw, pitch, roll = Rotation.from_matrix(np.asarray(R, dtype=float)).as_euler("ZYX")
    return float(yaw), float(pitch), float(roll)


def rotation_angle(R: np.ndarray) -> float:
    """Angle (radians) of a rotation matrix, robust near 0 and pi."""
    return float(np.linalg.norm(so3_log(R)))


def se3(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Build a 4x4 transform from a 3x3 rotation and a translation of length 3."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(t, dtype=float).reshape(3)
    return T


def se3_inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (uses R^T, not a general matrix inverse)."""
    R = T[:3, :3]
    t = T[:3, 3]
    return se3(R.T, -R.T @ t)


def compose(*transforms: np.ndarray) -> np.ndarray:
    """``compose(T_a_from_b, T_b_from_c) == T_a_from_c`` (right-to-left, like ``@``)."""
    out = np.eye(4)
    for T in transforms:
        out = out @ T
    return out


def transform_points(T_dst_from_src: np.ndarray, points_src: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to ``(N, 3)`` points."""
    pts = np.asarray(points_src, dtype=float)
    return pts @ T_dst_from_src[:3, :3].T + T_dst_from_src[:3, 3]


def relative_transform(T_world_from_a: np.ndarray, T_world_from_b: np.ndarray) -> np.ndarray:
    """``T_a_from_b``: the pose of frame b seen from frame a."""
    return se3_inverse(T_world_from_a) @ T_world_from_b
