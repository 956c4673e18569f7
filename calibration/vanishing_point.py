"""The road's vanishing point in one frame, and the camera's pitch and yaw from it.

Lane markings, kerbs and the road's edges are parallel lines on the ground; in the image their
straight pieces near the car meet at the point where the driving direction vanishes. Given the
focal length and principal point, that point's ray is the road's direction in the camera
frame, so it gives the mount's pitch and yaw (``geometry.camera.mount_rotation``'s angles, at
the roll given, 0 by default) without any depth or motion: a straight road calibrates them.

Per frame: line segments (OpenCV's LSD) in the image below ``TOP`` of its height, slanted
between ``MIN_SLANT_DEG`` and ``MAX_SLANT_DEG`` from the horizontal and at least
``MIN_LENGTH`` of the width long; a RANSAC over pairs of them picks the point that the most
segment length points at (a segment agrees when its direction is within ``AGREE_DEG`` of the
way to the point), which is then refitted by least squares over the agreeing segments. A frame
answers only where segments leaning both ways agree (one line alone fixes no point on it),
the point lies above all of them and within ``MAX_OFF_AXIS_DEG`` of the optical axis. On a
curve the point follows the tangent of the near road, so a segment's value is the median over
its frames (``segment_angles``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from calibration.mounting import RobustValue, robust_value
from geometry.frames import R_EGO_FROM_LEVEL_CAM
from geometry.transforms import rot_y

WORK_WIDTH = 640  # frames are searched at most this wide
TOP = 0.3  # segments above this fraction of the height are not looked at
BOTTOM = 0.95  # nor those below this one (a bonnet's edge)
MIN_LENGTH = 0.03  # of the width
MIN_SLANT_DEG, MAX_SLANT_DEG = 12.0, 80.0
AGREE_DEG = 1.5
ITERATIONS = 400
MIN_SIDE_LENGTH = 0.08  # of the width: agreeing length needed on each side
#: A dashcam looks along the road: points further than this from the optical axis (in either
#: direction) are not the road's.
MAX_OFF_AXIS_DEG = 12.0


@dataclass(frozen=True)
class VanishingPoint:
    u: float  # pixels, in the frame as given
    v: float
    support: float  # agreeing segment length over the frame's width
    segments: int  # agreeing segments


@dataclass(frozen=True)
class _Lines:
    """The candidate segments at the working scale, with what every RANSAC round reads."""

    mid: np.ndarray  # (N, 2)
    unit: np.ndarray  # (N, 2) directions
    normal: np.ndarray  # (N, 2), with ``offset``: normal . p = offset on the line
    offset: np.ndarray
    length: np.ndarray
    lean: np.ndarray  # sign of dx * dy: image rows grow downwards, > 0 right of the point


def _lines(gray: np.ndarray) -> _Lines:
    """The segments (OpenCV's LSD) that can be a road line's: low enough, slanted, long
    enough."""
    h, w = gray.shape
    found = cv2.createLineSegmentDetector().detect(gray)[0]
    seg = np.zeros((0, 4)) if found is None else found.reshape(-1, 4).astype(float)
    d = seg[:, 2:] - seg[:, :2]
    length = np.hypot(d[:, 0], d[:, 1])
    slant = np.degrees(np.arctan2(np.abs(d[:, 1]), np.abs(d[:, 0])))
    mid = 0.5 * (seg[:, :2] + seg[:, 2:])
    keep = (
        (length >= MIN_LENGTH * w)
        & (slant >= MIN_SLANT_DEG)
        & (slant <= MAX_SLANT_DEG)
        & (mid[:, 1] >= TOP * h)
        & (mid[:, 1] <= BOTTOM * h)
    )
    d, length, mid = d[keep], length[keep], mid[keep]
    unit = d / length[:, None]
    normal = np.stack([-unit[:, 1], unit[:, 0]], 1)
    return _Lines(mid, unit, normal, (normal * mid).sum(1), length, np.sign(d[:, 0] * d[:, 1]))


def _agreeing(lines: _Lines, point: np.ndarray) -> np.ndarray:
    """Which segments point at ``point`` (within ``AGREE_DEG``) and lie below it."""
    to = point[None] - lines.mid
    cos = np.abs((lines.unit * to).sum(1)) / (np.hypot(*to.T) + 1e-9)
    return (cos >= np.cos(np.radians(AGREE_DEG))) & (lines.mid[:, 1] > point[1])


def _least_squares(lines: _Lines, pick: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """The point nearest (weighted squared distance) to the picked segments' infinite lines."""
    n, c = lines.normal[pick], lines.offset[pick]
    A = (n * weight[:, None]).T @ n
    return np.linalg.solve(A + 1e-9 * np.eye(2), (n * weight[:, None]).T @ c)


def vanishing_point(image: np.ndarray, K: np.ndarray, seed: int = 0) -> VanishingPoint | None:
    """The road's vanishing point in ``image`` ((H, W) or (H, W, 3) uint8) seen with the
    camera ``K``, within ``MAX_OFF_AXIS_DEG`` of its axis, or None where the frame's lines do
    not fix one."""
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    scale = min(1.0, WORK_WIDTH / gray.shape[1])
    if scale < 1.0:
        gray = cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    w = gray.shape[1]
    centre = K[:2, 2] * scale
    reach = np.tan(np.radians(MAX_OFF_AXIS_DEG)) * np.array([K[0, 0], K[1, 1]]) * scale
    lines = _lines(gray)
    if len(lines.length) < 2:
        return None
    length, leans = lines.length, lines.lean
    rng = np.random.default_rng(seed)
    pairs = rng.choice(len(length), size=(ITERATIONS, 2), p=length / length.sum())
    best, best_score = None, 0.0
    for pair in pairs:
        if leans[pair[0]] == leans[pair[1]]:
            continue
        point = _least_squares(lines, pair, np.ones(2))
        if (np.abs(point - centre) > reach).any():
            continue
        score = length[_agreeing(lines, point)].sum()
        if score > best_score:
            best, best_score = point, score
    if best is None:
        return None
    agree = _agreeing(lines, best)
    point = _least_squares(lines, agree, length[agree])
    agree = _agreeing(lines, point)
    if (np.abs(point - centre) > reach).any():
        return None
    sides = [length[agree & (leans == s)].sum() for s in (-1.0, 1.0)]
    if min(sides) < MIN_SIDE_LENGTH * w:
        return None
    return VanishingPoint(
        float(point[0] / scale), float(point[1] / scale), float(sum(sides) / w), int(agree.sum())
    )


def camera_angles(K: np.ndarray, u: float, v: float, roll: float = 0.0) -> tuple[float, float]:
    """``(pitch, yaw)`` radians of a camera ``K`` mounted with ``roll`` whose driving
    direction vanishes at pixel ``(u, v)``."""
    ray = np.linalg.solve(K, np.array([u, v, 1.0]))
    # R_ego_from_cam = rot_z(yaw) rot_x(-pitch) rot_y(roll) R_level; the road's direction in
    # the ego frame is +y, so rot_y(roll) R_level ray = rot_x(pitch) rot_z(-yaw) (0, 1, 0)
    # = (sin yaw, cos yaw cos pitch, cos yaw sin pitch).
    r = rot_y(roll) @ R_EGO_FROM_LEVEL_CAM @ (ray / np.linalg.norm(ray))
    return float(np.arctan2(r[2], r[1])), float(np.arctan2(r[0], np.hypot(r[1], r[2])))


@dataclass(frozen=True)
class VanishingAngles:
    """Per frame where a vanishing point was found: its time, the pitch and yaw it gives."""

    times_s: np.ndarray
    pitch_deg: np.ndarray
    yaw_deg: np.ndarray
    frames: int  # frames looked at

    @property
    def pitch(self) -> RobustValue:
        return robust_value(self.pitch_deg)

    @property
    def yaw(self) -> RobustValue:
        return robust_value(self.yaw_deg)


def segment_angles(frames, K: np.ndarray, times_s, roll: float = 0.0) -> VanishingAngles:
    """The pitch and yaw (degrees) of every frame (images at ``K``'s size, taken at
    ``times_s``) whose vanishing point could be found."""
    rows, n = [], 0
    for n, (image, t) in enumerate(zip(frames, times_s, strict=True), start=1):
        vp = vanishing_point(image, K, seed=n)
        if vp is not None:
            rows.append((t, *np.degrees(camera_angles(K, vp.u, vp.v, roll))))
    out = np.array(rows, dtype=float).reshape(-1, 3)
    return VanishingAngles(out[:, 0], out[:, 1], out[:, 2], n)
