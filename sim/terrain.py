"""The ground beside the road: curb top, ditch, embankment and rolling terrain.

Heights are metres relative to the centreline's elevation at the same station, as functions of
``(s, t)``, so the ground is fixed in the world: every frame meshes the same surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d

from sim.cross_section import CrossSection
from sim.noise import fbm
from sim.road import DS, Centreline

FOLD_MARGIN = 0.8  # keep mesh offsets on the inside of a bend within this fraction of the radius


@dataclass(frozen=True)
class Terrain:
    section: CrossSection
    seed: int
    relief: float  # m, amplitude of the rolling terrain far from the road
    embankment_slope: float  # rise per metre beyond the ditch (may be negative: a falling verge)

    def height(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Ground height (m) above the centreline elevation at ``(s, t)``."""
        s = np.asarray(s, dtype=float)
        t = np.asarray(t, dtype=float)
        sec = self.section
        a = np.abs(t)
        road = sec.surface_height(t)
        beyond = np.maximum(a - sec.edge_t - sec.curb_width, 0.0)
        curb_top = sec.curb_height - sec.crown_slope * sec.edge_t
        ditch = -0.45 * np.exp(-(((beyond - 2.5) / 1.2) ** 2))
        far = np.maximum(beyond - 5.0, 0.0)
        slope = self.embankment_slope * far
        ramp = np.clip(far / 15.0, 0.0, 1.0)
        rolling = self.relief * ramp * fbm(s, t, self.seed, 60.0, 3)
        verge = curb_top + ditch + slope + rolling
        return np.where(a <= sec.verge_t, road, verge)


def inner_limits(centreline: Centreline, window: float = 40.0) -> np.ndarray:
    """Per centreline sample, the largest |t| on the inside of a bend that does not fold the
    (s, t) grid: ``FOLD_MARGIN`` times the smallest radius within ``window`` metres."""
    k = maximum_filter1d(np.abs(centreline.curvature), size=int(2 * window / DS) + 1)
    return FOLD_MARGIN / np.maximum(k, 1e-6)


def clamp_offsets(
    centreline: Centreline, limits: np.ndarray, s: np.ndarray, t: np.ndarray
) -> np.ndarray:
    """Offsets ``t`` clamped on the inside of bends to :func:`inner_limits`."""
    kappa = centreline.curvature_at(s)
    limit = np.interp(s, centreline.s, limits)
    inner = np.sign(t) == np.sign(kappa)
    return np.where(inner, np.sign(t) * np.minimum(np.abs(t), limit), t)
