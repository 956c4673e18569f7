"""The lane network shipped in the repository loads through ``model.inference`` (no path
given) and finds the lanes of a short town drive it never saw (the ``corner`` segment, seed
960; the lane network trained on seeds 100-105 and 110-113), scored with the OpenLane metric
against the simulator's ground truth with the true camera."""

import json

from geometry.camera_file import camera_from_json
from model.inference import DEFAULT_LANES_CHECKPOINT, NetworkLaneDetector, read_frames
from model.openlane_files import read_ground_truth
from model.openlane_metric import Lane, aggregate, score_frame

#: Measured on this segment when the checkpoint was shipped: F1 0.228, z error near 0.129 m
#: (x error near 1.50 m: this small network is far from the issue's targets; see README).
#: A network that finds nothing, or lanes at the wrong height, fails these bounds.
MIN_F1 = 0.15
MAX_Z_NEAR_M = 0.20


def test_the_shipped_lane_checkpoint_is_small_and_loads_by_default():
    assert DEFAULT_LANES_CHECKPOINT.stat().st_size <= 30 * 2**20
    assert NetworkLaneDetector().net.config.name == "tiny"


def test_the_shipped_lane_checkpoint_finds_the_lanes_of_an_unseen_drive(corner):
    camera = camera_from_json(json.loads((corner / "calibration.json").read_text()))
    frames, _ = read_frames(corner / "video.mp4")
    detector = NetworkLaneDetector()
    scores = []
    for i in range(0, len(frames), 6):
        _, truth = read_ground_truth(corner / "lanes" / f"{i:06d}.json")
        found = detector.detect(frames[i], camera.K, camera.T_cam_from_ego)
        scores.append(score_frame(truth, [Lane(d.points, d.category) for d in found]))
    s = aggregate(scores)
    assert s.f1 >= MIN_F1, s
    assert s.z_error_near <= MAX_Z_NEAR_M, s
