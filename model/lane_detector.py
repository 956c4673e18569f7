"""The trained lane network with its frozen depth network, for one image at a time: numpy in,
``DetectedLane`` (ego-frame points) out. Reached through ``model.inference``."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch

from model.checkpoint import DEFAULT_DEPTH_CHECKPOINT, DEFAULT_LANES_CHECKPOINT
from model.depth_net import depth_from_disparity
from model.depth_trainer import load_run as load_depth_run
from model.lane_anchors import ANCHOR_Y
from model.lane_decode import DetectedLane, decode_lanes
from model.lane_extension import extended_to_frame
from model.lane_refine import refine_lanes
from model.lane_trainer import load_run as load_lane_run


class NetworkLaneDetector:
    def __init__(
        self,
        checkpoint: Path | None = None,
        depth_checkpoint: Path | None = None,
        device: str | None = None,
        refine: bool = True,
        extend: bool = True,
    ):
        """``refine``: the second stage (``model.lane_refine``) on every detection;
        ``extend``: each lane carried on towards the car within the frame
        (``model.lane_extension``), after the second stage."""
        path = Path(checkpoint) if checkpoint else DEFAULT_LANES_CHECKPOINT
        if not path.exists():
            raise FileNotFoundError(
                f"no lane network checkpoint at {path}: train one with 'lanemap train lanes' "
                "and pass it with --checkpoint"
            )
        self.device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        self.net = load_lane_run(path).net.to(self.device).eval()
        depth_path = Path(depth_checkpoint) if depth_checkpoint else DEFAULT_DEPTH_CHECKPOINT
        self.depth_net = load_depth_run(depth_path).depth_net.to(self.device).eval()
        self.size = self.net.config.size
        self.refine = refine
        self.extend = extend

    @torch.no_grad()
    def detect(
        self, image: np.ndarray, K: np.ndarray, T_cam_from_ego: np.ndarray
    ) -> list[DetectedLane]:
        """Lanes in the ego frame of ``image (H, W, 3) uint8`` seen by a camera ``K`` (pixels
        of this image) mounted at ``T_cam_from_ego``."""
        h, w = image.shape[:2]
        small = cv2.resize(image, self.size, interpolation=cv2.INTER_AREA)
        scale = np.diag([self.size[0] / w, self.size[1] / h, 1.0])
        x = torch.from_numpy(small).permute(2, 0, 1)[None].float().to(self.device) / 255.0
        depth = depth_from_disparity(self.depth_net(x)[0])

        def tensor(a):
            return torch.tensor(np.asarray(a), dtype=torch.float32, device=self.device)[None]

        out = self.net(x, depth, tensor(scale @ K), tensor(T_cam_from_ego))
        lanes = decode_lanes(
            out.logits[0],
            self.net.anchor_x + out.dx[0],
            self.net.anchor_z + out.dz[0],
            out.vis_logit[0],
            ANCHOR_Y,
        )
        if self.refine:
            lanes = refine_lanes(image, K, T_cam_from_ego, lanes)
        return extended_to_frame(lanes, K, T_cam_from_ego, w, h) if self.extend else lanes
