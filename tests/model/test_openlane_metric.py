"""The OpenLane metric against the official evaluator's known answer on real OpenLane frames,
and on predictions whose errors are known."""

import json
from pathlib import Path

import numpy as np
import pytest

from mapping_service.cli.main import main
from model.openlane_files import evaluate, read_ground_truth
from model.openlane_metric import Lane, aggregate, score_frame

EXAMPLE = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "openlane-example"
#: The official evaluator's numbers on the example (../shared/data/README.md), with the
#: ratios' +1e-6 as it computes them.
KNOWN = {
    "f1": 0.7875,
    "recall": 0.70,
    "precision": 0.90,
    "category_accuracy": 0.80,
    "x_error_near": 0.12335687,
    "x_error_far": 0.27181567,
    "z_error_near": 0.078646793,
    "z_error_far": 0.097420203,
}


def test_the_official_example_scores_the_official_answer_to_six_decimals():
    scores = evaluate(EXAMPLE / "results", EXAMPLE / "annotations", EXAMPLE / "test_list.txt")
    for key, value in KNOWN.items():
        assert getattr(scores, key) == pytest.approx(value, abs=1e-6), key


def test_eval_command_prints_the_scores_as_json(capsys):
    args = ["--pred", str(EXAMPLE / "results"), "--gt", str(EXAMPLE / "annotations")]
    assert main(["eval", *args, "--list", str(EXAMPLE / "test_list.txt"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key, value in KNOWN.items():
        assert out[key] == pytest.approx(value, abs=1e-6), key


def test_eval_command_names_a_missing_prediction(tmp_path, capsys):
    args = ["--pred", str(tmp_path), "--gt", str(EXAMPLE / "annotations")]
    assert main(["eval", *args, "--list", str(EXAMPLE / "test_list.txt")]) == 2
    err = capsys.readouterr().err
    assert "no such file" in err and "Traceback" not in err


def ground_truth_frames():
    names = (EXAMPLE / "test_list.txt").read_text().split()
    files = [EXAMPLE / "annotations" / Path(n).with_suffix(".json") for n in names]
    return [read_ground_truth(f)[1] for f in files]


def as_prediction(lanes, dx=0.0, dz=0.0, category=None):
    out = []
    for ln in lanes:
        p = ln.points[np.argsort(ln.points[:, 1])] + [dx, 0.0, dz]
        out.append(Lane(p, ln.category if category is None else category))
    return out


def test_the_ground_truth_as_prediction_scores_one():
    s = aggregate([score_frame(gt, as_prediction(gt)) for gt in ground_truth_frames()])
    assert s.f1 == pytest.approx(1.0, abs=1e-5)
    assert s.category_accuracy == pytest.approx(1.0, abs=1e-5)
    assert s.x_error_near == pytest.approx(0.0, abs=1e-9)
    assert s.z_error_far == pytest.approx(0.0, abs=1e-9)


def test_a_shifted_prediction_has_the_shift_as_its_error():
    frames = ground_truth_frames()
    s = aggregate([score_frame(gt, as_prediction(gt, dx=0.3, dz=-0.1)) for gt in frames])
    assert s.f1 == pytest.approx(1.0, abs=1e-5)  # every sample within 1.5 m
    assert s.x_error_near == pytest.approx(0.3, abs=0.02)
    assert s.z_error_near == pytest.approx(0.1, abs=1e-6)
    far = aggregate([score_frame(gt, as_prediction(gt, dx=1.6)) for gt in frames])
    assert far.recall == pytest.approx(0.0)  # no sample within 1.5 m: matched, never a hit


def test_categories_20_and_21_are_one_way_alike():
    y = np.linspace(3, 60, 20)
    line = np.stack([np.zeros_like(y), y, np.zeros_like(y)], 1)
    assert score_frame([Lane(line, 21)], [Lane(line, 20)]).category_hits == 1
    assert score_frame([Lane(line, 20)], [Lane(line, 21)]).category_hits == 0
