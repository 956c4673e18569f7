"""`lanemap detect`'s output on a simulated segment, with a fake lane detector behind
``model.inference``'s protocol (the one test double the project allows): the ground truth's
own lanes come back as detections, so the OpenLane files it writes must score F1 = 1 against
the ground truth, and the overlay video must decode."""

import json

import numpy as np
import pytest

from geometry.camera_file import CameraFileError, read_camera
from mapping_service.cli.detect import detect_file
from model.inference import DetectedLane, read_frames
from model.openlane_files import evaluate, read_ground_truth


class GroundTruthDetector:
    """Returns frame i's true lanes (ego frame), frame after frame."""

    def __init__(self, folder):
        self.folder, self.i = folder, 0

    def detect(self, image, K, T_cam_from_ego):
        _, lanes = read_ground_truth(self.folder / "lanes" / f"{self.i:06d}.json")
        self.i += 1
        return [
            DetectedLane(ln.points[np.argsort(ln.points[:, 1])], ln.category, 0.9) for ln in lanes
        ]


def test_detections_are_written_as_openlane_files_and_an_overlay(simulated, tmp_path):
    folder = simulated.folders[0]
    camera = read_camera(folder / "calibration.json")
    n = detect_file(folder / "video.mp4", camera, GroundTruthDetector(folder), tmp_path)
    frames, _ = read_frames(tmp_path / "video_lanes.mp4")
    assert n == len(frames) == 24
    names = [f"{i:06d}.jpg" for i in range(n)]
    (tmp_path / "list.txt").write_text("\n".join(names))
    scores = evaluate(tmp_path, folder / "lanes", tmp_path / "list.txt")
    assert scores.f1 == pytest.approx(1.0, abs=1e-5)
    first = json.loads((tmp_path / "000000.json").read_text())
    assert first["file_path"] == f"{folder.name}/000000.jpg"


def test_a_calibration_without_a_focal_length_is_refused(tmp_path):
    path = tmp_path / "cal.json"
    path.write_text(json.dumps({"verdict": "insufficient_rotation", "fx": None}))
    with pytest.raises(CameraFileError, match="no focal length"):
        read_camera(path)


class OpenLaneTruth:
    """Returns a real OpenLane frame's true lanes (ego frame)."""

    def __init__(self, annotation):
        _, self.lanes = read_ground_truth(annotation)

    def detect(self, image, K, T_cam_from_ego):
        return [
            DetectedLane(ln.points[np.argsort(ln.points[:, 1])], ln.category, 0.9)
            for ln in self.lanes
        ]


def test_detect_output_on_real_openlane_frames_scores_directly(shared_data, tmp_path):
    """``lanemap detect`` on OpenLane's own images writes what ``lanemap eval`` scores against
    OpenLane's annotations as they are (their ``file_path`` starts with the split)."""
    openlane_example = shared_data / "openlane-example"
    annotations = sorted((openlane_example / "annotations").rglob("*.json"))
    for annotation in annotations:
        rel = annotation.relative_to(openlane_example / "annotations").with_suffix(".jpg")
        camera = read_camera(annotation)
        detect_file(openlane_example / "images" / rel, camera, OpenLaneTruth(annotation), tmp_path)
        written = json.loads((tmp_path / rel.with_suffix(".json")).read_text())
        assert written["file_path"] == rel.as_posix()
    scores = evaluate(
        tmp_path, openlane_example / "annotations", openlane_example / "test_list.txt"
    )
    assert scores.f1 == pytest.approx(1.0, abs=1e-5) and scores.frames == len(annotations)
