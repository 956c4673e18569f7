"""The trained lane network with its frozen depth network, for one image at a time: numpy in,
``DetectedLane`` (ego-frame points) out. Reached through ``model.inference``."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch

from model.checkpoint import DEFAULT_DEPTH_CHECKPOINT, DEFAULT_LANES_CHECKPOINT
from model.depth_net import metric_depth
from model.depth_trainer import load_run as load_depth_run
from model.lane_anchors import ANCHOR_Y, anchor_set
from model.lane_augment import mirrored_camera
from model.lane_decode import DetectedLane, decode_lanes
from model.lane_extension import extended_to_frame
from model.lane_refine import refine_lanes
from model.lane_trainer import load_run as load_lane_run
from model.mirror_average import averaged, mirror_permutation


class NetworkLaneDetector:
    def __init__(
        self,
        checkpoint: Path | None = None,
        depth_checkpoint: Path | None = None,
        device: str | None = None,
        refine: bool = True,
        extend: bool = True,
        mirror: bool = False,
    ):
        """``refine``: the second stage (``model.lane_refine``) on every detection;
        ``extend``: each lane carried on towards the car within the frame
        (``model.lane_extension``), after the second stage; ``mirror``: the network's
        proposals averaged with those of the mirrored frame (``model.mirror_average``)."""
        path = Path(checkpoint) if checkpoint else DEFAULT_LANES_CHECKPOINT
        if not path.exists():
            raise FileNotFoundError(
                f"no lane network checkpoint at {path}: train one with 'lanemap train lanes' "
                "and pass it with --checkpoint"
            )
        self.device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        self.net = load_lane_run(path).net.to(self.device).eval()
        depth_path = Path(depth_checkpoint) if depth_checkpoint else DEFAULT_DEPTH_CHECKPOINT
        depth_run = load_depth_run(depth_path)
        self.depth_net = depth_run.depth_net.to(self.device).eval()
        self.depth_size = depth_run.config.size
        self.size = self.net.config.size
        self.refine = refine
        self.extend = extend
        self.mirror_perm = None
        if mirror:
            perm = torch.from_numpy(mirror_permutation(anchor_set()))
            x = self.net.anchor_x.cpu()
            if len(x) != len(perm) or not torch.allclose(x[perm], -x):
                raise ValueError(f"{path}: its anchors are not the symmetric set it mirrors")
            self.mirror_perm = perm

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
        Ks, T = scale @ K, T_cam_from_ego
        cams = [(Ks, T)]
        if self.mirror_perm is not None:
            x = torch.cat([x, x.flip(-1)])
            cams.append(mirrored_camera(Ks, T, self.size[0]))
        depth = metric_depth(self.depth_net, x, self.depth_size)

        def tensor(arrays):
            return torch.tensor(np.stack(arrays), dtype=torch.float32, device=self.device)

        out = self.net(x, depth, tensor([c[0] for c in cams]), tensor([c[1] for c in cams]))
        logits, dx, dz, vis = (out.logits[0], out.dx[0], out.dz[0], out.vis_logit[0])
        if self.mirror_perm is not None:
            perm = self.mirror_perm.to(self.device)
            logits, dx, dz, vis = averaged(out.logits, out.dx, out.dz, out.vis_logit, perm)
        lanes = decode_lanes(logits, self.net.anchor_x + dx, self.net.anchor_z + dz, vis, ANCHOR_Y)
        if self.refine:
            lanes = refine_lanes(image, K, T_cam_from_ego, lanes)
        return extended_to_frame(lanes, K, T_cam_from_ego, w, h) if self.extend else lanes
