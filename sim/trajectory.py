"""Trajectories: a vehicle following a lane with variable speed, slowing for bends, and
changing lanes now and then."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter1d

from sim.road import DS
from sim.world import World

DT = 0.01  # s, the dense time step the trajectory is integrated at
LANE_CHANGE_S = 4.0


@dataclass(frozen=True)
class Trajectory:
    """Dense samples ``(N,)`` at ``DT``: station, lateral offset, ENU position of the ego origin
    (the road point below the camera), heading (rad from east) and pitch (rad, nose up)."""

    time: np.ndarray
    s: np.ndarray
    t: np.ndarray
    direction: int
    position: np.ndarray  # (N, 3)
    heading: np.ndarray
    pitch: np.ndarray

    def at(self, time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """ENU position ``(M, 3)``, heading and pitch ``(M,)`` at times ``time_s``."""
        ts = np.atleast_1d(np.asarray(time_s, dtype=float))
        pos = np.stack([np.interp(ts, self.time, self.position[:, d]) for d in range(3)], axis=1)
        return pos, np.interp(ts, self.time, self.heading), np.interp(ts, self.time, self.pitch)

    def T_enu_from_ego(self, time_s: float) -> np.ndarray:
        pos, psi, theta = self.at(time_s)
        return ego_pose(pos[0], float(psi[0]), float(theta[0]))

    def station_at(self, time_s: float) -> float:
        return float(np.interp(time_s, self.time, self.s))


def ego_pose(position: np.ndarray, heading: float, pitch: float) -> np.ndarray:
    """``T_enu_from_ego`` of a vehicle at ``position`` facing ``heading`` with ``pitch``."""
    forward = np.array(
        [np.cos(heading) * np.cos(pitch), np.sin(heading) * np.cos(pitch), np.sin(pitch)]
    )
    right = np.array([np.sin(heading), -np.cos(heading), 0.0])
    up = np.cross(right, forward)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = right, forward, up, position
    return T


def _speed_profile(
    rng, world: World, s_start: float, direction: int, duration: float
) -> np.ndarray:
    """Stations at every ``DT`` of a driver who cruises near a wandering target speed and keeps
    the lateral acceleration in bends below the preset's limit."""
    c, p = world.centreline, world.preset
    v_curve = np.sqrt(p.lateral_accel / np.maximum(np.abs(c.curvature), 1e-6))
    v_cap = minimum_filter1d(v_curve, size=int(60.0 / DS) + 1)  # look ahead and behind 30 m
    n = int(np.ceil(duration / DT)) + 1
    s = np.empty(n)
    s[0] = s_start
    lo, hi = p.speed_mps
    target = rng.uniform(lo, hi)
    v = min(target, float(np.interp(s_start, c.s, v_cap)))
    for k in range(1, n):
        if rng.random() < DT / 8.0:  # a new cruising speed every 8 s on average
            target = rng.uniform(lo, hi)
        cap = max(float(np.interp(s[k - 1], c.s, v_cap)), 5.0)
        goal = min(target, cap)
        v += float(np.clip(goal - v, -2.5 * DT, 1.5 * DT))
        s[k] = s[k - 1] + direction * v * DT
    return s


def _lateral_profile(rng, world: World, direction: int, n: int) -> np.ndarray:
    sec = world.section
    lane = int(rng.integers(sec.lanes_per_direction))
    t = np.empty(n)
    k = 0
    steps = int(LANE_CHANGE_S / DT)
    while k < n:
        hold = int(rng.uniform(6.0, 20.0) / DT)
        t[k : k + hold] = sec.lane_centre(lane, direction)
        k += hold
        if k >= n or sec.lanes_per_direction == 1:
            continue
        new = lane + (
            1
            if lane == 0
            else -1
            if lane == sec.lanes_per_direction - 1
            else int(rng.choice([-1, 1]))
        )
        a, b = sec.lane_centre(lane, direction), sec.lane_centre(new, direction)
        w = 0.5 - 0.5 * np.cos(np.pi * np.arange(steps) / steps)
        t[k : k + steps] = (a + (b - a) * w)[: max(0, min(steps, n - k))]
        k += steps
        lane = new
    sway = 0.08 * np.sin(2 * np.pi * np.arange(n) * DT / rng.uniform(5.0, 12.0))
    return t + sway


def generate_trajectory(
    rng: np.random.Generator, world: World, duration: float, direction: int, s_start: float
) -> Trajectory:
    s = _speed_profile(rng, world, s_start, direction, duration)
    t = _lateral_profile(rng, world, direction, len(s))
    c = world.centreline
    position = c.point(s, t, world.section.surface_height(t))
    vel = np.gradient(position, DT, axis=0)
    heading = np.unwrap(np.arctan2(vel[:, 1], vel[:, 0]))
    pitch = np.arctan2(vel[:, 2], np.hypot(vel[:, 0], vel[:, 1]))
    time = np.arange(len(s)) * DT
    return Trajectory(time, s, t, direction, position, heading, pitch)
