"""OpenLane's camera-frame lanes and extrinsics, converted to the ego frame exactly as the
official OpenLane 3D evaluator does.

OpenLane stores, per image:

- ``extrinsic``: 4x4 ``T_vehicle_from_cam`` with both frames in the Waymo convention
  (x forward, y left, z up); the vehicle origin is not below the camera;
- ``lane_lines[].xyz``: ``(3, n)`` points in the Waymo-convention camera frame.

The evaluator turns the extrinsic into ``T_ego_from_cam`` (optical camera, ego frame of
``geometry.frames``) with ``R' = inv(R_vg) R R_vg R_gc`` and zeroes its x/y translation, so the
ego origin lies on the ground directly below the camera.
"""

from __future__ import annotations

import numpy as np

from geometry.frames import R_EGO_FROM_LEVEL_CAM, R_OPENLANE_CAM_FROM_CAM
from geometry.transforms import se3

#: Vehicle (x forward, y left, z up) to ego (x right, y forward, z up), as the evaluator names it.
R_VG = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
#: The evaluator's ground-from-camera axis swap; equal to ``R_EGO_FROM_LEVEL_CAM``.
R_GC = R_EGO_FROM_LEVEL_CAM


def ego_from_openlane_extrinsic(extrinsic: np.ndarray) -> np.ndarray:
    """``T_ego_from_cam`` (optical camera axes) from an OpenLane ``extrinsic``."""
    E = np.asarray(extrinsic, dtype=float)
    R = np.linalg.inv(R_VG) @ E[:3, :3] @ R_VG @ R_GC
    return se3(R, [0.0, 0.0, E[2, 3]])


def openlane_extrinsic_from_ego(
    T_ego_from_cam: np.ndarray, forward_offset: float = 0.0
) -> np.ndarray:
    """The OpenLane ``extrinsic`` whose evaluator conversion gives ``T_ego_from_cam``.

    ``forward_offset`` (metres) places the vehicle origin that far behind the camera, as on a
    real car; the evaluator discards it.
    """
    R = R_VG @ T_ego_from_cam[:3, :3] @ np.linalg.inv(R_GC) @ np.linalg.inv(R_VG)
    return se3(R, [forward_offset, 0.0, T_ego_from_cam[2, 3]])


def cam_from_openlane_cam(xyz: np.ndarray) -> np.ndarray:
    """Points ``(3, n)`` of OpenLane's camera frame as ``(n, 3)`` optical camera-frame points."""
    return (R_OPENLANE_CAM_FROM_CAM.T @ np.asarray(xyz, dtype=float)).T


def openlane_cam_from_cam(points_cam: np.ndarray) -> np.ndarray:
    """Optical camera-frame points ``(n, 3)`` as OpenLane ``xyz`` rows ``(3, n)``."""
    return R_OPENLANE_CAM_FROM_CAM @ np.asarray(points_cam, dtype=float).T


def lane_to_ego(xyz: np.ndarray, extrinsic: np.ndarray) -> np.ndarray:
    """An OpenLane lane's ``xyz`` ``(3, n)`` as ego-frame points ``(n, 3)``.

    This is the evaluator's ``E' @ inv(T_openlane_cam_from_cam) @ [xyz; 1]``.
    """
    T = ego_from_openlane_extrinsic(extrinsic)
    pts = cam_from_openlane_cam(xyz)
    return pts @ T[:3, :3].T + T[:3, 3]


#: OpenLane's lane categories by number (its annotation guide), as LaneMap writes them.
CATEGORY_NAMES = {
    0: "unknown", 1: "white dashed", 2: "white solid", 3: "double white dashed",
    4: "double white solid", 5: "white left dashed, right solid",
    6: "white left solid, right dashed", 7: "yellow dashed", 8: "yellow solid",
    9: "double yellow dashed", 10: "double yellow solid", 11: "yellow left dashed, right solid",
    12: "yellow left solid, right dashed", 13: "fishbone", 14: "other", 20: "left kerb",
    21: "right kerb",
}  # fmt: skip


#: The kerbs (road edges): no paint, so no paint is looked for on them, and a kerb is never the
#: same line as a painted one.
KERB_CATEGORIES = (20, 21)


def category_name(category: int) -> str:
    return CATEGORY_NAMES.get(int(category), f"category {category}")
