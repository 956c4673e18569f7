"""Training samples from recorded segments: ``<dir>/segments/<id>/video.mp4`` plus its GPS
(the simulator's layout, which any folder of dashcam video + GPS can follow).

A sample is a target frame with the frames ``k`` before and after it, k = the frame offset
that spans about 0.1 s at the video's rate, and the GPS distance driven and the GPS turn over
each pair.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import av
import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from geometry.frame_pairs import pair_offset
from geometry.gps_files import read_track


@dataclass
class Segment:
    name: str
    frames: np.ndarray  # (N, H, W, 3) uint8, resized to the training size
    fps: float
    scale: tuple[float, float]  # training size / original size, in x and y
    distance_prev: np.ndarray  # (N,) metres driven from frame i-k to i (nan where unknown)
    turn_prev: np.ndarray  # (N,) rad turned left from frame i-k to i (nan where unknown)
    offset: int  # k


def decode_video(
    path: Path, size: tuple[int, int] | None = None, every: int = 1
) -> tuple[np.ndarray, float, tuple[int, int]]:
    """Frames (every ``every``-th from the first, resized to ``size`` = (W, H) if given), the
    frame rate and the original size."""
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        fps = float(stream.average_rate)
        frames = []
        for i, frame in enumerate(container.decode(stream)):
            if i % every:
                continue  # decoded (the codec needs it) but not kept
            rgb = frame.to_ndarray(format="rgb24")
            original = (rgb.shape[1], rgb.shape[0])
            if size is not None and original != tuple(size):
                rgb = cv2.resize(rgb, tuple(size), interpolation=cv2.INTER_AREA)
            frames.append(rgb)
    if not frames:
        raise ValueError(f"{path} has no decodable video frames")
    return np.stack(frames), fps, original


def load_segment(folder: Path, size: tuple[int, int]) -> Segment:
    frames, fps, (w0, h0) = decode_video(folder / "video.mp4", size)
    gps_path = folder / "gps.csv" if (folder / "gps.csv").exists() else folder / "gps.gpx"
    track = read_track(gps_path)
    k = pair_offset(fps)
    t = np.arange(len(frames)) / fps
    dist, turn = np.full(len(frames), np.nan), np.full(len(frames), np.nan)
    covered = (t - k / fps >= track.t[0]) & (t <= track.t[-1])
    covered[:k] = False
    dist[covered] = track.travelled(t[covered] - k / fps, t[covered])
    turn[covered] = track.turned(t[covered] - k / fps, t[covered])
    return Segment(folder.name, frames, fps, (size[0] / w0, size[1] / h0), dist, turn, k)


def find_segments(root: Path) -> list[Path]:
    """Every ``segments/<id>/video.mp4`` under ``root``, at any depth (several simulated
    worlds side by side make one training set)."""
    folders = sorted(p.parent for p in Path(root).glob("**/segments/*/video.mp4"))
    if not folders:
        raise FileNotFoundError(f"no segments/<id>/video.mp4 under {root}")
    return folders


class TripletDataset(Dataset):
    """(previous, target, next) frames as float tensors in [0, 1] and the GPS distances of the
    two pairs (and their GPS turns, nan where the track has no course); only targets whose both
    pairs have a GPS distance. With ``flip`` half the samples are mirrored left-right, all
    three frames alike (a mirrored drive is a drive: its turns change side, so their sign
    flips, and the principal point mirrors, which the networks predict anyway)."""

    def __init__(self, segments: list[Segment], flip: bool = False):
        self.segments = segments
        self.flip = flip
        self.index = []
        for s, seg in enumerate(segments):
            k = seg.offset
            for i in range(k, len(seg.frames) - k):
                if np.isfinite(seg.distance_prev[i]) and np.isfinite(seg.distance_prev[i + k]):
                    self.index.append((s, i))

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, n: int) -> dict[str, torch.Tensor]:
        s, i = self.index[n]
        seg = self.segments[s]
        k = seg.offset

        mirror = self.flip and bool(torch.rand(()) < 0.5)
        sign = -1.0 if mirror else 1.0

        def image(j):
            t = torch.from_numpy(seg.frames[j]).permute(2, 0, 1).float() / 255.0
            return t.flip(-1) if mirror else t

        return {
            "prev": image(i - k),
            "target": image(i),
            "next": image(i + k),
            "distance_prev": torch.tensor(seg.distance_prev[i], dtype=torch.float32),
            "distance_next": torch.tensor(seg.distance_prev[i + k], dtype=torch.float32),
            "turn_prev": torch.tensor(sign * seg.turn_prev[i], dtype=torch.float32),
            "turn_next": torch.tensor(sign * seg.turn_prev[i + k], dtype=torch.float32),
        }
