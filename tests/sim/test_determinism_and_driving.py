"""The same seed gives the same bytes; drivers turn, change speed and meet hills."""

import itertools
from pathlib import Path

import numpy as np

from geometry.transforms import relative_transform, rotation_angle, se3_inverse, transform_points
from sim.recorder import SimulationRequest, plan_segments, simulate
from sim.world import generate_world


def _files(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def test_same_seed_same_bytes_and_other_seed_differs(tmp_path):
    def run(out, seed):
        simulate(
            SimulationRequest(
                out=out,
                preset="urban",
                seed=seed,
                frames=6,
                width=160,
                height=96,
                workers=2,
                depth=True,
            )
        )
        return _files(out)

    a, b, c = run(tmp_path / "a", 5), run(tmp_path / "b", 5), run(tmp_path / "c", 6)
    assert a.keys() == b.keys() and len(a) > 10
    assert all(a[k] == b[k] for k in a), [k for k in a if a[k] != b[k]]
    video = next(k for k in a if k.endswith("video.mp4"))
    assert c[video.replace("-s5-", "-s6-")] != a[video]


def test_yaw_per_frame_spans_the_calibration_threshold_and_speeds_vary():
    world = generate_world(2, "rural")
    req = SimulationRequest(
        out=Path("unused"), preset="rural", seed=2, segments=12, frames=300, fps=10.0
    )
    yaws, speeds = [], []
    for plan in plan_segments(world, req):
        poses = [plan.trajectory.T_enu_from_ego(t) for t in plan.times]
        yaws += [
            rotation_angle(relative_transform(a, b)[:3, :3]) for a, b in itertools.pairwise(poses)
        ]
        pos = np.array([p[:3, 3] for p in poses])
        speeds.append(np.linalg.norm(np.diff(pos, axis=0), axis=1) * req.fps)
    yaws, speeds = np.array(yaws), np.concatenate(speeds)
    assert (yaws < 0.03).mean() > 0.3
    assert (yaws >= 0.03).sum() > 20  # tight bends: enough turning for the focal-length fit
    assert speeds.min() >= 4.9 and speeds.max() <= 30.0
    assert speeds.max() - speeds.min() > 5.0


def test_hills_break_the_flat_ground_assumption():
    world = generate_world(1, "hills")
    req = SimulationRequest(out=Path("unused"), preset="hills", seed=1, segments=6, frames=200)
    worst = 0.0
    c = world.centreline
    for plan in plan_segments(world, req):
        d = plan.trajectory.direction
        for t in plan.times[::20]:
            s0 = plan.trajectory.station_at(t)
            ahead = c.point(s0 + d * np.array([40.0, 60.0]), np.zeros(2))
            ego = transform_points(se3_inverse(plan.trajectory.T_enu_from_ego(t)), ahead)
            worst = max(worst, float(np.abs(ego[:, 2]).max()))
    assert worst > 1.0  # metres above or below the plane the car stands on
    assert np.abs(c.grade).max() <= 0.08 + 1e-9
