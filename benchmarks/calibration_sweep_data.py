"""The held-out sweep of the calibration benchmark: 40 segments of 20 s from worlds and
cameras that no test, training corpus or other benchmark uses (seeds 1100-1107), recorded once
under ``--data``.

Eight groups of five segments, every preset twice; each segment's vehicle draws its own
dashcam (focal length 0.5-1.3 image widths, mount, GPS receiver). Half the groups have barrel
lens distortion, half are recorded with domain randomisation (surfaces, paint, exposure,
blur, noise), and two run at 15 fps, so that ``--rz-min``'s meaning as a turn rate is tested
at another frame rate too.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from sim.recorder import SimulationRequest, simulate

COMPLETE = ".complete"
SECONDS = 20.0
PER_GROUP = 5


@dataclass(frozen=True)
class SweepGroup:
    preset: str
    seed: int
    distortion: bool
    varied: bool
    fps: float

    @property
    def name(self) -> str:
        lens = "distorted" if self.distortion else "pinhole"
        return f"{self.preset}-{self.seed}-{lens}-{self.fps:g}fps"


GROUPS = tuple(
    SweepGroup(p, 1100 + i, distortion=i % 2 == 1, varied=i >= 4, fps=15.0 if i in (2, 7) else 10.0)
    for i, p in enumerate(("urban", "rural", "hills", "highway") * 2)
)


def sweep_segments(root: Path, per_group: int = PER_GROUP) -> list[tuple[SweepGroup, Path]]:
    """Every sweep segment's folder with its group, recording what is not there yet (a group
    interrupted while recording is recorded again)."""
    out = []
    for group in GROUPS:
        folder = root / "sweep" / group.name
        if not (folder / COMPLETE).exists():
            simulate(
                SimulationRequest(
                    out=folder,
                    preset=group.preset,
                    seed=group.seed,
                    segments=per_group,
                    vehicles=per_group,
                    frames=round(SECONDS * group.fps),
                    fps=group.fps,
                    distortion=group.distortion,
                    varied=group.varied,
                )
            )
            (folder / COMPLETE).touch()
        out += [(group, f) for f in sorted((folder / "segments").iterdir())[:per_group]]
    return out


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="record the calibration sweep's segments")
    parser.add_argument("--data", default=str(Path(__file__).parent / ".data" / "calibration"))
    args = parser.parse_args()
    print(len(sweep_segments(Path(args.data))), "segments")
