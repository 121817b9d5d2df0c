"""Files: captures (an `.npz`, a folder of images, a video) with their sidecars, photos, camera
calibration files, and pose files."""

from .captures import (
    IMAGE_SUFFIXES,
    VIDEO_SUFFIXES,
    load_camera,
    load_capture,
    output_kind,
    pose_rows,
    read_image,
    read_photo,
    require_to_locate,
    save_capture,
    sidecar_path,
    write_poses,
)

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
]
