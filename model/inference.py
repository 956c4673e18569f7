"""The one seam between the service (and the calibration tools) and the networks.

Takes numpy images (H, W, 3) uint8 and returns numpy dataclasses; no tensor leaves this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np
import torch

from model.checkpoint import DEFAULT_DEPTH_CHECKPOINT, DEFAULT_LANES_CHECKPOINT
from model.depth_net import depth_from_disparity
from model.depth_trainer import load_run
from model.feature_tracks import track_features
from model.lane_decode import DetectedLane
from model.lane_detector import NetworkLaneDetector
from model.segment_data import decode_video
from model.undistortion import undistort_image

__all__ = [
    "DEFAULT_DEPTH_CHECKPOINT",
    "DEFAULT_LANES_CHECKPOINT",
    "CameraEstimator",
    "DetectedLane",
    "LaneDetector",
    "NetworkCameraEstimator",
    "NetworkLaneDetector",
    "PairMotion",
    "read_frames",
    "track_features",
    "undistort_image",
]


def read_frames(
    path: Path, every: int = 1, size: tuple[int, int] | None = None
) -> tuple[np.ndarray, float]:
    """The frames ``(N, H, W, 3) uint8`` of a video file (every ``every``-th from the first,
    resized to ``size`` = (W, H) if given) and its frame rate."""
    frames, fps, _ = decode_video(Path(path), size=size, every=every)
    return frames, fps


@dataclass(frozen=True)
class PairMotion:
    """What the pose network saw between a target frame and a source frame ``k`` later."""

    T_source_from_target: np.ndarray  # (4, 4), metres
    axis_angle: np.ndarray  # (3,) camera frame, radians
    K: np.ndarray  # (3, 3) in pixels of the original image, from the intrinsics head

    @property
    def yaw(self) -> float:
        """Rotation about the camera's vertical axis (its y axis points down), radians."""
        return float(self.axis_angle[1])


class CameraEstimator(Protocol):
    def depth(self, image: np.ndarray) -> np.ndarray: ...

    def motions(self, targets: list[np.ndarray], sources: list[np.ndarray]) -> list[PairMotion]: ...


class LaneDetector(Protocol):
    """What the lane worker needs: lanes in the ego frame of one image. The trained network
    (``NetworkLaneDetector``) or, in tests that must not depend on one, a fake."""

    def detect(
        self, image: np.ndarray, K: np.ndarray, T_cam_from_ego: np.ndarray
    ) -> list[DetectedLane]: ...


class NetworkCameraEstimator:
    """The trained depth and pose/intrinsics networks (the default checkpoint unless told)."""

    def __init__(self, checkpoint: Path | None = None, device: str | None = None):
        path = Path(checkpoint) if checkpoint else DEFAULT_DEPTH_CHECKPOINT
        if not path.exists():
            raise FileNotFoundError(
                f"no depth/pose checkpoint at {path}: train one with 'lanemap train depth' "
                "and pass it with --checkpoint"
            )
        run = load_run(path)
        self.size = run.config.size  # (W, H) the networks expect
        self.device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        self.depth_net = run.depth_net.to(self.device).eval()
        self.pose_net = run.pose_net.to(self.device).eval()

    def _tensor(self, images: list[np.ndarray]) -> torch.Tensor:
        resized = [cv2.resize(im, self.size, interpolation=cv2.INTER_AREA) for im in images]
        t = torch.from_numpy(np.stack(resized)).permute(0, 3, 1, 2).float() / 255.0
        return t.to(self.device)

    @torch.no_grad()
    def depth(self, image: np.ndarray) -> np.ndarray:
        """Metric depth (H, W) in metres at the image's own size."""
        disp = self.depth_net(self._tensor([image]))[0]
        depth = depth_from_disparity(disp)[0, 0].cpu().numpy()
        return cv2.resize(depth, (image.shape[1], image.shape[0]), interpolation=cv2.INTER_LINEAR)

    @torch.no_grad()
    def motions(self, targets: list[np.ndarray], sources: list[np.ndarray]) -> list[PairMotion]:
        """The pose network's motion and K for each (target, source) pair."""
        out = self.pose_net(self._tensor(targets), self._tensor(sources))
        h, w = targets[0].shape[:2]
        sx, sy = self.size[0] / w, self.size[1] / h
        scale = np.diag([1 / sx, 1 / sy, 1.0])
        return [
            PairMotion(
                out.T_source_from_target[i].cpu().numpy().astype(float),
                out.axis_angle[i].cpu().numpy().astype(float),
                scale @ out.K[i].cpu().numpy().astype(float),
            )
            for i in range(len(targets))
        ]

    def motion(self, target: np.ndarray, source: np.ndarray) -> PairMotion:
        return self.motions([target], [source])[0]
