"""The vehicle's GPS: fixes with a slowly drifting bias, white noise and the odd outlier,
written as CSV and GPX the way loggers do."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np

from geometry.geodesy import LocalENU
from sim.trajectory import Trajectory
from sim.vehicle import GpsReceiver


@dataclass(frozen=True)
class GpsTrack:
    time: np.ndarray  # (M,) s from the first video frame
    true_enu: np.ndarray  # (M, 3) the antenna's true position
    enu: np.ndarray  # (M, 3) what the receiver reported
    lat: np.ndarray
    lon: np.ndarray
    alt: np.ndarray
    speed_mps: np.ndarray
    heading_deg: np.ndarray  # course over ground, clockwise from north
    outlier: np.ndarray  # (M,) bool, ground truth only


def record_gps(
    rng: np.random.Generator,
    receiver: GpsReceiver,
    trajectory: Trajectory,
    duration: float,
    antenna_height_m: float,
    enu: LocalENU,
) -> GpsTrack:
    dt = 1.0 / receiver.rate_hz
    time = np.arange(rng.uniform(0.0, dt), duration, dt)
    pos, heading, _ = trajectory.at(time)
    true = pos + np.array([0.0, 0.0, antenna_height_m])
    omega = 2 * np.pi / rng.uniform(60.0, 300.0)
    phase = rng.uniform(0, 2 * np.pi, 2)
    bias = receiver.bias_amplitude_m * np.stack(
        [np.cos(omega * time + phase[0]), np.sin(omega * time + phase[1])], axis=1
    )
    vertical_bias = rng.uniform(-1.0, 1.0) * receiver.vertical_bias_m
    noise_h = rng.normal(0.0, receiver.horizontal_sigma_m, (len(time), 2))
    noise_v = rng.normal(0.0, receiver.vertical_sigma_m, len(time))
    measured = true.copy()
    measured[:, :2] += bias + noise_h
    measured[:, 2] += vertical_bias + noise_v
    outlier = rng.random(len(time)) < receiver.outlier_rate
    angle = rng.uniform(0, 2 * np.pi, outlier.sum())
    jump = rng.uniform(8.0, 30.0, outlier.sum())
    measured[outlier, 0] += jump * np.cos(angle)
    measured[outlier, 1] += jump * np.sin(angle)
    geo = enu.geodetic_from_enu(measured)
    vel = np.gradient(trajectory.position, trajectory.time, axis=0)
    speed = np.hypot(
        np.interp(time, trajectory.time, vel[:, 0]), np.interp(time, trajectory.time, vel[:, 1])
    )
    course = np.mod(90.0 - np.degrees(heading), 360.0)
    return GpsTrack(
        time,
        true,
        measured,
        geo[:, 0],
        geo[:, 1],
        geo[:, 2],
        np.maximum(speed + rng.normal(0.0, 0.1, len(time)), 0.0),
        np.mod(course + rng.normal(0.0, 1.0, len(time)), 360.0),
        outlier,
    )


def write_csv(track: GpsTrack, path: Path) -> None:
    rows = ["t,lat,lon,alt,speed,heading"]
    for k in range(len(track.time)):
        rows.append(
            f"{track.time[k]:.3f},{track.lat[k]:.8f},{track.lon[k]:.8f},{track.alt[k]:.2f},"
            f"{track.speed_mps[k]:.2f},{track.heading_deg[k]:.1f}"
        )
    path.write_text("\n".join(rows) + "\n")


def write_gpx(track: GpsTrack, path: Path, start: datetime, name: str) -> None:
    points = []
    for k in range(len(track.time)):
        stamp = (start + timedelta(seconds=float(track.time[k]))).isoformat(timespec="milliseconds")
        points.append(
            f'      <trkpt lat="{track.lat[k]:.8f}" lon="{track.lon[k]:.8f}">'
            f"<ele>{track.alt[k]:.2f}</ele><time>{stamp.replace('+00:00', 'Z')}</time>"
            f"<speed>{track.speed_mps[k]:.2f}</speed><course>{track.heading_deg[k]:.1f}</course>"
            "</trkpt>"
        )
    body = "\n".join(points)
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<gpx version="1.0" creator="lanemap-sim" xmlns="http://www.topografix.com/GPX/1/0">\n'
        f"  <trk><name>{name}</name>\n    <trkseg>\n{body}\n    </trkseg>\n  </trk>\n</gpx>\n"
    )
