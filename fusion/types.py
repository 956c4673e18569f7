"""What fusion takes and gives, in a local metric frame (ENU metres): the frame-by-frame lanes
of each traversal in, the map's lanes out. Pure data; the algorithms are in
``traversal_lines``, ``traversal_offsets`` and ``lane_fusion``."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime

import numpy as np


@dataclass(frozen=True)
class FusionConfig:
    #: Stations along a line are this far apart (m).
    station_m: float = 1.0
    #: Two lines are the same where they are closer than this (m) and run within
    #: ``match_heading_deg`` of each other over at least ``match_overlap_m``.
    traversal_match_m: float = 1.2
    map_match_m: float = 1.2
    match_heading_deg: float = 15.0
    match_overlap_m: float = 4.0
    #: The per-traversal offset search: how far (m) and how finely, and the prior's scale.
    offset_search_m: float = 4.0
    offset_step_m: float = 0.5
    offset_prior_m: float = 2.0
    #: Points further than this (m) from the map do not pull a traversal's offset.
    offset_inlier_m: float = 0.75
    #: A traversal's correction is a shift at knots this far apart (m) along its path, linear
    #: between them (``fusion.registration``; 0: one rigid shift), changing by about
    #: ``knot_step_m`` from one knot to the next.
    knot_m: float = 25.0
    knot_step_m: float = 0.25
    #: Place the traversals against each other (``fusion.pose_graph``) before the map is
    #: built, instead of each against the map built so far.
    pairwise: bool = True
    #: Huber scale (m) of the robust mean across traversals.
    huber_m: float = 0.4
    #: Gaps (m) in a line's support that are bridged; longer ones split it.
    max_gap_m: float = 6.0
    #: Only the nearest stretch of each detection is used: further out it is too unsure.
    near_range_m: float = 35.0
    #: A traversal line needs this many detections behind it (fewer: a false detection).
    min_detections: int = 6
    #: Alternations of offsets and lane means.
    rounds: int = 4
    #: A lane that this many traversals drove past since it was last seen, none of them
    #: seeing it, is retired (repainted, removed): kept, no longer served.
    retire_after: int = 3
    #: A traversal drove past a lane where its path came this close (m) to most of it.
    passing_m: float = 15.0
    #: A map cell is fused from its most recent traversals, this many at most
    #: (``fusion.cells.latest``).
    cell_traversals: int = 30


@dataclass(frozen=True)
class FrameLane:
    """One lane detected in one frame: points ``(n, 3)`` ENU in the order the detector gave
    them (nearest first)."""

    points: np.ndarray
    category: int
    confidence: float
    frame_index: int


@dataclass(frozen=True)
class Traversal:
    """One segment's lanes and where it drove (``path``, ``(n, 3)`` ENU, the ego origin in
    frame order). ``weight`` (0-1) says how far its camera is trusted."""

    segment_id: str
    contributor_id: int
    device_id: str
    seen_at: datetime
    weight: float
    lanes: tuple[FrameLane, ...]
    path: np.ndarray | None = None


@dataclass(eq=False)
class TraversalLine:
    """One line as one traversal saw it: its frames' lanes averaged, every ``station_m``."""

    segment_id: str
    points: np.ndarray  # (M, 3)
    support: np.ndarray  # (M,) summed weight of the detections behind each point
    category: int
    confidence: float
    n_detections: int


@dataclass(frozen=True)
class FusedLane:
    points: np.ndarray  # (M, 3) ENU
    category: int
    n_observations: int  # traversals that saw it
    n_detections: int  # frames that saw it, over all traversals
    n_contributors: int
    n_devices: int
    sigma_m: float  # median over stations of the lateral spread of the traversals
    confidence: float
    first_seen: datetime
    last_seen: datetime
    segment_ids: tuple[str, ...]
    #: Traversals that drove past it after it was last seen, none of them seeing it.
    missed_since_seen: int = 0
    retired: bool = False


@dataclass
class FusionResult:
    lanes: list[FusedLane]
    #: Each traversal's estimated offset (east, north, m), removed before averaging.
    offsets: dict[str, np.ndarray] = field(default_factory=dict)
