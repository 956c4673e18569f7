"""Calibrating a segment's camera from its video: the networks behind ``model.inference``
give per-pair motion, the intrinsics head's focal length and per-frame depth; features tracked
through ``model.inference`` and the GPS course give each turning pair's focal length
(``calibration.turn_focal``; the head's value is what a track without courses falls back to);
``calibration`` turns them into one camera with a verdict."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Sequence

import numpy as np

from calibration.diagnostics import CalibrationDiagnostics
from calibration.focal_fit import FocalObservations, fit_focal, pool
from calibration.mounting import GroundPlane, fit_ground_plane
from calibration.road_flow import road_plane, road_tracks
from calibration.segment_calibration import SegmentCalibration, calibrate_segment
from calibration.turn_focal import STRAIGHT_RZ, focal_from_turns
from calibration.vanishing_point import segment_angles
from geometry.camera import PinholeCamera
from geometry.frame_pairs import baseline_pairs, pair_offset
from geometry.gps_track import GpsTrack
from model.inference import CameraEstimator, track_features

BATCH = 16
DEPTH_FRAMES = 24  # frames whose depth the ground plane is fitted to
ROAD_MAX_DEPTH_M = 25.0
MIN_FLOW_PLANES = 5  # straight pairs whose road flow must give a plane to be trusted
MIN_BASELINE_M = 0.5  # pairs driven less than this say too little about the road
VANISHING_FRAMES = 60  # frames, evenly spread, searched for the road's vanishing point


def road_points(depth: np.ndarray, camera: PinholeCamera) -> np.ndarray:
    """Camera-frame points of the image region where the road usually is: below the
    principal point, the middle 60 % of the width, closer than ``ROAD_MAX_DEPTH_M``."""
    h, w = depth.shape
    v, u = np.mgrid[int(camera.cy + 0.1 * h) : h, int(0.2 * w) : int(0.8 * w)]
    d = depth[v, u]
    near = (d > 0.5) & (d < ROAD_MAX_DEPTH_M)
    uv = np.stack([u[near] + 0.5, v[near] + 0.5], 1)
    return camera.backproject(uv, d[near])


def flow_planes(
    tracks: list[tuple[np.ndarray, np.ndarray]],
    chain_t: np.ndarray,
    track: GpsTrack,
    camera: PinholeCamera,
    foe_px: np.ndarray,
) -> tuple[list[GroundPlane | None], np.ndarray]:
    """The road plane of each chain pair driven straight (``calibration.road_flow``), the
    camera having moved the GPS distance towards the focus of expansion, and the pairs' times."""
    turn = track.turned(chain_t[:-1], chain_t[1:])
    driven = track.travelled(chain_t[:-1], chain_t[1:])
    ahead = camera.backproject(foe_px[None], np.ones(1))[0]
    ahead /= np.linalg.norm(ahead)
    planes, times = [], []
    for i, (a, b) in enumerate(tracks):
        if abs(turn[i]) < STRAIGHT_RZ and driven[i] > MIN_BASELINE_M:
            road = road_tracks(a, foe_px, camera.width, camera.height)
            planes.append(road_plane(a[road], b[road], camera, driven[i] * ahead, seed=i))
            times.append(chain_t[i])
    return planes, np.array(times)


