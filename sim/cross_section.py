"""The road's cross-section: lanes, markings, shoulders, curbs and verge.

Offsets ``t`` are metres to the left of the direction of increasing ``s``. Traffic keeps right:
the "forward" carriageway (driving towards increasing s) lies at t < 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# OpenLane lane categories used by the simulator.
WHITE_DASH, WHITE_SOLID = 1, 2
YELLOW_DASH, DOUBLE_YELLOW_DASH, DOUBLE_YELLOW_SOLID = 7, 9, 10
YELLOW_LDASH_RSOLID, YELLOW_LSOLID_RDASH = 11, 12
LEFT_CURBSIDE, RIGHT_CURBSIDE = 20, 21
#: Centre-line styles a world may use: its category, seen driving towards increasing s, and
#: which of its stripes (left, i.e. t > 0, first) are dashed. A single stripe has one entry.
CENTRE_STYLES = {
    DOUBLE_YELLOW_SOLID: (False, False),
    DOUBLE_YELLOW_DASH: (True, True),
    YELLOW_DASH: (True,),
    YELLOW_LDASH_RSOLID: (True, False),
    YELLOW_LSOLID_RDASH: (False, True),
}
# Seen from the opposite driving direction, left and right swap.
_MIRRORED = {
    5: 6,
    6: 5,
    11: 12,
    12: 11,
    LEFT_CURBSIDE: RIGHT_CURBSIDE,
    RIGHT_CURBSIDE: LEFT_CURBSIDE,
}


def category_seen_from(category: int, direction: int) -> int:
    """A line's category (defined for ``direction`` +1) as seen driving in ``direction``."""
    return category if direction > 0 else _MIRRORED.get(category, category)


@dataclass(frozen=True)
class Stripe:
    offset: float  # m from the line's centre, to the left
    dashed: bool


@dataclass(frozen=True)
class LaneLine:
    """One physical line along the road: a painted marking (one or two stripes) or a road edge
    (a curb: no stripes)."""

    line_id: int
    t: float  # m, left of the centreline
    category: int  # OpenLane category seen driving towards increasing s
    stripes: tuple[Stripe, ...]
    yellow: bool

    @property
    def dashed(self) -> bool:
        return any(stripe.dashed for stripe in self.stripes)


@dataclass(frozen=True)
class CrossSection:
    lanes_per_direction: int
    lane_width: float  # m
    shoulder_width: float  # m
    marking_width: float  # m
    dash_length: float  # m
    gap_length: float  # m
    centre_style: int = DOUBLE_YELLOW_SOLID  # a key of CENTRE_STYLES
    curb_height: float = 0.15
    curb_width: float = 0.25
    crown_slope: float = 0.01  # fall per metre from the centre towards the edges

    @property
    def edge_t(self) -> float:
        """Offset of the asphalt edge (the curb's face) from the centreline."""
        return self.lanes_per_direction * self.lane_width + self.shoulder_width

    @property
    def verge_t(self) -> float:
        """Offset where the verge begins: the kerb's outer edge."""
        return self.edge_t + self.curb_width

    def lines(self) -> list[LaneLine]:
        """All lines, ordered from the left road edge (t > 0) to the right one."""
        n, w = self.lanes_per_direction, self.lane_width
        solid, dash = (Stripe(0.0, False),), (Stripe(0.0, True),)
        centre = CENTRE_STYLES[self.centre_style]
        if len(centre) == 1:
            centre_stripes = (Stripe(0.0, centre[0]),)
        else:
            g = 0.5 * self.marking_width + 0.06  # 12 cm between the two stripes
            centre_stripes = (Stripe(g, centre[0]), Stripe(-g, centre[1]))
        specs: list[tuple[float, int, tuple[Stripe, ...], bool]] = [
            (self.edge_t, LEFT_CURBSIDE, (), False),
            (n * w, WHITE_SOLID, solid, False),
        ]
        specs += [(k * w, WHITE_DASH, dash, False) for k in range(n - 1, 0, -1)]
        specs.append((0.0, self.centre_style, centre_stripes, True))
        specs += [(-k * w, WHITE_DASH, dash, False) for k in range(1, n)]
        specs += [
            (-n * w, WHITE_SOLID, solid, False),
            (-self.edge_t, RIGHT_CURBSIDE, (), False),
        ]
        return [LaneLine(i, *spec) for i, spec in enumerate(specs)]

    def lane_centre(self, lane: int, direction: int) -> float:
        """Offset of lane ``lane`` (0 = next to the centre line) of the carriageway of
        ``direction``."""
        return -direction * (lane + 0.5) * self.lane_width

    def surface_height(self, t: np.ndarray) -> np.ndarray:
        """Height (m) of the road surface and curb above the centreline at offsets ``t``;
        the verge beyond the curb is handled by the terrain."""
        a = np.abs(np.asarray(t, dtype=float))
        z = -self.crown_slope * np.minimum(a, self.edge_t)
        on_curb = a > self.edge_t + 1e-3
        return np.where(on_curb, z + self.curb_height, z)

    def mesh_offsets(self) -> np.ndarray:
        """Lateral offsets of the ground mesh's vertex columns, sorted increasing."""
        e = self.edge_t
        verge = [0.0, 1e-3, self.curb_width, 1.5, 3.0, 6.0, 10.0, 16.0, 24.0, 34.0, 46.0, 60.0]
        right_side = [e + v for v in verge]
        inner = [k * self.lane_width for k in range(self.lanes_per_direction + 1)]
        half = sorted(set(inner + right_side))
        return np.array(sorted({-h for h in half} | set(half)))
