"""The lane stage of a segment: frames decoded at the configured rate, lanes detected with
the segment's fitted camera, the motions between frames (the pose network's, with the GPS's
course and speed) chained into a trajectory that is laid over the GPS positions, and each
frame's lanes written as observations in WGS84. A rerun replaces the segment's observations,
so a worker killed half way leaves no duplicates."""

from __future__ import annotations

import dataclasses
import json
import logging
import uuid
from datetime import timedelta

import numpy as np

from fusion.lane_tracking import track_lanes
from fusion.types import FrameLane
from geometry.camera_file import CameraFileError, camera_from_json
from geometry.ego_trajectory import (
    WorldTrajectory,
    chain_motions,
    geodetic_lane,
    gps_steps,
    place_on_gps,
)
from geometry.gps_files import read_track
from geometry.gps_track import GpsTrack
from geometry.transforms import se3, se3_inverse, so3_exp, transform_points
from mapping_service.core.database import unit_of_work
from mapping_service.core.queue import FUSE_TASK
from mapping_service.core.settings import PIPELINE_VERSION
from mapping_service.core.tables import LaneObservation
from mapping_service.segments import blob_refs
from mapping_service.segments import repository as repo
from mapping_service.segments.status import FINAL, Status
from mapping_service.workers.context import WorkerContext
from mapping_service.workers.frame_previews import draw_lanes, pick_frames, store_frame
from mapping_service.workers.stages import SegmentFailedError, start_stage
from model.inference import undistort_image

BATCH = 16

log = logging.getLogger(__name__)


def chain_frame_motions(ctx: WorkerContext, frames: np.ndarray, t: np.ndarray, track: GpsTrack):
    """``T_next_from_cam`` between consecutive frames of the chain (at times ``t``): the pose
    network's rotation and direction of travel, with the turn (about the camera's vertical)
    and the distance from the GPS (``gps_steps``: its course and speed, else its averaged
    positions) wherever the track covers them.

    The network's own yaw and distance drift too much to chain over a segment: on the 60 s
    drive of benchmarks/segment_pipeline.py its trajectory, laid over the GPS, was off the true
    one by 38 m (median; 22 m with its yaw rescaled by the focal lengths), and by 2.4 m (max
    5.3 m) with the GPS's course and speed, 2.6 m (max 7.9 m) with its positions alone,
    against 2.1 m for the true motions (the receiver's bias)."""
    motions = []
    for s in range(0, len(frames) - 1, BATCH):
        a, b = frames[s : s + BATCH], frames[s + 1 : s + BATCH + 1]
        motions += ctx.estimator().motions(list(a[: len(b)]), list(b))
    turn, dist = gps_steps(track, t)
    out = []
    for m, left, d in zip(motions, turn, dist):
        axis_angle = m.axis_angle.copy()
        if np.isfinite(left):
            axis_angle[1] = left  # the camera's y axis points down: a left turn is positive
        step = m.T_source_from_target[:3, 3]
        norm = float(np.linalg.norm(step))
        if np.isfinite(d) and norm > 1e-6:
            step = step * (d / norm)
        out.append(se3(so3_exp(axis_angle), step))
    return np.stack(out)


