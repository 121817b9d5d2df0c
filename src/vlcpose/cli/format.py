"""How the commands print a pose and a size."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def format_pose(pose) -> str:
    """A pose on one line: its position (m) and Euler angles phi/theta/psi (Eq. 16, degrees)."""
    phi, theta, psi = np.degrees(pose.euler())
    x, y, z = pose.position
    return f"position ({x:8.4f}, {y:8.4f}, {z:8.4f}) m   euler phi/theta/psi ({phi:8.3f}, {theta:8.3f}, {psi:8.3f}) deg"


def track_and_report(located, smooth: bool, unit: str):
    """`--track`: the tracker run over a located capture's poses, its last pose and its frames'
    statuses printed. `located.measured` marks the frames that are a measurement of their own
    (the others repeat one: a key frame's window, a window of one set of luminaires); `unit`
    names those measurements in the printed line. Returns the `Track`."""
    from ..tracking import track

    measured = located.measured
    tracked = track(located.times, located.result, smooth=smooth, measured=measured)
    kinds, counts = np.unique(tracked.status, return_counts=True)
    print(
        f"{'smoothed' if smooth else 'filtered'} from {int(measured.sum())} {unit}(s):"
        f" last {format_pose(tracked.poses[-1])};"
        f" frames {', '.join(f'{n} {kind}' for kind, n in zip(kinds, counts))}"
    )
    return tracked


def size_on_disk(path) -> str:
    """The size on disk of a file or a folder's files, in MB."""
    path = Path(path)
    files = path.rglob("*") if path.is_dir() else [path]
    return f"{sum(f.stat().st_size for f in files if f.is_file()) / 1e6:.1f} MB"
