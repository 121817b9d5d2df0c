"""A capture: camera frames with their times, and what is known of how they were taken; saved
to and read from an `.npz` file (`model.capture_file`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CaptureArgumentError, CaptureError
from .camera import Camera
from .capture_file import _CHUNK, NpzWriter, _read_capture
from .capture_file import NpzHeader as NpzHeader
from .capture_file import camera_from_dict as camera_from_dict
from .capture_file import camera_to_dict as camera_to_dict
from .capture_file import iter_npz_frames as iter_npz_frames
from .capture_file import read_npz_header as read_npz_header
from .luminaire import Luminaire
from .pose import Pose

# What the arguments that a capture may lack are called in its error.
_NOUNS = {"camera": "camera", "chip_rate": "chip rate", "fps": "frame rate"}


def require(**values) -> None:
    """Raises CaptureArgumentError when any of `values` (camera=, chip_rate=, fps=) is missing
    (None or 0), naming all the missing at once, so that one error tells all that must be passed."""
    missing = [name for name, value in values.items() if not value]
    if missing:
        raise CaptureArgumentError(
            f"the capture carries no {' and no '.join(_NOUNS[name] for name in missing)}:"
            f" pass {' and '.join(f'{{{name}}}' for name in missing)}"
        )


@dataclass(frozen=True, eq=False)
class Capture:
    """frames: (T, H, W) uint8 or uint16 images; times: (T,) seconds, increasing.

    key_frame: a full frame (H_full, W_full) when `frames` are a region of interest, with
    `roi_origin` = (row, col) of the region in the full frame; the geometry is measured on the
    key frame and the VLC stream on the region. camera, chip_rate, truth (per-frame `Pose`) and
    luminaire are what the renderer knew; a real capture may lack them.

    Saved to and loaded from an `.npz` (`save`, `load`); `io.sources.open_source` reads one frame
    by frame instead, holding none but the frame in hand.

    >>> import numpy as np, vlcpose, tempfile, os
    >>> frames = np.zeros((3, 4, 5), np.uint8)
    >>> capture = vlcpose.Capture(frames, [0.0, 0.01, 0.02], chip_rate=400.0)
    >>> path = os.path.join(tempfile.mkdtemp(), "capture.npz")
    >>> capture.save(path)
    >>> back = vlcpose.Capture.load(path)
    >>> back.frames.shape, back.times.tolist(), back.chip_rate
    ((3, 4, 5), [0.0, 0.01, 0.02], 400.0)
    >>> vlcpose.Capture(frames, [0.0, 0.02, 0.01])
    Traceback (most recent call last):
    ...
    vlcpose.errors.CaptureError: times must be strictly increasing
    """

    frames: np.ndarray
    times: np.ndarray
    camera: Camera | None = None
    chip_rate: float | None = None
    key_frame: np.ndarray | None = None
    roi_origin: tuple[int, int] | None = None
    truth: Pose | None = None
    luminaire: Luminaire | None = None

    def __post_init__(self):
        frames = np.asarray(self.frames)
        times = np.asarray(self.times, dtype=float)
        if frames.ndim != 3 or frames.shape[0] == 0:
            raise CaptureError(f"frames must have shape (T, H, W) with T >= 1, got {frames.shape}")
        if times.shape != frames.shape[:1] or not np.all(np.isfinite(times)):
            raise CaptureError(f"times must be {frames.shape[0]} finite seconds, got shape {times.shape}")
        if times.size > 1 and not np.all(np.diff(times) > 0):
            raise CaptureError("times must be strictly increasing")
        if (self.key_frame is None) != (self.roi_origin is None):
            raise CaptureError("a region-of-interest capture needs both key_frame and roi_origin")
        object.__setattr__(self, "frames", frames)
        object.__setattr__(self, "times", times)

    def save(self, path, progress=None, deflate: bool = True) -> None:
        """To the `.npz` file `path`; progress: called as progress(done, total) over the frames;
        deflate: False stores the frames uncompressed (`NpzWriter`: read without inflating)."""
        shape = self.frames.shape
        with NpzWriter(path, shape[0], shape[1:], self.frames.dtype, deflate=deflate) as writer:
            for start in range(0, self.frames.shape[0], _CHUNK):
                writer.write(self.frames[start : start + _CHUNK])
                if progress:
                    progress(writer.written, self.frames.shape[0])
            writer.finish(
                self.times, self.camera, self.chip_rate, self.key_frame, self.roi_origin, self.truth, self.luminaire
            )

    @classmethod
    def load(cls, path, progress=None) -> Capture:
        """From an `.npz` file written by `save` (or by numpy.savez); progress as for `save`."""
        header, frames = _read_capture(path, frames_progress=progress)
        assert frames is not None  # asked for
        return cls(
            frames,
            header.times,
            header.camera,
            header.chip_rate,
            header.key_frame,
            header.roi_origin,
            header.truth,
            header.luminaire,
        )
