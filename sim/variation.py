"""Domain randomisation of a world, aimed at what real roads look like and the plain worlds lack:
concrete as well as asphalt, worn and faded paint, other countries' dash patterns, tree and
building shadows on the road, and guardrails beside it.

A varied world is still a pure function of its seed: the draws come from their own random
stream, so the plain world of the same seed (what every test and benchmark records) does not
change.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from sim.cross_section import CrossSection
from sim.distractors import draw_distractors
from sim.mesh import Material, Mesh, box, concatenate
from sim.road import Centreline
from sim.terrain import Terrain

#: (dash, gap) metres drawn on top of a preset's own: the US's 3/9, the UK's 2/7 and 4/2
#: (motorway and warning), Germany's 6/12 and 3/6, France's 3/10 and 39/13 (T'3 approach), and
#: raised markers about 1.2 m apart (California's Botts' dots, as on TuSimple's highways).
COUNTRY_DASHES = (
    (3.0, 9.0),
    (2.0, 7.0),
    (4.0, 2.0),
    (6.0, 12.0),
    (3.0, 6.0),
    (3.0, 10.0),
    (39.0, 13.0),
    (0.15, 1.05),
)
GUARDRAIL_SEGMENT_M = 4.0
GUARDRAIL_GREY = np.array([0.55, 0.56, 0.58])
CONCRETE_BARRIER_GREY = np.array([0.62, 0.60, 0.56])


@dataclass(frozen=True)
class WorldVariation:
    concrete: bool  # a concrete pavement (light, with transverse joints) instead of asphalt
    joint_spacing_m: float  # between the concrete slabs' joints
    grey: float  # the pavement's albedo
    wear: float  # how faded the markings are, 0..0.7
    shadow_cover: float  # fraction of the road under tree or building shadow, 0..0.45
    shadow_scale_m: float  # the shadows' size along the road
    dash: tuple[float, float] | None  # a country's dash pattern replacing the preset's
    guardrail_sides: tuple[float, ...]  # +1 left, -1 right of the centreline: guardrails there
    concrete_barrier: bool  # the guardrail is a solid concrete (New Jersey) wall


def draw_variation(seed: int) -> WorldVariation:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xDA7A]))
    concrete = bool(rng.random() < 0.3)
    sides = [(), (1.0,), (-1.0,), (1.0, -1.0)][int(rng.integers(4))]
    return WorldVariation(
        concrete=concrete,
        joint_spacing_m=float(rng.uniform(4.0, 6.5)),
        grey=float(rng.uniform(0.30, 0.46) if concrete else rng.uniform(0.07, 0.24)),
        wear=float(rng.uniform(0.0, 0.7)),
        shadow_cover=float(rng.uniform(0.0, 0.45) if rng.random() < 0.6 else 0.0),
        shadow_scale_m=float(rng.uniform(3.0, 12.0)),
        dash=COUNTRY_DASHES[int(rng.integers(len(COUNTRY_DASHES)))] if rng.random() < 0.5 else None,
        guardrail_sides=sides,
        concrete_barrier=bool(rng.random() < 0.35),
    )


def varied_section(section: CrossSection, v: WorldVariation) -> CrossSection:
    if v.dash is None:
        return section
    return replace(section, dash_length=v.dash[0], gap_length=v.dash[1])


def varied_looks(looks, v: WorldVariation):
    tint = looks.asphalt / max(float(looks.asphalt[0]), 1e-6)
    return replace(
        looks,
        asphalt=tint * v.grey,
        shoulder=tint * v.grey * 1.08,
        wear=v.wear,
        joint_spacing=v.joint_spacing_m if v.concrete else 0.0,
        shadow_cover=v.shadow_cover,
        shadow_scale=v.shadow_scale_m,
    )


def varied_distractors(looks, section: CrossSection, seed: int):
    """``looks`` with a world's hard negatives (``sim.distractors``), from their own stream."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xD157]))
    distractors, walk = draw_distractors(rng, section)
    return replace(looks, distractors=distractors, sidewalk=walk)


def guardrails(
    v: WorldVariation,
    centreline: Centreline,
    section: CrossSection,
    terrain: Terrain,
    sidewalk_m: float = 0.0,
) -> tuple[Mesh, np.ndarray]:
    """Guardrail (or concrete wall) meshes along the chosen sides, just outside the kerb (and
    the sidewalk, ``sidewalk_m`` wide), and the station of each triangle."""
    parts, stations = [], []
    t_off = section.verge_t + sidewalk_m + 0.6
    step = GUARDRAIL_SEGMENT_M
    for side in v.guardrail_sides:
        for s in np.arange(20.0 + 0.5 * step, centreline.length - 20.0, step):
            t = side * t_off
            p = centreline.point(s, t)
            z = float(p[2] + terrain.height(np.array(s), np.array(t)))
            heading = float(centreline.heading_at(s))
            if v.concrete_barrier:
                mesh = box(
                    p, z - 0.1, heading, step, 0.45, 0.9, Material.SIGN, CONCRETE_BARRIER_GREY
                )
            else:
                beam = box(p, z + 0.45, heading, step, 0.12, 0.33, Material.SIGN, GUARDRAIL_GREY)
                post = box(
                    p, z - 0.1, heading, 0.12, 0.12, 0.6, Material.POLE, GUARDRAIL_GREY * 0.8
                )
                mesh = concatenate([beam, post])
            parts.append(mesh)
            stations.append(np.full(len(mesh.triangles), s))
    if not parts:
        return Mesh.empty(), np.zeros(0)
    return concatenate(parts), np.concatenate(stations)
