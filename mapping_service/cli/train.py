"""``lanemap train``: the depth or the lane network on recorded segments."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _train(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    if args.what == "depth":
        from model.depth_trainer import export_weights, train

        shown, extra = ("gps", "turn"), {}
    else:
        from model.lane_trainer import export_weights, train

        shown = ("x", "z")
        extra = {
            "depth_checkpoint": Path(args.depth_checkpoint) if args.depth_checkpoint else None,
            "init": Path(args.init) if args.init else None,
            "every": args.every,
            "lr": args.lr,
        }
    config = args.config or "tiny"
    with tqdm(unit="step", desc=f"train {args.what} ({config})", disable=args.quiet) as bar:

        def progress(step: int, record: dict) -> None:
            if bar.total is None:  # known once the data is read; a resumed run starts part way
                bar.reset(total=record["total_steps"])
                bar.update(step - 1)
            bar.update(1)
            post = {k: f"{record[k]:.3f}" for k in shown}
            bar.set_postfix(epoch=record["epoch"], loss=f"{record['loss']:.4f}", **post)

        try:
            run = train(
                Path(args.data),
                Path(args.out),
                config,
                epochs=args.epochs,
                batch_size=args.batch_size,
                resume=args.resume,
                max_steps=args.max_steps,
                progress=progress,
                **extra,
            )
        except (FileNotFoundError, ValueError) as err:
            print(f"lanemap train: {err}", file=sys.stderr)
            return 2
    print(f"{args.out}: epoch {run.epoch}, step {run.step}")
    if args.export:
        export_weights(run, Path(args.export))
        print(f"{args.export}: weights for inference")
    return 0


def add_train_command(sub, positive) -> None:
    tr = sub.add_parser("train", help="train a network on recorded segments")
    tr.add_argument(
        "what",
        choices=["depth", "lanes"],
        help="depth: depth + pose/intrinsics networks; lanes: the lane network (depth frozen)",
    )
    tr.add_argument(
        "--config",
        choices=["tiny", "paper", "tiny384", "tiny_no_bev", "paper_no_bev", "tiny384_no_bev"],
        help="default tiny (tiny384 and the _no_bev ones are for lanes; tiny384 starts from "
        "a trained tiny's --init)",
    )
    tr.add_argument("--depth-checkpoint", help="lanes: the frozen depth net (default: shipped)")
    tr.add_argument(
        "--data", required=True, help="folder with segments/<id>/video.mp4 + GPS (+ lanes/)"
    )
    tr.add_argument("--out", required=True, help="checkpoint file to write (and resume)")
    tr.add_argument(
        "--epochs", type=positive(int), default=None, help="default: the config's schedule"
    )
    tr.add_argument("--batch-size", type=positive(int), default=None, help="default: the config's")
    tr.add_argument(
        "--max-steps", type=positive(int), default=None, help="stop after this many steps"
    )
    tr.add_argument("--resume", action="store_true", help="continue an existing --out")
    tr.add_argument("--init", help="lanes: start a new run from these weights")
    tr.add_argument(
        "--every", type=positive(int), default=None, help="lanes: train on every n-th frame"
    )
    tr.add_argument(
        "--lr", type=positive(float), default=None,
        help="lanes: the cosine schedule's peak rate (its floor a tenth); default the config's",
    )  # fmt: skip
    tr.add_argument("--export", default=None, help="also write the weights alone to this file")
    tr.add_argument("--quiet", action="store_true", help="no progress bar")
    tr.set_defaults(func=_train)
