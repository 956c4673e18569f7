"""What a segment's calibration saw, pair by pair, kept beside its result: the picture of the
paper's fit (each pair's turn against its focal length, and which pairs the fit used)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CalibrationDiagnostics:
    rz: np.ndarray  # per pair, rad: the GPS turn where known, else the pose net's yaw
    net_rz: np.ndarray  # per pair, rad: the pose net's yaw
    f_hat: np.ndarray  # per pair, px: what the fit used (from the turn; the head's if no course)
    f_head: np.ndarray  # per pair, px: the pose net's intrinsics head
    used: np.ndarray  # per pair, bool: counted in the focal fit
    gps_scale: float | None  # GPS distance / predicted translation (1 = metric already)
    head_principal_point: tuple[float, float]  # px, the intrinsics head's median
    road_from_flow: bool  # the road plane came from the road's flow (else from the depth net)
    span_s: float  # s between the frames of each pair
