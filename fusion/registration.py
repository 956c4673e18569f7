"""Registration of a traversal to the map along the road. A GPS receiver's bias wanders by
metres over a drive, so one shift per traversal cannot follow it: the correction is a shift
(east, north) at knots every ``knot_m`` of the traversal's own path, linear between them
(a heading error is a shift that changes along the path).

Its unknowns are tied by three kinds of terms, solved as one least-squares problem
(Gauss-Newton with the correspondences taken afresh each step, points further than
``offset_inlier_m`` from the map left out):
- each point of the traversal's lines to the nearest map line (point to line: along a
  straight road a line says nothing about the along-road shift);
- the odometry between consecutive knots: the correction changes by about ``knot_step_m``
  from one knot to the next (how far a receiver's bias wanders over ``knot_m``);
- the GPS itself, a weak prior (``offset_prior_m``) towards no correction.
The traversals are tied to each other through the map they are registered to, which
``fusion.fuse`` re-estimates between rounds; ``local_gauge`` then takes the fleet's local
mean correction out of every knot, so that the map sits at the mean of many receivers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion.offsets import MapPoints
from fusion.types import FusionConfig, TraversalLine
from geometry.station_frame import StationFrame

#: A point of a traversal line about the map line (m), and the length (m) along a line over
#: which its points are one look (a traversal line is an average of nearby detections).
POINT_SIGMA_M = 0.3
POINT_CORRELATION_M = 5.0
STEPS = 5
#: The GPS prior's weight on a knot, as a share of the weight of the points it moves.
PRIOR_SHARE = 0.01
#: How far (m) a knot may move along the road from the traversal's rigid anchor.
ALONG_SIGMA_M = 0.1


@dataclass(eq=False)
class Correction:
    """One traversal's correction: ``shifts (K, 2)`` at its path's stations ``knots (K,)``;
    ``where`` and ``ahead (K, 2)`` are the knots' places (ENU) and the path's direction
    there, ``anchor (K, 2)`` the rigid shift the knots may not leave along the road, and
    ``stations`` each line's points' stations."""

    knots: np.ndarray
    shifts: np.ndarray
    where: np.ndarray
    ahead: np.ndarray
    stations: dict[int, np.ndarray]
    anchor: np.ndarray | None = None

    @classmethod
    def along(cls, lines: list[TraversalLine], path: np.ndarray | None, knot_m: float):
        """A zero correction with knots along ``path`` over the stretch the lines cover (one
        knot, a rigid shift, where there is no path or ``knot_m`` is 0)."""
        if path is None or len(path) < 2 or not lines or knot_m <= 0:
            centre = (
                np.mean([ln.points[:, :2].mean(0) for ln in lines], 0) if lines else np.zeros(2)
            )
            zero = {id(ln): np.zeros(len(ln.points)) for ln in lines}
            return cls(np.zeros(1), np.zeros((1, 2)), centre[None], np.zeros((1, 2)), zero)
        frame = StationFrame(path[:, :2])
        stations = {id(ln): frame.project(ln.points[:, :2])[0] for ln in lines}
        s = np.concatenate(list(stations.values()))
        lo, hi = np.floor(s.min() / knot_m) * knot_m, np.ceil(s.max() / knot_m) * knot_m
        knots = np.arange(lo, hi + 0.5 * knot_m, knot_m)
        on = np.clip(knots, 0.0, frame.length)
        where = frame.point(on, np.zeros(len(knots)))
        ahead = frame.point(np.minimum(on + 1.0, frame.length), 0.0) - frame.point(
            np.maximum(on - 1.0, 0.0), 0.0
        )
        ahead /= np.maximum(np.linalg.norm(ahead, axis=1, keepdims=True), 1e-12)
        return cls(knots, np.zeros((len(knots), 2)), where, ahead, stations)

    def basis(self, line: TraversalLine) -> tuple[np.ndarray, np.ndarray]:
        """The knot left of each point and the point's share of the next one (0 to 1)."""
        s = self.stations[id(line)]
        if len(self.knots) == 1:
            return np.zeros(len(s), dtype=int), np.zeros(len(s))
        step = self.knots[1] - self.knots[0]
        u = np.clip((s - self.knots[0]) / step, 0.0, len(self.knots) - 1 - 1e-9)
        k = np.floor(u).astype(int)
        return k, u - k

    def of_line(self, line: TraversalLine) -> np.ndarray:
        """``(n, 2)`` the shift of each point of ``line``."""
        k, a = self.basis(line)
        nxt = np.minimum(k + 1, len(self.knots) - 1)
        return self.shifts[k] * (1 - a)[:, None] + self.shifts[nxt] * a[:, None]

    def move(self, shift: np.ndarray) -> None:
        """Every knot moved by one rigid ``shift`` (a search's result), which becomes the
        anchor along the road."""
        self.shifts = self.shifts + np.asarray(shift, dtype=float)
        self.anchor = self.shifts.copy()

    def support(self, lines: list[TraversalLine], weights: list[np.ndarray]) -> np.ndarray:
        """``(K,)`` the summed weight of the points each knot moves."""
        out = np.zeros(len(self.knots))
        for ln, w in zip(lines, weights):
            k, a = self.basis(ln)
            np.add.at(out, k, w * (1 - a))
            np.add.at(out, np.minimum(k + 1, len(self.knots) - 1), w * a)
        return out

    def mean(self) -> np.ndarray:
        return self.shifts.mean(0)


