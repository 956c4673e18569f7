"""The per-segment focal length fit of Depth3DLane (its equation for f_s):

    f_s = argmin_f  L(f),   L(f) = sum_i ReLU(|f - f_i| - 2 f^2 / (W^2 |r_i|))

over the frame pairs whose yaw |r_i| is at least ``r_z_min``. The band ``2 f^2 / (W^2 |r|)`` is
Gordon et al.'s bound: under a yaw of r radians, a focal length off by less than it moves no
pixel by more than one, so a per-pair estimate f_i inside the band carries no information.

Frame rate and baseline. The paper's r_z is the yaw between consecutive frames at OpenLane's
10 Hz. Uploads come at 10-60 fps, so the shortest pairs here span about the same time: frame t
with frame t + k, k = max(1, round(fps * 0.1 s)) (``geometry.frame_pairs``), and the threshold
is a yaw *rate*: such a pair spanning ``span_s`` seconds is used when
``|r| >= r_z_min * span_s / 0.1 s``. Longer pairs (up to 1.5 s, ``BASELINE_LINKS``) let a long
gentle curve count; their threshold grows as the square root of the span (``turn_threshold``).
The band keeps the pair's own r, as Gordon's bound is about the rotation actually seen. The
same turn then selects the same stretch of road and gives the same bands at any frame rate.

Exact global minimum. Each term is zero where ``|f - f_i| <= c_i f^2`` (c_i = 2 / (W^2 |r_i|))
and elsewhere equals ``f - f_i - c_i f^2`` or ``f_i - f - c_i f^2``: a concave quadratic in f. Its
breakpoints are f_i and the positive roots of ``c_i f^2 -+ f +- f_i = 0``. Between consecutive
breakpoints of all terms, L is a sum of concave functions, hence concave, so its minimum over
that closed interval lies at one of the interval's ends. The global minimum over [f_lo, f_hi]
is therefore the smallest value of L over all breakpoints inside it and the two ends: we
enumerate and evaluate them all (no search that could stop in a local minimum).

When the minimum is an interval. L is constant on an interval only if it is concave there and
equal at both ends, i.e. (being a sum of concave terms) every term is constant on it; in
practice that is the interval where L = 0, where every band contains f. Then every f in it is
equally consistent with the data; we return its midpoint and report the interval, whose
half-width is the fit's own tolerance. Isolated ties between breakpoints are resolved towards
the median of the used f_i.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from geometry.frame_pairs import REFERENCE_SPAN_S

_CHUNK = 2048  # candidate f values evaluated per vectorised step
#: The focal lengths searched, in image widths: horizontal fields of view from 146 to 19
#: degrees. Not wider, because the band grows as f^2: beyond about f = W^2 |r| / 2 (in pixels;
#: 3500-5800 px for W = 480 and turns of 0.03-0.05 rad) every band contains every estimate,
#: so L is zero there whatever the data, a minimum that says nothing. With 10 widths as the
#: upper end, a 480 px wide segment whose estimates clustered round 500 px was fitted at
#: 4680 px.
DEFAULT_BOUNDS = (0.15, 3.0)


@dataclass(frozen=True)
class FocalObservations:
    """Per frame pair: the network's focal length ``f_hat`` (px), the yaw ``rz`` (rad) of the
    pair and the time ``span_s`` (s) between its frames, for images ``width`` px wide.
    Observations of one camera from several segments can be pooled with :func:`pool`."""

    f_hat: np.ndarray
    rz: np.ndarray
    width: int
    span_s: np.ndarray | float = REFERENCE_SPAN_S
    #: (N,) s, each pair's first frame, for the uncertainty's time blocks; None: unknown (each
    #: pair is then taken as independent of the others)
    start_s: np.ndarray | None = None

    def __post_init__(self) -> None:
        if np.shape(self.f_hat) != np.shape(self.rz):
            raise ValueError("f_hat and rz must have the same length")
        if self.start_s is not None and np.shape(self.start_s) != np.shape(self.rz):
            raise ValueError("start_s must have one time per pair")

    @property
    def spans(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.span_s, dtype=float), np.shape(self.rz))

    @property
    def starts(self) -> np.ndarray:
        if self.start_s is None:  # far apart: every pair a block of its own
            return 1e3 * np.arange(np.size(self.rz), dtype=float)
        return np.asarray(self.start_s, dtype=float)


def pool(observations: list[FocalObservations]) -> FocalObservations:
    """All observations of one camera together (they must share the image width)."""
    widths = {o.width for o in observations}
    if len(widths) != 1:
        raise ValueError(f"observations of one camera must share an image width, got {widths}")
    starts, offset = [], 0.0
    for o in observations:  # each segment from the next whole hour after the previous one's
        starts.append(o.starts - o.starts.min(initial=0.0) + offset)
        offset = 3600.0 * (np.floor(starts[-1].max(initial=offset) / 3600.0) + 1.0)
    return FocalObservations(
        np.concatenate([np.asarray(o.f_hat, float) for o in observations]),
        np.concatenate([np.asarray(o.rz, float) for o in observations]),
        widths.pop(),
        np.concatenate([o.spans for o in observations]),
        np.concatenate(starts),
    )


@dataclass(frozen=True)
class FocalFit:
    focal: float | None  # px; None when no pair turned enough
    minimum: float  # L at the fitted focal length (px of excess over the bands)
    interval: tuple[float, float] | None  # where L is minimal (a point: lo == hi)
    frames_used: int
    frames_total: int
    rz_min: float
    max_abs_rz: float  # the largest |r_z| seen, also when too small to fit
    used: np.ndarray  # (N,) bool over the observations: which pairs the fit counted


def band_coefficient(rz: np.ndarray, width: int) -> np.ndarray:
    """``c`` of the paper's tolerance band: a pair turning by ``rz`` tolerates an estimate
    ``2 f^2 / (W^2 |r_z|) = c f^2`` px either side of the focal length ``f``."""
    return 2.0 / (width**2 * np.abs(np.asarray(rz, dtype=float)))


def turn_threshold(rz_min: float, span_s: np.ndarray | float) -> np.ndarray:
    """The |r_z| a pair spanning ``span_s`` seconds must reach to be used: ``r_z_min`` per
    0.1 s for pairs up to 0.1 s (so that every frame rate selects the same stretch of road);
    a longer pair, whose image turn is chained from 0.1 s links, needs ``r_z_min`` times the
    square root of its number of links: the chained turn's error grows as that root, so the
    pair's turn stands as far above its own error as a 0.1 s pair's at ``r_z_min``."""
    ratio = np.asarray(span_s, dtype=float) / REFERENCE_SPAN_S
    return np.maximum(rz_min * np.minimum(ratio, np.sqrt(ratio)), 1e-9)  # the root beyond 1


def objective(f: np.ndarray, f_hat: np.ndarray, rz: np.ndarray, width: int) -> np.ndarray:
    """L(f) for every value in ``f`` (vectorised over f)."""
    f = np.atleast_1d(np.asarray(f, dtype=float))
    c = band_coefficient(rz, width)
    out = np.empty(len(f))
    for start in range(0, len(f), _CHUNK):
        fc = f[start : start + _CHUNK, None]
        out[start : start + _CHUNK] = np.maximum(np.abs(fc - f_hat) - c * fc**2, 0.0).sum(1)
    return out


def breakpoints(f_hat: np.ndarray, rz: np.ndarray, width: int) -> np.ndarray:
    """Every f > 0 where some term of L changes its formula."""
    a = np.asarray(f_hat, dtype=float)
    c = band_coefficient(rz, width)
    points = [a]
    # f > f_i side: c f^2 - f + a = 0 has real roots when 1 - 4 a c >= 0.
    disc = 1.0 - 4.0 * a * c
    ok = disc >= 0
    root = np.sqrt(np.where(ok, disc, 0.0))
    points += [((1.0 - root) / (2 * c))[ok], ((1.0 + root) / (2 * c))[ok]]
    # f < f_i side: c f^2 + f - a = 0, one positive root.
    points.append((-1.0 + np.sqrt(1.0 + 4.0 * a * c)) / (2 * c))
    allp = np.concatenate(points)
    return np.unique(allp[np.isfinite(allp) & (allp > 0)])


def fit_focal(
    obs: FocalObservations, rz_min: float = 0.03, bounds: tuple[float, float] | None = None
) -> FocalFit:
    """The exact global minimiser of L over the pairs that turn at least ``rz_min`` per 0.1 s.

    ``bounds`` (px) limits the search; by default ``DEFAULT_BOUNDS`` image widths.
    """
    f_hat = np.asarray(obs.f_hat, dtype=float)
    rz = np.asarray(obs.rz, dtype=float)
    good = np.isfinite(f_hat) & np.isfinite(rz) & (f_hat > 0)
    max_rz = float(np.abs(rz[good]).max()) if good.any() else 0.0
    threshold = turn_threshold(rz_min, obs.spans)
    used = good & (np.abs(np.nan_to_num(rz)) >= threshold)
    total = len(obs.f_hat)
    if not used.any():
        return FocalFit(None, float("nan"), None, 0, total, rz_min, max_rz, used)
    a, r = f_hat[used], rz[used]
    lo, hi = bounds if bounds is not None else tuple(b * obs.width for b in DEFAULT_BOUNDS)
    cand = breakpoints(a, r, obs.width)
    cand = np.unique(np.concatenate([[lo, hi], cand[(cand > lo) & (cand < hi)]]))
    values = objective(cand, a, r, obs.width)
    best = values.min()
    tol = 1e-9 * max(1.0, best) + 1e-9
    ties = np.nonzero(values <= best + tol)[0]
    # Consecutive tied candidates with L flat between them form an interval of minimisers
    # (L is concave between them, so equal ends and an equal midpoint mean L is constant).
    runs, start = [], ties[0]
    for prev, cur in itertools.pairwise(ties):
        mid = 0.5 * (cand[prev] + cand[cur])
        if cur != prev + 1 or objective(mid, a, r, obs.width)[0] > best + tol:
            runs.append((cand[start], cand[prev]))
            start = cur
    runs.append((cand[start], cand[ties[-1]]))
    centre = float(np.median(a))
    lo_run, hi_run = min(runs, key=lambda iv: abs(0.5 * (iv[0] + iv[1]) - centre))
    return FocalFit(
        0.5 * (lo_run + hi_run),
        float(best),
        (float(lo_run), float(hi_run)),
        int(used.sum()),
        total,
        rz_min,
        max_rz,
        used,
    )
