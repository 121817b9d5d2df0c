"""Pose files: one row per located frame, columns named with their units, as CSV or JSON: the
poses of a `Located` (`write_poses`, whether of one luminaire or several; `write_site_poses` is
the same writer) and photos' (`photo_row` of each photo's `Located`, `write_photo_poses`)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CaptureError

# The columns that hold a list (a JSON array in a CSV cell): the 6 x 6 matrices, a site frame's ids.
_LIST_COLUMNS = (
    "covariance_rad_m",
    "ros_covariance_m_rad",
    "filtered_covariance_rad_m",
    "filtered_ros_covariance_m_rad",
    "luminaire_ids",
)


def pose_rows(located, tracked=None) -> list[dict]:
    """One row per located frame, each column named with its unit: time in s, position in m,
    Euler angles phi/theta/psi (Eq. 16) in degrees as the console prints them, reprojection in px,
    the orientation as the quaternion qx, qy, qz, qw (`Pose.quaternion`), and for a method that
    gives one, the 6 x 6 covariance over the world-frame rotation vector (rad) then the position
    (m), as docs/conventions.md defines it, and the same in ROS's order (`ros_covariance`).
    tracked: a `vlcpose.Track` of the same frames; its estimates follow in the columns of
    the same names prefixed "filtered_" (the filter's or the smoother's: `Track.smoothed`), with
    its status per frame in `filtered_status`."""
    rows = _frame_rows(located)
    if tracked is not None:
        for row, extra in zip(rows, _tracked_columns(tracked)):
            row.update(extra)
    return rows


def _tracked_columns(tracked) -> list[dict]:
    angles = np.degrees(np.stack(tracked.poses.euler(), axis=-1))
    quaternions, ros_covariances = tracked.poses.quaternion(), tracked.ros_covariances()
    columns = []
    for i in range(len(tracked)):
        row: dict[str, Any] = {"filtered_status": str(tracked.status[i])}
        row.update({f"filtered_{axis}_m": float(v) for axis, v in zip("xyz", tracked.poses.position[i])})
        row.update({f"filtered_{name}_deg": float(v) for name, v in zip(("phi", "theta", "psi"), angles[i])})
        row.update({f"filtered_q{axis}": float(v) for axis, v in zip("xyzw", quaternions[i])})
        row["filtered_covariance_rad_m"] = tracked.covariances[i].tolist()
        row["filtered_ros_covariance_m_rad"] = ros_covariances[i].tolist()
        columns.append(row)
    return columns


def _frame_rows(located) -> list[dict]:
    result = located.result
    angles = np.degrees(np.stack(result.pose.euler(), axis=-1))
    quaternions, ros_covariances = result.pose.quaternion(), result.ros_covariance()
    rows = []
    for i, k in enumerate(located.frame_indices):
        row: dict[str, Any] = {
            "frame": int(k),
            "time_s": float(located.times[i]),
            "status": str(located.status[i]),
            "ok": bool(located.ok[i]),
        }
        row.update({f"{axis}_m": float(v) for axis, v in zip("xyz", result.pose.position[i])})
        row.update({f"{name}_deg": float(v) for name, v in zip(("phi", "theta", "psi"), angles[i])})
        row["reprojection_rms_px"] = float(result.reprojection_rms[i])
        row.update({f"q{axis}": float(v) for axis, v in zip("xyzw", quaternions[i])})
        if result.covariance is not None:
            row["covariance_rad_m"] = result.covariance[i].tolist()
            row["ros_covariance_m_rad"] = ros_covariances[i].tolist()
        row["luminaire_ids"] = list(located.used[i])
        rows.append(row)
    return rows


def write_poses(located, path, tracked=None) -> None:
    """`pose_rows` of a `Located` (with the `tracked` estimates when given) to a .csv (each
    covariance, and the ids each frame was solved from, `luminaire_ids`, as a JSON array in its
    cell) or a .json (with every luminaire's vertices, m, by id, and where exactly one was used
    its id and vertices as `luminaire_id`, `luminaire_m`)."""
    header: dict[str, Any] = {}
    if located.luminaire is not None:
        header = {"luminaire_id": located.luminaire_id, "luminaire_m": located.luminaire.vertices_world.tolist()}
    header["luminaires_m"] = {str(k): v.vertices_world.tolist() for k, v in located.luminaires.items()}
    _write_rows(pose_rows(located, tracked), path, header)


# A site's poses are written as any others.
write_site_poses = write_poses


def photo_row(index: int, name, time: float, located, site) -> dict:
    """One photo's row of a pose file (`located` as `locate_image` returns it), columns named
    with their units as `pose_rows`'s (NaN, and no covariance, where the photo has no pose);
    `beacons` is pose.json's list (the JSON file's rows keep it, a CSV's do not)."""
    photo = located.photo
    row: dict[str, Any] = {"frame": index}
    row.update({"file": name} if name is not None else {"time_s": time})
    row.update({"status": photo.status, "ok": photo.ok, "beacons_used": int((photo.beacon >= 0).sum())})
    result = photo.result
    pose = None if result is None else result.pose
    nan3 = (math.nan,) * 3
    row.update({f"{axis}_m": float(v) for axis, v in zip("xyz", nan3 if pose is None else pose.position)})
    angles = nan3 if pose is None else np.degrees(pose.euler())
    row.update({f"{angle}_deg": float(v) for angle, v in zip(("phi", "theta", "psi"), angles)})
    row["reprojection_rms_px"] = math.nan if result is None else float(result.reprojection_rms)
    quaternion = (math.nan,) * 4 if pose is None else pose.quaternion()
    row.update({f"q{axis}": float(v) for axis, v in zip("xyzw", quaternion)})
    row["covariance_rad_m"] = None if result is None else result.covariance.tolist()
    row["ros_covariance_m_rad"] = None if result is None else result.ros_covariance().tolist()
    alternative = photo.alternative
    row.update(
        {
            f"alternative_{axis}_m": float(v)
            for axis, v in zip("xyz", nan3 if alternative is None else alternative.position)
        }
    )
    row["beacons"] = photo.as_dict(site)["beacons"]
    return row


def write_photo_poses(rows: list[dict], path) -> None:
    """Photos' rows (`photo_row`) to a .json ({"poses": rows}) or a .csv (without each row's beacons)."""
    _write_rows(rows, path, {}, leave_out_of_csv=("beacons",))


def _write_rows(rows: list[dict], path, header: dict, leave_out_of_csv=()) -> None:
    """rows to a .json ({**header, "poses": rows}) or a .csv (a list as a JSON array in its cell)."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        path.write_text(json.dumps({**header, "poses": rows}, indent=1))
    elif path.suffix.lower() == ".csv":
        names = [name for name in rows[0] if name not in leave_out_of_csv]
        with open(path, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=names, extrasaction="ignore")
            writer.writeheader()
            for row in rows:
                writer.writerow({name: json.dumps(row[name]) if name in _LIST_COLUMNS else row[name] for name in names})
    else:
        raise CaptureError(f"poses output {str(path)!r}: expected .csv or .json")
