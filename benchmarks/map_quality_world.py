"""The world of benchmarks/map_quality.py: one urban street driven 20 times by 5 vehicles (each
with its own dashcam and GPS receiver), in both directions, recorded once under
benchmarks/.data/map_quality. Run alone, it records (or finds) the traversals and prints them."""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

from sim.recorder import SimulationRequest, simulate  # noqa: E402

DATA = Path(__file__).parent / ".data" / "map_quality"
#: The street: seed 961's urban road (two lanes each way), 300 m from station 400 with two
#: corners on it (so that every segment has the turns its focal-length fit needs).
REQUEST = SimulationRequest(
    DATA / "world", "urban", 961, segments=20, vehicles=5, frames=500, fps=10.0,
    start_station=400.0, stretch_m=300.0,
)  # fmt: skip


def traversals() -> list[Path]:
    """The 20 segment folders, in the order they are uploaded."""
    root = REQUEST.out / "segments"
    found = sorted(root.glob("*/calibration.json")) if root.exists() else []
    if len(found) < REQUEST.segments:
        simulate(REQUEST)
        found = sorted(root.glob("*/calibration.json"))
    return [f.parent for f in found]


if __name__ == "__main__":
    for folder in traversals():
        cal = json.loads((folder / "calibration.json").read_text())
        print(folder.name, cal.get("device_id", ""))