def calibrate_frames(
    frames: np.ndarray,
    fps: float,
    estimator: CameraEstimator,
    rz_min: float = 0.03,
    track: GpsTrack | None = None,
    progress: Callable[[int, int], None] | None = None,
    prior: Sequence[FocalObservations] = (),
) -> tuple[SegmentCalibration, CalibrationDiagnostics]:
    """``frames (N, H, W, 3) uint8``; ``track``, the segment's GPS, if any. Its distances
    correct the depth scale used for the camera height, and its turns (from the course, where
    the file has one) are each pair's r_z and, against the image's own turn, its focal length:
    the networks' own yaw, on a camera whose focal length they have not learnt, is off by as
    much as the focal length (measured: half the true turn for a 1.08 W focal length), since
    only their product moves the image. Without courses the pose net's yaw and the intrinsics
    head's focal length are all there is. ``progress(done, total)`` follows the pairs.

    ``prior``: focal pairs of earlier segments of the same camera (at this width, with their
    GPS turns): pooled with this segment's, so that a device's focal length, and its
    interval, improve as it drives; the mount is this segment's own."""
    n, h, w = frames.shape[:3]
    k = pair_offset(fps)
    if n <= k:
        raise ValueError(f"a segment needs more than {k} frames at {fps} fps to be calibrated")
    targets = np.arange(0, n - k)
    t0, t1 = targets / fps, (targets + k) / fps
    gps_turn = track.turned(t0, t1) if track is not None else np.full(len(targets), np.nan)
    motions = []
    for start in range(0, len(targets), BATCH):
        idx = targets[start : start + BATCH]
        motions += estimator.motions([frames[i] for i in idx], [frames[i + k] for i in idx])
        if progress is not None:
            progress(len(motions), len(targets))
    net_rz = np.array([m.yaw for m in motions])
    rz = np.where(np.isfinite(gps_turn), gps_turn, net_rz)
    f_head = np.array([m.K[0, 0] for m in motions])
    pp = np.array([[m.K[0, 2], m.K[1, 2]] for m in motions])
    head_pp = (float(np.median(pp[:, 0])), float(np.median(pp[:, 1])))
    # The principal point is taken at the image centre: the intrinsics head's is further
    # from the truth than the centre is (benchmarks/calibration.py), and the pitch and the
    # road plane inherit its error (a 9 px error in c_y is 1.2 degrees of pitch at f = 430).
    principal_point = (w / 2, h / 2)
    foe, tracks, chain = None, [], np.arange(0, n, k)
    # Without courses: the head's focal length on every 0.1 s pair, the pose net's yaw.
    obs = FocalObservations(f_head, rz, w, span_s=k / fps, start_s=t0)
    if np.isfinite(gps_turn).any():
        # Pairs end to end, so that their turns add up to a heading; the focal pairs span
        # 1 to 15 links of it (0.1-1.5 s), each with its own GPS turn.
        tracks = [track_features(frames[a], frames[b]) for a, b in itertools.pairwise(chain)]
        first, last = baseline_pairs(len(chain) - 1)
        p0, p1 = chain[first] / fps, chain[last] / fps
        turns = focal_from_turns(tracks, chain / fps, p0, p1, track, w, h, principal_point)
        obs = FocalObservations(turns.f_hat, turns.gps_turn, w, span_s=p1 - p0, start_s=p0)
        foe = turns.foe_px
    translations = np.array([m.T_source_from_target[:3, 3] for m in motions])
    travel = np.array(
        [-m.T_source_from_target[:3, :3].T @ m.T_source_from_target[:3, 3] for m in motions]
    )
    scale = None
    if track is not None:
        gps = track.travelled(t0, t1)
        pred = np.linalg.norm(translations, axis=1)
        ok = np.isfinite(gps) & (pred > 1e-3) & (gps > 0.2)
        scale = float(np.median(gps[ok] / pred[ok])) if ok.any() else None
    own = obs
    earlier = [p for p in prior if p.width == w]
    if earlier and np.isfinite(gps_turn).any():
        obs = pool([*earlier, own])  # this segment's pairs last
    # Back-project the road with the fitted focal length (the per-pair median if none).
    fit = fit_focal(obs, rz_min=rz_min)
    measured = obs.f_hat[np.isfinite(obs.f_hat)]
    f_road = fit.focal or float(np.median(measured if len(measured) else f_head))
    camera = PinholeCamera(f_road, f_road, *principal_point, w, h)
    # The road plane from the road's flow where the GPS gives the distance driven, else (or
    # if too few straight pairs show it) from the depth network's metres.
    planes, plane_t = [], np.zeros(0)
    if foe is not None:
        planes, plane_t = flow_planes(tracks, chain / fps, track, camera, foe)
    from_flow = sum(p is not None for p in planes) >= MIN_FLOW_PLANES
    if not from_flow:
        planes, depth_frames = [], np.linspace(0, n - 1, min(DEPTH_FRAMES, n)).astype(int)
        for i in depth_frames:
            depth = estimator.depth(frames[i]) * (scale or 1.0)
            planes.append(fit_ground_plane(road_points(depth, camera), seed=int(i)))
        plane_t = depth_frames / fps
    # The direction of travel for the yaw offset: the focus of expansion of straight pairs'
    # features where there is one, else the pose net's straight translations.
    if foe is not None:
        straight = camera.backproject(np.asarray(foe)[None], np.ones(1))
    else:
        straight = travel[np.abs(rz) < STRAIGHT_RZ]
    # The pitch from the road's vanishing point, at roll 0. A roll mixes the point's sideways
    # offset into the pitch (0.15 deg at 3 deg of roll and of yaw), but the road plane's roll
    # is itself about 0.9 deg off (median): at it, the held-out sweep's pitch error went from
    # 0.384 to 0.404 deg (segments given a focal length), so it is not used.
    looked = np.linspace(0, n - 1, min(VANISHING_FRAMES, n)).astype(int)
    vanishing = segment_angles((frames[i] for i in looked), camera.K, looked / fps)
    centre = np.array([principal_point])
    cal = calibrate_segment(
        obs, h, centre, planes, straight, rz_min, fit, plane_t, vanishing=vanishing
    )
    if obs is not own:
        cal = dataclasses.replace(cal, pooled_segments=len(earlier) + 1)
    mine = fit.used[len(obs.rz) - len(own.rz) :]
    diag = CalibrationDiagnostics(
        own.rz, own.f_hat, mine, own.spans, own.starts, rz, net_rz, f_head, scale, head_pp,
        from_flow,
    )  # fmt: skip
    return cal, diag
