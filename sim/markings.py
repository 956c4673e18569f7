"""Painted lane markings as a function of road coordinates, anti-aliased per pixel."""

from __future__ import annotations

import numpy as np

from sim.cross_section import CrossSection, LaneLine


def band_coverage(distance: np.ndarray, half_width: float, footprint: np.ndarray) -> np.ndarray:
    """How much of a pixel (``footprint`` metres wide) at ``distance`` from a band's centre
    lies on the band of half-width ``half_width``: the band box-filtered, in [0, 1]."""
    return np.clip((half_width - distance) / footprint + 0.5, 0.0, 1.0)


def dash_coverage(u: np.ndarray, dash: float, period: float, footprint_s: np.ndarray):
    """How much of a pixel's length along the road lies on a dash, in [0, 1]; ``u`` is the
    station within the pattern's period, its dashes ``dash`` long from u = 0."""
    # Signed distance to the nearest dash end: positive inside a dash.
    inside = np.where(u <= dash, np.minimum(u, dash - u), -np.minimum(u - dash, period - u))
    return np.clip(inside / np.maximum(footprint_s, 1e-3) + 0.5, 0.0, 1.0)


def joint_coverage(s: np.ndarray, spacing: float, half_width: float, footprint_s: np.ndarray):
    """Coverage of transverse joints (a pavement's, a sidewalk's) every ``spacing`` metres."""
    d = np.abs(np.mod(s + 0.5 * spacing, spacing) - 0.5 * spacing)
    return band_coverage(d, half_width, np.maximum(footprint_s, 1e-3))


class Markings:
    def __init__(self, section: CrossSection, seed: int):
        self.section = section
        self.lines: list[LaneLine] = [ln for ln in section.lines() if ln.stripes]
        self.period = section.dash_length + section.gap_length
        rng = np.random.default_rng(seed)
        self.phase = {ln.line_id: float(rng.uniform(0.0, self.period)) for ln in self.lines}
        self.half_width = 0.5 * section.marking_width

    def painted(self, line: LaneLine, s: np.ndarray, stripe: int = 0) -> np.ndarray:
        """Whether stripe ``stripe`` of the line has paint at station ``s``."""
        s = np.asarray(s, dtype=float)
        if not line.stripes:
            return np.zeros(s.shape, dtype=bool)
        if not line.stripes[stripe].dashed:
            return np.ones(s.shape, dtype=bool)
        return np.mod(s - self.phase[line.line_id], self.period) < self.section.dash_length

    def coverage(
        self, s: np.ndarray, t: np.ndarray, footprint_t: np.ndarray, footprint_s: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Paint coverage in [0, 1] and a yellow-paint mask at road points ``(s, t)``.

        Each stripe's edges are smoothed over the pixel footprint (box-filtered), so thin or
        distant markings fade instead of flickering.
        """
        cov = np.zeros(np.shape(t), dtype=np.float32)
        yellow = np.zeros(np.shape(t), dtype=bool)
        fpt = np.maximum(footprint_t, 1e-4)
        reach = self.half_width + 0.2 + fpt
        for line in self.lines:
            near = np.abs(t - line.t) < reach
            if not near.any():
                continue
            tn, fn = t[near], fpt[near]
            c = np.zeros(tn.shape, dtype=np.float32)
            dash = self._dash_coverage(line, s[near], footprint_s[near]) if line.dashed else None
            for stripe in line.stripes:
                d = np.abs(tn - (line.t + stripe.offset))
                across = band_coverage(d, self.half_width, fn)
                c = np.maximum(c, across * dash if stripe.dashed else across)
            cov[near] = np.maximum(cov[near], c)
            if line.yellow:
                yellow[near] |= c > 0
        return cov, yellow

    def _dash_coverage(self, line: LaneLine, s: np.ndarray, footprint_s: np.ndarray):
        """How much of a pixel's length along the road lies on one of the line's dashes."""
        u = np.mod(s - self.phase[line.line_id], self.period)
        return dash_coverage(u, self.section.dash_length, self.period, footprint_s)
