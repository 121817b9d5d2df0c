"""Files: captures (an `.npz`, a folder of images, a video) with their sidecars, and photos
(`captures`); camera calibration files (`cameras`); pose files (`poses`)."""

from .cameras import load_camera
from .captures import (
    IMAGE_SUFFIXES,
    VIDEO_SUFFIXES,
    load_capture,
    output_kind,
    read_image,
    read_photo,
    require_to_locate,
    save_capture,
    sidecar_path,
    write_rendering,
)
from .poses import pose_rows, write_poses

__all__ = [
    "IMAGE_SUFFIXES",
    "VIDEO_SUFFIXES",
    "load_camera",
    "load_capture",
    "output_kind",
    "pose_rows",
    "read_image",
    "read_photo",
    "require_to_locate",
    "save_capture",
    "sidecar_path",
    "write_poses",
    "write_rendering",
]
