"""Hard negatives: things along a real road that look like lane lines and are not.

On real footage the lane network draws lines along sealed cracks, the seams between paving
passes, the scars of removed (ghost) paint, repair strips, and beyond the kerb along the edges
and joints of a concrete or brick sidewalk. The plain worlds have none of them, so a network
trained there learns that any long line on a road is paint. A varied world draws a few of
each (``draw_distractors``); ``shade_distractors`` darkens or lightens the asphalt under them
and ``shade_sidewalk`` paves the verge next to the kerb. None of them is ever a lane in the
truth or the label, and none touches a true line's paint.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from sim.cross_section import CrossSection
from sim.markings import band_coverage, dash_coverage, joint_coverage

BRICK_M = (0.22, 0.11)  # a paver's length along the pavement and its width
CLEARANCE_M = 0.25  # between a distractor's edge and the nearest paint


class Kind(IntEnum):
    CRACK = 0  # sealed: dark, narrow, meandering
    SEAM = 1  # a step in brightness between two paving passes
    GHOST = 2  # removed paint: a faint stripe beside today's line, solid or dashed
    REPAIR = 3  # a strip of newer (mostly darker) asphalt along a trench


@dataclass(frozen=True)
class Distractor:
    kind: Kind
    t: float  # m left of the centreline, its mean offset
    width: float  # m across (a seam's ramp width)
    contrast: float  # relative brightness change, negative darkens
    wobble: float  # m amplitude of its lateral meander
    wavelength: float  # m of that meander
    phase: float  # rad of the meander; also sets where a ghost's old dashes start
    dash: tuple[float, float] | None  # a ghost line's old (dash, gap), None: continuous


@dataclass(frozen=True)
class Sidewalk:
    width: float  # m of pavement beyond the kerb; 0: none (the verge starts at the kerb)
    brick: bool  # small pavers instead of concrete slabs
    joint_m: float  # between a concrete sidewalk's transverse joints
    grey: float  # its albedo


NO_SIDEWALK = Sidewalk(0.0, False, 1.5, 0.4)
_WIDTHS = {Kind.CRACK: (0.03, 0.10), Kind.SEAM: (0.01, 0.05), Kind.GHOST: (0.10, 0.18),
           Kind.REPAIR: (0.3, 1.2)}  # fmt: skip


def draw_distractors(
    rng: np.random.Generator, section: CrossSection
) -> tuple[tuple[Distractor, ...], Sidewalk]:
    """One to five distractors on the asphalt of ``section``, each at least ``CLEARANCE_M``
    from every stripe's paint (meander and widths included), and a sidewalk (half of worlds)."""
    all_lines = section.lines()
    paint = np.array([ln.t + st.offset for ln in all_lines for st in ln.stripes])  # centres
    lines = np.array([ln.t for ln in all_lines])
    edge = section.edge_t
    out: list[Distractor] = []
    n = int(rng.integers(1, 6))
    for _ in range(n * 4):
        if len(out) == n:
            break
        kind = Kind(int(rng.integers(4)))
        if kind == Kind.GHOST:  # old paint, shifted from where a line is now
            t = float(rng.choice(lines) + rng.choice([-1, 1]) * rng.uniform(0.3, 1.6))
        else:
            t = float(rng.uniform(-edge + 0.2, edge - 0.2))
        wobble = float(rng.uniform(0.02, 0.25) if kind == Kind.CRACK else rng.uniform(0, 0.04))
        width = float(rng.uniform(*_WIDTHS[kind]))
        reach = wobble + 0.5 * width + 0.5 * section.marking_width + CLEARANCE_M
        if np.min(np.abs(paint - t)) < reach or abs(t) + 0.5 * width > edge:
            continue
        sign = -1.0 if kind in (Kind.CRACK, Kind.REPAIR) and rng.random() < 0.8 else 1.0
        strong = kind == Kind.CRACK
        contrast = sign * float(rng.uniform(0.4, 0.8) if strong else rng.uniform(0.1, 0.4))
        dash = None
        if kind == Kind.GHOST and rng.random() < 0.5:
            dash = (float(rng.uniform(2.0, 6.0)), float(rng.uniform(4.0, 12.0)))
        wavelength, phase = float(rng.uniform(8.0, 40.0)), float(rng.uniform(0.0, 2 * np.pi))
        out.append(Distractor(kind, t, width, contrast, wobble, wavelength, phase, dash))
    has_walk = rng.random() < 0.5
    walk = Sidewalk(
        width=float(rng.uniform(1.2, 4.0)) if has_walk else 0.0,
        brick=bool(rng.random() < 0.35),
        joint_m=float(rng.uniform(1.2, 2.5)),
        grey=float(rng.uniform(0.3, 0.55)),
    )
    return tuple(out), walk


def shade_distractors(
    distractors: tuple[Distractor, ...],
    s: np.ndarray,
    t: np.ndarray,
    fp_across: np.ndarray,
    fp_s: np.ndarray,
) -> np.ndarray:
    """The factor ``(N,)`` each asphalt sample's brightness is multiplied by."""
    f = np.ones(np.shape(t), np.float32)
    fpa = np.maximum(fp_across, 1e-3)
    for d in distractors:
        centre = d.t + d.wobble * np.sin(s / d.wavelength * 2 * np.pi + d.phase)
        dt = t - centre
        if d.kind == Kind.SEAM:  # a step: the left side older, a touch brighter or darker
            cov = np.clip(dt / np.maximum(fpa, d.width) + 0.5, 0.0, 1.0)
        else:
            cov = band_coverage(np.abs(dt), 0.5 * d.width, fpa)
        if d.dash is not None:
            period = d.dash[0] + d.dash[1]
            cov = cov * dash_coverage(np.mod(s + d.phase * 10.0, period), d.dash[0], period, fp_s)
        f *= 1.0 + d.contrast * cov
    return f


def shade_sidewalk(
    walk: Sidewalk, s: np.ndarray, beyond: np.ndarray, fp_across: np.ndarray, fp_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Which verge samples ``beyond`` metres past the kerb are sidewalk, and their grey level:
    joints and paver edges darker, filtered over the footprints (``fp_s`` along the road,
    ``fp_across`` across it); pavers fade to their mean once a pixel spans several."""
    on = beyond < walk.width
    if not walk.brick:
        return on, (walk.grey * (1.0 - 0.5 * joint_coverage(s, walk.joint_m, 0.01, fp_s)))
    length, width = BRICK_M
    row = np.floor(beyond / width)
    u = np.mod(s + 0.5 * length * np.mod(row, 2), length)
    ends = band_coverage(np.minimum(u, length - u), 0.006, np.maximum(fp_s, 1e-3))
    dv = 0.5 * width - np.abs(np.mod(beyond, width) - 0.5 * width)
    sides = band_coverage(dv, 0.006, np.maximum(fp_across, 1e-3))
    # Fade to the pattern's mean (joints about 15 % of the area, no row tint) as pixels grow
    # from a third of a paver to two pavers.
    fade = np.clip((np.maximum(fp_s, fp_across) - width / 3) / (2 * width), 0.0, 1.0)
    gap = (1.0 - fade) * np.maximum(ends, sides) + fade * 0.15
    tint = 1.0 + (1.0 - fade) * 0.15 * np.cos(row * 2.3)
    return on, (walk.grey * (1.0 - 0.45 * gap) * tint).astype(np.float32)
