"""A lane detector made of the world's true lines and a noise model, for measuring fusion
without rendering or a network (``benchmarks/fusion_quality.py``, ``benchmarks/map_scale.py``).

Each frame sees the lines within ``near_m``-``far_m`` ahead, in the ego frame, as a real
detector would give them: a lateral offset per line that wanders from frame to frame (an AR(1)
process with the measured frame-to-frame correlation), an error growing with range (a slope),
jitter per point, the odd detection anywhere near its line, lines missed, lines where there is
none and categories mistaken. ``benchmarks/detector_noise.py`` fits the numbers to the shipped
network's errors on held-out segments and writes them to ``benchmarks/detector_noise.json``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from geometry.openlane import KERB_CATEGORIES
from geometry.transforms import se3_inverse, transform_points
from sim.cross_section import LaneLine, category_seen_from
from sim.lane_truth import line_points
from sim.world import World


@dataclass(frozen=True)
class DetectorNoise:
    #: Std (m) of a detection's lateral offset from its true line (the inliers').
    lateral_sigma_m: float = 0.35
    #: Correlation of that offset between one line's consecutive detected frames.
    lateral_rho: float = 0.5
    #: Std of the lateral error's growth with range (m per m ahead).
    slope_sigma: float = 0.01
    #: Std (m) of what is left per point after the offset and the slope.
    point_sigma_m: float = 0.05
    #: Share of detections at any offset within ``outlier_m`` of their line instead.
    outlier_rate: float = 0.05
    outlier_m: float = 1.5
    #: Chance that a line in view is not detected in a frame.
    miss_rate: float = 0.3
    #: Lines detected where there is none, a frame (mean), and the chance that one is there
    #: again in the next frame (a shadow, a crack, a kerb taken for paint: fixed in the
    #: world); each lies about ``false_offset_m`` from the true line beside it.
    false_per_frame: float = 0.5
    false_persist: float = 0.3
    false_offset_m: float = 1.5
    #: Chance that a detected line is taken for a kerb where it is paint or the other way
    #: round, and that it is otherwise given another category of its own kind.
    family_error: float = 0.05
    category_error: float = 0.3
    #: The detected range ahead (m).
    near_m: float = 3.0
    far_m: float = 40.0

    def with_scatter(self, sigma_m: float) -> DetectorNoise:
        """The same detector with another lateral scatter (the slope and outliers scaled
        alike), e.g. one at the perception issue's target."""
        k = sigma_m / max(self.lateral_sigma_m, 1e-9)
        return replace(
            self,
            lateral_sigma_m=sigma_m,
            slope_sigma=self.slope_sigma * k,
            outlier_rate=self.outlier_rate * min(k, 1.0),
        )

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> DetectorNoise:
        known = {k: float(v) for k, v in data.items() if k in cls.__dataclass_fields__}
        return cls(**known)

    @classmethod
    def read(cls, path: Path) -> DetectorNoise:
        return cls.from_json(json.loads(Path(path).read_text())["model"])


@dataclass(frozen=True)
class SimulatedLane:
    """One detected lane: ``(n, 3)`` ego-frame points, nearest first."""

    points: np.ndarray
    category: int
    score: float
    line_id: int  # the true line it came from; -1 for a false one


class SimulatedDetector:
    """The noise model run over one traversal's frames in order (the offsets' wander is a
    state carried from frame to frame)."""

    def __init__(
        self,
        world: World,
        noise: DetectorNoise,
        direction: int,
        seed: int,
        removed: frozenset[int] = frozenset(),
    ):
        """``removed``: ids of lines repainted away since the world was made (the world
        changed between traversals): they are no longer there to be seen."""
        self.world, self.noise, self.direction = world, noise, direction
        self.rng = np.random.default_rng(seed)
        self.lines = [ln for ln in world.section.lines() if ln.line_id not in removed]
        self.categories = sorted({category_seen_from(ln.category, direction) for ln in self.lines})
        self.offset: dict[int, float] = {}
        self.ghosts: list[LaneLine] = []  # the false lines of the frame before
        self.born = 0

    def _wander(self, line_id: int) -> float:
        n, rng = self.noise, self.rng
        prev = self.offset.get(line_id)
        fresh = rng.normal(0.0, n.lateral_sigma_m)
        o = fresh if prev is None else n.lateral_rho * prev + np.sqrt(1 - n.lateral_rho**2) * fresh
        self.offset[line_id] = o
        return o

    def frame(self, T_enu_from_ego: np.ndarray, station: float) -> list[SimulatedLane]:
        """The lanes detected from a vehicle at ``T_enu_from_ego`` on station ``station``."""
        n, rng, d = self.noise, self.rng, self.direction
        lo, hi = sorted((station - d * 5.0, station + d * (n.far_m + 10.0)))
        s = np.arange(max(lo, 0.0), min(hi, self.world.centreline.length), 1.0)
        T_ego_from_enu = se3_inverse(T_enu_from_ego)
        out = []
        self._renew_ghosts()
        for line in self.lines + self.ghosts:
            offset = self._wander(line.line_id)  # wanders whether or not it is seen
            pts = transform_points(T_ego_from_enu, line_points(self.world, line, s))
            pts = pts[(pts[:, 1] >= n.near_m) & (pts[:, 1] <= n.far_m)]
            ghost = line.line_id < 0
            if len(pts) < 5 or (not ghost and rng.random() < n.miss_rate):
                continue
            if rng.random() < n.outlier_rate:
                offset = rng.uniform(-n.outlier_m, n.outlier_m)
            pts = pts[np.argsort(pts[:, 1])]
            ahead = pts[:, 1] - n.near_m
            pts[:, 0] += offset + rng.normal(0.0, n.slope_sigma) * ahead
            pts[:, 0] += rng.normal(0.0, n.point_sigma_m, len(pts))
            category = self._category(category_seen_from(line.category, d))
            score = float(rng.uniform(0.3, 0.7) if ghost else rng.uniform(0.5, 0.95))
            out.append(SimulatedLane(pts, category, score, -1 if ghost else line.line_id))
        return out

    def _renew_ghosts(self) -> None:
        """False lines: each of the last frame's stays with ``false_persist``, new ones come
        so that a frame has ``false_per_frame`` of them on average, each a true line's copy
        ``false_offset_m`` (0.5 to 1.5 times) to one side of it."""
        n, rng = self.noise, self.rng
        kept = [g for g in self.ghosts if rng.random() < n.false_persist]
        for _ in range(rng.poisson(n.false_per_frame * (1.0 - n.false_persist))):
            base = self.lines[int(rng.integers(len(self.lines)))]
            side = rng.choice([-1.0, 1.0]) * n.false_offset_m * rng.uniform(0.5, 1.5)
            self.born += 1
            kept.append(replace(base, t=base.t + side, line_id=-self.born))
        self.ghosts = kept

    def _category(self, true: int) -> int:
        """The category the detector gives a line of category ``true``."""
        rng, kerb = self.rng, lambda c: c in KERB_CATEGORIES
        if rng.random() < self.noise.family_error:
            other = [c for c in self.categories if kerb(c) != kerb(true)]
            return int(rng.choice(other)) if other else true
        if rng.random() < self.noise.category_error:
            same = [c for c in self.categories if kerb(c) == kerb(true) and c != true]
            return int(rng.choice(same)) if same else true
        return true
