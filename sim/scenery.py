"""Static scenery beside the road: poles, signs, buildings, trees, billboards, parked cars."""

from __future__ import annotations

import numpy as np

from sim.cross_section import CrossSection
from sim.mesh import Material, Mesh, box, concatenate, frustum
from sim.presets import Preset
from sim.road import Centreline
from sim.terrain import Terrain

BUILDING_COLOURS = np.array(
    [
        [0.62, 0.55, 0.45],
        [0.55, 0.30, 0.25],
        [0.70, 0.70, 0.68],
        [0.45, 0.42, 0.40],
        [0.80, 0.75, 0.62],
        [0.35, 0.38, 0.45],
    ]
)
CAR_COLOURS = np.array(
    [
        [0.75, 0.75, 0.78],
        [0.08, 0.08, 0.09],
        [0.55, 0.06, 0.05],
        [0.10, 0.18, 0.45],
        [0.85, 0.85, 0.85],
        [0.30, 0.32, 0.30],
        [0.60, 0.50, 0.20],
    ]
)


class _Placer:
    """Places objects at (s, t) on the ground, avoiding the inside of tight bends."""

    def __init__(self, centreline: Centreline, terrain: Terrain, limits: np.ndarray):
        self.c, self.terrain, self.limits = centreline, terrain, limits

    def ok(self, s: float, t: float) -> bool:
        if not 20.0 < s < self.c.length - 20.0:
            return False
        inner = np.sign(t) == np.sign(self.c.curvature_at(s))
        return not inner or abs(t) < 0.8 * float(np.interp(s, self.c.s, self.limits))

    def ground(self, s: float, t: float) -> tuple[np.ndarray, float, float]:
        """ENU position, ground height and road heading at (s, t)."""
        p = self.c.point(s, t)
        z = float(p[2] + self.terrain.height(np.array(s), np.array(t)))
        return p, z, float(self.c.heading_at(s))


def _stations(rng: np.random.Generator, length: float, per_100m: float) -> np.ndarray:
    n = rng.poisson(per_100m * length / 100.0)
    return np.sort(rng.uniform(0.0, length, n))


def generate_scenery(
    rng: np.random.Generator,
    preset: Preset,
    centreline: Centreline,
    section: CrossSection,
    terrain: Terrain,
    limits: np.ndarray,
) -> tuple[Mesh, np.ndarray]:
    """The scenery mesh and, per triangle, the station (m) of the object it belongs to."""
    placer = _Placer(centreline, terrain, limits)
    e = section.verge_t
    parts: list[Mesh] = []
    stations: list[float] = []  # the station each part stands at
    length = centreline.length
    for side in (1.0, -1.0):
        if preset.pole_spacing:
            s0 = rng.uniform(0, preset.pole_spacing)
            for s in np.arange(s0, length, preset.pole_spacing):
                t = side * (e + rng.uniform(0.8, 1.6))
                if not placer.ok(s, t):
                    continue
                p, z, h = placer.ground(s, t)
                tall = rng.uniform(5.0, 9.0)
                grey = rng.uniform(0.35, 0.6)
                stations.append(s)
                parts.append(
                    frustum(
                        p,
                        z - 0.2,
                        z + tall,
                        0.09,
                        0.07,
                        6,
                        Material.POLE,
                        [grey, grey, grey * 1.02],
                    )
                )
                if rng.random() < 0.3:
                    panel = [rng.uniform(0.6, 0.95), rng.uniform(0.1, 0.8), rng.uniform(0.1, 0.3)]
                    sign_p = centreline.point(s, t - side * 0.6)
                    stations.append(s)
                    parts.append(
                        box(sign_p, z + tall * 0.45, h, 0.05, 0.9, 0.7, Material.SIGN, panel)
                    )
        for s in _stations(rng, length, preset.building_density):
            depth, width = rng.uniform(6.0, 16.0), rng.uniform(6.0, 20.0)
            t = side * (e + rng.uniform(4.0, 12.0) + 0.5 * depth)
            if not placer.ok(s, t):
                continue
            p, z, h = placer.ground(s, t)
            colour = BUILDING_COLOURS[rng.integers(len(BUILDING_COLOURS))] * rng.uniform(0.85, 1.1)
            stations.append(s)
            parts.append(
                box(
                    p,
                    z - 0.5,
                    h + rng.normal(0, 0.05),
                    width,
                    depth,
                    rng.uniform(4.0, 18.0),
                    Material.BUILDING,
                    np.clip(colour, 0, 1),
                )
            )
        for s in _stations(rng, length, preset.tree_density):
            t = side * (e + rng.uniform(2.5, 40.0))
            if not placer.ok(s, t):
                continue
            p, z, _ = placer.ground(s, t)
            trunk = rng.uniform(1.5, 3.0)
            crown = rng.uniform(4.0, 10.0)
            r = rng.uniform(1.2, 3.2)
            stations.append(s)
            parts.append(
                frustum(
                    p,
                    z - 0.2,
                    z + trunk,
                    0.18,
                    0.14,
                    5,
                    Material.TRUNK,
                    [0.30, 0.22, 0.15],
                    cap=False,
                )
            )
            green = np.array(
                [rng.uniform(0.10, 0.25), rng.uniform(0.28, 0.45), rng.uniform(0.08, 0.18)]
            )
            stations.append(s)
            parts.append(
                frustum(
                    p,
                    z + trunk,
                    z + trunk + crown,
                    r,
                    0.15,
                    7,
                    Material.FOLIAGE,
                    green,
                    phase=rng.uniform(0, 6.3),
                )
            )
        for s in _stations(rng, length, preset.billboard_density):
            t = side * (e + rng.uniform(4.0, 10.0))
            if not placer.ok(s, t):
                continue
            p, z, h = placer.ground(s, t)
            colour = rng.uniform(0.2, 0.95, 3)
            stations.append(s)
            parts.append(box(p, z + 3.0, h + side * 0.3, 0.2, 6.0, 3.0, Material.SIGN, colour))
            for leg in (-2.0, 2.0):
                lp = centreline.point(s + leg, t)
                stations.append(s)
                parts.append(
                    frustum(
                        lp,
                        z - 0.2,
                        z + 3.0,
                        0.12,
                        0.12,
                        4,
                        Material.POLE,
                        [0.4, 0.4, 0.4],
                        cap=False,
                    )
                )
        for s in _stations(rng, length, preset.parked_density):
            t = side * (section.edge_t - 1.0)
            if not placer.ok(s, t):
                continue
            stations.append(s)
            parts.append(
                car_mesh(
                    rng,
                    centreline.point(s, t),
                    placer.ground(s, t)[1],
                    float(centreline.heading_at(s)),
                )
            )
    mesh = concatenate(parts)
    per_triangle = np.repeat(stations, [len(m.triangles) for m in parts])
    return mesh, per_triangle


def car_mesh(rng: np.random.Generator, position: np.ndarray, base_z: float, heading: float) -> Mesh:
    """A simple two-box car: body and cabin."""
    colour = CAR_COLOURS[rng.integers(len(CAR_COLOURS))]
    length, width = rng.uniform(4.0, 5.0), rng.uniform(1.7, 1.95)
    body = box(position, base_z + 0.25, heading, length, width, 0.8, Material.VEHICLE, colour)
    cabin = box(
        position,
        base_z + 1.05,
        heading,
        0.55 * length,
        0.92 * width,
        0.5,
        Material.VEHICLE,
        colour * 0.4,
    )
    return concatenate([body, cabin])
