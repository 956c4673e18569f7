"""The `lanemap` command: errors a user can act on, and a real run."""

import json

import pytest

from mapping_service.cli.main import main


@pytest.mark.parametrize(
    "argv, message",
    [
        (["simulate", "--out", "x", "--size", "481x320"], "even"),
        (["simulate", "--out", "x", "--size", "big"], "WIDTHxHEIGHT"),
        (["simulate", "--out", "x", "--preset", "moon"], "invalid choice"),
        (["simulate", "--out", "x", "--frames", "0"], "must be positive"),
    ],
)
def test_bad_arguments_exit_2_with_a_message(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_too_long_a_segment_is_refused_clearly(tmp_path, capsys):
    code = main(["simulate", "--out", str(tmp_path), "--frames", "100000", "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert "record fewer frames" in err and "Traceback" not in err


def test_simulate_writes_a_segment(tmp_path, capsys):
    code = main(
        [
            "simulate",
            "--out",
            str(tmp_path),
            "--frames",
            "4",
            "--size",
            "160x96",
            "--quiet",
            "--preset",
            "highway",
            "--seed",
            "3",
        ]
    )
    assert code == 0
    folder = tmp_path / "segments" / "highway-s3-000"
    assert capsys.readouterr().out.strip() == str(folder)
    cal = json.loads((folder / "calibration.json").read_text())
    assert (cal["width"], cal["height"]) == (160, 96)
