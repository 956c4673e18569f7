"""``lanemap detect``: lanes of an image or a video with a known camera, written as OpenLane
prediction files and drawn over the frames (a PNG for an image, an MP4 for a video).

The camera file is either a simulator/OpenLane-style ``calibration.json`` (``intrinsic`` and
``extrinsic``) or what ``lanemap calibrate --json`` prints (``fx, fy, cx, cy`` and the mount).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from geometry.camera import mount_transform, project_with, projection_image_from_ego
from geometry.openlane import ego_from_openlane_extrinsic
from geometry.transforms import se3_inverse
from model.inference import DetectedLane, LaneDetector, read_frames
from sim.video import VideoWriter

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp"}
#: Drawing colours (RGB): markings white or yellow by OpenLane category, road edges green.
YELLOW = {7, 8, 9, 10, 11, 12}
EDGES = {20, 21}


class CameraFileError(ValueError):
    """The camera file cannot be read; the message says why."""


@dataclass(frozen=True)
class Camera:
    K: np.ndarray  # (3, 3) pixels of the video
    T_cam_from_ego: np.ndarray  # (4, 4)


def read_camera(path: Path) -> Camera:
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise CameraFileError(f"{path}: no such file") from None
    except json.JSONDecodeError as e:
        raise CameraFileError(f"{path}: not JSON ({e})") from None
    return camera_from_json(data, str(path))


def camera_from_json(data: dict, source: str = "camera") -> Camera:
    """A camera from a ``calibration.json`` dict or ``SegmentCalibration.to_json()``."""
    if "intrinsic" not in data and data.get("fx") is None:
        raise CameraFileError(
            f"{source}: the calibration has no focal length ({data.get('verdict')})"
        )
    try:
        if "intrinsic" in data:
            K = np.asarray(data["intrinsic"], dtype=float).reshape(3, 3)
            T_ego_from_cam = ego_from_openlane_extrinsic(np.asarray(data["extrinsic"], float))
        else:
            K = np.array([[data["fx"], 0, data["cx"]], [0, data["fy"], data["cy"]], [0, 0, 1.0]])
            angles = (np.radians(data.get(k) or 0.0) for k in ("pitch_deg", "roll_deg", "yaw_deg"))
            T_ego_from_cam = mount_transform(float(data["camera_height_m"]), *angles)
    except (KeyError, TypeError, ValueError) as e:
        raise CameraFileError(f"{source}: not a camera file ({e!r})") from None
    return Camera(K, se3_inverse(T_ego_from_cam))


def prediction_json(lanes: list[DetectedLane], file_path: str) -> dict:
    """OpenLane's prediction format: ``xyz`` rows in the ego frame, increasing y."""
    return {
        "file_path": file_path,
        "lane_lines": [
            {"xyz": ln.points.tolist(), "category": ln.category, "score": ln.score} for ln in lanes
        ],
    }


def draw_lanes(frame: np.ndarray, lanes: list[DetectedLane], camera: Camera) -> np.ndarray:
    out = frame.copy()
    P = projection_image_from_ego(camera.K, camera.T_cam_from_ego)
    for ln in lanes:
        uv, depth = project_with(P, ln.points)
        uv = uv[depth > 0.5]
        if len(uv) < 2:
            continue
        colour = (40, 200, 60) if ln.category in EDGES else (
            (240, 200, 30) if ln.category in YELLOW else (255, 255, 255))  # fmt: skip
        pts = np.round(uv * 4).astype(np.int32)[:, None]  # 2 bits of sub-pixel precision
        cv2.polylines(out, [pts], False, colour, 2, cv2.LINE_AA, shift=2)
    return out


def detect_file(source: Path, camera: Camera, detector: LaneDetector, out_dir: Path) -> int:
    """Detect every frame of ``source``; writes ``<frame>.json`` per frame (the image's own
    name for an image) and the overlay; returns the number of frames."""
    out_dir.mkdir(parents=True, exist_ok=True)
    if source.suffix.lower() in IMAGE_SUFFIXES:
        image = cv2.imread(str(source))
        if image is None:
            raise ValueError(f"{source} is not a readable image")
        frames, fps = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)[None], None
    else:
        frames, fps = read_frames(source)
    overlay = None
    if fps is not None:
        h, w = frames.shape[1:3]
        overlay = VideoWriter(out_dir / f"{source.stem}_lanes.mp4", w, h, fps)
    # Frames are named as the simulator's ground truth names them, "<segment>/<frame>.jpg"
    # (a segment's video is segments/<segment>/video.mp4), so lanemap eval can compare them.
    clip = source.parent.name if source.stem == "video" else source.stem
    try:
        for i, frame in enumerate(frames):
            lanes = detector.detect(frame, camera.K, camera.T_cam_from_ego)
            name = f"{clip}/{i:06d}.jpg" if overlay else source.name
            pred = prediction_json(lanes, name)
            (out_dir / Path(name).name).with_suffix(".json").write_text(json.dumps(pred))
            drawn = draw_lanes(frame, lanes, camera)
            if overlay:
                overlay.write(drawn)
            else:
                cv2.imwrite(str(out_dir / f"{source.stem}_lanes.png"), drawn[..., ::-1])
    finally:
        if overlay:
            overlay.close()
    return len(frames)
