"""Surface appearance: what colour each rendered pixel gets (linear RGB).

All texture lookups use world-fixed surface coordinates; lighting is Lambertian with one sun
and an ambient term, shared by every surface.
"""

from __future__ import annotations

import numpy as np

from sim.distractors import shade_distractors, shade_sidewalk
from sim.markings import Markings, joint_coverage
from sim.mesh import Material
from sim.noise import value_noise
from sim.world import World


def shade_ground(world: World, markings: Markings, material, s, t, fp_across, fp, fp_s):
    """Colour ``(N, 3)`` and label ``(N,)`` of road, curb and verge samples.

    Footprints (m): ``fp_across`` is the pixel's width across the viewing direction (what a
    line along the road is filtered with), ``fp`` an isotropic compromise for textures and
    ``fp_s`` the foreshortened length along the viewing direction (dash ends)."""
    lk, sec = world.looks, world.section
    n = len(s)
    colour = np.empty((n, 3), np.float32)
    label = material.copy()
    fine = lk.fine.sample(s, t, fp)
    coarse = lk.coarse.sample(s * 0.7, t * 1.3, fp, trilinear=False)

    road = material == Material.ASPHALT
    if road.any():
        sr, tr = s[road], t[road]
        base = np.where(
            (np.abs(tr) > sec.lanes_per_direction * sec.lane_width)[:, None],
            lk.shoulder,
            lk.asphalt,
        )
        # Wheel tracks polish the asphalt, the lane centre collects oil.
        lane_pos = np.mod(tr, sec.lane_width) - 0.5 * sec.lane_width
        tracks = np.exp(-(((np.abs(lane_pos) - 0.85) / 0.3) ** 2)) * 0.12
        oil = np.exp(-((lane_pos / 0.35) ** 2)) * 0.10
        patch = np.clip((coarse[road] - 0.12) * 6.0, 0.0, 1.0) * 0.25
        shade = 1.0 + 0.9 * fine[road] + tracks - oil - patch
        if lk.joint_spacing > 0:  # concrete slabs: a dark sealed joint every few metres
            shade = shade - 0.45 * joint_coverage(sr, lk.joint_spacing, 0.02, fp_s[road])
        if lk.distractors:
            shade = shade * shade_distractors(lk.distractors, sr, tr, fp_across[road], fp_s[road])
        col = base * shade[:, None]
        paint_cov, yellow = markings.coverage(sr, tr, fp_across[road], fp_s[road])
        worn = 1.0 - lk.wear * np.clip(fine[road] * 4.0 + 0.5, 0.0, 1.0)
        cov = paint_cov * worn
        # Most road pixels carry no paint: blend only where some is.
        m = cov > 0
        paint = np.where(yellow[m, None], lk.yellow, lk.white) * (1.0 + 0.3 * fine[road][m, None])
        col[m] += (paint - col[m]) * cov[m, None]
        colour[road] = col
        lab = label[road]
        lab[paint_cov > 0.5] = Material.MARKING
        label[road] = lab
    curb = material == Material.CURB
    if curb.any():
        colour[curb] = lk.curb * (1.0 + 0.8 * fine[curb])[:, None]
    verge = material == Material.VERGE
    if verge.any():
        mix = np.clip(coarse[verge] * 3.0 + 0.5, 0.0, 1.0)[:, None]
        col = lk.verge + (lk.verge_dry - lk.verge) * mix
        detail = lk.fine.sample(s[verge] * 0.37, t[verge] * 0.37, fp[verge] * 0.37)
        col = col * (1.0 + 1.4 * detail + 0.6 * fine[verge])[:, None]
        if lk.sidewalk.width > 0:
            beyond = np.abs(t[verge]) - sec.verge_t
            on, grey = shade_sidewalk(lk.sidewalk, s[verge], beyond, fp_across[verge], fp_s[verge])
            tint = lk.curb / float(lk.curb.mean())
            walk = grey[:, None] * tint * (1.0 + 0.5 * fine[verge])[:, None]
            col[on] = walk[on]
        colour[verge] = col
    if lk.shadow_cover > 0:
        colour *= 1.0 - 0.5 * shadow(lk.shadow_cover, lk.shadow_scale, s, t, world.seed)[:, None]
    return colour, label


def shadow(cover: float, scale: float, s: np.ndarray, t: np.ndarray, seed: int) -> np.ndarray:
    """How much of the sun is blocked at ground points ``(s, t)``: soft-edged blobs of tree
    and building shade, fixed in the world, covering about ``cover`` of the ground."""
    n = value_noise(s / scale + 17.0, t / (0.6 * scale) + 5.0, seed + 4242)
    return np.clip((n - (1.0 - cover)) / 0.05, 0.0, 1.0).astype(np.float32)


def shade_objects(world: World, material, albedo, u, v, fp):
    """Colour ``(N, 3)`` of object samples from per-triangle albedo and face coordinates."""
    lk = world.looks
    detail = lk.fine.sample(u * 0.5, v * 0.5, fp * 0.5)
    colour = albedo * (1.0 + 0.6 * detail)[:, None]
    building = material == Material.BUILDING
    if building.any():
        ub, vb = u[building], v[building]
        window = (
            (np.mod(ub, 3.0) > 0.9)
            & (np.mod(ub, 3.0) < 2.1)
            & (np.mod(vb, 3.2) > 1.0)
            & (np.mod(vb, 3.2) < 2.3)
            & (vb > 1.0)
        )
        glass = np.array([0.12, 0.15, 0.2], np.float32) * (1.0 + 2.0 * detail[building])[:, None]
        cb = colour[building]
        cb[window] = glass[window]
        colour[building] = cb
    foliage = material == Material.FOLIAGE
    if foliage.any():
        leaves = lk.coarse.sample(u[foliage] * 4.0, v[foliage] * 4.0, fp[foliage] * 4.0)
        colour[foliage] *= (1.0 + 1.5 * leaves + 0.8 * detail[foliage])[:, None]
    return colour


class Sky:
    """Sky gradient and a distant ridge line, both at infinity (so fixed in direction)."""

    RESOLUTION = 4096  # azimuth samples of the ridge line

    def __init__(self, world: World):
        self.looks = world.looks
        az = np.linspace(-np.pi, np.pi, self.RESOLUTION, dtype=np.float32)
        zero = np.zeros_like(az)
        self.ridge = np.radians(
            0.4
            + 2.5 * value_noise(az * 5.0 + 40.0, zero, world.seed + 11)
            + 0.8 * value_noise(az * 23.0 + 40.0, zero, world.seed + 12)
        ).astype(np.float32)

    def shade(self, rays_enu: np.ndarray) -> np.ndarray:
        lk = self.looks
        up = np.clip(rays_enu[:, 2], -1.0, 1.0)
        elevation = np.arcsin(up)
        azimuth = np.arctan2(rays_enu[:, 1], rays_enu[:, 0])
        w = np.sqrt(np.clip(elevation / (np.pi / 2), 0.0, 1.0))[:, None]
        sky = lk.sky_horizon + (lk.sky_zenith - lk.sky_horizon) * w
        k = ((azimuth + np.pi) * ((self.RESOLUTION - 1) / (2 * np.pi))).astype(np.int32)
        hills = elevation < self.ridge[k]
        if hills.any():
            a, e = azimuth[hills] * 400.0, elevation[hills] * 400.0
            tex = lk.coarse.sample(a, e, np.full(a.shape, 0.5, np.float32))
            sky[hills] = lk.distant_hills * (1.0 + 0.8 * tex)[:, None]
        return sky.astype(np.float32)
