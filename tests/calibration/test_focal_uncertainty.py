"""The block bootstrap of ``calibration.focal_uncertainty``: its intervals hold the truth as
often as they claim when each stretch of road errs its own way, where resampling single
pairs would not, and they narrow as a device's segments are pooled."""

import numpy as np

from calibration.focal_fit import FocalObservations, fit_focal, pool
from calibration.focal_uncertainty import bootstrap_focal, bootstrap_median

W, F = 480, 400.0


def _segment(rng, seconds=30.0, per_block=20, bias=0.03, span_s=1.0, with_times=True):
    """Long turning pairs whose per-pair error is small but shared within each 3 s stretch of
    road (a bias of ``bias`` std per stretch: the course and the features of one corner)."""
    blocks = int(seconds // 3)
    start = np.concatenate([3.0 * b + rng.uniform(0, 3, per_block) for b in range(blocks)])
    shift = np.repeat(rng.normal(0.0, bias, blocks), per_block)
    rz = rng.uniform(0.2, 0.4, len(start)) * rng.choice([-1, 1], len(start))
    f_hat = F * (1.0 + shift + rng.normal(0.0, 0.003, len(start)))
    return FocalObservations(f_hat, rz, W, span_s, start if with_times else None)


def _coverage(with_times: bool) -> float:
    held = []
    for seed in range(40):
        obs = _segment(np.random.default_rng(seed), with_times=with_times)
        fit = fit_focal(obs)
        spread = bootstrap_focal(obs, fit, draws=100)
        held.append(spread.lo <= F <= spread.hi)
    return float(np.mean(held))


def test_the_interval_holds_the_truth_as_often_as_it_claims():
    by_blocks, by_pairs = _coverage(True), _coverage(False)
    # 90 % intervals over 10 stretches: nearly nine in ten; pairs resampled alone: far fewer.
    assert by_blocks >= 0.75
    assert by_pairs < by_blocks - 0.2


def test_a_devices_interval_narrows_as_its_segments_are_pooled():
    rng = np.random.default_rng(1)
    segments = [_segment(rng, seconds=12.0) for _ in range(16)]
    widths = []
    for n in (1, 4, 16):
        obs = pool(segments[:n])
        spread = bootstrap_focal(obs, fit_focal(obs), draws=100)
        widths.append(spread.hi - spread.lo)
        assert spread.blocks == 4 * n  # segments apart in time: their stretches never merge
    assert widths[0] > 1.5 * widths[1] > 1.5 * 1.5 * widths[2]


def test_one_block_gives_the_interval_of_one_value():
    values = np.random.default_rng(2).normal(1.5, 0.1, 30)
    (lo, hi), blocks = bootstrap_median(values, np.zeros(30, int))
    mad = 1.4826 * np.median(np.abs(values - np.median(values)))
    assert blocks == 1 and hi - lo >= 2 * 1.645 * mad * 0.999
    (lo_many, hi_many), blocks = bootstrap_median(values, np.arange(30))
    assert blocks == 30 and hi_many - lo_many < 0.5 * (hi - lo)