def register(
    corr: Correction,
    lines: list[TraversalLine],
    weights: list[np.ndarray],
    ref: MapPoints,
    cfg: FusionConfig,
) -> Correction:
    """The correction that best lays ``lines`` (with per-point ``weights``) on the map,
    from ``corr``'s shifts (changed in place and returned)."""
    K = len(corr.knots)
    ks, As, pts, w = [], [], [], []
    for ln, wt in zip(lines, weights):
        k, a = corr.basis(ln)
        ks.append(k), As.append(a), pts.append(ln.points[:, :2]), w.append(wt)
    k, a, p, w = (np.concatenate(v) for v in (ks, As, pts, w))
    nxt = np.minimum(k + 1, K - 1)
    w = w / max(float(w.mean()), 1e-12) / (POINT_SIGMA_M**2 * POINT_CORRELATION_M)
    # A traversal cut to a map cell has tens of knots: its normal equations are solved dense.
    D = np.diff(np.eye(K), axis=0)
    smooth = np.kron(np.eye(2), D.T @ D) / cfg.knot_step_m**2
    # The prior weighs on each knot as on the old rigid shift: a share of the knot's own data
    # (where the lines say nothing, e.g. along a straight road, the GPS decides).
    support = np.bincount(k, w * (1 - a), K) + np.bincount(nxt, w * a, K)
    prior = np.diag(np.tile(PRIOR_SHARE * support + 1.0, 2)) / cfg.offset_prior_m**2
    # Along the road the knots keep to the anchor: there the lines of a short piece say
    # little (nothing on a straight), while the whole traversal's bends fixed the anchor.
    t = corr.ahead
    along = np.block([
        [np.diag(t[:, 0] ** 2), np.diag(t[:, 0] * t[:, 1])],
        [np.diag(t[:, 0] * t[:, 1]), np.diag(t[:, 1] ** 2)],
    ]) / ALONG_SIGMA_M**2  # fmt: skip
    if K == 1 or corr.anchor is None:  # a rigid shift: nothing to keep along the road
        along = np.zeros((2 * K, 2 * K))
    anchor = (corr.anchor if corr.anchor is not None else corr.shifts).T.reshape(-1)
    for _ in range(STEPS):
        x = corr.shifts.T.reshape(-1)  # all east shifts, then all north ones
        moved = p + corr.shifts[k] * (1 - a)[:, None] + corr.shifts[nxt] * a[:, None]
        dist, j = ref.tree.query(moved, distance_upper_bound=cfg.offset_inlier_m)
        near = np.isfinite(dist)
        if near.sum() < 3:
            return corr
        n = ref.normals[j[near]]
        r = ((moved[near] - ref.points[j[near]]) * n).sum(1)
        # Each point's row of the Jacobian has four entries (two knots, east and north):
        # its normal equations are summed entry by entry, never built as a matrix.
        an, kn, xn, wn = a[near], k[near], nxt[near], w[near]
        cols = np.stack([kn, xn, K + kn, K + xn], 1)
        vals = np.stack([n[:, 0] * (1 - an), n[:, 0] * an, n[:, 1] * (1 - an), n[:, 1] * an], 1)
        pair = (cols[:, :, None] * (2 * K) + cols[:, None, :]).reshape(-1)
        outer = (wn[:, None, None] * vals[:, :, None] * vals[:, None, :]).reshape(-1)
        JtWJ = np.bincount(pair, outer, (2 * K) ** 2).reshape(2 * K, 2 * K)
        JtWr = np.bincount(cols.reshape(-1), (vals * (wn * r)[:, None]).reshape(-1), 2 * K)
        A = JtWJ + smooth + prior + along
        b = -(JtWr + smooth @ x + prior @ x + along @ (x - anchor))
        delta = np.linalg.solve(A, b)
        corr.shifts = (x + delta).reshape(2, K).T.copy()
        if np.abs(delta).max() < 1e-3:
            break
    return corr
