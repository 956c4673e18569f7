"""The lane networks shipped in the repository load through ``model.inference`` (the default
with no path given, ``lanes_tiny384.pt`` by its path) and find the lanes of a short town drive
they never saw (the ``corner`` segment, seed 960), scored with the OpenLane metric against the
simulator's ground truth with the true camera."""

import json

import numpy as np
import pytest

from geometry.camera_file import camera_from_json
from model.inference import DEFAULT_LANES_CHECKPOINT, NetworkLaneDetector, read_frames
from model.openlane_files import read_ground_truth
from model.openlane_metric import Lane, aggregate, score_frame

#: Measured on this segment when the checkpoint was shipped: F1 0.193, x error near 1.24 m,
#: z error near 0.18 m (its benchmark, on 24 held-out segments, is better: see README). The
#: bar is a baseline computed here, which a network that learned nothing does not pass: four
#: straight lines at the nominal lane width (3.5 m) on flat ground, in every frame (F1 0.087,
#: x error near 2.56 m on this segment). A network must find twice its F1, place what it
#: finds closer, and put lanes at the right height.
BASELINE_LANE_WIDTH_M = 3.5
MIN_F1_OVER_BASELINE = 2.0
MAX_Z_NEAR_M = 0.20
#: The other shipped lane network, not the default: tiny at 384x256 (model/checkpoints/README.md).
TINY384 = DEFAULT_LANES_CHECKPOINT.with_name("lanes_tiny384.pt")


def nominal_lanes() -> list[Lane]:
    y = np.linspace(3.0, 60.0, 20)
    xs = BASELINE_LANE_WIDTH_M * np.array([-1.5, -0.5, 0.5, 1.5])
    return [Lane(np.stack([np.full_like(y, x), y, np.zeros_like(y)], 1), 1) for x in xs]


def test_the_shipped_lane_checkpoint_is_small_and_loads_by_default():
    assert DEFAULT_LANES_CHECKPOINT.stat().st_size <= 30 * 2**20
    assert NetworkLaneDetector().net.config.name == "tiny"


def test_the_384_checkpoint_is_small_and_loads_at_its_size():
    assert TINY384.stat().st_size <= 30 * 2**20
    net = NetworkLaneDetector(TINY384).net
    assert net.config.name == "tiny384" and net.config.size == (384, 256)


@pytest.mark.parametrize("checkpoint", [None, TINY384], ids=["default", "tiny384"])
def test_the_shipped_lane_checkpoint_finds_the_lanes_of_an_unseen_drive(corner, checkpoint):
    camera = camera_from_json(json.loads((corner / "calibration.json").read_text()))
    frames, _ = read_frames(corner / "video.mp4")
    detector = NetworkLaneDetector(checkpoint)
    scores, baseline = [], []
    for i in range(0, len(frames), 6):
        _, truth = read_ground_truth(corner / "lanes" / f"{i:06d}.json")
        found = detector.detect(frames[i], camera.K, camera.T_cam_from_ego)
        scores.append(score_frame(truth, [Lane(d.points, d.category) for d in found]))
        baseline.append(score_frame(truth, nominal_lanes()))
    s, b = aggregate(scores), aggregate(baseline)
    assert b.f1 > 0  # the baseline matches some lanes, so its x error means something
    assert s.f1 >= MIN_F1_OVER_BASELINE * b.f1, (s, b)
    assert s.x_error_near < b.x_error_near, (s, b)
    assert s.z_error_near <= MAX_Z_NEAR_M, s
