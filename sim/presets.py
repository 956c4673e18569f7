"""World presets: what kind of road, scenery and traffic a generated world has."""

from __future__ import annotations

from dataclasses import dataclass

from sim.road import RoadShape


@dataclass(frozen=True)
class Preset:
    name: str
    road: RoadShape
    lanes_per_direction: tuple[int, int]  # inclusive range
    lane_width: tuple[float, float]  # m
    shoulder_width: tuple[float, float]  # m
    marking_width: tuple[float, float]  # m
    dash_pattern: tuple[tuple[float, float], ...]  # (dash, gap) metres, one is drawn per world
    centre_styles: tuple[int, ...]  # OpenLane categories of the centre line, one per world
    speed_mps: tuple[float, float]  # cruising speed range
    lateral_accel: float  # m/s^2 the drivers accept in bends
    relief: float  # m, rolling terrain amplitude
    pole_spacing: float  # m between poles along each side (0: none)
    building_density: float  # per 100 m per side
    tree_density: float  # per 100 m per side
    billboard_density: float  # per 100 m per side
    parked_density: float  # parked cars per 100 m per side
    traffic_density: float  # moving vehicles per 100 m per carriageway
    anchor: tuple[float, float, float]  # latitude, longitude (deg), height (m) of the ENU origin


PRESETS: dict[str, Preset] = {
    "highway": Preset(
        name="highway",
        road=RoadShape(
            4000.0,
            (400.0, 1500.0),
            (150.0, 500.0),
            (100.0, 400.0),
            (60.0, 150.0),
            0.04,
            (200.0, 500.0),
        ),
        lanes_per_direction=(3, 4),
        lane_width=(3.5, 3.75),
        shoulder_width=(2.5, 3.5),
        marking_width=(0.15, 0.20),
        dash_pattern=((3.0, 9.0), (4.5, 7.5), (6.0, 12.0)),
        centre_styles=(10,),
        speed_mps=(22.0, 30.0),
        lateral_accel=2.0,
        relief=3.0,
        pole_spacing=50.0,
        building_density=0.2,
        tree_density=1.5,
        billboard_density=0.3,
        parked_density=0.05,
        traffic_density=0.8,
        anchor=(52.0907, 5.1214, 10.0),
    ),
    "rural": Preset(
        name="rural",
        road=RoadShape(
            3000.0, (25.0, 220.0), (60.0, 250.0), (30.0, 120.0), (20.0, 50.0), 0.07, (120.0, 300.0)
        ),
        lanes_per_direction=(2, 2),
        lane_width=(3.0, 3.5),
        shoulder_width=(0.5, 1.5),
        marking_width=(0.10, 0.15),
        dash_pattern=((3.0, 9.0), (3.0, 6.0)),
        centre_styles=(10, 7, 9, 11, 12),
        speed_mps=(12.0, 24.0),
        lateral_accel=3.5,
        relief=4.0,
        pole_spacing=45.0,
        building_density=0.4,
        tree_density=6.0,
        billboard_density=0.1,
        parked_density=0.1,
        traffic_density=0.4,
        anchor=(51.4416, 5.4697, 20.0),
    ),
    "hills": Preset(
        name="hills",
        road=RoadShape(
            3000.0, (60.0, 400.0), (80.0, 250.0), (50.0, 200.0), (30.0, 80.0), 0.08, (80.0, 180.0)
        ),
        lanes_per_direction=(2, 3),
        lane_width=(3.25, 3.6),
        shoulder_width=(1.0, 2.5),
        marking_width=(0.12, 0.18),
        dash_pattern=((3.0, 9.0), (4.0, 8.0)),
        centre_styles=(10, 11, 12, 7),
        speed_mps=(12.0, 25.0),
        lateral_accel=3.0,
        relief=8.0,
        pole_spacing=60.0,
        building_density=0.2,
        tree_density=4.0,
        billboard_density=0.05,
        parked_density=0.05,
        traffic_density=0.3,
        anchor=(46.8182, 8.2275, 600.0),
    ),
    "urban": Preset(
        name="urban",
        road=RoadShape(
            2500.0, (15.0, 50.0), (60.0, 160.0), (20.0, 50.0), (8.0, 20.0), 0.03, (150.0, 300.0)
        ),
        lanes_per_direction=(2, 3),
        lane_width=(3.0, 3.3),
        shoulder_width=(2.0, 2.5),
        marking_width=(0.10, 0.15),
        dash_pattern=((3.0, 6.0), (2.0, 4.0)),
        centre_styles=(10, 9, 7),
        speed_mps=(8.0, 15.0),
        # Town corners are tight and taken briskly: at 15 m and 4 m/s^2 the car yaws about
        # 0.05 rad per 0.1 s, the kind of turn the focal-length fit needs (r_z_min 0.03).
        lateral_accel=4.0,
        relief=0.5,
        pole_spacing=30.0,
        building_density=5.0,
        tree_density=2.0,
        billboard_density=0.2,
        parked_density=3.0,
        traffic_density=1.0,
        anchor=(52.3676, 4.9041, 2.0),
    ),
}
