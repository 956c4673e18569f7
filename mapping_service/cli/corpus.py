"""``lanemap corpus``: record the lane network's training corpus (``sim.corpus``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _corpus(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from sim.corpus import CorpusRequest, make_corpus

    req = CorpusRequest(
        out=Path(args.out),
        worlds=args.worlds,
        segments=args.segments,
        frames=args.frames,
        first_seed=args.first_seed,
        workers=args.workers,
    )
    with tqdm(total=req.worlds, unit="world", desc="corpus", disable=args.quiet) as bar:

        def progress(name: str, done: int, total: int) -> None:
            bar.n = done
            bar.set_postfix_str(name)
            bar.refresh()

        try:
            manifest = make_corpus(req, progress)
        except ValueError as err:
            print(f"lanemap corpus: {err}", file=sys.stderr)
            return 2
    worlds = manifest["worlds"].values()
    segments = sum(w["segments"] for w in worlds)
    frames = sum(w["segments"] * w["frames"] for w in worlds)
    print(f"{req.out}: {len(manifest['worlds'])} worlds, {segments} segments, {frames} frames")
    return 0


def add_corpus_command(sub, positive) -> None:
    c = sub.add_parser(
        "corpus",
        help="record a varied training corpus over every preset (resumes where it stopped)",
    )
    c.add_argument("--out", required=True, help="output folder (its corpus.json lists the worlds)")
    c.add_argument("--worlds", type=positive(int), default=40, help="worlds, presets in turn (40)")
    c.add_argument(
        "--segments", type=positive(int), default=8, help="segments per world, one dashcam each (8)"
    )
    c.add_argument("--frames", type=positive(int), default=24, help="frames per segment (24)")
    c.add_argument("--first-seed", type=int, default=300, help="the first world's seed (300)")
    c.add_argument("--workers", type=positive(int), default=2, help="rendering processes")
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.set_defaults(func=_corpus)
