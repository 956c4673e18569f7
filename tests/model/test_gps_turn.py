"""The GPS turn the pose net is trained towards is the camera's true yaw between frames, in the
sign convention of ``T_source_from_target`` (positive turning left with the source later),
and the loss ignores pairs without a course."""

from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from geometry.gps_files import parse_csv
from model.losses import gps_turn
from sim.gps import write_csv
from sim.recorder import SimulationRequest, plan_segments, segment_gps
from sim.world import generate_world


def test_the_gps_course_turn_matches_the_cameras_yaw_between_frames(tmp_path):
    world = generate_world(11, "urban")
    req = SimulationRequest(out=Path("unused"), preset="urban", seed=11, segments=6, frames=200)
    true, gps = [], []
    for plan in plan_segments(world, req):
        # Through the file, as uploads arrive.
        write_csv(segment_gps(world, plan), tmp_path / "gps.csv")
        parsed = parse_csv((tmp_path / "gps.csv").read_text())
        cams = [
            plan.trajectory.T_enu_from_ego(float(t)) @ plan.vehicle.T_ego_from_cam
            for t in plan.times
        ]
        for i in range(len(cams) - 1):
            T_source_from_target = np.linalg.inv(cams[i + 1]) @ cams[i]
            true.append(Rotation.from_matrix(T_source_from_target[:3, :3]).as_rotvec()[1])
        gps.append(parsed.turned(plan.times[:-1], plan.times[1:]))
    true, gps = np.array(true), np.concatenate(gps)
    known = np.isfinite(gps)
    assert known.mean() > 0.8
    true, gps = true[known], gps[known]
    assert np.abs(true).max() > 0.03  # town corners: turns the focal fit can use
    assert np.corrcoef(true, gps)[0, 1] > 0.9
    assert 0.9 < np.polyfit(gps, true, 1)[0] < 1.1
    assert np.median(np.abs(true - gps)) < 0.003  # rad per 0.1 s, from courses good to 1 deg


def test_the_turn_loss_is_zero_at_the_gps_turn_and_skips_unknown_pairs():
    yaw = torch.tensor([0.02, -0.01, 0.3], requires_grad=True)
    turn = torch.tensor([0.02, -0.01, float("nan")])
    assert gps_turn(yaw, turn).item() == 0.0
    assert gps_turn(yaw, turn + 0.01).item() == torch.tensor(1.0).item()
    none = gps_turn(yaw, torch.full((3,), float("nan")))
    none.backward()
    assert none.item() == 0.0 and torch.isfinite(yaw.grad).all()