def run_lanes(ctx: WorkerContext, segment_id: str) -> str:
    with unit_of_work(ctx.sessions) as s:
        seg = repo.get(s, segment_id)
        if seg is None:
            return "missing"
        if seg.status in FINAL:
            return seg.status
        cal = repo.calibration(s, segment_id)
        if cal is None:
            raise SegmentFailedError("the segment has no calibration")
        start_stage(s, seg, Status.DETECTING, seg.frames, ctx.settings.max_attempts)
        result, video_key, gps_key = dict(cal.result), seg.video_key, seg.gps_key
        seg_fps, n_frames, size = seg.fps, seg.frames, (seg.width, seg.height)
        owner = (seg.contributor_id, seg.device_id, seg.recorded_at)
    try:
        camera = camera_from_json(result, "the segment's calibration")
    except CameraFileError as err:
        raise SegmentFailedError(str(err)) from None

    work = ctx.decode(ctx.store.local_path(video_key), seg_fps, *size)
    frames, fps, k, K = work.frames, seg_fps, work.every, work.K(camera.K)
    track = read_track(ctx.store.local_path(gps_key), owner[2])
    chain = np.arange(len(frames)) * k  # each kept frame's index in the video
    if len(chain) < 3:
        raise SegmentFailedError(
            f"the video is too short to follow: {len(chain)} frames 0.1 s apart"
        )
    step = max(1, round(fps / ctx.settings.lane_fps / k))  # chain frames per detected frame
    T_ego_from_cam = se3_inverse(camera.T_cam_from_ego)
    motions = chain_frame_motions(ctx, frames, chain / fps, track)
    T_odom_from_ego = chain_motions(motions, T_ego_from_cam)
    try:
        world = place_on_gps(chain / fps, T_odom_from_ego, track)
    except ValueError as err:
        raise SegmentFailedError(
            f"the trajectory cannot be placed on the GPS track: {err}"
        ) from None
    detected, found = range(0, len(chain), step), []
    for c in detected:
        frame = undistort_image(frames[c], K, camera.distortion)  # a known lens's distortion
        lanes = ctx.detector().detect(frame, K, camera.T_cam_from_ego)
        found.append([ln for ln in lanes if len(ln.points) >= 2])
        ctx.progress(segment_id, chain[c] + 1, n_frames)
    if ctx.settings.lane_tracking:
        found = tracked(found, detected, world)
    rows = [
        observation(segment_id, owner, int(chain[c]), j, fps, lane, world, c)
        for c, lanes in zip(detected, found)
        for j, lane in enumerate(lanes)
    ]
    # This run's own holder: a retried or redelivered run of the segment holds its own frames.
    drawn, holder = [], f"frames:{segment_id}:{uuid.uuid4().hex[:12]}"

    def hold(key: str) -> None:
        blob_refs.hold(ctx.sessions, holder, key)

    try:
        for i in pick_frames([len(f) for f in found]):
            c = detected[i]
            img = draw_lanes(frames[c], found[i], K, camera.T_cam_from_ego)
            t_s, n = chain[c] / fps, len(found[i])
            drawn.append(store_frame(ctx.store, segment_id, int(chain[c]), t_s, img, n, hold))
    except BaseException:  # the frames drawn so far go, unless another run has the same bytes
        blob_refs.discard_all(
            ctx.sessions, ctx.store, blob_refs.held_by(ctx.sessions, holder), holder
        )
        raise
    with unit_of_work(ctx.sessions) as s:
        seg = repo.get(s, segment_id, lock=True)
        ended = "missing" if seg is None else seg.status if seg.status in FINAL else None
        if ended is not None:  # deleted while it was being detected
            stale = [f.blob_key for f in drawn]
        else:
            repo.replace_observations(s, segment_id, PIPELINE_VERSION, rows, driven_path(world))
            stale = repo.replace_frames(s, segment_id, drawn)
            repo.set_status(s, segment_id, Status.DETECTING, n_frames, n_frames)
        blob_refs.release(s, holder)
    blob_refs.discard_all(ctx.sessions, ctx.store, stale)  # the frames nothing holds any more
    if ended is not None:
        return ended
    log.info("%d lane observations in %d detected frames", len(rows), len(detected))
    ctx.dispatcher.send(FUSE_TASK, segment_id)
    return Status.DETECTING


def tracked(found: list[list], detected: range, world: WorldTrajectory) -> list[list]:
    """Each frame's lanes followed through the segment and smoothed along the road
    (``fusion.lane_tracking``), back in that frame's ego frame; flickers dropped."""
    T = world.T_enu_from_ego
    enu = [
        (f, j, FrameLane(transform_points(T[c], ln.points), ln.category, ln.score, c))
        for f, (c, lanes) in enumerate(zip(detected, found))
        for j, ln in enumerate(lanes)
    ]
    out: list[list] = [[] for _ in found]
    for t in track_lanes([e[2] for e in enu], T[:, :3, 3]):
        f, j, lane = enu[t.source]
        ego = transform_points(se3_inverse(T[lane.frame_index]), t.lane.points)
        out[f].append(dataclasses.replace(found[f][j], points=ego))
    return out


def driven_path(world) -> str:
    """Where the vehicle drove (the ego origin of every kept frame), as GeoJSON coordinates."""
    lat_lon_h = world.enu.geodetic_from_enu(world.T_enu_from_ego[:, :3, 3])
    coords = [[round(lon, 7), round(lat, 7), round(h, 2)] for lat, lon, h in lat_lon_h.tolist()]
    return json.dumps(coords, separators=(",", ":"))


def observation(segment_id, owner, frame, index, fps, lane, world, pose) -> LaneObservation:
    contributor_id, device_id, recorded_at = owner
    lon_lat_h = geodetic_lane(world, pose, lane.points)
    coords = [[round(x, 7), round(y, 7), round(h, 3)] for x, y, h in lon_lat_h.tolist()]
    return LaneObservation(
        segment_id=segment_id,
        pipeline_version=PIPELINE_VERSION,
        frame_index=frame,
        lane_index=index,
        contributor_id=contributor_id,
        device_id=device_id,
        observed_at=None if recorded_at is None else recorded_at + timedelta(seconds=frame / fps),
        t_s=frame / fps,
        category=int(lane.category),
        confidence=float(lane.score),
        coordinates=json.dumps(coords, separators=(",", ":")),
        min_lon=float(lon_lat_h[:, 0].min()),
        min_lat=float(lon_lat_h[:, 1].min()),
        max_lon=float(lon_lat_h[:, 0].max()),
        max_lat=float(lon_lat_h[:, 1].max()),
    )
