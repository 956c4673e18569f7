"""Shared fixtures: the real data of ../shared/data, and one small simulated world with two
segments."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from sim.recorder import SegmentPlan, SimulationRequest, plan_segments, simulate
from sim.world import World, generate_world

REPO = Path(__file__).resolve().parents[1]
#: The keys issue 3 requires of a calibration's JSON (``lanemap calibrate --json``).
CALIBRATION_JSON_KEYS = (
    "fx",
    "fy",
    "cx",
    "cy",
    "width",
    "height",
    "verdict",
    "frames_used",
    "frames_total",
    "rz_min",
    "camera_height_m",
    "pitch_deg",
    "roll_deg",
)
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.fail(f"the real test data is missing: expected {SHARED_DATA}")
    return SHARED_DATA


@dataclass
class Simulated:
    request: SimulationRequest
    world: World
    plans: list[SegmentPlan]
    folders: list[Path]


@pytest.fixture(scope="session")
def simulated(tmp_path_factory) -> Simulated:
    req = SimulationRequest(
        out=tmp_path_factory.mktemp("sim"),
        preset="rural",
        seed=7,
        segments=2,
        vehicles=2,
        frames=24,
        fps=10.0,
        width=480,
        height=320,
        workers=2,
        depth=True,
    )
    folders = simulate(req)
    world = generate_world(req.seed, req.preset)
    return Simulated(req, world, plan_segments(world, req), folders)


@pytest.fixture(scope="session")
def corner(tmp_path_factory) -> Path:
    """A short town drive round a corner, with depth: seed 960 is in neither the training set
    (100-105) nor the benchmark (900-903, 950); 36 of its 59 pairs turn by 0.03 rad or more."""
    req = SimulationRequest(
        out=tmp_path_factory.mktemp("corner"), preset="urban", seed=960, frames=60, depth=True
    )
    return simulate(req)[0]


@pytest.fixture(scope="session")
def town_drive(tmp_path_factory) -> Path:
    """The ``corner`` drive carried on for 12 s: round the corner and then along the street
    beyond it, long enough for the map. On the corner alone the detector's lanes are right only
    in its last two seconds, which fusion (a line needs 6 detections, 3 s at the service's rate)
    rightly does not map."""
    req = SimulationRequest(
        out=tmp_path_factory.mktemp("town"), preset="urban", seed=960, frames=120
    )
    return simulate(req)[0]
