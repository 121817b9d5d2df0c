"""How the commands print a pose and a size."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def format_pose(pose) -> str:
    """A pose on one line: its position (m) and Euler angles phi/theta/psi (Eq. 16, degrees)."""
    phi, theta, psi = np.degrees(pose.euler())
    x, y, z = pose.position
    return f"position ({x:8.4f}, {y:8.4f}, {z:8.4f}) m   euler phi/theta/psi ({phi:8.3f}, {theta:8.3f}, {psi:8.3f}) deg"


def size_on_disk(path) -> str:
    """The size on disk of a file or a folder's files, in MB."""
    path = Path(path)
    files = path.rglob("*") if path.is_dir() else [path]
    return f"{sum(f.stat().st_size for f in files if f.is_file()) / 1e6:.1f} MB"
