"""A GPS track, with times relative to the first video frame, and what training and mapping
need from it: positions, distances and turns at any time. ``geometry.gps_files`` reads the
file formats vehicles upload."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.geodesy import LocalENU

COURSE_WINDOW_S = 1.0


@dataclass(frozen=True)
class GpsTrack:
    t: np.ndarray  # (N,) seconds from the first video frame, increasing
    lat: np.ndarray  # degrees
    lon: np.ndarray
    alt: np.ndarray  # metres (nan where unknown)
    speed_mps: np.ndarray  # nan where the file has none
    course_deg: np.ndarray  # course over ground, clockwise from north; nan where none

    def enu(self, frame: LocalENU) -> np.ndarray:
        return frame.enu_from_geodetic(self.lat, self.lon, np.nan_to_num(self.alt))

    def travelled(
        self, t0: np.ndarray, t1: np.ndarray, frame: LocalENU | None = None
    ) -> np.ndarray:
        """Distance (m) driven between times t0 and t1: the integral of the reported speed
        where the track has speeds (Doppler speed is far less noisy than differences of
        positions), else the distance between interpolated positions, in ``frame`` (default:
        a local frame at the first fix)."""
        t0, t1 = np.asarray(t0, dtype=float), np.asarray(t1, dtype=float)
        if np.isfinite(self.speed_mps).all():
            fine = np.linspace(0.0, 1.0, 9)
            ts = t0[:, None] + (t1 - t0)[:, None] * fine
            v = np.interp(ts, self.t, self.speed_mps)
            return np.trapezoid(v, ts, axis=1)
        p = self.enu(frame or LocalENU(float(self.lat[0]), float(self.lon[0]), 0.0))
        at = lambda ts: np.stack([np.interp(ts, self.t, p[:, i]) for i in range(2)], 1)  # noqa: E731
        return np.linalg.norm(at(t1) - at(t0), axis=1)

    def turned(self, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
        """How far the vehicle turned left (rad; right turns negative) between times t0 and
        t1, from the receiver's course over ground (Doppler course is good to about a degree
        above walking pace), averaged over ``COURSE_WINDOW_S`` first: a 10 Hz receiver's
        degree of noise would otherwise swamp the turn over 0.1 s (0.025 rad against turns of
        0.03). Nan without courses, below 2 m/s or outside the track."""
        if not np.isfinite(self.course_deg).all():
            return np.full(np.broadcast(t0, t1).shape, np.nan)
        return self._smoothed_turn(np.unwrap(np.radians(-self.course_deg)), t0, t1)

    def turned_from(
        self, times: np.ndarray, heading: np.ndarray, t0: np.ndarray, t1: np.ndarray
    ) -> np.ndarray:
        """The turn (rad) between t0 and t1 of another heading signal (rad, left positive,
        sampled at ``times``, e.g. one chained from the video) seen exactly as ``turned``
        sees the course: sampled at the fixes and smoothed alike, so the two compare without
        the smoothing's lag and blur."""
        at_fixes = np.interp(self.t, times, heading, left=np.nan, right=np.nan)
        return self._smoothed_turn(at_fixes, t0, t1)

    def _smoothed_turn(self, left: np.ndarray, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
        t0, t1 = np.asarray(t0, dtype=float), np.asarray(t1, dtype=float)
        smooth = moving_average(self.t, left, COURSE_WINDOW_S)
        slow = np.where(self.speed_mps < 2.0, np.nan, 0.0)  # nan speeds leave courses alone

        def at(ts):
            return np.interp(ts, self.t, smooth, left=np.nan, right=np.nan) + np.interp(
                ts, self.t, slow
            )

        return at(t1) - at(t0)


def moving_average(t: np.ndarray, x: np.ndarray, window_s: float) -> np.ndarray:
    """The mean of ``x`` over the samples within ``window_s / 2`` of each sample's time (nan
    where the window holds a nan)."""
    lo = np.searchsorted(t, t - window_s / 2, side="left")
    hi = np.searchsorted(t, t + window_s / 2, side="right")
    csum = np.concatenate([[0.0], np.cumsum(np.nan_to_num(x))])
    gaps = np.concatenate([[0], np.cumsum(np.isnan(x))])
    mean = (csum[hi] - csum[lo]) / (hi - lo)
    return np.where(gaps[hi] > gaps[lo], np.nan, mean)
