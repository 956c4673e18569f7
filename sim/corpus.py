"""A training corpus: many varied worlds over every preset, each recorded by several dashcams.

Every world draws its own picture size (3:2, 16:9, 4:3), frame rate and whether its dashcams
have lens distortion, and is recorded with domain randomisation (``SimulationRequest.varied``).
``corpus.json`` in the output lists what each world was recorded with; a world already listed
there is skipped, so an interrupted run resumes where it stopped.

Seeds start at ``first_seed`` (300 by default); the tests' worlds (0-11, 960) and the
benchmarks' (900-903, 950, 961, 970, the calibration sweep's 1100-1107, the device's 1200) are
refused, whatever the first seed.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sim.presets import PRESETS
from sim.recorder import SimulationRequest, simulate

SIZES = ((480, 320), (480, 270), (448, 336))
FRAME_RATES = (5.0, 7.5, 10.0, 15.0)
#: Seeds held out for evaluation, refused as corpus worlds.
HELD_OUT_SEEDS = (
    frozenset(range(12)) | {900, 901, 902, 903, 950, 960, 961, 970, 1200} | set(range(1100, 1108))
)


@dataclass(frozen=True)
class CorpusRequest:
    out: Path
    worlds: int = 40
    segments: int = 8  # per world, each by its own dashcam
    frames: int = 24  # per segment
    first_seed: int = 300
    workers: int = 2


@dataclass(frozen=True)
class CorpusWorld:
    name: str
    preset: str
    seed: int
    width: int
    height: int
    fps: float
    distortion: bool


def plan_corpus(req: CorpusRequest) -> list[CorpusWorld]:
    presets = sorted(PRESETS)
    worlds = []
    for i in range(req.worlds):
        seed = req.first_seed + i
        if seed in HELD_OUT_SEEDS:
            raise ValueError(f"seed {seed} is held out for evaluation; start the corpus elsewhere")
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0xC0C0]))
        preset = presets[i % len(presets)]
        w, h = SIZES[int(rng.integers(len(SIZES)))]
        fps = float(FRAME_RATES[int(rng.integers(len(FRAME_RATES)))])
        distortion = bool(rng.random() < 0.5)  # drawn, not tied to the preset
        worlds.append(CorpusWorld(f"{preset}-{seed}", preset, seed, w, h, fps, distortion))
    return worlds


def _manifest(path: Path) -> dict:
    return json.loads(path.read_text()) if path.exists() else {"worlds": {}}


def make_corpus(req: CorpusRequest, progress: Callable[[str, int, int], None] | None = None):
    """Records every world of the plan not yet in ``corpus.json``; returns the manifest."""
    req.out.mkdir(parents=True, exist_ok=True)
    manifest_path = req.out / "corpus.json"
    manifest = _manifest(manifest_path)
    plan = plan_corpus(req)
    for done, world in enumerate(plan):
        if world.name in manifest["worlds"]:
            continue
        simulate(
            SimulationRequest(
                out=req.out / world.name,
                preset=world.preset,
                seed=world.seed,
                segments=req.segments,
                vehicles=req.segments,
                frames=req.frames,
                fps=world.fps,
                width=world.width,
                height=world.height,
                workers=req.workers,
                distortion=world.distortion,
                varied=True,
            )
        )
        manifest["worlds"][world.name] = {**asdict(world), "segments": req.segments,
                                          "frames": req.frames}  # fmt: skip
        tmp = manifest_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(manifest, indent=1))
        tmp.replace(manifest_path)
        if progress:
            progress(world.name, done + 1, len(plan))
    return manifest
