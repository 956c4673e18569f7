"""OpenLane's per-image JSON files: ground truth (``lane3d_*/`` annotations, lanes in the
camera frame with visibility) and predictions (lanes as ego-frame rows), read into
``model.openlane_metric`` lanes, and the evaluation of a prediction folder against a ground
truth folder over a list of images, as the official evaluator reads them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from geometry.json_file import read_json
from geometry.openlane import lane_to_ego
from model.openlane_metric import Lane, OpenLaneScores, aggregate, score_frame


class OpenLaneFileError(ValueError):
    """A file that is missing or not an OpenLane lane file; the message names it."""


def _load(path: Path) -> dict:
    data = read_json(path, OpenLaneFileError)
    if not isinstance(data, dict) or not isinstance(data.get("lane_lines"), list):
        raise OpenLaneFileError(f"{path}: no 'lane_lines' list")
    return data


def read_ground_truth(path: Path) -> tuple[str, list[Lane]]:
    """``file_path`` and the visible part of each lane, in the ego frame."""
    data = _load(path)
    try:
        extrinsic = np.asarray(data["extrinsic"], dtype=float)
        lanes = []
        for ln in data["lane_lines"]:
            points = lane_to_ego(np.asarray(ln["xyz"], dtype=float), extrinsic)
            visible = np.asarray(ln["visibility"], dtype=float) > 0
            lanes.append(Lane(points[visible], int(ln["category"])))
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise OpenLaneFileError(f"{path}: not an OpenLane annotation ({e!r})") from None
    return str(data.get("file_path", "")), lanes


def read_prediction(path: Path) -> tuple[str, list[Lane]]:
    """``file_path`` and the predicted lanes, ``xyz`` rows in the ego frame."""
    data = _load(path)
    try:
        lanes = [
            Lane(np.asarray(ln["xyz"], dtype=float).reshape(-1, 3), int(ln["category"]))
            for ln in data["lane_lines"]
        ]
    except (KeyError, TypeError, ValueError) as e:
        raise OpenLaneFileError(f"{path}: not an OpenLane prediction ({e!r})") from None
    return str(data.get("file_path", "")), lanes


def same_image(a: str, b: str) -> bool:
    """Whether two ``file_path`` s name one image: the shorter is the longer's end, whole
    folders (``segment/frame.jpg`` is ``validation/segment/frame.jpg``: OpenLane's paths start
    with the split, which a detector given the image alone cannot know)."""
    pa, pb = Path(a).parts, Path(b).parts
    n = min(len(pa), len(pb))
    return n > 0 and pa[-n:] == pb[-n:]


def evaluate(pred_dir: Path, gt_dir: Path, image_list: Path) -> OpenLaneScores:
    """Score every image of ``image_list`` (one image path a line, relative to both folders,
    ``.jpg`` standing for the ``.json`` beside it)."""
    try:
        names = [s.strip() for s in Path(image_list).read_text().splitlines() if s.strip()]
    except FileNotFoundError:
        raise OpenLaneFileError(f"{image_list}: no such file") from None
    scores = []
    for name in names:
        rel = Path(name).with_suffix(".json")
        gt_path, gt = read_ground_truth(Path(gt_dir) / rel)
        pred_path, pred = read_prediction(Path(pred_dir) / rel)
        if pred_path and gt_path and not same_image(pred_path, gt_path):
            raise OpenLaneFileError(f"{rel}: prediction is for {pred_path}, not {gt_path}")
        scores.append(score_frame(gt, pred))
    return aggregate(scores)
