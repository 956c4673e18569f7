"""Per-pair focal lengths from tracked image features and the GPS turn.

A turn of psi moves the image by about f * psi pixels whatever the depth, so images alone give
only the product (the networks' intrinsics head, trained on images, learns little more than the
training set's mean focal length; see benchmarks/calibration.py). The receiver's course gives
psi in radians, so for each candidate focal length the image's own turn is measured (the yaw
that best explains the feature flow) and the pair's focal length is the one at which the image
turned as far as the GPS says.

The GPS course is smoothed before it is differenced (``GpsTrack.turned``), which blurs the
turn's onset and end over about a second: comparing a raw 0.1 s image turn with it is biased by
up to 8 % per segment (measured on the calibration benchmark). So the image turns are chained
into a heading and seen through the same smoothing (``GpsTrack.turned_from``) before the two
are compared: the kernels cancel and only the course's noise is left.

Flow model for one pair, with f and the yaw psi given: the source frame's features are the
target's rotated by -psi about the vehicle's vertical axis and then pushed radially away from
the focus of expansion (the direction of travel, rotated by half the turn: the chord of the
arc). The vertical axis is the camera's up made perpendicular to the direction of travel,
which the focus of expansion of straight pairs gives once per segment, so the camera's pitch
tilts the axis as it should (ignoring it biases f by about 2 % per degree of pitch).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares, minimize_scalar

from geometry.camera import PinholeCamera
from geometry.gps_track import COURSE_WINDOW_S, GpsTrack
from geometry.transforms import so3_exp

GRID_WIDTHS = (0.3, 2.0)  # the focal lengths tried, as image widths, evenly in log f
GRID_SIZE = 8
MIN_TRACKS = 12  # features a pair needs for its yaw to be measured
ROBUST_PX = 0.3  # scale of the pseudo-Huber loss on the flow's off-radial residual
MAX_YAW = 0.3  # rad per pair searched either way
STRAIGHT_RZ = 0.004  # rad per pair: a GPS turn below this is driving straight
FAR_ROWS = 0.03  # of the image height: features above the focus of expansion plus this are far
REFINE_REACH = (0.005, 0.25)  # rad and share of the convex fit's yaw the robust refit may move


@dataclass(frozen=True)
class TurnFocal:
    f_hat: np.ndarray  # (N,) px per pair, nan where not measured
    foe_px: np.ndarray | None  # (2,) focus of expansion of straight driving, if any was seen
    gps_turn: np.ndarray  # (N,) rad per pair: the course's turn it was matched to


def focal_grid(width: int) -> np.ndarray:
    return np.exp(np.linspace(*np.log(np.multiply(GRID_WIDTHS, width)), GRID_SIZE))


def off_radial(source_px, from_px, foe_px) -> np.ndarray:
    """Pixels by which each flow (from ``from_px`` to ``source_px``) misses the line through
    the focus of expansion: zero for pure forward motion."""
    d = source_px - from_px
    u = from_px - foe_px
    u = u / (np.linalg.norm(u, axis=1, keepdims=True) + 1e-9)
    return u[:, 0] * d[:, 1] - u[:, 1] * d[:, 0]


def focus_of_expansion(target_px: np.ndarray, source_px: np.ndarray) -> np.ndarray:
    """The point ``(2,)`` px that a nearly straight pair's flow radiates from.

    "Straight" pairs still turn and pitch a little (below ``STRAIGHT_RZ``: up to a pixel or
    two of shift at wide angles), and a shift the size of a far feature's radial flow moves a
    focus fitted to radial lines alone by tens of pixels (measured on the held-out sweep: 10-25
    px, which biased the turn's focal lengths by 10-40 %). So the flow is modelled as a uniform
    shift ``s`` (the small rotation) plus a radial flow from the focus ``e``: each feature's
    flow minus ``s`` must lie on its line through ``e``, fitted robustly (soft L1, 0.3 px)."""
    d = source_px - target_px
    A = np.stack([d[:, 1], -d[:, 0]], 1)
    b = d[:, 1] * target_px[:, 0] - d[:, 0] * target_px[:, 1]
    w = 1.0 / (np.linalg.norm(d, axis=1) + 0.05)
    start = np.linalg.lstsq(A * w[:, None], b * w, rcond=None)[0]

    def residual(x: np.ndarray) -> np.ndarray:
        return off_radial(source_px - x[2:], target_px, x[:2])

    fit = least_squares(residual, np.r_[start, 0.0, 0.0], loss="soft_l1", f_scale=ROBUST_PX)
    return fit.x[:2]


def vertical_axis(camera: PinholeCamera, foe_px: np.ndarray) -> np.ndarray:
    """The vehicle's up axis in the camera frame: the camera's up, made perpendicular to the
    direction of travel."""
    t = camera.backproject(foe_px[None], np.ones(1))[0]
    t /= np.linalg.norm(t)
    up = np.array([0.0, -1.0, 0.0])
    a = up - up.dot(t) * t
    return a / np.linalg.norm(a)


def pair_yaw(target_px, source_px, camera: PinholeCamera, foe_px: np.ndarray) -> float:
    """How far (rad, left positive) the vehicle turned between the frames, at ``camera``'s
    focal length: the yaw whose flow model best explains the tracked features.

    Two things bias it towards no turn at all, both measured on the held-out sweep's hill
    segments against the simulator's poses (at the true focal length the image turned 5-8 %
    less than the car): features that do not move with the world (a car ahead, the bonnet,
    glare), which a convex loss lets pull the yaw towards zero, and the road's own features
    near the car, whose large radial flow and perspective stretch track a few per cent short.
    So the yaw is measured on the features at and above the horizon (far away, their flow
    nearly all rotation) wherever a pair has ``MIN_TRACKS`` of them, and refined with a
    redescending loss (Cauchy) from the convex fit."""
    far = target_px[:, 1] < foe_px[1] + FAR_ROWS * camera.height
    if far.sum() >= MIN_TRACKS:
        target_px, source_px = target_px[far], source_px[far]
    axis = vertical_axis(camera, foe_px)
    # Back-projected once: each trial yaw only rotates them (the foe's ray last).
    rays = camera.backproject(np.vstack([target_px, foe_px[None]]), np.ones(len(target_px) + 1))

    def residual(psi: float) -> np.ndarray:
        moved = np.vstack(
            [rays[:-1] @ so3_exp(-psi * axis).T, rays[-1:] @ so3_exp(-0.5 * psi * axis).T]
        )
        uv = camera.project(moved)[0]
        return off_radial(source_px, uv[:-1], uv[-1]) / ROBUST_PX

    def convex(psi: float) -> float:
        r = residual(psi)
        return float(np.sum(np.sqrt(1.0 + r * r) - 1.0))

    def redescending(psi: float) -> float:
        return float(np.sum(np.log1p(residual(psi) ** 2)))

    opts = {"xatol": 1e-5}
    start = minimize_scalar(convex, bounds=(-MAX_YAW, MAX_YAW), method="bounded", options=opts).x
    reach = REFINE_REACH[0] + REFINE_REACH[1] * abs(start)
    bounds = (max(-MAX_YAW, start - reach), min(MAX_YAW, start + reach))
    return float(minimize_scalar(redescending, bounds=bounds, method="bounded", options=opts).x)


def focal_from_turns(
    tracks: list[tuple[np.ndarray, np.ndarray]],
    chain_t: np.ndarray,
    pair_t0: np.ndarray,
    pair_t1: np.ndarray,
    gps: GpsTrack,
    width: int,
    height: int,
    principal_point: tuple[float, float],
) -> TurnFocal:
    """``tracks``: the features of consecutive chain pairs, frames at ``chain_t[i]`` and
    ``chain_t[i + 1]`` (s); ``pair_t0, pair_t1`` (N,) the times of the pairs to give a focal
    length. Returns, for each pair, the focal length at which the image turned as far as the
    GPS course (nan where the course, the speed or the features do not say)."""
    gps_turn = gps.turned(chain_t[:-1], chain_t[1:])
    enough = np.array([len(p) >= MIN_TRACKS for p, _ in tracks])
    straight = enough & (np.abs(np.nan_to_num(gps_turn, nan=1.0)) < STRAIGHT_RZ)
    pair_turn = gps.turned(pair_t0, pair_t1)
    if not straight.any():
        return TurnFocal(np.full(len(pair_t0), np.nan), None, pair_turn)
    foes = [focus_of_expansion(*tracks[i]) for i in np.nonzero(straight)[0]]
    foe = np.median(foes, axis=0)
    grid = focal_grid(width)
    cx, cy = principal_point
    image_turn = np.empty((len(pair_t0), len(grid)))
    for j, f in enumerate(grid):
        camera = PinholeCamera(f, f, cx, cy, width, height)
        # A pair with too few features is taken to have turned as the GPS says (0 if unknown).
        yaws = [
            pair_yaw(*tracks[i], camera, foe) if ok else np.nan_to_num(gps_turn[i])
            for i, ok in enumerate(enough)
        ]
        heading = np.concatenate([[0.0], np.cumsum(yaws)])
        image_turn[:, j] = gps.turned_from(chain_t, heading, pair_t0, pair_t1)
    f_hat = _matching_focal(grid, image_turn, pair_turn)
    f_hat[~tracked_throughout(chain_t, enough, pair_t0, pair_t1)] = np.nan
    return TurnFocal(f_hat, foe, pair_turn)


def tracked_throughout(
    chain_t: np.ndarray, enough: np.ndarray, t0: np.ndarray, t1: np.ndarray
) -> np.ndarray:
    """Mask of the pairs whose image turn is measured, not borrowed: every chain link that
    the course's smoothing window reaches from ``t0`` to ``t1`` had ``MIN_TRACKS`` features
    (a link without them was given the GPS turn, which would compare the GPS with itself)."""
    bad = np.nonzero(~np.asarray(enough, bool))[0]
    half = 0.5 * COURSE_WINDOW_S
    ok = np.ones(len(t0), bool)
    for i in bad:  # link i spans chain_t[i] .. chain_t[i + 1]
        ok &= ~((chain_t[i] < np.asarray(t1) + half) & (chain_t[i + 1] > np.asarray(t0) - half))
    return ok


def _matching_focal(grid: np.ndarray, image_turn: np.ndarray, gps_turn: np.ndarray) -> np.ndarray:
    """Per pair, the focal length at which ``|image_turn|`` equals ``|gps_turn|``, interpolated
    on ``grid`` in log f against log turn (the image's turn is nearly proportional to 1 / f);
    nan where the GPS turn lies outside what the grid's focal lengths give."""
    out = np.full(len(gps_turn), np.nan)
    log_grid = np.log(grid)
    for i, (row, target) in enumerate(zip(np.abs(image_turn), np.abs(gps_turn))):
        if not (np.isfinite(target) and target > 0 and np.isfinite(row).all() and row.min() > 0):
            continue
        if not row.min() <= target <= row.max():
            continue
        order = np.argsort(row)
        out[i] = np.exp(np.interp(np.log(target), np.log(row[order]), log_grid[order]))
    return out
