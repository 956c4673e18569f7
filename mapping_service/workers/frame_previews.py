"""A few frames of a segment with the lanes the detector found drawn on them, so that the
contributor sees what the map was made of: JPEGs in the blob store (``SegmentFrame`` rows),
made by the lane stage from the frames it already holds."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from geometry.camera import project_with, projection_image_from_ego
from mapping_service.core.blob_store import BlobStore, Hold
from mapping_service.core.tables import SegmentFrame
from model.inference import DetectedLane

FRAMES_SHOWN = 4
JPEG_QUALITY = 85
#: The web page's colours by category group (mapping_service/web/lane_style.js), as RGB.
CATEGORY_COLOURS = (
    ((1, 3), "#5b8fc7"),  # white dashed
    ((2, 4, 5, 6), "#1d3557"),  # white solid
    ((7, 9, 11, 12), "#f0a202"),  # yellow dashed
    ((8, 10), "#c2410c"),  # yellow solid
    ((20, 21), "#8d6e63"),  # kerb
)
OTHER_COLOUR = "#9b5de5"


def pick_frames(lanes_per_frame: Sequence[int], shown: int = FRAMES_SHOWN) -> list[int]:
    """Positions of up to ``shown`` detected frames spread over the segment, taken among
    the frames where lanes were found (all of them if none were)."""
    with_lanes = [i for i, n in enumerate(lanes_per_frame) if n > 0]
    pool = with_lanes or list(range(len(lanes_per_frame)))
    if len(pool) <= shown:
        return pool
    at = np.linspace(0, len(pool) - 1, shown).round().astype(int)
    return [pool[i] for i in at]


def lane_colour(category: int) -> tuple[int, int, int]:
    """RGB of a category, as the web page's map draws it."""
    colour = next((c for cats, c in CATEGORY_COLOURS if category in cats), OTHER_COLOUR)
    return tuple(int(colour[i : i + 2], 16) for i in (1, 3, 5))


def draw_lanes(
    frame_rgb: np.ndarray, lanes: Sequence[DetectedLane], K: np.ndarray, T_cam_from_ego: np.ndarray
) -> np.ndarray:
    """The frame (RGB) with each lane projected with ``K`` and the mount, in its category's
    colour on a white outline, so that a line drawn over paint or asphalt stays visible."""
    img = np.ascontiguousarray(frame_rgb).copy()
    P = projection_image_from_ego(K, T_cam_from_ego)
    thickness = max(2, round(img.shape[1] / 320))
    for lane in lanes:
        uv, depth = project_with(P, np.asarray(lane.points, dtype=float))
        seen = np.isfinite(uv).all(1) & (depth > 0.5)
        if seen.sum() < 2:
            continue
        pts = np.round(uv[seen] * 4).astype(np.int32)[:, None]  # 2 bits of sub-pixel precision
        cv2.polylines(img, [pts], False, (255, 255, 255), thickness + 2, cv2.LINE_AA, shift=2)
        cv2.polylines(
            img, [pts], False, lane_colour(lane.category), thickness, cv2.LINE_AA, shift=2
        )
    return img


def store_frame(
    store: BlobStore,
    segment_id: str,
    frame_index: int,
    t_s: float,
    image_rgb: np.ndarray,
    lanes: int,
    hold: Hold | None = None,
) -> SegmentFrame:
    """The drawn frame as a JPEG blob (held by ``hold`` until its row is committed), and its
    row (not yet added to a session)."""
    bgr = cv2.cvtColor(image_rgb, cv2.COLOR_RGB2BGR)
    ok, jpeg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise ValueError(f"frame {frame_index} could not be encoded as JPEG")
    blob = store.put([jpeg.tobytes()], hold=hold)
    return SegmentFrame(
        segment_id=segment_id, frame_index=frame_index, t_s=t_s, lanes=lanes, blob_key=blob.key
    )
