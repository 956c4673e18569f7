"""Hard negatives: things along a real road that look like lane lines and are not.

Real footage shows the lane network lines the shipped network takes for markings: sealed
cracks, the seams between paving passes, the scars of removed (ghost) paint, repair strips,
and beyond the kerb the edges and joints of a concrete or brick pavement. The plain worlds have
none of them, so a network trained there learns that any long line on a road is paint. A varied
world draws a few of each (``draw_distractors``) and ``shade_distractors`` darkens or lightens
the road and verge under them; none of them is ever a lane in the truth or the label.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CRACK, SEAM, GHOST, REPAIR = 0, 1, 2, 3
BRICK_M = (0.22, 0.11)  # a paver's length along the pavement and its width


@dataclass(frozen=True)
class Distractor:
    kind: int  # CRACK, SEAM, GHOST or REPAIR
    t: float  # m left of the centreline, its mean offset
    width: float  # m across (a seam's ramp width)
    contrast: float  # relative brightness change, negative darkens
    wobble: float  # m amplitude of its lateral meander
    wavelength: float  # m of that meander
    phase: float
    dash: tuple[float, float] | None  # a ghost line's old dash pattern, None: continuous


@dataclass(frozen=True)
class Sidewalk:
    width: float  # m of pavement beyond the kerb; 0: none (the verge starts at the kerb)
    brick: bool  # small pavers instead of concrete slabs
    joint_m: float  # between a concrete sidewalk's transverse joints
    grey: float  # its albedo


NO_SIDEWALK = Sidewalk(0.0, False, 1.5, 0.4)


def draw_distractors(rng: np.random.Generator, lane_t: np.ndarray, edge_t: float):
    """A few distractors on a road whose lines lie at ``lane_t`` and whose asphalt ends at
    ``+-edge_t``, and a sidewalk. Each is kept off the true lines by at least 0.25 m."""
    out: list[Distractor] = []
    n = int(rng.integers(1, 6))
    for _ in range(n * 4):
        if len(out) == n:
            break
        kind = int(rng.integers(4))
        if kind == GHOST:  # old paint, shifted from where the lines are now
            t = float(rng.choice(lane_t) + rng.choice([-1, 1]) * rng.uniform(0.3, 1.6))
        else:
            t = float(rng.uniform(-edge_t + 0.2, edge_t - 0.2))
        wobble = float(rng.uniform(0.02, 0.25)) if kind == CRACK else float(rng.uniform(0, 0.04))
        if np.min(np.abs(lane_t - t)) < 0.25 + wobble or abs(t) > edge_t - 0.1:
            continue
        width = {
            CRACK: rng.uniform(0.03, 0.10),
            SEAM: rng.uniform(0.01, 0.05),
            GHOST: rng.uniform(0.10, 0.18),
            REPAIR: rng.uniform(0.3, 1.2),
        }[kind]
        sign = -1.0 if kind in (CRACK, REPAIR) and rng.random() < 0.8 else 1.0
        contrast = sign * float(rng.uniform(0.4, 0.8) if kind == CRACK else rng.uniform(0.1, 0.4))
        dash = None
        if kind == GHOST and rng.random() < 0.5:
            dash = (float(rng.uniform(2.0, 6.0)), float(rng.uniform(4.0, 12.0)))
        out.append(
            Distractor(
                kind,
                t,
                float(width),
                contrast,
                wobble,
                float(rng.uniform(8.0, 40.0)),
                float(rng.uniform(0.0, 2 * np.pi)),
                dash,
            )
        )
    has_walk = rng.random() < 0.5
    walk = Sidewalk(
        width=float(rng.uniform(1.2, 4.0)) if has_walk else 0.0,
        brick=bool(rng.random() < 0.35),
        joint_m=float(rng.uniform(1.2, 2.5)),
        grey=float(rng.uniform(0.3, 0.55)),
    )
    return tuple(out), walk


def _box(d: np.ndarray, half: float, fp: np.ndarray) -> np.ndarray:
    """Coverage of a band of half-width ``half`` at distance ``d``, box-filtered over ``fp``."""
    return np.clip((half - d) / fp + 0.5, 0.0, 1.0)


def shade_distractors(distractors, s, t, fp_across, fp_s) -> np.ndarray:
    """The factor ``(N,)`` each road sample's brightness is multiplied by."""
    f = np.ones(np.shape(t), np.float32)
    fpa = np.maximum(fp_across, 1e-3)
    for d in distractors:
        centre = d.t + d.wobble * np.sin(s / d.wavelength * 2 * np.pi + d.phase)
        dt = t - centre
        if d.kind == SEAM:  # a step: one side older, a touch brighter or darker
            cov = np.clip(dt / np.maximum(fpa, d.width) + 0.5, 0.0, 1.0)
        else:
            cov = _box(np.abs(dt), 0.5 * d.width, fpa)
        if d.dash is not None:
            u = np.mod(s + d.phase * 10.0, d.dash[0] + d.dash[1])
            inside = np.where(u <= d.dash[0], np.minimum(u, d.dash[0] - u), -1.0)
            cov = cov * np.clip(inside / np.maximum(fp_s, 1e-3) + 0.5, 0.0, 1.0)
        f *= 1.0 + d.contrast * cov
    return f


def shade_sidewalk(walk: Sidewalk, s, beyond, fp) -> tuple[np.ndarray, np.ndarray]:
    """Where verge samples ``beyond`` metres past the kerb are sidewalk, and their grey level
    (joints and paver edges darker, filtered over the footprint ``fp``)."""
    on = beyond < walk.width
    if walk.brick:
        length, width = BRICK_M
        row = np.floor(beyond / width)
        u = np.mod(s + 0.5 * length * np.mod(row, 2), length)
        du = np.minimum(u, length - u)
        dv = np.abs(np.mod(beyond, width) - 0.5 * width)
        gap = np.maximum(_box(du, 0.006, fp), _box(0.5 * width - dv, 0.006, fp))
        # Below a paver the pattern is grey mush: let it fade to its mean.
        gap = np.where(fp > 0.5 * width, 0.12, gap)
        grey = walk.grey * (1.0 - 0.45 * gap) * (1.0 + 0.15 * np.cos(row * 2.3))
    else:
        d = np.abs(np.mod(s + 0.5 * walk.joint_m, walk.joint_m) - 0.5 * walk.joint_m)
        grey = walk.grey * (1.0 - 0.5 * _box(d, 0.01, fp))
    return on, grey.astype(np.float32)
