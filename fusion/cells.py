"""The map's fixed cells: a grid of ``CELL_DEG`` in longitude and latitude, the same for every
map and every upload. Each cell is fused on its own, from the traversals that came within
``MARGIN_DEG`` of it (their lines and paths cut to the cell and its margin, so that lines
near its edge are fused with their context), and owns the fused lanes' pieces inside its own
edges (cut there, ``geometry.polyline.pieces_inside_box``: two cells cut a line crossing
their shared edge at the same point). A new traversal touches only the cells it drove
through, so one upload's fusion costs the same whatever the size of the map."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from fusion.types import Traversal, TraversalLine
from geometry.geodesy import LocalENU
from geometry.polyline import pieces_inside_box

#: A cell's size (degrees of longitude and of latitude; about 340 x 560 m at 52°N).
CELL_DEG = 0.005
#: A cell is fused with what lies this far (degrees, about 70-110 m) beyond its edges.
MARGIN_DEG = 0.001
#: A line cut to a cell keeps pieces of at least this many stations.
MIN_POINTS = 3


@dataclass(frozen=True, order=True)
class Cell:
    """Cell ``(i, j)`` covers longitudes ``[i, i + 1) * CELL_DEG`` and latitudes ``[j, j +
    1) * CELL_DEG``."""

    i: int
    j: int

    @property
    def key(self) -> str:
        return f"{self.i}:{self.j}"

    @classmethod
    def parse(cls, key: str) -> Cell:
        """The cell of ``key`` (``"i:j"``); ``ValueError`` for anything else."""
        i, j = key.split(":")
        return cls(int(i), int(j))

    def box(self, margin_deg: float = 0.0) -> tuple[float, float, float, float]:
        """``(min_lon, min_lat, max_lon, max_lat)`` of the cell widened by ``margin_deg``."""
        return (
            self.i * CELL_DEG - margin_deg,
            self.j * CELL_DEG - margin_deg,
            (self.i + 1) * CELL_DEG + margin_deg,
            (self.j + 1) * CELL_DEG + margin_deg,
        )

    def enu(self) -> LocalENU:
        """The cell's local frame, at its centre."""
        return LocalENU((self.j + 0.5) * CELL_DEG, (self.i + 0.5) * CELL_DEG, 0.0)

    def enu_box(self, margin_deg: float = MARGIN_DEG) -> np.ndarray:
        """``(4,)`` min east, min north, max east, max north (m, in ``enu()``) that holds the
        widened cell."""
        a, b, c, d = self.box(margin_deg)
        lat, lon = np.array([b, b, d, d]), np.array([a, c, a, c])
        corners = self.enu().enu_from_geodetic(lat, lon, np.zeros(4))
        return np.concatenate([corners[:, :2].min(0), corners[:, :2].max(0)])


def cells_near(lon, lat, margin_deg: float = MARGIN_DEG) -> list[Cell]:
    """The cells (sorted) whose box widened by ``margin_deg`` holds any of the points."""
    lon, lat = np.asarray(lon, dtype=float).ravel(), np.asarray(lat, dtype=float).ravel()
    ok = np.isfinite(lon) & np.isfinite(lat)
    lon, lat = lon[ok], lat[ok]
    if not len(lon):
        return []
    found = set()
    for di in (-margin_deg, margin_deg):
        for dj in (-margin_deg, margin_deg):
            i = np.floor((lon + di) / CELL_DEG).astype(int)
            j = np.floor((lat + dj) / CELL_DEG).astype(int)
            found |= set(zip(i.tolist(), j.tolist()))
    return sorted(Cell(i, j) for i, j in found)


def cut_lines(lines: list[TraversalLine], box: np.ndarray) -> list[TraversalLine]:
    """The lines' pieces inside ``box`` (ENU, ``(4,)``), each with its share of the line's
    detections."""
    out = []
    for ln in lines:
        both = np.column_stack([ln.points, ln.support])
        for piece in pieces_inside_box(both, box):
            if len(piece) < MIN_POINTS:
                continue
            share = len(piece) / max(len(ln.points), 1)
            out.append(
                TraversalLine(ln.segment_id, piece[:, :-1], piece[:, -1], ln.category,
                              ln.confidence, max(1, math.ceil(ln.n_detections * share)))
            )  # fmt: skip
    return out


def cut_path(trav: Traversal, box: np.ndarray) -> Traversal:
    """The traversal with its path cut to ``box``: from where it first comes in to where it
    last leaves (a road that bends out and back in is kept whole between); none if it never
    comes in."""
    if trav.path is None or len(trav.path) < 2:
        return trav
    p = trav.path
    inside = np.flatnonzero(
        (p[:, 0] >= box[0]) & (p[:, 0] <= box[2]) & (p[:, 1] >= box[1]) & (p[:, 1] <= box[3])
    )
    path = p[inside[0] : inside[-1] + 1] if len(inside) >= 2 else None
    return dataclasses.replace(trav, path=path)


def latest(traversals: list[Traversal], n: int) -> list[Traversal]:
    """The ``n`` most recent traversals (by when they were recorded, then by id), by id: a
    cell is fused from its recent traffic, so the cost of fusing it does not grow with the
    years of drives behind it, and lanes that changed are seen as they are now."""
    recent = sorted(traversals, key=lambda t: (t.seen_at, t.segment_id), reverse=True)[:n]
    return sorted(recent, key=lambda t: t.segment_id)
