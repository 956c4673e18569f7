"""Training-time augmentation of lane samples, drawn anew every time a sample is read.

- Mirror: the image, its depth and its lanes flipped left to right, with the camera mirrored
  to match (``u -> W - u``, so ``cx -> W - cx``; ``T -> F T F`` with ``F`` the flip of the
  x axis in both frames). A right-hand-traffic world becomes a left-hand one, and a lane's
  left/right-specific categories swap (OpenLane 5<->6, 11<->12, 20<->21).
- Photometric: brightness, contrast, saturation, a gamma and sensor noise, on top of what the
  corpus's dashcams already do (``sim.camera_effects``), so no two epochs see the same pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

MIRRORED_CATEGORIES = {5: 6, 6: 5, 11: 12, 12: 11, 20: 21, 21: 20}
FLIP_X = np.diag([-1.0, 1.0, 1.0, 1.0])


@dataclass(frozen=True)
class Augmentation:
    mirror_probability: float = 0.5
    brightness: float = 0.25  # multiplies by exp(U(-b, b))
    contrast: float = 0.25
    saturation: float = 0.4
    gamma: float = 0.25
    noise_max: float = 0.02  # sensor noise sigma, up to this (fraction of full scale)


def mirrored_camera(K: np.ndarray, T_cam_from_ego: np.ndarray, width: int):
    """``K``, ``T`` of the same camera seeing its ``width`` px frame flipped left to right."""
    K = np.array(K, dtype=float)
    K[0, 2] = width - K[0, 2]
    return K, FLIP_X @ T_cam_from_ego @ FLIP_X


def mirror_sample(image, depth, K, T_cam_from_ego, lanes, categories):
    """The left-right mirror of one sample: ``image (3, H, W)`` and ``depth (1, H, W)``
    tensors, ``K``, ``T`` (numpy), ``lanes`` ego points ``(n, 3)``, OpenLane categories."""
    K, T = mirrored_camera(K, T_cam_from_ego, image.shape[-1])
    lanes = [p * np.array([-1.0, 1.0, 1.0]) for p in lanes]
    categories = [MIRRORED_CATEGORIES.get(int(c), int(c)) for c in categories]
    return image.flip(-1), depth.flip(-1), K, T, lanes, categories


def photometric(image: torch.Tensor, aug: Augmentation, g: torch.Generator) -> torch.Tensor:
    """``image (3, H, W)`` in [0, 1], jittered."""

    def u(scale: float) -> float:
        return float((torch.rand((), generator=g) * 2 - 1) * scale)

    img = image * float(np.exp(u(aug.brightness)))
    mean = img.mean()
    img = (img - mean) * float(np.exp(u(aug.contrast))) + mean
    grey = img.mean(0, keepdim=True)
    img = (img - grey) * float(np.exp(u(aug.saturation))) + grey
    img = img.clamp(0.0, 1.0) ** float(np.exp(u(aug.gamma)))
    sigma = float(torch.rand((), generator=g)) * aug.noise_max
    img = img + torch.randn(img.shape, generator=g) * sigma
    return img.clamp(0.0, 1.0)
