"""Per-frame 3-D lane ground truth in OpenLane's JSON format.

Points are sampled along each physical line every ``SPACING`` metres of station from just
behind the camera to ``AHEAD`` metres ahead, on the rendered road surface. A point is visible
when it projects into the image in front of the camera and the rendered depth there does not
hide it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.camera import PinholeCamera
from geometry.openlane import openlane_cam_from_cam
from geometry.transforms import se3_inverse, transform_points
from sim.cross_section import LaneLine, category_seen_from
from sim.lens import Lens
from sim.world import World

SPACING = 1.0  # m of station between ground-truth points
AHEAD = 120.0  # m


@dataclass(frozen=True)
class LaneTruth:
    line: LaneLine
    category: int  # as seen from the driving direction
    attribute: int  # OpenLane: 1 left-left, 2 left, 3 right, 4 right-right, 0 other
    s: np.ndarray  # (n,) stations of the points
    points_cam: np.ndarray  # (n, 3) optical camera frame
    visible: np.ndarray  # (n,) bool
    uv: np.ndarray  # (n, 2) pixels (nan where behind the camera)


def _attributes(lines: list[LaneLine], t_vehicle: float, direction: int) -> dict[int, int]:
    """OpenLane's left-left/left/right/right-right attribute of the lines nearest the vehicle."""
    rightward = {ln.line_id: -direction * (ln.t - t_vehicle) for ln in lines}
    left = sorted((v for v in rightward.items() if v[1] < 0), key=lambda kv: -kv[1])
    right = sorted((v for v in rightward.items() if v[1] >= 0), key=lambda kv: kv[1])
    out = {}
    for (line_id, _), code in zip(left, (2, 1)):
        out[line_id] = code
    for (line_id, _), code in zip(right, (3, 4)):
        out[line_id] = code
    return out


def line_points(world: World, line: LaneLine, s: np.ndarray) -> np.ndarray:
    """ENU points ``(n, 3)`` of a line at stations ``s``, on the road surface."""
    t = np.full(s.shape, line.t)
    return world.centreline.point(s, t, world.section.surface_height(t))


def frame_lanes(
    world: World,
    camera: PinholeCamera,
    T_enu_from_cam: np.ndarray,
    s_camera: float,
    t_vehicle: float,
    direction: int,
    depth: np.ndarray,
    lens: Lens | None = None,
) -> list[LaneTruth]:
    a, b = sorted((s_camera - direction * 5.0, s_camera + direction * AHEAD))
    s = np.arange(np.ceil(max(a, 0.0)), min(b, world.centreline.length), SPACING)
    if direction < 0:
        s = s[::-1]
    T_cam_from_enu = se3_inverse(T_enu_from_cam)
    lines = world.section.lines()
    attributes = _attributes(lines, t_vehicle, direction)
    out = []
    for line in lines:
        pts = transform_points(T_cam_from_enu, line_points(world, line, s))
        front = pts[:, 2] > 0.5
        if front.sum() < 2:
            continue
        sl, pts = s[front], pts[front]
        uv, z = lens.project(pts) if lens is not None else camera.project(pts)
        inside = camera.in_image(uv)
        visible = np.zeros(len(pts), dtype=bool)
        iu = np.clip(np.floor(uv[inside, 0]).astype(int), 0, camera.width - 1)
        iv = np.clip(np.floor(uv[inside, 1]).astype(int), 0, camera.height - 1)
        seen = depth[iv, iu]
        visible[inside] = z[inside] <= seen * 1.02 + 0.3
        if visible.sum() < 2:
            continue
        out.append(
            LaneTruth(
                line,
                category_seen_from(line.category, direction),
                attributes.get(line.line_id, 0),
                sl,
                pts,
                visible,
                uv,
            )
        )
    return out


def openlane_json(
    lanes: list[LaneTruth], K: np.ndarray, extrinsic: np.ndarray, file_path: str
) -> dict:
    """The OpenLane annotation of one frame."""
    return {
        "file_path": file_path,
        "intrinsic": np.asarray(K).tolist(),
        "extrinsic": np.asarray(extrinsic).tolist(),
        "lane_lines": [
            {
                "category": lane.category,
                "visibility": lane.visible.astype(float).tolist(),
                "uv": lane.uv[lane.visible].T.tolist(),
                "xyz": openlane_cam_from_cam(lane.points_cam).tolist(),
                "attribute": lane.attribute,
                "track_id": lane.line.line_id,
            }
            for lane in lanes
        ],
    }
