"""The road of ``benchmarks/map_scale.py``: one long rural road (a preset's world with its
centreline drawn ``length_m`` long and unrolled; no scenery is needed without rendering),
connected from end to end, so that fusing by connected areas would fuse all of it; and a fleet
whose drives move out along it as the map grows, so that every stretch is driven about as
often and the mapped road grows from 1 km to its whole length. Nothing here is rendered."""

from __future__ import annotations

from dataclasses import replace
from datetime import timedelta

import numpy as np
from scipy.integrate import cumulative_trapezoid
from scipy.ndimage import uniform_filter1d

from sim.recorder import START, SegmentPlan
from sim.renderer import random_lighting
from sim.road import generate_centreline
from sim.terrain import inner_limits
from sim.trajectory import generate_trajectory
from sim.vehicle import generate_vehicle
from sim.world import World, generate_world

#: Kept clear at both ends of the road (m): a drive's view must not run off it.
END_M = 120.0
#: The drawn road's heading is taken relative to its mean over this length (m).
UNROLL_M = 800.0


def long_world(seed: int, length_m: float, preset: str = "rural") -> World:
    """The preset's world of ``seed`` with its road ``length_m`` long (the rest of the world,
    its scenery and traffic, stays that of the short road: unused without rendering)."""
    world = generate_world(seed, preset)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x10A6]))
    drawn = generate_centreline(rng, replace(world.preset.road, length=length_m))
    # Unrolled: the heading less its mean over UNROLL_M, so that the road keeps its bends but
    # goes on across the country instead of coiling back over itself (a new stretch of road
    # is new map, as the benchmark means it).
    step = float(drawn.s[1] - drawn.s[0])
    heading = drawn.heading - uniform_filter1d(drawn.heading, int(UNROLL_M / step), mode="nearest")
    heading += drawn.heading[0]
    x = cumulative_trapezoid(np.cos(heading), drawn.s, initial=0.0)
    y = cumulative_trapezoid(np.sin(heading), drawn.s, initial=0.0)
    centre = replace(drawn, x=x, y=y, heading=heading, curvature=np.gradient(heading, step))
    return replace(world, centreline=centre, limits=inner_limits(centre), traffic=[])


def growing_fleet(
    world: World, drives: int, vehicles: int, duration_s: float, first_km: float, seed: int
) -> list[tuple[SegmentPlan, float]]:
    """``drives`` segments of ``duration_s`` by ``vehicles`` vehicles, each with the length
    of road mapped once it is in (km): the first ``first_km`` is driven as often as every
    later kilometre will be before the front moves, then it grows evenly to the whole road;
    each drive starts within the last kilometre before that front, in either direction."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5CA1E]))
    fleet = [generate_vehicle(rng, i, 480, 320) for i in range(vehicles)]
    length = world.centreline.length - 2 * END_M
    reach = duration_s * world.preset.speed_mps[1] * 1.1 + 10.0
    warm = max(1, round(drives * first_km * 1000.0 / length))
    out = []
    for k in range(drives):
        grown = max(k - warm + 1, 0) / max(drives - warm, 1)
        front = first_km * 1000.0 + (length - first_km * 1000.0) * grown
        start = END_M + rng.uniform(max(front - reach - 1000.0, 0.0), max(front - reach, 1.0))
        direction = int(rng.choice([-1, 1]))
        s_start = start if direction > 0 else start + reach
        traj = generate_trajectory(rng, world, duration_s + 1.0, direction, s_start)
        plan = SegmentPlan(
            segment_id=f"scale-{k:04d}",
            vehicle=fleet[k % vehicles],
            trajectory=traj,
            lighting=random_lighting(rng),
            times=np.arange(int(duration_s * 10)) / 10.0,
            noise_seed=int(rng.integers(1 << 31)),
            recorded_at=START + timedelta(minutes=20 * k),
        )
        out.append((plan, (END_M + front) / 1000.0))
    return out
