"""The lane network's training loop: the paper's learning-rate schedule, checkpoints that
resume, and the command."""

import json

import pytest

from mapping_service.cli.main import main
from model.lane_trainer import LaneTrainingConfig, learning_rate_factor, load_run


def test_cosine_cycles_of_three_epochs_with_decaying_peaks():
    cfg = LaneTrainingConfig("tiny", epochs=9)
    assert learning_rate_factor(cfg, 0, 10) == pytest.approx(1.0)
    assert learning_rate_factor(cfg, 15, 10) == pytest.approx((2e-5 + (2e-4 - 2e-5) / 2) / 2e-4)
    assert learning_rate_factor(cfg, 29, 10) == pytest.approx(0.1, abs=0.01)  # near the floor
    assert learning_rate_factor(cfg, 30, 10) == pytest.approx(0.95)  # second cycle's peak
    assert learning_rate_factor(cfg, 60, 10) == pytest.approx(0.95**2)


def test_train_lanes_checkpoints_resumes_and_exports(simulated, tmp_path, capsys):
    out, weights = tmp_path / "lanes.pt", tmp_path / "lanes_tiny.pt"
    args = ["train", "lanes", "--data", str(simulated.request.out), "--out", str(out)]
    assert main([*args, "--max-steps", "2", "--batch-size", "2", "--quiet"]) == 0
    assert load_run(out).step == 2
    assert main([*args, "--max-steps", "3", "--resume", "--quiet", "--export", str(weights)]) == 0
    run = load_run(weights)
    assert run.step == 3 and run.config.batch_size == 2  # resumed with its own settings
    log = [json.loads(line) for line in (tmp_path / "lanes.pt.log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [1, 2, 3] and all(r["loss"] > 0 for r in log)
    assert "step 3" in capsys.readouterr().out


def test_tiny384_starts_from_a_trained_tiny_and_refuses_another_shape(simulated, tmp_path):
    data = str(simulated.request.out)
    tiny, hr = tmp_path / "tiny.pt", tmp_path / "hr.pt"
    base = ["train", "lanes", "--data", data, "--max-steps", "1", "--batch-size", "2", "--quiet"]
    assert main([*base, "--out", str(tiny)]) == 0
    assert main([*base, "--out", str(hr), "--config", "tiny384", "--init", str(tiny)]) == 0
    start, run = load_run(tiny), load_run(hr)
    assert run.config.net == "tiny384" and run.net.config.size == (384, 256)
    # one step of Adam (rate 1e-3) from the same weights: each weight moved by about the rate
    diffs = [
        float((a - b).abs().max())
        for a, b in zip(start.net.parameters(), run.net.parameters(), strict=True)
    ]
    assert max(diffs) < 3e-3
    paper_out = tmp_path / "paper.pt"
    args = ["--out", str(paper_out), "--config", "paper_no_bev", "--init", str(tiny)]
    assert main([*base, *args]) == 2 and not paper_out.exists()
