"""`lanemap calibrate` end to end on a simulated segment: real decoding, the real networks
(a checkpoint trained for a few steps here; the accuracy targets are measured by
benchmarks/calibration.py on the shipped checkpoint), the exact fit, JSON and the plot."""

import json
import math

import cv2
import pytest

from geometry.frame_pairs import BASELINE_LINKS
from mapping_service.cli.main import main
from model.depth_trainer import train
from tests.conftest import CALIBRATION_JSON_KEYS


@pytest.fixture(scope="module")
def checkpoint(simulated, tmp_path_factory):
    path = tmp_path_factory.mktemp("ckpt") / "depth.pt"
    train(simulated.request.out, path, "tiny", epochs=1, batch_size=2, max_steps=2)
    return path


def test_calibrate_prints_the_camera_as_json_and_draws_the_plot(
    simulated, checkpoint, tmp_path, capsys
):
    folder = simulated.folders[0]
    plot = tmp_path / "cal.png"
    code = main(
        [
            "calibrate",
            str(folder / "video.mp4"),
            "--gps",
            str(folder / "gps.csv"),
            "--checkpoint",
            str(checkpoint),
            "--json",
            "--plot",
            str(plot),
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in CALIBRATION_JSON_KEYS:
        assert key in out
    assert (out["width"], out["height"]) == (480, 320)
    # 24 frames at 10 fps: a chain of 23 links, pairs (i, i + m) for each baseline of m links
    assert out["frames_total"] == sum(24 - m for m in BASELINE_LINKS) == 122
    assert out["verdict"] in ("calibrated", "low_confidence", "insufficient_rotation")
    assert out["gps_scale"] > 0
    image = cv2.imread(str(plot))
    assert image is not None and image.shape == (480, 720, 3)


def test_calibrate_explains_a_missing_file(tmp_path, capsys):
    assert main(["calibrate", str(tmp_path / "nope.mp4")]) == 2
    err = capsys.readouterr().err
    assert "nope.mp4" in err and "Traceback" not in err


def test_without_gps_the_networks_alone_calibrate(simulated, checkpoint, capsys):
    """No track: r_z is the pose net's yaw, f the intrinsics head's, the road plane the depth
    network's; the command still answers (here, after two training steps, with whatever
    verdict that earns) and says there was no GPS scale."""
    folder = simulated.folders[0]
    code = main(["calibrate", str(folder / "video.mp4"), "--checkpoint", str(checkpoint), "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["gps_scale"] is None
    assert out["frames_total"] == 23  # without courses: the pose net's pairs (i, i + 1)
    assert math.isfinite(out["camera_height_m"]) and out["camera_height_m"] > 0
