"""One camera for one segment (or one device, from pooled segments): the focal-length fit,
the principal point and the mounting, with a verdict on how far to trust them."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from calibration.focal_fit import FocalFit, FocalObservations, fit_focal
from calibration.focal_uncertainty import bootstrap_focal, bootstrap_median, pair_blocks
from calibration.mounting import GroundPlane, RobustValue, robust_value, yaw_from_travel
from calibration.vanishing_point import VanishingAngles

MAX_RESIDUAL = 0.05  # mean excess over the bands, as a fraction of f, for a confident fit
# What a calibrated camera must show (90 % intervals, calibration.focal_uncertainty):
MIN_BLOCKS = 2  # time blocks with used pairs: one short corner is one look, however many pairs
FOCAL_HALF_WIDTH = 0.03  # of the focal length
HEIGHT_HALF_WIDTH_M = 0.1
PITCH_HALF_WIDTH_DEG = 0.5
ROLL_HALF_WIDTH_DEG = 1.0
# A mount no car has is never calibrated, however tight its interval.
PLAUSIBLE_HEIGHT_M = (0.8, 3.5)
PLAUSIBLE_ROLL_DEG = 15.0
#: Frames with a vanishing point needed for the pitch to come from it rather than from the
#: road plane (held-out corpus segments: median error 0.13 deg against the plane's 0.68).
MIN_VANISHING_FRAMES = 8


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
    focal_interval: tuple[float, float] | None  # 90 % interval (px)
    camera_height_m: RobustValue
    pitch_deg: RobustValue
    roll_deg: RobustValue
    yaw_deg: RobustValue
    focal_blocks: int = 0  # time blocks whose pairs the fit used
    #: 90 % intervals of the mount, (nan, nan) where unknown
    height_interval_m: tuple[float, float] = (float("nan"), float("nan"))
    pitch_interval_deg: tuple[float, float] = (float("nan"), float("nan"))
    roll_interval_deg: tuple[float, float] = (float("nan"), float("nan"))
    reasons: tuple[str, ...] = ()  # why the verdict is not ``calibrated``
    pooled_segments: int = 1  # segments of the device whose focal pairs the fit pooled
    pitch_source: str = "road_plane"  # or "vanishing_point"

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
            "focal_blocks": self.focal_blocks,
            "pooled_segments": self.pooled_segments,
            "pitch_source": self.pitch_source,
            "reasons": list(self.reasons),
        }
        for name in ("height_interval_m", "pitch_interval_deg", "roll_interval_deg"):
            lo, hi = getattr(self, name)
            out[name] = None if not np.isfinite([lo, hi]).all() else [lo, hi]
        for name in ("camera_height_m", "pitch_deg", "roll_deg", "yaw_deg"):
            rv: RobustValue = getattr(self, name)
            # null, not NaN, where nothing was seen (JSON has no NaN; PostgreSQL refuses it)
            out[name] = rv.value if np.isfinite(rv.value) else None
            out[f"{name}_spread"] = rv.spread if np.isfinite(rv.spread) else None
        return out


def calibrate_segment(
    focal: FocalObservations,
    height: int,
    principal_points: np.ndarray,
    planes: list[GroundPlane | None],
    straight_travel_cam: np.ndarray,
    rz_min: float = 0.03,
    fit: FocalFit | None = None,
    plane_times_s: np.ndarray | None = None,
    vanishing: VanishingAngles | None = None,
) -> SegmentCalibration:
    """Combine per-frame network outputs into one camera.

    ``principal_points`` (N, 2) px per frame; ``planes`` the road plane fitted to each frame's
    metric depth, or to each straight pair's road flow, at ``plane_times_s`` (for the
    intervals' time blocks; None: each plane independent); ``straight_travel_cam`` (M, 3)
    camera-frame translations of pairs driven straight (for the yaw offset). ``fit``: the
    focal fit of ``focal``, if the caller already made it. ``vanishing``: the road's
    vanishing point in the frames (``calibration.vanishing_point``), which gives the pitch
    where it was found in at least ``MIN_VANISHING_FRAMES`` of them.
    """
    fit = fit if fit is not None else fit_focal(focal, rz_min=rz_min)
    pp = np.asarray(principal_points, dtype=float).reshape(-1, 2)
    cx, cy = (float(np.median(pp[:, i])) for i in range(2))
    times = 1e3 * np.arange(len(planes)) if plane_times_s is None else np.asarray(plane_times_s)
    kept = [(p, t) for p, t in zip(planes, times) if p is not None]
    good = [p for p, _ in kept]
    blocks = pair_blocks(np.array([t for _, t in kept]))
    values = {
        "height": np.array([p.height for p in good]),
        "pitch": np.degrees([p.pitch for p in good]),
        "roll": np.degrees([p.roll for p in good]),
    }
    heights, pitch, roll = (robust_value(values[k]) for k in ("height", "pitch", "roll"))
    mount = {name: bootstrap_median(v, blocks)[0] for name, v in values.items()}
    pitch_source = "road_plane"
    if vanishing is not None and len(vanishing.pitch_deg) >= MIN_VANISHING_FRAMES:
        pitch, pitch_source = vanishing.pitch, "vanishing_point"
        mount["pitch"] = bootstrap_median(vanishing.pitch_deg, pair_blocks(vanishing.times_s))[0]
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
    spread = bootstrap_focal(focal, fit)
    height_iv = (float("nan"), float("nan"))  # the road's flow gives focal x height only
    if spread is not None:  # the focal length's error carries over
        lo, hi = mount["height"]
        height_iv = (lo * fit.focal / spread.hi, hi * fit.focal / spread.lo)
    residual = None if fit.focal is None else fit.minimum / fit.frames_used
    reasons = _doubts(fit, spread, residual, heights.value, roll.value, height_iv, mount)
    if fit.focal is None:
        verdict = Verdict.INSUFFICIENT_ROTATION
    else:
        verdict = Verdict.LOW_CONFIDENCE if reasons else Verdict.CALIBRATED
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
        focal_interval=None if spread is None else (spread.lo, spread.hi),
        camera_height_m=heights,
        pitch_deg=pitch,
        roll_deg=roll,
        yaw_deg=yaw,
        focal_blocks=0 if spread is None else spread.blocks,
        height_interval_m=height_iv,
        pitch_interval_deg=mount["pitch"],
        roll_interval_deg=mount["roll"],
        reasons=tuple(reasons),
        pitch_source=pitch_source,
    )


def _doubts(fit, spread, residual, height_m, roll_deg, height_iv, mount) -> list[str]:
    """Every reason not to call the camera calibrated (none: it is)."""
    if fit.focal is None:
        return ["no pair turned enough for a focal length"]
    out = []
    if spread.blocks < MIN_BLOCKS:
        out.append(f"the turns came from {spread.blocks} stretch(es) of road, {MIN_BLOCKS} needed")
    if spread.relative_half_width(fit.focal) > FOCAL_HALF_WIDTH:
        out.append(f"focal length interval +-{100 * spread.relative_half_width(fit.focal):.1f} %")
    if residual > MAX_RESIDUAL * fit.focal:
        out.append("the pairs disagree beyond their bands")
    lo, hi = PLAUSIBLE_HEIGHT_M
    if not lo <= height_m <= hi:
        out.append(f"camera height {height_m:.2f} m is outside {lo}-{hi} m")
    if not abs(roll_deg) <= PLAUSIBLE_ROLL_DEG:
        out.append(f"roll {roll_deg:.1f} deg is beyond {PLAUSIBLE_ROLL_DEG} deg")
    for name, iv, limit, unit in (
        ("camera height", height_iv, HEIGHT_HALF_WIDTH_M, "m"),
        ("pitch", mount["pitch"], PITCH_HALF_WIDTH_DEG, "deg"),
        ("roll", mount["roll"], ROLL_HALF_WIDTH_DEG, "deg"),
    ):
        half = 0.5 * (iv[1] - iv[0])
        if not half <= limit:  # nan (no road plane) fails too
            out.append(f"{name} interval +-{half:.2f} {unit}")
    return out
