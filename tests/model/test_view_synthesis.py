"""Equation 1 with the simulator's true depth, pose and K rebuilds the next frame; with a
wrong focal length it does not. This is what lets the pose net learn K at all."""

import json

import numpy as np
import torch

from model.camera_ops import synthesize
from model.inference import read_frames
from model.losses import photometric_error


def _load(folder, k):
    depth = np.load(folder / "depth" / f"{k:06d}.npz")["depth"].astype(np.float64)
    return torch.tensor(depth)[None, None]


def test_true_camera_reconstructs_the_target_and_a_wrong_focal_length_does_not(simulated):
    folder = simulated.folders[0]
    frames, _ = read_frames(folder / "video.mp4")
    poses = json.loads((folder / "poses.json").read_text())["frames"]
    K = np.array(json.loads((folder / "calibration.json").read_text())["intrinsic"])
    t, s = 10, 11
    target = torch.tensor(frames[t] / 255.0).permute(2, 0, 1)[None]
    source = torch.tensor(frames[s] / 255.0).permute(2, 0, 1)[None]
    depth = _load(folder, t)
    T_s = np.array(poses[s]["T_enu_from_cam"])
    T_t = np.array(poses[t]["T_enu_from_cam"])
    T_source_from_target = torch.tensor(np.linalg.inv(T_s) @ T_t)[None]
    valid = (depth > 0) & (depth < 60)
    valid[..., :, :8] = False  # the border, where the source does not see the target
    valid[..., :, -8:] = False

    def error(K_used):
        rebuilt = synthesize(
            source, depth.clamp_min(0.1), torch.tensor(K_used)[None], T_source_from_target
        )
        return photometric_error(rebuilt, target)[valid].mean().item()

    identity = photometric_error(source, target)[valid].mean().item()
    true_k = error(K)
    assert true_k < 0.05
    assert true_k < 0.7 * identity  # warping explains the motion
    # The true focal length is where the error is lowest; far from it the error grows.
    for scale in (0.8, 0.9, 1.1, 1.3):
        wrong = K.copy()
        wrong[:2, :2] *= scale
        assert error(wrong) > true_k * (1.05 if abs(scale - 1) < 0.15 else 1.25), scale
