"""Records segments in a world: plans each traversal, renders it (in parallel processes),
and writes exactly what a vehicle uploads plus the ground truth beside it."""

from __future__ import annotations

import multiprocessing as mp
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from sim.camera_effects import CameraEffects, draw_camera_effects
from sim.gps import GpsTrack, record_gps, write_csv, write_gpx
from sim.ground_mesh import VIEW_RANGE
from sim.lane_truth import frame_lanes, openlane_json
from sim.lens import Lens
from sim.renderer import Lighting, Renderer, random_lighting
from sim.trajectory import Trajectory, generate_trajectory
from sim.truth_files import calibration_json, map_geojson, poses_json, write_json
from sim.vehicle import Vehicle, generate_vehicle
from sim.video import VideoWriter
from sim.world import World, generate_world

START = datetime(2026, 6, 1, 8, 0, 0, tzinfo=UTC)


@dataclass(frozen=True)
class SimulationRequest:
    out: Path
    preset: str = "rural"
    seed: int = 0
    segments: int = 1
    vehicles: int = 1
    frames: int = 100
    fps: float = 10.0
    width: int = 480
    height: int = 320
    workers: int = 2
    supersample: int = 1
    depth: bool = False
    distortion: bool = False  # give the dashcams radial (barrel) lens distortion
    #: Domain randomisation: a varied world (``sim.variation``) and each segment's dashcam
    #: effects (``sim.camera_effects``).
    varied: bool = False
    #: Where the traversals drive: None draws a start anywhere on the road per segment; a
    #: station (m) makes every segment cover the same stretch, ``[start_station,
    #: start_station + stretch_m]``, in either direction (many cars on one street).
    start_station: float | None = None
    stretch_m: float = 300.0


@dataclass(frozen=True)
class SegmentPlan:
    segment_id: str
    vehicle: Vehicle
    trajectory: Trajectory
    lighting: Lighting
    times: np.ndarray
    noise_seed: int
    recorded_at: datetime
    effects: CameraEffects | None = None


def plan_segments(world: World, req: SimulationRequest) -> list[SegmentPlan]:
    vrng = np.random.default_rng(np.random.SeedSequence([req.seed, 0xCA4]))
    vehicles = [
        generate_vehicle(vrng, i, req.width, req.height, req.distortion)
        for i in range(req.vehicles)
    ]
    duration = req.frames / req.fps
    travel = duration * world.preset.speed_mps[1] * 1.1 + 10.0
    length = world.centreline.length
    if travel + VIEW_RANGE + 20.0 > length:
        raise ValueError(
            f"{req.frames} frames at {req.fps} fps need up to {travel:.0f} m of road plus the view "
            f"range, but the {req.preset} road is {length:.0f} m long: record fewer frames"
        )
    plans = []
    for k in range(req.segments):
        rng = np.random.default_rng(np.random.SeedSequence([req.seed, 0x5E6, k]))
        direction = int(rng.choice([-1, 1]))
        if req.start_station is None:
            start = rng.uniform(10.0, length - travel - VIEW_RANGE - 10.0)
            s_start = start if direction > 0 else length - start
        else:
            s_start = _stretch_start(req, rng, direction, length)
        traj = generate_trajectory(rng, world, duration + 1.0, direction, s_start)
        plans.append(
            SegmentPlan(
                segment_id=f"{req.preset}-s{req.seed}-{k:03d}",
                vehicle=vehicles[k % len(vehicles)],
                trajectory=traj,
                lighting=random_lighting(rng),
                times=np.arange(req.frames) / req.fps,
                noise_seed=int(rng.integers(1 << 31)),
                recorded_at=START + timedelta(hours=3 * k, seconds=int(rng.integers(3600))),
                effects=_effects(req, k),
            )
        )
    return plans


def _effects(req: SimulationRequest, k: int) -> CameraEffects | None:
    if not req.varied:
        return None
    return draw_camera_effects(np.random.default_rng(np.random.SeedSequence([req.seed, 0xEFF, k])))


def _stretch_start(req: SimulationRequest, rng, direction: int, length: float) -> float:
    """A start a little before the stretch, at its near end for the direction driven."""
    lo, hi = req.start_station, req.start_station + req.stretch_m
    if lo < VIEW_RANGE or hi > length - VIEW_RANGE:
        raise ValueError(
            f"the stretch {lo:.0f}-{hi:.0f} m does not fit on the {length:.0f} m road with "
            f"{VIEW_RANGE:.0f} m to see beyond either end"
        )
    return lo - rng.uniform(0.0, 10.0) if direction > 0 else hi + rng.uniform(0.0, 10.0)


_state: dict = {}


def _init_worker(world: World, supersample: int, plans: list[SegmentPlan]) -> None:
    # Forked workers inherit the world and plans from the parent instead of regenerating them.
    # The per-segment caches start empty: they are keyed by a segment's index in its world,
    # and one process records world after world when it renders alone (workers=1).
    _state.update(
        world=world, renderer=Renderer(world, supersample), plans=plans, calibrations={}, lenses={}
    )


