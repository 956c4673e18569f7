"""The paper's calibration picture as a PNG: per-pair (r_z, f) points, the tolerance band of
the fitted focal length, the r_z_min threshold, and which pairs the fit used."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from calibration.diagnostics import CalibrationDiagnostics
from calibration.focal_fit import band_coefficient
from calibration.segment_calibration import SegmentCalibration

SIZE = (720, 480)
MARGIN = 60
GREY, GREEN, RED, BLACK = (170, 170, 170), (40, 160, 40), (40, 40, 220), (0, 0, 0)


def draw_calibration(cal: SegmentCalibration, diag: CalibrationDiagnostics, path: Path) -> None:
    w, h = SIZE
    img = np.full((h, w, 3), 255, np.uint8)
    # Pairs without a focal length (straight ones, where the turn gives none) are not drawn.
    shown = np.isfinite(diag.f_hat) & np.isfinite(diag.rz)
    rz_span = max(float(np.abs(diag.rz[shown]).max(initial=0.0)) * 1.1, 2 * cal.rz_min, 1e-3)
    f_lo, f_hi = 0.3 * cal.width, 2.0 * cal.width
    if shown.any():
        f_lo, f_hi = np.percentile(diag.f_hat[shown], [1, 99])
    if cal.fx is not None:
        f_lo, f_hi = min(f_lo, 0.7 * cal.fx), max(f_hi, 1.3 * cal.fx)
    f_lo, f_hi = f_lo - 0.05 * (f_hi - f_lo) - 1, f_hi + 0.05 * (f_hi - f_lo) + 1

    def px(rz, f):
        x = MARGIN + (np.asarray(rz) + rz_span) / (2 * rz_span) * (w - 2 * MARGIN)
        y = h - MARGIN - (np.asarray(f) - f_lo) / (f_hi - f_lo) * (h - 2 * MARGIN)
        return np.stack([x, y], -1).astype(np.int32)

    cv2.rectangle(img, (MARGIN, MARGIN), (w - MARGIN, h - MARGIN), BLACK, 1)
    for r in (-cal.rz_min, cal.rz_min):
        x = int(px(r, f_lo)[0])
        cv2.line(img, (x, MARGIN), (x, h - MARGIN), RED, 1, cv2.LINE_AA)
    if cal.fx is not None:
        f = cal.fx
        r = np.linspace(-rz_span, rz_span, 400)
        r = r[np.abs(r) > 1e-3]
        band = band_coefficient(r, cal.width) * f**2
        for sign in (-1, 1):
            for side in (r < 0, r > 0):
                pts = px(r[side], f + sign * band[side])
                cv2.polylines(img, [pts], False, GREEN, 1, cv2.LINE_AA)
        cv2.line(img, tuple(px(-rz_span, f)), tuple(px(rz_span, f)), GREEN, 2, cv2.LINE_AA)
    for used in (False, True):
        sel = shown & (diag.used == used)
        for p in px(diag.rz[sel], diag.f_hat[sel]):
            cv2.circle(img, tuple(int(c) for c in p), 2, GREEN if used else GREY, -1, cv2.LINE_AA)
    title = (f"f = {cal.fx:.1f} px" if cal.fx is not None else "no focal length") + (
        f"   {cal.verdict}   pairs used {cal.frames_used}/{cal.frames_total}"
    )
    cv2.putText(img, title, (MARGIN, 35), cv2.FONT_HERSHEY_SIMPLEX, 0.55, BLACK, 1, cv2.LINE_AA)
    cv2.putText(
        img,
        f"r_z per pair (rad), threshold +-{cal.rz_min:g}",
        (MARGIN, h - 20),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.5,
        BLACK,
        1,
        cv2.LINE_AA,
    )
    for f_tick in np.linspace(f_lo, f_hi, 5):
        y = int(px(0.0, f_tick)[1])
        cv2.putText(img, f"{f_tick:.0f}", (5, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, BLACK, 1)
    cv2.imwrite(str(path), img)
