"""The road centreline: a parametric curve in the local ENU frame as a function of arc length.

Plan view: a sequence of straights, clothoid transitions and circular arcs, i.e. a curvature
``kappa(s)`` that is piecewise linear in arc length ``s``. Profile: a grade ``g(s)`` that is
piecewise linear between random knots, so the elevation is made of parabolic crests and dips.
Both are sampled densely (``ds``) once; everything else interpolates those samples.

Lateral offsets ``t`` are measured to the left of the direction of increasing ``s``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_trapezoid

DS = 0.25  # metres between centreline samples


@dataclass(frozen=True)
class RoadShape:
    """What a preset says about the road's plan and profile."""

    length: float  # m
    radius_range: tuple[float, float]  # m, radii of the arcs
    straight_range: tuple[float, float]  # m, lengths of the straights
    arc_range: tuple[float, float]  # m, lengths of the arcs
    clothoid_range: tuple[float, float]  # m, lengths of the transitions
    max_grade: float  # e.g. 0.08 for 8 %
    grade_knot_spacing: tuple[float, float]  # m between grade knots


@dataclass(frozen=True)
class Centreline:
    """Dense samples of the centreline; arrays are ``(N,)`` over ``s = 0, DS, 2 DS, ...``."""

    s: np.ndarray
    x: np.ndarray  # east, m
    y: np.ndarray  # north, m
    z: np.ndarray  # up, m
    heading: np.ndarray  # rad, counter-clockwise from east
    curvature: np.ndarray  # 1/m, > 0 turning left
    grade: np.ndarray  # dz/ds

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def _interp(self, values: np.ndarray, s: np.ndarray) -> np.ndarray:
        return np.interp(s, self.s, values)

    def point(self, s: np.ndarray, t: np.ndarray, dz: np.ndarray | float = 0.0) -> np.ndarray:
        """ENU points ``(..., 3)`` at stations ``s``, lateral offsets ``t`` (left), ``dz`` above
        the centreline's elevation."""
        s = np.asarray(s, dtype=float)
        t = np.asarray(t, dtype=float)
        h = self._interp(self.heading, s)
        x = self._interp(self.x, s) - t * np.sin(h)
        y = self._interp(self.y, s) + t * np.cos(h)
        z = self._interp(self.z, s) + dz
        return np.stack(np.broadcast_arrays(x, y, z), axis=-1)

    def heading_at(self, s: np.ndarray) -> np.ndarray:
        return self._interp(self.heading, np.asarray(s, dtype=float))

    def curvature_at(self, s: np.ndarray) -> np.ndarray:
        return self._interp(self.curvature, np.asarray(s, dtype=float))

    def grade_at(self, s: np.ndarray) -> np.ndarray:
        return self._interp(self.grade, np.asarray(s, dtype=float))

    def elevation_at(self, s: np.ndarray) -> np.ndarray:
        return self._interp(self.z, np.asarray(s, dtype=float))


def _curvature_knots(rng: np.random.Generator, shape: RoadShape) -> tuple[list, list]:
    s_knots, k_knots = [0.0], [0.0]
    s = 0.0
    while s < shape.length:
        s += rng.uniform(*shape.straight_range)
        s_knots.append(s)
        k_knots.append(0.0)
        kappa = rng.choice([-1.0, 1.0]) / rng.uniform(*shape.radius_range)
        for segment_kappa, length in (
            (kappa, rng.uniform(*shape.clothoid_range)),
            (kappa, rng.uniform(*shape.arc_range)),
            (0.0, rng.uniform(*shape.clothoid_range)),
        ):
            s += length
            s_knots.append(s)
            k_knots.append(segment_kappa)
    return s_knots, k_knots


def generate_centreline(rng: np.random.Generator, shape: RoadShape) -> Centreline:
    """A random centreline starting at the ENU origin heading along a random direction."""
    s = np.arange(0.0, shape.length + DS / 2, DS)
    s_knots, k_knots = _curvature_knots(rng, shape)
    curvature = np.interp(s, s_knots, k_knots)
    heading = rng.uniform(-np.pi, np.pi) + cumulative_trapezoid(curvature, s, initial=0.0)
    x = cumulative_trapezoid(np.cos(heading), s, initial=0.0)
    y = cumulative_trapezoid(np.sin(heading), s, initial=0.0)

    g_s, g_v = [0.0], [0.0]
    while g_s[-1] < shape.length:
        g_s.append(g_s[-1] + rng.uniform(*shape.grade_knot_spacing))
        g_v.append(rng.uniform(-shape.max_grade, shape.max_grade))
    grade = np.interp(s, g_s, g_v)
    z = cumulative_trapezoid(grade, s, initial=0.0)
    return Centreline(s=s, x=x, y=y, z=z, heading=heading, curvature=curvature, grade=grade)
