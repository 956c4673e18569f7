"""The calibration stage of a segment: its video and GPS through ``calibrate_frames``, the
result stored, the lane stage enqueued. A segment whose device has a known camera
(``segments.device_cameras``) is given that camera, scaled to its video, and nothing is
fitted; otherwise its focal pairs are pooled with those of the device's newest other
segments, so that the device's camera improves as it drives. Idempotent: a segment already
past this stage for the current pipeline version only has its next stage enqueued again."""

from __future__ import annotations

from calibration.diagnostics import stored_observations
from geometry.gps_files import read_track
from mapping_service.core.database import unit_of_work
from mapping_service.core.queue import LANES_TASK
from mapping_service.core.settings import PIPELINE_VERSION
from mapping_service.segments import device_cameras
from mapping_service.segments import repository as repo
from mapping_service.segments.status import FINAL, Status
from mapping_service.workers.camera_calibration import calibrate_frames
from mapping_service.workers.context import WorkerContext
from mapping_service.workers.stages import SegmentFailedError, start_stage

#: A segment's focal length pools the pairs of this many segments of its device at most (its
#: own and the newest others'): the exact fit's cost grows as the square of the pairs.
POOLED_SEGMENTS = 5


def run_calibration(ctx: WorkerContext, segment_id: str) -> str:
    """Calibrates the segment; returns the status it ends in."""
    with unit_of_work(ctx.sessions) as s:
        seg = repo.get(s, segment_id)
        if seg is None:
            return "missing"
        cal = repo.calibration(s, segment_id)
        done = cal is not None and cal.pipeline_version == PIPELINE_VERSION
        if seg.status in FINAL or (done and seg.status != Status.CALIBRATING):
            status = seg.status
        else:
            status = None
            start_stage(s, seg, Status.CALIBRATING, seg.frames, ctx.settings.max_attempts)
        video_key, gps_key, recorded_at = seg.video_key, seg.gps_key, seg.recorded_at
        fps, width, height, n_frames = seg.fps, seg.width, seg.height, seg.frames
        contributor_id, device_id = seg.contributor_id, seg.device_id
        known = device_cameras.get_camera(s, contributor_id, device_id) if device_id else None
        known = None if known is None else dict(known.camera)
        fits = status is None and known is None and device_id  # else nothing is pooled
        earlier = (
            repo.device_pairs(s, contributor_id, device_id, segment_id, POOLED_SEGMENTS - 1)
            if fits
            else []
        )
    if status is not None:
        if status in (Status.CALIBRATED, Status.DETECTING):
            ctx.dispatcher.send(LANES_TASK, segment_id)
        return status
    if known is not None:
        return _use_known_camera(ctx, segment_id, known, width, height, n_frames)

    # Bounded memory: the fit runs on the working frames and is scaled back to the video.
    work = ctx.decode(ctx.store.local_path(video_key), fps, width, height)
    track = read_track(ctx.store.local_path(gps_key), recorded_at)
    result, diag = calibrate_frames(
        work.frames,
        work.fps,
        ctx.estimator(),
        rz_min=ctx.settings.r_z_min,
        track=track,
        # pairs done, shown as frames of the video (the stage's total)
        progress=lambda d, _: ctx.progress(segment_id, min(d * work.every, n_frames), n_frames),
        prior=[o for o in map(stored_observations, earlier) if o is not None],
    )
    source = "pooled" if result.pooled_segments > 1 else "segment"
    data = {**result.at_size(width, height).to_json(), "camera_source": source}
    with unit_of_work(ctx.sessions) as s:
        seg = repo.get(s, segment_id, lock=True)
        if seg is None or seg.status in FINAL:  # deleted while it was being calibrated
            return "missing" if seg is None else seg.status
        if data["fx"] is None and device_id:
            # Too little turning to fit a focal length: the same camera's newest fit stands in.
            other = repo.device_calibration(s, contributor_id, device_id)
            if other is not None:
                data = {**other.result, "camera_source": "device", "frames_total": n_frames}
        data["pairs"] = diag.pairs_json(result.width)  # this segment's own, for its picture
        repo.save_calibration(s, segment_id, PIPELINE_VERSION, data)
        status = Status.CALIBRATED if data["fx"] is not None else Status.INSUFFICIENT_ROTATION
        error = None
        if status == Status.INSUFFICIENT_ROTATION:
            error = (
                f"no pair of frames turned by r_z_min = {ctx.settings.r_z_min} rad or more "
                f"(the largest turn was {data['max_abs_rz']:.4f} rad): drive a curve"
            )
        repo.set_status(s, segment_id, status, n_frames, n_frames, error)
    if status == Status.CALIBRATED:
        ctx.dispatcher.send(LANES_TASK, segment_id)
    return status


def _use_known_camera(
    ctx: WorkerContext, segment_id: str, camera: dict, width: int, height: int, n_frames: int
) -> str:
    """The device's known camera, at the video's size, is the segment's calibration: no
    focal fit, no mount fit (the video is not even decoded)."""
    try:
        data = device_cameras.calibration_of(camera, width, height, ctx.settings.r_z_min)
    except device_cameras.DeviceCameraError as err:
        raise SegmentFailedError(str(err)) from None
    with unit_of_work(ctx.sessions) as s:
        seg = repo.get(s, segment_id, lock=True)
        if seg is None or seg.status in FINAL:  # deleted meanwhile
            return "missing" if seg is None else seg.status
        repo.save_calibration(s, segment_id, PIPELINE_VERSION, data)
        repo.set_status(s, segment_id, Status.CALIBRATED, n_frames, n_frames)
    ctx.dispatcher.send(LANES_TASK, segment_id)
    return Status.CALIBRATED
