"""The data of the paper's calibration picture for the web page: each frame pair's turn r̂_z
against its focal length f̂, which pairs the fit used, the fitted focal length and the
tolerance band round it (``calibration.focal_fit.band_coefficient``), in the video's pixels.

The pairs are kept with the calibration (``CalibrationDiagnostics.pairs_json``, at the size
the fit ran at);
``picture`` scales them to the video."""

from __future__ import annotations

import numpy as np

from calibration.focal_fit import band_coefficient, turn_threshold
from geometry.frame_pairs import REFERENCE_SPAN_S
from mapping_service.api.schemas import BandPoint, CalibrationPicture, PairPoint

BAND_SAMPLES = 48  # per side of r_z = 0


def picture(segment_id: str, result: dict) -> CalibrationPicture:
    """The picture of a stored calibration (``Calibration.result``): this segment's pairs
    (also where the camera was borrowed from another segment of the device, whose focal
    length is then the one drawn); a calibration made before pairs were kept has none."""
    pairs = result.get("pairs") or {"fit_width": result["width"], "rz": [], "f_hat": [], "used": []}
    scale = result["width"] / pairs["fit_width"]  # fit pixels to video pixels
    points = [
        PairPoint(rz=r, f_hat=None if f is None else round(f * scale, 2), used=u)
        for r, f, u in zip(pairs["rz"], pairs["f_hat"], pairs["used"])
        if r is not None
    ]
    # The threshold of the shortest pairs (longer ones need more: ``turn_threshold``).
    spans = np.atleast_1d(pairs.get("span_s", REFERENCE_SPAN_S)).astype(float)
    threshold = float(turn_threshold(result["rz_min"], spans.min(initial=REFERENCE_SPAN_S)))
    fx = result.get("fx")
    span = max([abs(p.rz) for p in points if p.f_hat is not None] + [2 * threshold]) * 1.1
    band = []
    if fx is not None:
        # The band the fit used: c(r, W_fit) f_fit^2 in fit pixels, f_fit = fx / scale.
        for r in np.concatenate([-np.geomspace(span, span / 40, BAND_SAMPLES),
                                 np.geomspace(span / 40, span, BAND_SAMPLES)]):  # fmt: skip
            half = float(band_coefficient(r, pairs["fit_width"]) * (fx / scale) ** 2 * scale)
            band.append(
                BandPoint(
                    rz=round(float(r), 6), lower=round(fx - half, 2), upper=round(fx + half, 2)
                )
            )
    return CalibrationPicture(
        segment_id=segment_id,
        verdict=result["verdict"],
        camera_source=result.get("camera_source", "segment"),
        fx=fx,
        width=result["width"],
        fit_width=pairs["fit_width"],
        r_z_min=result["rz_min"],
        r_z_threshold=round(threshold, 6),
        rz_span=round(span, 6),
        # Of the pairs drawn: for a borrowed camera, this segment's (none used), not the fit's.
        frames_used=sum(p.used for p in points) if points else result["frames_used"],
        frames_total=len(pairs["rz"]) if points else result["frames_total"],
        camera_height_m=result.get("camera_height_m"),
        pitch_deg=result.get("pitch_deg"),
        pairs=points,
        band=band,
    )
