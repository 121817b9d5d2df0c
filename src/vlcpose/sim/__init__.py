"""Simulation: the seeded scene generator shared by the tests, the benchmarks and the CLI."""

from .scenes import (
    Scenes,
    look_at,
    observe,
    orientation_errors,
    random_scenes,
    table2_camera,
    table2_luminaire,
    table3_camera,
)

__all__ = [
    "Scenes",
    "look_at",
    "observe",
    "orientation_errors",
    "random_scenes",
    "table2_camera",
    "table2_luminaire",
    "table3_camera",
]
