"""Triangle meshes of the scene and the primitives that scenery is built from.

Every vertex carries 2-D surface coordinates (metres) that textures are looked up with: the
road's ``(s, t)`` for the ground, and face-local coordinates for objects, so a surface point
keeps its appearance from frame to frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np


class Material(IntEnum):
    """Per-pixel labels of the rendered scene (also the ``label`` ground truth)."""

    SKY = 0
    ASPHALT = 1
    MARKING = 2
    CURB = 3
    VERGE = 4
    BUILDING = 5
    POLE = 6
    SIGN = 7
    TRUNK = 8
    FOLIAGE = 9
    VEHICLE = 10


@dataclass
class Mesh:
    vertices: np.ndarray  # (V, 3) ENU metres
    surface: np.ndarray  # (V, 2) surface coordinates, metres
    triangles: np.ndarray  # (T, 3) vertex indices
    material: np.ndarray  # (T,) Material
    colour: np.ndarray  # (T, 3) linear RGB albedo in [0, 1]

    @staticmethod
    def empty() -> Mesh:
        return Mesh(
            np.zeros((0, 3)),
            np.zeros((0, 2)),
            np.zeros((0, 3), np.int64),
            np.zeros(0, np.uint8),
            np.zeros((0, 3), np.float32),
        )

    @property
    def normals(self) -> np.ndarray:
        """Unit face normals ``(T, 3)`` (ENU), oriented by the triangles' winding."""
        v = self.vertices[self.triangles]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)

    def subset(self, keep: np.ndarray) -> Mesh:
        """The triangles selected by the boolean mask or index array ``keep``."""
        return Mesh(
            self.vertices,
            self.surface,
            self.triangles[keep],
            self.material[keep],
            self.colour[keep],
        )


def concatenate(meshes: list[Mesh]) -> Mesh:
    meshes = [m for m in meshes if len(m.triangles)]
    if not meshes:
        return Mesh.empty()
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return Mesh(
        np.concatenate([m.vertices for m in meshes]),
        np.concatenate([m.surface for m in meshes]),
        np.concatenate([m.triangles + o for m, o in zip(meshes, offsets)]),
        np.concatenate([m.material for m in meshes]),
        np.concatenate([m.colour for m in meshes]),
    )


def _quads(corners: np.ndarray, surface: np.ndarray, material: int, colour) -> Mesh:
    """Quads ``(Q, 4, 3)`` given counter-clockwise seen from outside, as two triangles each."""
    q = len(corners)
    base = 4 * np.arange(q)[:, None]
    tris = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
    return Mesh(
        corners.reshape(-1, 3),
        surface.reshape(-1, 2),
        tris,
        np.full(2 * q, material, np.uint8),
        np.tile(np.asarray(colour, np.float32), (2 * q, 1)),
    )


def frustum(
    centre: np.ndarray,
    z0: float,
    z1: float,
    r0: float,
    r1: float,
    sides: int,
    material: int,
    colour,
    phase: float = 0.0,
    cap: bool = True,
) -> Mesh:
    """A vertical prism or frustum with ``sides`` faces, radius ``r0`` at ``z0`` and ``r1`` at
    ``z1`` (absolute heights), around the ENU point ``centre`` (x, y)."""
    a = phase + 2 * np.pi * np.arange(sides + 1) / sides
    ca, sa = np.cos(a), np.sin(a)
    cx, cy = float(centre[0]), float(centre[1])
    lo = np.stack([cx + r0 * ca, cy + r0 * sa, np.full_like(a, z0)], 1)
    hi = np.stack([cx + r1 * ca, cy + r1 * sa, np.full_like(a, z1)], 1)
    corners = np.stack([lo[:-1], lo[1:], hi[1:], hi[:-1]], 1)
    arc = np.cumsum(np.r_[0.0, np.full(sides, 2 * np.pi * max(r0, r1) / sides)])
    surf = np.stack(
        [
            np.stack([arc[:-1], np.full(sides, z0)], 1),
            np.stack([arc[1:], np.full(sides, z0)], 1),
            np.stack([arc[1:], np.full(sides, z1)], 1),
            np.stack([arc[:-1], np.full(sides, z1)], 1),
        ],
        1,
    )
    parts = [_quads(corners, surf, material, colour)]
    if cap and r1 > 0:
        top = np.stack([hi[:-1], hi[1:], np.tile([cx, cy, z1], (sides, 1))], 1)
        parts.append(
            Mesh(
                top.reshape(-1, 3),
                top.reshape(-1, 3)[:, :2],
                np.arange(3 * sides).reshape(-1, 3),
                np.full(sides, material, np.uint8),
                np.tile(np.asarray(colour, np.float32), (sides, 1)),
            )
        )
    return concatenate(parts)


def box(
    centre: np.ndarray,
    base_z: float,
    heading: float,
    length: float,
    width: float,
    height: float,
    material: int,
    colour,
) -> Mesh:
    """An upright box: ``length`` along ``heading`` (rad from east), ``width`` across, standing
    on ``base_z``; four sides and a top."""
    f = np.array([np.cos(heading), np.sin(heading)])
    left = np.array([-f[1], f[0]])
    c = np.asarray(centre, dtype=float)[:2]
    hl, hw = 0.5 * length, 0.5 * width
    ground = [
        c - hl * f - hw * left,
        c + hl * f - hw * left,
        c + hl * f + hw * left,
        c - hl * f + hw * left,
    ]
    edges = [length, width, length, width]
    corners, surf = [], []
    u0 = 0.0
    for k in range(4):
        a, b = ground[k], ground[(k + 1) % 4]
        corners.append([[*a, base_z], [*b, base_z], [*b, base_z + height], [*a, base_z + height]])
        u1 = u0 + edges[k]
        surf.append([[u0, 0.0], [u1, 0.0], [u1, height], [u0, height]])
        u0 = u1
    top = [[*p, base_z + height] for p in ground]
    corners.append(top)
    surf.append([[0.0, 0.0], [length, 0.0], [length, width], [0.0, width]])
    return _quads(np.array(corners), np.array(surf), material, colour)
