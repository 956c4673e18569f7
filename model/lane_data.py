"""Lane training samples: a frame, its camera and its 3D lanes, from the simulator's segments
(``segments/<id>/video.mp4`` with ``lanes/<frame>.json`` in OpenLane's format beside it) or
from OpenLane itself (``images/<file_path>`` and ``lane3d_*/.../<frame>.json``), both read
through ``model.openlane_files``.

Each sample is resized to the network's input size (K scaled with it) and carries the frozen
depth network's metric depth, computed once per frame when the dataset is built. A simulated
segment whose dashcam has lens distortion (``calibration.json``'s ``distortion``) is
undistorted first (``model.undistortion``): its lanes' 3D points project into the frame with
the pinhole ``K`` only once the frame is a pinhole one.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from geometry.camera_file import read_camera
from geometry.openlane import ego_from_openlane_extrinsic
from geometry.transforms import se3_inverse
from model.depth_net import DepthNet, metric_depth
from model.lane_anchors import ANCHOR_Y
from model.lane_augment import Augmentation, mirror_sample, photometric
from model.lane_targets import LaneTargets, lane_targets
from model.openlane_files import read_ground_truth
from model.segment_data import decode_video, find_segments
from model.undistortion import undistort_image


@dataclass(frozen=True)
class LaneSample:
    image: np.ndarray  # (H, W, 3) uint8 at the network's size
    K: np.ndarray  # (3, 3) at that size
    T_cam_from_ego: np.ndarray  # (4, 4)
    lanes: list[np.ndarray]  # ego-frame points (n, 3) of each lane's visible part
    categories: list[int]
    name: str


def _resized(image: np.ndarray, K: np.ndarray, size: tuple[int, int]):
    h, w = image.shape[:2]
    scale = np.diag([size[0] / w, size[1] / h, 1.0])
    return cv2.resize(image, size, interpolation=cv2.INTER_AREA), scale @ K


def _sample(
    image: np.ndarray,
    annotation: Path,
    size: tuple[int, int],
    name: str,
    distortion: tuple[float, float] = (0.0, 0.0),
) -> LaneSample:
    data = json.loads(annotation.read_text())
    _, lanes = read_ground_truth(annotation)
    K = np.asarray(data["intrinsic"], dtype=float)
    small, K = _resized(undistort_image(image, K, distortion), K, size)
    T = se3_inverse(ego_from_openlane_extrinsic(np.asarray(data["extrinsic"], dtype=float)))
    return LaneSample(small, K, T, [ln.points for ln in lanes], [ln.category for ln in lanes], name)


def simulator_samples(root: Path, size: tuple[int, int], every: int = 1) -> list[LaneSample]:
    """Every ``every``-th frame of every segment under ``root``."""
    samples = []
    for folder in find_segments(root):
        frames, _, _ = decode_video(folder / "video.mp4")
        lens = _distortion(folder / "calibration.json")
        for i in range(0, len(frames), every):
            ann = folder / "lanes" / f"{i:06d}.json"
            if ann.exists():
                samples.append(_sample(frames[i], ann, size, f"{folder.name}/{i:06d}", lens))
    if not samples:
        raise FileNotFoundError(f"no segments with lanes/<frame>.json under {root}")
    return samples


def _distortion(calibration: Path) -> tuple[float, float]:
    """The segment's radial (k1, k2); a segment without ``calibration.json`` is a pinhole."""
    return read_camera(calibration).distortion if calibration.is_file() else (0.0, 0.0)


def openlane_samples(images: Path, annotations: Path, size: tuple[int, int]) -> list[LaneSample]:
    """OpenLane's layout: every annotation JSON under ``annotations`` with its image, found
    under ``images`` by the annotation's ``file_path``."""
    samples = []
    images = Path(images)
    for ann in sorted(Path(annotations).rglob("*.json")):
        rel = Path(json.loads(ann.read_text())["file_path"])
        # OpenLane's file_path starts with its split ("validation/..."), which an images
        # folder may or may not keep.
        found = [p for p in (images / rel, images / Path(*rel.parts[1:])) if p.is_file()]
        if not found:
            raise FileNotFoundError(f"{ann}: no image {rel} under {images}")
        path = found[0]
        image = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
        samples.append(_sample(image, ann, size, str(rel)))
    return samples


class LaneDataset(Dataset):
    """Tensors for ``model.depth3dlane``: image, depth, K, T_cam_from_ego and the targets."""

    def __init__(
        self,
        samples: list[LaneSample],
        depth_net: DepthNet,
        batch: int = 8,
        augment: Augmentation | None = None,
        seed: int = 0,
        depth_size: tuple[int, int] | None = None,
    ):
        """``augment``: mirror and jitter each sample as it is read (training only);
        ``depth_size``: the (W, H) the depth network runs at (``metric_depth``; default the
        samples' own)."""
        self.samples = samples
        self.augment = augment
        self.generator = torch.Generator().manual_seed(seed)
        self.depths = []
        depth_net.eval()
        with torch.no_grad():
            for start in range(0, len(samples), batch):
                images = torch.stack([_image(s) for s in samples[start : start + batch]])
                self.depths += list(metric_depth(depth_net, images, depth_size))

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, i: int) -> tuple[dict[str, torch.Tensor], LaneTargets]:
        s = self.samples[i]
        image, depth, K, T = _image(s), self.depths[i], s.K, s.T_cam_from_ego
        lanes, categories = s.lanes, s.categories
        aug, g = self.augment, self.generator
        if aug is not None:
            if float(torch.rand((), generator=g)) < aug.mirror_probability:
                image, depth, K, T, lanes, categories = mirror_sample(
                    image, depth, K, T, lanes, categories
                )
            image = photometric(image, aug, g)
        inputs = {
            "image": image,
            "depth": depth,
            "K": torch.tensor(K, dtype=torch.float32),
            "T_cam_from_ego": torch.tensor(T, dtype=torch.float32),
        }
        return inputs, lane_targets(lanes, categories, ANCHOR_Y)


def _image(s: LaneSample) -> torch.Tensor:
    return torch.from_numpy(s.image).permute(2, 0, 1).float() / 255.0


def collate(items):
    inputs = {k: torch.stack([it[0][k] for it in items]) for k in items[0][0]}
    return inputs, [it[1] for it in items]
