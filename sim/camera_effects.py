"""What a cheap dashcam does to the picture, drawn once per segment for domain randomisation:
white balance, contrast, exposure bias, blur (focus and motion), sensor noise, vignetting,
glare from the sun, JPEG-like compression and the car's own bonnet at the bottom of the frame.

The bonnet is part of the scene, not only of the picture: its pixels get a depth of a metre
or so, which hides the road points under it from the lane truth (``sim.lane_truth``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

BONNET_DEPTH_M = 1.2


@dataclass(frozen=True)
class CameraEffects:
    white_balance: tuple[float, float, float]  # per-channel gains
    contrast: float  # around mid grey
    exposure_bias: float  # multiplies the image
    blur_sigma_px: float  # defocus
    motion_px: float  # vertical streak length of motion blur (0: none)
    noise_sigma: float  # sensor noise, grey levels
    vignetting: float  # darkening at the corners, 0..0.5
    glare: float  # a veiling bright blob, 0..1
    glare_centre: tuple[float, float]  # its centre, fractions of width and height
    jpeg_quality: int  # 0: no extra compression
    bonnet_rows: float  # the bonnet's height at the image centre, a fraction of the height
    bonnet_curve: float  # how much lower its edge lies at the image sides (fraction)
    bonnet_grey: tuple[float, float, float]  # its paint


def draw_camera_effects(rng: np.random.Generator) -> CameraEffects:
    bonnet = rng.random() < 0.4
    paint = rng.uniform(0.03, 0.6) * np.array([1.0, 1.0, 1.0]) + rng.uniform(0.0, 0.1, 3)
    # White balance errs mostly along the warm-cold axis, a little along green-magenta.
    warm, tint = rng.uniform(-0.12, 0.12), rng.uniform(-0.03, 0.03)
    return CameraEffects(
        white_balance=(1.0 + warm, 1.0 + tint, 1.0 - warm),
        contrast=float(rng.uniform(0.75, 1.25)),
        exposure_bias=float(np.exp(rng.uniform(-0.45, 0.35))),
        blur_sigma_px=float(rng.uniform(0.0, 1.2) if rng.random() < 0.5 else 0.0),
        motion_px=float(rng.uniform(2.0, 6.0) if rng.random() < 0.2 else 0.0),
        noise_sigma=float(rng.uniform(1.0, 7.0)),
        vignetting=float(rng.uniform(0.0, 0.4)),
        glare=float(rng.uniform(0.2, 0.8) if rng.random() < 0.25 else 0.0),
        glare_centre=(float(rng.uniform(0.1, 0.9)), float(rng.uniform(0.0, 0.4))),
        jpeg_quality=int(rng.integers(25, 80)) if rng.random() < 0.5 else 0,
        bonnet_rows=float(rng.uniform(0.05, 0.16)) if bonnet else 0.0,
        bonnet_curve=float(rng.uniform(0.0, 0.08)),
        bonnet_grey=tuple(float(c) for c in np.clip(paint, 0.0, 1.0)),
    )


def bonnet_mask(fx: CameraEffects, width: int, height: int) -> np.ndarray:
    """``(H, W)`` bool: the pixels the bonnet covers."""
    if fx.bonnet_rows <= 0:
        return np.zeros((height, width), dtype=bool)
    u = (np.arange(width) + 0.5) / width - 0.5
    edge = height * (1.0 - fx.bonnet_rows + fx.bonnet_curve * (2.0 * u) ** 2)
    return (np.arange(height)[:, None] + 0.5) >= edge[None, :]


def apply_camera_effects(
    fx: CameraEffects, srgb: np.ndarray, depth: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The frame ``srgb (H, W, 3)`` float in 0..255 as this dashcam records it (uint8), and the
    depth with the bonnet in it."""
    H, W = srgb.shape[:2]
    img = srgb * np.asarray(fx.white_balance, np.float32) * np.float32(fx.exposure_bias)
    img = (img - 128.0) * np.float32(fx.contrast) + 128.0
    mask = bonnet_mask(fx, W, H)
    if mask.any():
        rows = np.linspace(0.0, 1.0, H, dtype=np.float32)[:, None, None]
        paint = np.asarray(fx.bonnet_grey, np.float32) * 255.0
        # The sky's reflection makes the bonnet lighter towards its far edge.
        shaded = paint * (1.3 - 0.5 * rows) + 25.0 * (1.0 - rows)
        img = np.where(mask[..., None], np.broadcast_to(shaded, img.shape), img)
        depth = np.where(mask, np.float32(BONNET_DEPTH_M), depth)
    if fx.glare > 0 or fx.vignetting > 0:
        v, u = np.mgrid[0:H, 0:W].astype(np.float32)
    if fx.glare > 0:
        cu, cv = fx.glare_centre[0] * W, fx.glare_centre[1] * H
        r2 = ((u - cu) ** 2 + (v - cv) ** 2) / (0.35 * W) ** 2
        img = img + (fx.glare * 180.0 * np.exp(-r2))[..., None] + fx.glare * 20.0
    if fx.vignetting > 0:
        r2 = ((u - W / 2) / (W / 2)) ** 2 + ((v - H / 2) / (H / 2)) ** 2
        img = img * (1.0 - fx.vignetting * 0.5 * r2)[..., None]
    if fx.blur_sigma_px > 0.2:
        img = cv2.GaussianBlur(img, (0, 0), fx.blur_sigma_px)
    if fx.motion_px > 0:
        k = max(1, round(fx.motion_px))
        img = cv2.filter2D(img, -1, np.full((k, 1), 1.0 / k, np.float32))
    img = img + rng.standard_normal(img.shape, dtype=np.float32) * np.float32(fx.noise_sigma)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if fx.jpeg_quality:
        ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, fx.jpeg_quality])
        out = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED) if ok else out
    return out, depth
