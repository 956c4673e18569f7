"""A generated world: one road with its cross-section, terrain, scenery, traffic and looks.

A world is a pure function of ``(seed, preset)``; many segments can be recorded in it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.geodesy import LocalENU
from sim.cross_section import CrossSection
from sim.distractors import NO_SIDEWALK, Distractor, Sidewalk
from sim.mesh import Mesh, concatenate
from sim.presets import PRESETS, Preset
from sim.road import Centreline, generate_centreline
from sim.scenery import generate_scenery
from sim.terrain import Terrain, inner_limits
from sim.texture import MipTexture
from sim.traffic import MovingVehicle, generate_traffic
from sim.variation import (
    draw_variation,
    guardrails,
    varied_distractors,
    varied_looks,
    varied_section,
)


@dataclass(frozen=True)
class Looks:
    """Colours and textures of a world (linear RGB)."""

    asphalt: np.ndarray  # (3,)
    shoulder: np.ndarray
    verge: np.ndarray
    verge_dry: np.ndarray
    curb: np.ndarray
    white: np.ndarray
    yellow: np.ndarray
    sky_horizon: np.ndarray
    sky_zenith: np.ndarray
    distant_hills: np.ndarray
    fine: MipTexture  # asphalt grain and object detail
    coarse: MipTexture  # patches, wear, verge patterns
    wear: float  # how faded the markings are, 0..0.5 (0..0.7 in a varied world)
    joint_spacing: float = 0.0  # m between a concrete pavement's joints; 0: asphalt
    shadow_cover: float = 0.0  # fraction of the road in tree or building shadow
    shadow_scale: float = 6.0  # m, the shadows' size along the road
    distractors: tuple[Distractor, ...] = ()  # cracks, seams, ghost paint, repair strips
    sidewalk: Sidewalk = NO_SIDEWALK  # a pavement beyond the kerb


@dataclass(frozen=True)
class World:
    seed: int
    preset: Preset
    enu: LocalENU
    centreline: Centreline
    section: CrossSection
    terrain: Terrain
    limits: np.ndarray  # per centreline sample: largest |t| inside a bend (see sim.terrain)
    scenery: Mesh
    scenery_station: np.ndarray  # (T,) station of the object each scenery triangle belongs to
    traffic: list[MovingVehicle]
    looks: Looks


def _looks(rng: np.random.Generator) -> Looks:
    grey = rng.uniform(0.14, 0.22)
    return Looks(
        asphalt=np.array([grey, grey, grey * rng.uniform(1.0, 1.08)]),
        shoulder=np.array([grey, grey, grey]) * rng.uniform(1.05, 1.25),
        verge=np.array([rng.uniform(0.10, 0.18), rng.uniform(0.22, 0.32), rng.uniform(0.06, 0.1)]),
        verge_dry=np.array(
            [rng.uniform(0.3, 0.4), rng.uniform(0.28, 0.36), rng.uniform(0.15, 0.2)]
        ),
        curb=np.array([0.55, 0.55, 0.52]) * rng.uniform(0.8, 1.1),
        white=np.array([0.85, 0.85, 0.82]) * rng.uniform(0.85, 1.0),
        yellow=np.array([0.85, 0.62, 0.08]) * rng.uniform(0.85, 1.0),
        sky_horizon=np.array([0.78, 0.84, 0.90]) * rng.uniform(0.9, 1.05),
        sky_zenith=np.array([0.25, 0.45, 0.80]) * rng.uniform(0.8, 1.1),
        distant_hills=np.array([0.35, 0.42, 0.45]) * rng.uniform(0.8, 1.1),
        fine=MipTexture(512, 0.012, int(rng.integers(1 << 30))),
        coarse=MipTexture(256, 0.25, int(rng.integers(1 << 30))),
        wear=float(rng.uniform(0.0, 0.35)),
    )


def generate_world(seed: int, preset: str = "rural", varied: bool = False) -> World:
    """The world of ``(seed, preset)``; ``varied`` adds the domain randomisation of
    ``sim.variation`` (drawn from its own stream: the plain world stays the same)."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
    p = PRESETS[preset]
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5157]))
    centreline = generate_centreline(rng, p.road)
    dash, gap = p.dash_pattern[rng.integers(len(p.dash_pattern))]
    section = CrossSection(
        lanes_per_direction=int(
            rng.integers(p.lanes_per_direction[0], p.lanes_per_direction[1] + 1)
        ),
        lane_width=float(rng.uniform(*p.lane_width)),
        shoulder_width=float(rng.uniform(*p.shoulder_width)),
        marking_width=float(rng.uniform(*p.marking_width)),
        dash_length=float(dash),
        gap_length=float(gap),
        centre_style=int(p.centre_styles[rng.integers(len(p.centre_styles))]),
    )
    terrain = Terrain(
        section, int(rng.integers(1 << 30)), p.relief, float(rng.uniform(-0.05, 0.25))
    )
    limits = inner_limits(centreline)
    scenery, scenery_station = generate_scenery(rng, p, centreline, section, terrain, limits)
    traffic = generate_traffic(rng, p, centreline, section)
    lat, lon, h = p.anchor
    enu = LocalENU(lat + rng.uniform(-0.05, 0.05), lon + rng.uniform(-0.05, 0.05), h)
    looks = _looks(rng)
    if varied:
        v = draw_variation(seed)
        section, looks = varied_section(section, v), varied_looks(looks, v)
        looks = varied_distractors(looks, section, seed)
        rails, rail_station = guardrails(v, centreline, section, terrain, looks.sidewalk.width)
        scenery = concatenate([scenery, rails])
        scenery_station = np.concatenate([scenery_station, rail_station])
    return World(
        seed,
        p,
        enu,
        centreline,
        section,
        terrain,
        limits,
        scenery,
        scenery_station,
        traffic,
        looks,
    )