def _lens(vehicle: Vehicle) -> Lens | None:
    """The vehicle's lens model, built once per process (its resampling maps take a while)."""
    if vehicle.distortion == (0.0, 0.0):
        return None
    cache = _state.setdefault("lenses", {})
    if vehicle.device_id not in cache:
        cache[vehicle.device_id] = Lens(vehicle.camera, *vehicle.distortion)
    return cache[vehicle.device_id]


def _render_job(job: tuple[int, int]):
    seg, k = job
    world, renderer, plan = _state["world"], _state["renderer"], _state["plans"][seg]
    time_s = float(plan.times[k])
    T_cam = plan.trajectory.T_enu_from_ego(time_s) @ plan.vehicle.T_ego_from_cam
    s_cam = plan.trajectory.station_at(time_s)
    d = plan.trajectory.direction
    lens = _lens(plan.vehicle)
    frame = renderer.render(
        plan.vehicle.camera, T_cam, time_s, s_cam, d, plan.lighting, plan.noise_seed + k, lens,
        plan.effects,
    )  # fmt: skip
    t_vehicle = float(np.interp(time_s, plan.trajectory.time, plan.trajectory.t))
    lanes = frame_lanes(world, plan.vehicle.camera, T_cam, s_cam, t_vehicle, d, frame.depth, lens)
    cal = _state.setdefault("calibrations", {}).get(seg)
    if cal is None:  # the same camera for every frame of the segment
        cal = _state["calibrations"][seg] = calibration_json(plan.vehicle, 0.0)
    truth = openlane_json(
        lanes, cal["intrinsic"], cal["extrinsic"], f"{plan.segment_id}/{k:06d}.jpg"
    )
    return k, frame.rgb, frame.depth, truth


def segment_gps(world: World, plan: SegmentPlan) -> GpsTrack:
    """What the segment's GPS receiver records over its frames (seeded by the plan)."""
    return record_gps(
        np.random.default_rng(plan.noise_seed),
        plan.vehicle.gps,
        plan.trajectory,
        float(plan.times[-1]) + 1e-3,
        plan.vehicle.height_m,
        world.enu,
    )


def simulate(req: SimulationRequest, progress=None) -> list[Path]:
    """Writes ``req.out/map.geojson`` and ``req.out/segments/<id>/...``; returns the segment
    folders. ``progress(n)`` is called with the number of frames just finished."""
    # Parallelism comes from the rendering processes; BLAS threads on top of them would
    # oversubscribe the cores (measured: 8 instead of 13 frames/s on two cores).
    with threadpool_limits(limits=1):
        return _simulate(req, progress)


def _simulate(req: SimulationRequest, progress) -> list[Path]:
    world = generate_world(req.seed, req.preset, req.varied)
    plans = plan_segments(world, req)
    req.out.mkdir(parents=True, exist_ok=True)
    write_json(req.out / "map.geojson", map_geojson(world))
    folders = []
    _init_worker(world, req.supersample, plans)
    pool = mp.get_context("fork").Pool(req.workers) if req.workers > 1 else None
    try:
        for i, plan in enumerate(plans):
            folders.append(_write_segment(world, req, plan, i, pool, progress))
    finally:
        if pool is not None:
            # Every result has been consumed (or an error is on its way up): stop the workers.
            pool.terminate()
            pool.join()
    return folders


def _write_segment(world, req, plan: SegmentPlan, index: int, pool, progress) -> Path:
    folder = req.out / "segments" / plan.segment_id
    (folder / "lanes").mkdir(parents=True, exist_ok=True)
    if req.depth:
        (folder / "depth").mkdir(exist_ok=True)
    jobs = [(index, k) for k in range(len(plan.times))]
    results = pool.imap(_render_job, jobs, chunksize=2) if pool else map(_render_job, jobs)
    with VideoWriter(folder / "video.mp4", req.width, req.height, req.fps) as video:
        for k, rgb, depth, truth in results:
            video.write(rgb)
            write_json(folder / "lanes" / f"{k:06d}.json", truth)
            if req.depth:
                np.savez_compressed(
                    folder / "depth" / f"{k:06d}.npz",
                    depth=np.where(np.isfinite(depth), depth, 0).astype(np.float16),
                )
            if progress:
                progress(1)
    track = segment_gps(world, plan)
    write_csv(track, folder / "gps.csv")
    write_gpx(track, folder / "gps.gpx", plan.recorded_at, plan.segment_id)
    write_json(
        folder / "gps_truth.json",
        {
            "t": track.time.tolist(),
            "true_enu": track.true_enu.tolist(),
            "outlier": track.outlier.tolist(),
            "receiver": vars(plan.vehicle.gps),
            "recorded_at": plan.recorded_at.isoformat(),
        },
    )
    write_json(folder / "calibration.json", calibration_json(plan.vehicle, req.fps))
    write_json(folder / "poses.json", poses_json(world, plan.trajectory, plan.vehicle, plan.times))
    return folder
