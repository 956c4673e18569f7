"""Domain randomisation: a varied world keeps its plain twin unchanged, the bonnet hides the
road under it from the lane truth, and the corpus command plans, refuses held-out seeds and
resumes."""

import json

import numpy as np
import pytest

from mapping_service.cli.main import main
from sim.camera_effects import bonnet_mask
from sim.corpus import CorpusRequest, make_corpus, plan_corpus
from sim.recorder import SimulationRequest, plan_segments, simulate
from sim.world import generate_world


def test_a_varied_world_differs_and_its_plain_twin_does_not_change():
    plain, again = generate_world(5, "highway"), generate_world(5, "highway")
    varied = generate_world(5, "highway", varied=True)
    assert np.array_equal(plain.scenery.vertices, again.scenery.vertices)
    assert np.array_equal(plain.centreline.s, varied.centreline.s)  # the same road
    assert not np.array_equal(plain.looks.asphalt, varied.looks.asphalt)  # its own pavement
    assert plain.looks.wear != varied.looks.wear
    twin = generate_world(5, "highway", varied=True)
    assert np.array_equal(twin.scenery.vertices, varied.scenery.vertices)
    assert len(twin.scenery_station) == len(twin.scenery.triangles)


def _seed_with_a_bonnet():
    for seed in range(300, 340):
        req = SimulationRequest(out=None, preset="rural", seed=seed, frames=2, varied=True)
        plan = plan_segments(generate_world(seed, "rural", varied=True), req)[0]
        if plan.effects.bonnet_rows > 0.08:
            return seed, plan.effects
    raise AssertionError("no bonnet among 40 seeds")


def test_the_bonnet_covers_the_bottom_of_the_frame_and_hides_the_lanes_under_it(tmp_path):
    seed, effects = _seed_with_a_bonnet()
    req = SimulationRequest(tmp_path, "rural", seed, frames=2, width=160, height=96, workers=1,
                            varied=True)  # fmt: skip
    folder = simulate(req)[0]
    mask = bonnet_mask(effects, 160, 96)
    top = int(np.argmax(mask[:, 80]))  # the bonnet's edge at the image centre
    truth = json.loads((folder / "lanes" / "000000.json").read_text())
    seen = [np.array(ln["uv"]).T for ln in truth["lane_lines"] if ln["uv"][0]]
    assert seen, "some lane must stay visible above the bonnet"
    for uv in seen:
        iu = np.clip(uv[:, 0].astype(int), 0, 159)
        iv = np.clip(uv[:, 1].astype(int), 0, 95)
        assert not mask[iv, iu].any()
    assert top < 96 - 5


def test_the_corpus_plans_every_preset_refuses_held_out_seeds_and_resumes(tmp_path, capsys):
    plan = plan_corpus(CorpusRequest(tmp_path, worlds=8))
    assert {w.preset for w in plan} == {"highway", "hills", "rural", "urban"}
    assert {w.distortion for w in plan} == {True, False}
    for first in (958, 1098, 1195):  # the tests' corner, the sweep's and the device's worlds
        with pytest.raises(ValueError, match="held out"):
            plan_corpus(CorpusRequest(tmp_path, worlds=6, first_seed=first))
    args = ["--out", str(tmp_path), "--worlds", "1", "--segments", "1", "--frames", "2"]
    assert main(["corpus", *args, "--workers", "1", "--quiet"]) == 0
    assert "1 worlds, 1 segments, 2 frames" in capsys.readouterr().out
    req = CorpusRequest(tmp_path, worlds=1, segments=1, frames=2, workers=1)
    manifest = json.loads((tmp_path / "corpus.json").read_text())
    (name,) = manifest["worlds"]
    video = next((tmp_path / name / "segments").iterdir()) / "video.mp4"
    stamp = video.stat().st_mtime_ns
    again = make_corpus(req)
    assert again == manifest and video.stat().st_mtime_ns == stamp
    assert manifest["worlds"][name]["frames"] == 2
