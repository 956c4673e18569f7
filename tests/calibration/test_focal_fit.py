import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize, minimize_scalar

from calibration.focal_fit import (
    FocalObservations,
    breakpoints,
    fit_focal,
    objective,
    pool,
)
from geometry.frame_pairs import pair_offset

W = 480


def _band(f, rz):
    return 2 * f**2 / (W**2 * np.abs(rz))


def _draw(rng, f_true, n, outliers=0.1, rz_range=(0.03, 0.15)):
    """Per-pair estimates as Gordon et al. describe them: inside the bound, mostly under."""
    rz = rng.uniform(*rz_range, n) * rng.choice([-1, 1], n)
    f_hat = f_true + _band(f_true, rz) * rng.uniform(-1.0, 0.3, n) + rng.normal(0, 2.0, n)
    bad = rng.random(n) < outliers
    f_hat[bad] = rng.uniform(0.5 * f_true, 1.5 * f_true, bad.sum())
    return FocalObservations(f_hat, rz, W)


@pytest.mark.parametrize("f_true", [260.0, 400.0, 600.0])
def test_recovers_a_known_focal_length_despite_noise_and_outliers(f_true):
    rng = np.random.default_rng(int(f_true))
    obs = _draw(rng, f_true, 300)
    # Straight driving adds pairs below the threshold with wild estimates: they must not count.
    straight = FocalObservations(rng.uniform(100, 900, 200), rng.uniform(-0.01, 0.01, 200), W)
    fit = fit_focal(pool([obs, straight]))
    assert abs(fit.focal - f_true) / f_true < 0.03
    assert fit.frames_used <= 300 and fit.frames_total == 500
    assert fit.used.sum() == fit.frames_used and not fit.used[300:].any()


def test_finds_the_global_minimum_where_a_local_search_stops_early():
    rng = np.random.default_rng(0)
    # Gentle turns (wide bands) say about 300 px, sharp turns (narrow bands) about 650 px.
    f_hat = np.r_[rng.normal(300.0, 3.0, 40), rng.normal(650.0, 3.0, 30)]
    rz = np.r_[np.full(40, 0.035), np.full(30, 0.3)]
    obs = FocalObservations(f_hat, rz, W)
    fit = fit_focal(obs)
    grid = np.linspace(48.0, 4800.0, 200_001)
    values = objective(grid, f_hat, rz, W)
    assert fit.minimum <= values.min() + 1e-9
    assert abs(fit.focal - grid[values.argmin()]) < 0.1
    assert abs(fit.focal - 635.0) < 5.0

    def L(x):
        return objective(np.atleast_1d(x), f_hat, rz, W)[0]

    # Local searches from the usual starting points end in the other basin.
    local = minimize(L, x0=[np.median(f_hat)], method="Nelder-Mead")
    bounded = minimize_scalar(L, bounds=(48.0, 4800.0), method="bounded")
    assert local.fun > fit.minimum + 50.0 and abs(local.x[0] - 330.0) < 10.0
    assert bounded.fun > fit.minimum + 50.0


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 40))
def test_exact_minimum_matches_dense_search_on_random_instances(seed, n):
    rng = np.random.default_rng(seed)
    obs = FocalObservations(rng.uniform(150, 900, n), rng.uniform(0.03, 0.3, n), W)
    fit = fit_focal(obs, bounds=(100.0, 1000.0))
    grid = np.linspace(100.0, 1000.0, 90_001)
    assert fit.minimum <= objective(grid, obs.f_hat, obs.rz, W).min() + 1e-7
    # The premise of the enumeration: L is concave between consecutive breakpoints.
    bp = breakpoints(obs.f_hat, obs.rz, W)
    bp = bp[(bp > 100) & (bp < 1000)]
    if len(bp) > 2:
        a, b = bp[:-1], bp[1:]
        mid = objective(0.5 * (a + b), obs.f_hat, obs.rz, W)
        ends = 0.5 * (objective(a, obs.f_hat, obs.rz, W) + objective(b, obs.f_hat, obs.rz, W))
        assert (mid >= ends - 1e-6).all()


def test_a_flat_minimum_returns_its_interval_and_midpoint():
    obs = FocalObservations(np.full(10, 400.0), np.full(10, 0.1), W)
    fit = fit_focal(obs)
    lo, hi = fit.interval
    assert fit.minimum == 0.0
    assert lo < 400.0 < hi and hi - lo > 10.0
    assert fit.focal == pytest.approx(0.5 * (lo + hi))
    # The interval is exactly where every band holds f: |f - 400| = c f^2 at both ends.
    for f in (lo, hi):
        assert abs(f - 400.0) == pytest.approx(_band(f, 0.1), rel=1e-6)


def test_no_turn_no_focal_length():
    obs = FocalObservations(np.full(50, 420.0), np.linspace(-0.02, 0.025, 50), W)
    fit = fit_focal(obs, rz_min=0.03)
    assert fit.focal is None and fit.frames_used == 0
    assert fit.max_abs_rz == pytest.approx(0.025)


def test_the_same_drive_gives_the_same_fit_at_any_frame_rate():
    f_true, duration = 420.0, 40.0
    yaw_rate = lambda t: 0.45 * np.exp(-(((t - 20.0) / 6.0) ** 2)) * np.sin(t / 3.0)  # noqa: E731
    fits, used_time = [], []
    for fps in (10.0, 25.0, 30.0, 60.0):
        k = pair_offset(fps)
        t = np.arange(0.0, duration - k / fps, 1.0 / fps)
        fine = np.linspace(0, 1, 21)
        rz = np.array(
            [np.trapezoid(yaw_rate(ti + fine * k / fps), ti + fine * k / fps) for ti in t]
        )
        u = np.sin(7.0 * t) * 0.6 - 0.3  # the same estimate errors at the same moments
        obs = FocalObservations(f_true + _band(f_true, rz) * u, rz, W, span_s=k / fps)
        fit = fit_focal(obs)
        fits.append(fit.focal)
        used_time.append(fit.frames_used / fps)
    assert pair_offset(10) == 1 and pair_offset(30) == 3 and pair_offset(60) == 6
    assert max(fits) - min(fits) < 0.01 * f_true
    assert max(used_time) - min(used_time) < 0.15 * max(used_time)


def test_pooling_needs_one_image_width():
    a = FocalObservations(np.ones(2), np.ones(2), 480)
    b = FocalObservations(np.ones(2), np.ones(2), 640)
    with pytest.raises(ValueError, match="width"):
        pool([a, b])


def test_the_default_range_excludes_the_zone_where_every_band_covers_everything():
    # W = 480, turns of 0.03-0.04 rad: beyond ~4000 px every band contains every estimate.
    rng = np.random.default_rng(3)
    rz = rng.uniform(0.03, 0.04, 30) * rng.choice([-1, 1], 30)
    obs = FocalObservations(rng.normal(500.0, 60.0, 30), rz, 480)
    assert objective(np.array([4500.0]), obs.f_hat, obs.rz, 480)[0] == 0.0
    fit = fit_focal(obs)
    assert abs(fit.focal - 500.0) < 50.0
