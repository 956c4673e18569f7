"""A few frames of a segment with the lanes the detector found drawn on them, so that the
contributor sees what the map was made of: JPEGs in the blob store (``SegmentFrame`` rows),
made by the lane stage from the frames it already holds."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from geometry.camera import project_with, projection_image_from_ego
from mapping_service.blob_store import BlobStore
from mapping_service.db_models import SegmentFrame
from model.inference import DetectedLane

FRAMES_SHOWN = 4
JPEG_QUALITY = 85
#: One colour per lane of a frame (BGR), cycling.
COLOURS = ((0, 200, 255), (255, 120, 0), (80, 220, 80), (220, 80, 220), (255, 255, 255))


def pick_frames(lanes_per_frame: Sequence[int], shown: int = FRAMES_SHOWN) -> list[int]:
    """Positions of up to ``shown`` detected frames spread over the segment, taken among
    the frames where lanes were found (all of them if none were)."""
    with_lanes = [i for i, n in enumerate(lanes_per_frame) if n > 0]
    pool = with_lanes or list(range(len(lanes_per_frame)))
    if len(pool) <= shown:
        return pool
    at = np.linspace(0, len(pool) - 1, shown).round().astype(int)
    return [pool[i] for i in at]


def draw_lanes(
    frame_rgb: np.ndarray, lanes: Sequence[DetectedLane], K: np.ndarray, T_cam_from_ego: np.ndarray
) -> np.ndarray:
    """The frame (BGR) with each lane's points, projected with ``K`` and the mount, joined."""
    img = cv2.cvtColor(np.ascontiguousarray(frame_rgb), cv2.COLOR_RGB2BGR)
    P = projection_image_from_ego(K, T_cam_from_ego)
    thickness = max(2, round(img.shape[1] / 320))
    for j, lane in enumerate(lanes):
        uv, depth = project_with(P, np.asarray(lane.points, dtype=float))
        seen = np.isfinite(uv).all(1) & (depth > 0)
        if seen.sum() < 2:
            continue
        pts = np.round(uv[seen]).astype(np.int32)
        colour = COLOURS[j % len(COLOURS)]
        cv2.polylines(img, [pts], False, colour, thickness, cv2.LINE_AA)
        for p in pts:
            cv2.circle(img, (int(p[0]), int(p[1])), thickness + 1, colour, -1, cv2.LINE_AA)
    return img


def store_frame(
    store: BlobStore,
    segment_id: str,
    frame_index: int,
    t_s: float,
    image_bgr: np.ndarray,
    lanes: int,
) -> SegmentFrame:
    """The drawn frame as a JPEG blob, and its row (not yet added to a session)."""
    ok, jpeg = cv2.imencode(".jpg", image_bgr, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise ValueError(f"frame {frame_index} could not be encoded as JPEG")
    blob = store.put([jpeg.tobytes()])
    return SegmentFrame(
        segment_id=segment_id, frame_index=frame_index, t_s=t_s, lanes=lanes, blob_key=blob.key
    )
