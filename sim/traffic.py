"""Other vehicles driving along the lanes at constant speed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.cross_section import CrossSection
from sim.mesh import Mesh, concatenate
from sim.presets import Preset
from sim.road import Centreline
from sim.scenery import car_mesh


@dataclass(frozen=True)
class MovingVehicle:
    s0: float  # m, station at time 0
    t: float  # m, lane offset
    direction: int  # +1 towards increasing s
    speed_mps: float
    template: Mesh  # in vehicle coordinates: x forward, y left, z up, origin on the ground

    def station(self, time_s: float) -> float:
        return self.s0 + self.direction * self.speed_mps * time_s


def generate_traffic(
    rng: np.random.Generator, preset: Preset, centreline: Centreline, section: CrossSection
) -> list[MovingVehicle]:
    vehicles = []
    for direction in (1, -1):
        n = rng.poisson(preset.traffic_density * centreline.length / 100.0)
        for s0 in rng.uniform(0.0, centreline.length, n):
            lane = int(rng.integers(section.lanes_per_direction))
            template = car_mesh(rng, np.zeros(3), 0.0, 0.0)
            speed = rng.uniform(*preset.speed_mps) * rng.uniform(0.8, 1.1)
            vehicles.append(
                MovingVehicle(
                    float(s0),
                    section.lane_centre(lane, direction),
                    direction,
                    float(speed),
                    template,
                )
            )
    return vehicles


def traffic_mesh(
    vehicles: list[MovingVehicle],
    centreline: Centreline,
    time_s: float,
    near_s: float,
    radius: float,
) -> Mesh:
    """The vehicles within ``radius`` metres of station ``near_s`` at ``time_s``, in ENU."""
    parts = []
    for v in vehicles:
        s = v.station(time_s)
        if not (0.0 < s < centreline.length) or abs(s - near_s) > radius:
            continue
        heading = float(centreline.heading_at(s)) + (0.0 if v.direction > 0 else np.pi)
        origin = centreline.point(s, v.t)
        c, sn = np.cos(heading), np.sin(heading)
        R = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
        m = v.template
        parts.append(Mesh(m.vertices @ R.T + origin, m.surface, m.triangles, m.material, m.colour))
    return concatenate(parts)
