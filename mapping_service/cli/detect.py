"""``lanemap detect``: lanes of an image or a video with a known camera, written as OpenLane
prediction files and drawn over the frames (a PNG for an image, an MP4 for a video).

The camera file is read by ``geometry.camera_file`` (a ``calibration.json`` or what
``lanemap calibrate --json`` prints).
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2

from geometry.camera_file import Camera
from mapping_service.workers.frame_previews import draw_lanes
from model.inference import DetectedLane, LaneDetector, read_frames, undistort_image
from sim.video import VideoWriter

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp"}


def prediction_json(lanes: list[DetectedLane], file_path: str) -> dict:
    """OpenLane's prediction format: ``xyz`` rows in the ego frame, increasing y."""
    return {
        "file_path": file_path,
        "lane_lines": [
            {"xyz": ln.points.tolist(), "category": ln.category, "score": ln.score} for ln in lanes
        ],
    }


def detect_file(
    source: Path, camera: Camera, detector: LaneDetector, out_dir: Path, progress=None
) -> int:
    """Detect every frame of ``source``; writes ``<frame>.json`` per frame of a video, or
    ``<folder>/<image>.json`` for an image (OpenLane's layout: an image of
    ``images/<segment>/<frame>.jpg`` is scored by ``lanemap eval`` against
    ``annotations/<segment>/<frame>.json`` as it is), and the overlay; returns the number of
    frames. ``progress(done, total)`` is called after each frame."""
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
            # A lens with distortion is undistorted first: the network's camera is a pinhole.
            frame = undistort_image(frame, camera.K, camera.distortion)
            lanes = detector.detect(frame, camera.K, camera.T_cam_from_ego)
            name = f"{clip}/{i:06d}.jpg" if overlay else f"{source.parent.name}/{source.name}"
            pred = prediction_json(lanes, name)
            written = out_dir / (Path(name).name if overlay else name)
            written.parent.mkdir(parents=True, exist_ok=True)
            written.with_suffix(".json").write_text(json.dumps(pred))
            drawn = draw_lanes(frame, lanes, camera.K, camera.T_cam_from_ego)
            if overlay:
                overlay.write(drawn)
            else:
                cv2.imwrite(str(out_dir / f"{source.stem}_lanes.png"), drawn[..., ::-1])
            if progress is not None:
                progress(i + 1, len(frames))
    finally:
        if overlay:
            overlay.close()
    return len(frames)
