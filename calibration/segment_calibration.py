"""One camera for one segment (or one device, from pooled segments): the focal-length fit,
the principal point and the mounting, with a verdict on how far to trust them."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from calibration.focal_fit import FocalFit, FocalObservations, fit_focal
from calibration.mounting import GroundPlane, RobustValue, robust_value, yaw_from_travel

MIN_FRAMES = 10  # pairs above the threshold needed for a confident focal length
MAX_RESIDUAL = 0.05  # mean excess over the bands, as a fraction of f, for a confident fit


class Verdict(StrEnum):
    CALIBRATED = "calibrated"
    LOW_CONFIDENCE = "low_confidence"  # a focal length, from few or disagreeing pairs
    INSUFFICIENT_ROTATION = "insufficient_rotation"  # no pair turned enough: no focal length


@dataclass(frozen=True)
class SegmentCalibration:
    verdict: Verdict
    width: int
    height: int
    fx: float | None
    fy: float | None
    cx: float
    cy: float
    rz_min: float
    frames_used: int
    frames_total: int
    max_abs_rz: float
    residual: float | None  # mean excess (px) of the used pairs over their bands
    focal_interval: tuple[float, float] | None
    camera_height_m: RobustValue
    pitch_deg: RobustValue
    roll_deg: RobustValue
    yaw_deg: RobustValue

    @property
    def K(self) -> np.ndarray | None:
        if self.fx is None:
            return None
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def at_size(self, width: int, height: int) -> SegmentCalibration:
        """The same camera for the video at ``width`` x ``height`` (fitted on a resized copy):
        focal lengths, principal point and pixel residuals scale; angles and metres do not."""
        sx, sy = width / self.width, height / self.height

        def scale(v, k):
            return None if v is None else v * k

        interval = self.focal_interval
        return dataclasses.replace(
            self, width=width, height=height, fx=scale(self.fx, sx), fy=scale(self.fy, sy),
            cx=self.cx * sx, cy=self.cy * sy, residual=scale(self.residual, sx),
            focal_interval=None if interval is None else (interval[0] * sx, interval[1] * sx),
        )  # fmt: skip

    def to_json(self) -> dict:
        K = self.K
        out = {
            "verdict": str(self.verdict),
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "K": None if K is None else K.tolist(),
            "rz_min": self.rz_min,
            "frames_used": self.frames_used,
            "frames_total": self.frames_total,
            "max_abs_rz": self.max_abs_rz,
            "residual": self.residual,
            "focal_interval": None if self.focal_interval is None else list(self.focal_interval),
        }
        for name in ("camera_height_m", "pitch_deg", "roll_deg", "yaw_deg"):
            rv: RobustValue = getattr(self, name)
            out[name] = rv.value
            out[f"{name}_spread"] = rv.spread
        return out


def calibrate_segment(
    focal: FocalObservations,
    height: int,
    principal_points: np.ndarray,
    planes: list[GroundPlane | None],
    straight_travel_cam: np.ndarray,
    rz_min: float = 0.03,
    fit: FocalFit | None = None,
) -> SegmentCalibration:
    """Combine per-frame network outputs into one camera.

    ``principal_points`` (N, 2) px per frame; ``planes`` the road plane fitted to each frame's
    metric depth; ``straight_travel_cam`` (M, 3) camera-frame translations of pairs driven
    straight (for the yaw offset). ``fit``: the focal fit of ``focal``, if the caller already
    made it.
    """
    fit = fit if fit is not None else fit_focal(focal, rz_min=rz_min)
    pp = np.asarray(principal_points, dtype=float).reshape(-1, 2)
    cx, cy = (float(np.median(pp[:, i])) for i in range(2))
    good = [p for p in planes if p is not None]
    heights = robust_value([p.height for p in good])
    pitch = robust_value([np.degrees(p.pitch) for p in good])
    roll = robust_value([np.degrees(p.roll) for p in good])
    yaws = (
        [
            yaw_from_travel(d, np.radians(pitch.value), np.radians(roll.value))
            for d in np.asarray(straight_travel_cam, dtype=float).reshape(-1, 3)
            if np.linalg.norm(d) > 1e-6
        ]
        if good
        else []
    )
    yaw = robust_value(np.degrees(yaws))
    if fit.focal is None:
        verdict, residual = Verdict.INSUFFICIENT_ROTATION, None
    else:
        residual = fit.minimum / fit.frames_used
        confident = fit.frames_used >= MIN_FRAMES and residual <= MAX_RESIDUAL * fit.focal
        verdict = Verdict.CALIBRATED if confident else Verdict.LOW_CONFIDENCE
    return SegmentCalibration(
        verdict=verdict,
        width=focal.width,
        height=height,
        fx=fit.focal,
        fy=fit.focal,
        cx=cx,
        cy=cy,
        rz_min=rz_min,
        frames_used=fit.frames_used,
        frames_total=fit.frames_total,
        max_abs_rz=fit.max_abs_rz,
        residual=residual,
        focal_interval=fit.interval,
        camera_height_m=heights,
        pitch_deg=pitch,
        roll_deg=roll,
        yaw_deg=yaw,
    )
