"""The ground mesh seen from one camera position: the road corridor as an (s, t) grid.

Station rows come from fixed global lattices (0.5 m near the camera, up to 4 m far away), so
each row lies at the same place in the world in every frame that uses it.
"""

from __future__ import annotations

import numpy as np

from sim.mesh import Material, Mesh
from sim.terrain import clamp_offsets
from sim.world import World

#: (from, to, spacing) in metres ahead of the camera.
STATION_BANDS = ((-1.0, 20.0, 0.5), (20.0, 60.0, 1.0), (60.0, 120.0, 2.0), (120.0, 260.0, 4.0))
VIEW_RANGE = STATION_BANDS[-1][1]


def ground_stations(s_camera: float, direction: int, length: float) -> np.ndarray:
    rows = []
    for near, far, step in STATION_BANDS:
        a, b = sorted((s_camera + direction * near, s_camera + direction * far))
        rows.append(np.arange(np.ceil(a / step), np.floor(b / step) + 1) * step)
    s = np.unique(np.concatenate(rows))
    return s[(s >= 0.0) & (s <= length)]


def ground_mesh(world: World, s_camera: float, direction: int) -> Mesh:
    c, sec = world.centreline, world.section
    s = ground_stations(s_camera, direction, c.length)
    offsets = sec.mesh_offsets()
    S, T = np.meshgrid(s, offsets, indexing="ij")
    T = clamp_offsets(c, world.limits, S, T)
    Z = world.terrain.height(S, T)
    vertices = c.point(S, T, Z).reshape(-1, 3)
    surface = np.stack([S, T], axis=-1).reshape(-1, 2)
    ns, nt = S.shape
    i, j = np.meshgrid(np.arange(ns - 1), np.arange(nt - 1), indexing="ij")
    a = (i * nt + j).ravel()
    b, cc, d = a + nt, a + nt + 1, a + 1
    triangles = np.concatenate([np.stack([a, b, cc], 1), np.stack([a, cc, d], 1)])
    t_mid = np.abs(0.5 * (offsets[:-1] + offsets[1:]))
    column = np.where(
        t_mid < sec.edge_t,
        Material.ASPHALT,
        np.where(t_mid < sec.verge_t, Material.CURB, Material.VERGE),
    ).astype(np.uint8)
    material = np.tile(np.broadcast_to(column, (ns - 1, nt - 1)).ravel(), 2)
    colour = np.zeros((len(triangles), 3), np.float32)
    return Mesh(vertices, surface, triangles, material, colour)
