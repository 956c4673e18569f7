"""Simulated vehicles: each has its own uncalibrated dashcam and its own GPS receiver."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.camera import PinholeCamera, mount_transform


@dataclass(frozen=True)
class GpsReceiver:
    rate_hz: float
    horizontal_sigma_m: float  # white noise per axis
    vertical_sigma_m: float
    bias_amplitude_m: float  # slowly varying horizontal bias, per traversal
    vertical_bias_m: float  # largest magnitude of the vertical bias
    outlier_rate: float  # fraction of fixes that are way off


@dataclass(frozen=True)
class Vehicle:
    device_id: str
    camera: PinholeCamera
    height_m: float  # camera above the road
    pitch_deg: float  # > 0: looking down
    roll_deg: float
    yaw_deg: float  # > 0: looking left of the driving direction
    forward_offset_m: float  # camera ahead of the vehicle's reference point (OpenLane extrinsic)
    gps: GpsReceiver
    distortion: tuple[float, float] = (0.0, 0.0)  # radial k1, k2 (Brown); zeros: a pinhole

    @property
    def T_ego_from_cam(self) -> np.ndarray:
        return mount_transform(
            self.height_m,
            np.radians(self.pitch_deg),
            np.radians(self.roll_deg),
            np.radians(self.yaw_deg),
        )


def _barrel_distortion(rng: np.random.Generator, camera: PinholeCamera) -> tuple[float, float]:
    """Barrel distortion that stays invertible out to the image corners: the distorted radius
    must still grow with the undistorted one there."""
    corner = np.hypot(
        max(camera.cx, camera.width - camera.cx) / camera.fx,
        max(camera.cy, camera.height - camera.cy) / camera.fy,
    )
    k1, k2 = -rng.uniform(0.05, 0.3), rng.uniform(0.0, 0.05)
    r = np.linspace(0.0, 2.0 * corner, 400)
    while k1 < -1e-3:
        rd = r * (1 + k1 * r**2 + k2 * r**4)
        rising = np.diff(rd) > 0
        if rising.all() or rd[1:][~rising][0] > 1.1 * corner:
            break
        k1 *= 0.7
    return float(k1), float(k2)


def generate_vehicle(
    rng: np.random.Generator, index: int, width: int, height: int, distortion: bool = False
) -> Vehicle:
    """A vehicle with a camera drawn from the ranges cheap dashcams cover; with ``distortion``
    its lens also has barrel distortion."""
    f = rng.uniform(0.5, 1.3) * width
    camera = PinholeCamera(
        fx=f,
        fy=f,
        cx=width / 2 + rng.normal(0.0, 0.01 * width),
        cy=height / 2 + rng.normal(0.0, 0.01 * height),
        width=width,
        height=height,
    )
    gps = GpsReceiver(
        rate_hz=float(rng.choice([1.0, 2.0, 5.0, 10.0])),
        horizontal_sigma_m=float(rng.uniform(0.3, 1.0)),
        vertical_sigma_m=float(rng.uniform(1.0, 3.0)),
        bias_amplitude_m=float(rng.uniform(1.0, 3.0)),
        vertical_bias_m=float(rng.uniform(0.0, 3.0)),
        outlier_rate=float(rng.uniform(0.0, 0.02)),
    )
    return Vehicle(
        device_id=f"dashcam-{index:03d}-{int(rng.integers(1 << 24)):06x}",
        camera=camera,
        height_m=float(rng.uniform(1.2, 2.0)),
        pitch_deg=float(rng.uniform(-4.0, 4.0)),
        roll_deg=float(rng.uniform(-1.5, 1.5)),
        yaw_deg=float(rng.uniform(-2.0, 2.0)),
        forward_offset_m=float(rng.uniform(0.5, 2.0)),
        gps=gps,
        distortion=_barrel_distortion(rng, camera) if distortion else (0.0, 0.0),
    )
