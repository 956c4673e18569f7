"""What a segment's calibration saw, pair by pair, kept beside its result: the picture of the
paper's fit (each pair's turn against its focal length, and which pairs the fit used)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calibration.focal_fit import FocalObservations


@dataclass(frozen=True)
class CalibrationDiagnostics:
    # The pairs of the focal fit (0.1-1.5 s apart where the track has courses):
    rz: np.ndarray  # per pair, rad: the GPS turn where known, else the pose net's yaw
    f_hat: np.ndarray  # per pair, px: from the turn (the head's if no course)
    used: np.ndarray  # per pair, bool: counted in the focal fit
    span_s: np.ndarray  # per pair, s between its frames
    start_s: np.ndarray  # per pair, s: its first frame's time
    # The pose net's 0.1 s pairs, every frame with the one 0.1 s later:
    head_rz: np.ndarray  # per pair, rad: the GPS turn where known, else the pose net's yaw
    net_rz: np.ndarray  # per pair, rad: the pose net's yaw
    f_head: np.ndarray  # per pair, px: the pose net's intrinsics head
    gps_scale: float | None  # GPS distance / predicted translation (1 = metric already)
    head_principal_point: tuple[float, float]  # px, the intrinsics head's median
    road_from_flow: bool  # the road plane came from the road's flow (else from the depth net)

    def pairs_json(self, fit_width: int) -> dict:
        """What the calibration picture needs of a fit, stored in the calibration's JSON as
        ``pairs`` (at the size the fit ran at)."""
        return {
            "fit_width": fit_width,
            "span_s": [_number(t, 4) for t in np.asarray(self.span_s, float).tolist()],
            "start_s": [_number(t, 3) for t in np.asarray(self.start_s, float).tolist()],
            "rz": [_number(r, 6) for r in self.rz.tolist()],
            "f_hat": [_number(f, 2) for f in self.f_hat.tolist()],
            "used": [bool(u) for u in self.used.tolist()],
        }


def stored_observations(pairs: dict) -> FocalObservations | None:
    """The focal pairs a stored calibration kept (``pairs_json``), as observations to pool
    with a later segment of the same device; None for pairs kept before their times were."""
    if not pairs or "start_s" not in pairs or not pairs.get("rz"):
        return None

    def column(key: str) -> np.ndarray:
        return np.array([np.nan if v is None else v for v in pairs[key]], dtype=float)

    return FocalObservations(
        column("f_hat"), column("rz"), int(pairs["fit_width"]), column("span_s"), column("start_s")
    )


def _number(x: float, digits: int) -> float | None:
    return round(float(x), digits) if math.isfinite(x) else None
