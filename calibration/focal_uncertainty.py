"""How far the fitted focal length could move: a block bootstrap over the segment's time.

The pairs of one segment are not independent: pairs of every baseline from 0.1 to 1.5 s
start at every link, so one corner gives hundreds of pairs that share their frames, their
tracked features and their GPS course. Resampling single pairs would call that corner as
good as hundreds of corners. So the segment's time is cut into blocks of ``BLOCK_S`` seconds
(longer than the longest pair plus the course's smoothing), whole blocks are drawn with
replacement, and the paper's objective, weighted by how often each pair's block was drawn,
is minimised again for each draw. The spread of those minima is the interval; the number of
blocks that hold used pairs says how many nearly independent looks at the camera there were.

Each draw's minimum is found on a fine grid round the fit (0.25 % steps over +-40 %), not by
the exact enumeration of ``calibration.focal_fit``: the bootstrap asks how far the minimum
moves, and a grid answers that to well within its step at a fraction of the cost. A draw
whose minimum lies on the grid's edge makes the interval reach that edge: no tighter claim.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibration.focal_fit import FocalFit, FocalObservations, band_coefficient, fit_focal
from calibration.mounting import MAD_TO_SIGMA

BLOCK_S = 3.0
SHORT_S = 0.5  # pairs up to this long and those longer are fitted apart as well
DRAWS = 200
GRID = np.exp(np.linspace(np.log(0.6), np.log(1.4), 271))  # relative to the fitted focal
LEVEL = 0.9  # the interval holds this share of the draws
Z_LEVEL = 1.645  # the normal quantile of that level


@dataclass(frozen=True)
class FocalSpread:
    lo: float  # px
    hi: float
    blocks: int  # blocks of BLOCK_S seconds holding used pairs

    def relative_half_width(self, focal: float) -> float:
        return 0.5 * (self.hi - self.lo) / focal


def pair_blocks(start_s: np.ndarray, block_s: float = BLOCK_S) -> np.ndarray:
    """The block each pair belongs to, by its start time."""
    return np.floor(np.asarray(start_s, dtype=float) / block_s).astype(int)


def bootstrap_focal(
    obs: FocalObservations, fit: FocalFit, draws: int = DRAWS, seed: int = 0
) -> FocalSpread | None:
    """The ``LEVEL`` interval of the fitted focal length over block-bootstrap draws of the used
    pairs (blocks by ``obs.starts``); None without a fit."""
    if fit.focal is None:
        return None
    used = fit.used
    blocks = pair_blocks(obs.starts)
    f_hat = np.asarray(obs.f_hat, dtype=float)[used]
    c = band_coefficient(np.asarray(obs.rz, dtype=float)[used], obs.width)
    ids, block_of = np.unique(np.asarray(blocks)[used], return_inverse=True)
    f = fit.focal * GRID
    # terms[g, i]: pair i's excess over its band at the grid's focal length g
    terms = np.maximum(np.abs(f[:, None] - f_hat[None]) - c[None] * f[:, None] ** 2, 0.0)
    per_block = np.zeros((len(f), len(ids)))
    np.add.at(per_block.T, block_of, terms.T)
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(ids), (draws, len(ids)))
    weights = np.zeros((draws, len(ids)))
    np.add.at(weights, (np.repeat(np.arange(draws), len(ids)), picks.ravel()), 1.0)
    best = f[np.argmin(per_block @ weights.T, axis=0)]
    tail = 50.0 * (1.0 - LEVEL)
    lo, hi = np.percentile(best, [tail, 100.0 - tail])
    apart = [f for f in baseline_fits(obs, fit) if f is not None]
    lo, hi = min([lo, fit.focal, *apart]), max([hi, fit.focal, *apart])
    return FocalSpread(float(lo), float(hi), len(ids))


def baseline_fits(obs: FocalObservations, fit: FocalFit) -> tuple[float | None, float | None]:
    """The fit of the short pairs (up to ``SHORT_S``) and of the long ones, apart.

    The bootstrap sees chance, not bias; a bias of the image's turn that is the same all
    along a segment moves every draw alike. Short and long pairs err differently (a bias per
    0.1 s link adds up along a long pair's chain while the GPS turn grows with the curve; the
    course's noise weighs on short pairs), so where the two disagree the interval takes in
    both."""
    spans = obs.spans
    out = []
    for part in (spans <= SHORT_S, spans > SHORT_S):
        keep = fit.used & part
        if keep.sum() < 2:
            out.append(None)
            continue
        sub = FocalObservations(np.asarray(obs.f_hat)[keep], np.asarray(obs.rz)[keep], obs.width,
                                spans[keep])  # fmt: skip
        out.append(fit_focal(sub, fit.rz_min).focal)
    return out[0], out[1]


def bootstrap_median(values: np.ndarray, blocks: np.ndarray, draws: int = DRAWS, seed: int = 1):
    """The ``LEVEL`` interval ``(lo, hi)`` of the median of ``values`` over block-bootstrap
    draws (nan-free input), and the number of blocks; ``(nan, nan), 0`` without values.

    With few blocks the draws barely differ (one block: not at all), so the interval is at
    least the normal one of a median of one value per block: +-1.645 spreads / sqrt(blocks)."""
    v = np.asarray(values, dtype=float)
    if not len(v):
        return (float("nan"), float("nan")), 0
    ids, block_of = np.unique(np.asarray(blocks), return_inverse=True)
    rng = np.random.default_rng(seed)
    members = [v[block_of == b] for b in range(len(ids))]
    meds = []
    for _ in range(draws):
        pick = rng.integers(0, len(ids), len(ids))
        meds.append(np.median(np.concatenate([members[p] for p in pick])))
    tail = 50.0 * (1.0 - LEVEL)
    lo, hi = np.percentile(meds, [tail, 100.0 - tail])
    centre = float(np.median(v))
    floor = Z_LEVEL * MAD_TO_SIGMA * float(np.median(np.abs(v - centre))) / np.sqrt(len(ids))
    return (float(min(lo, centre - floor)), float(max(hi, centre + floor))), len(ids)
