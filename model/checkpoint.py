"""A checkpoint is one file: the weights and the resolved configuration, plus (for resuming)
the optimiser state and how far training got."""

from __future__ import annotations

from pathlib import Path

import torch

#: The shipped default checkpoints (model/checkpoints/README.md says how each was made).
SHIPPED = Path(__file__).parent / "checkpoints"
DEFAULT_DEPTH_CHECKPOINT = SHIPPED / "depth_tiny.pt"
DEFAULT_LANES_CHECKPOINT = SHIPPED / "lanes_tiny.pt"


def save(path: Path, payload: dict) -> None:
    """Write atomically: a crash mid-write never leaves a truncated checkpoint behind."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)


def load(path: Path) -> dict:
    try:
        return torch.load(Path(path), map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise FileNotFoundError(f"no checkpoint at {path}") from None
