"""The photometric focal search finds a turning pair's true focal length when given the true
depth and motion, and an informative answer needs a turn: on a straight pair the error hardly
changes with f."""

import json

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from model.focal_search import _errors, photometric_focal
from model.inference import read_frames


def _pairs(folder, turning: bool, count: int = 4):
    frames, _ = read_frames(folder / "video.mp4")
    poses = [
        np.array(p["T_enu_from_cam"])
        for p in json.loads((folder / "poses.json").read_text())["frames"]
    ]
    K = np.array(json.loads((folder / "calibration.json").read_text())["intrinsic"])
    chosen = []
    for t in range(len(frames) - 1):
        T = np.linalg.inv(poses[t + 1]) @ poses[t]
        yaw = abs(Rotation.from_matrix(T[:3, :3]).as_rotvec()[1])
        if (yaw > 0.03) == turning:
            chosen.append((t, T))
    chosen = chosen[:: max(1, len(chosen) // count)][:count]
    assert len(chosen) == count

    def image(i):
        return torch.tensor(frames[i] / 255.0, dtype=torch.float32).permute(2, 0, 1)

    depth = [
        np.load(folder / "depth" / f"{t:06d}.npz")["depth"].astype(np.float32) for t, _ in chosen
    ]
    depth = torch.tensor(np.where(np.stack(depth) > 0, np.stack(depth), 80.0))[:, None]
    return (
        torch.stack([image(t) for t, _ in chosen]),
        torch.stack([image(t + 1) for t, _ in chosen]),
        depth.clamp(0.1, 80.0),
        torch.tensor(K, dtype=torch.float32).expand(count, 3, 3),
        torch.tensor(np.stack([T for _, T in chosen]), dtype=torch.float32),
        K[0, 0],
    )


def test_true_depth_and_motion_give_the_true_focal_length_on_a_turn(corner):
    target, source, depth, K, T, f_true = _pairs(corner, turning=True)
    found = photometric_focal(target, source, depth, K, T).numpy()
    assert np.all(np.abs(found - f_true) / f_true < 0.05), (found, f_true)


def test_a_straight_pair_barely_tells_focal_lengths_apart(corner):
    errors = {}
    for turning in (True, False):
        target, source, depth, K, T, f_true = _pairs(corner, turning, count=2)
        focals = torch.tensor([[0.8 * f_true, f_true]]).expand(2, 2)
        e = _errors(target, source, depth, K, T, 1.0, focals)
        errors[turning] = (e[:, 0] / e[:, 1]).mean().item()  # 20 % off against the truth
    assert errors[True] > 1.1 and errors[True] > errors[False]
