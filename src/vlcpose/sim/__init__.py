"""Simulation: the seeded scene generator shared by the tests, the benchmarks and the CLI, and
seeded motion (walking, a robot) recorded frame by frame with an IMU."""

from .motion import Imu, Recording, alternative_covariances, record, solve_recording, tracking_luminaire
from .scenes import (
    Scenes,
    gravity_readings,
    look_at,
    observe,
    orientation_errors,
    random_scenes,
    table2_camera,
    table2_luminaire,
    table3_camera,
)

__all__ = [
    "Imu",
    "Recording",
    "alternative_covariances",
    "record",
    "solve_recording",
    "tracking_luminaire",
    "Scenes",
    "gravity_readings",
    "look_at",
    "observe",
    "orientation_errors",
    "random_scenes",
    "table2_camera",
    "table2_luminaire",
    "table3_camera",
]
