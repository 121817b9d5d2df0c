"""The one result of locating: `Located`, the poses of a run of frames (a capture's, a stream's,
or one photo's), each frame with its status from the one vocabulary (`vlcpose.status.Status`),
and `FramePose`, one frame's, as `Locator.push` hands them out."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..estimation.result import PoseResult
from ..model.pose import Pose
from ..status import Status


@dataclass(frozen=True, eq=False)
class FramePose:
    """One frame's outcome: index and time (s) of the frame; status (a `Status`): the pose's when
    a solve was made, else why not (NO_LUMINAIRE, NOT_DECODED, UNKNOWN_LUMINAIRE); result: the
    single `PoseResult` (None where no solve was made); used: the ids of the luminaires whose
    corners it was solved from; detection: the window whose geometry it was solved from (-1:
    none)."""

    index: int
    time: float
    status: str
    result: PoseResult | None
    used: tuple = ()
    detection: int = -1

    @property
    def ok(self) -> bool:
        return self.status == Status.OK


@dataclass(frozen=True, eq=False)
class Located:
    """Poses of M frames: what `vlcpose.locate` (a capture), `Locator` (frame by frame),
    `vlcpose.stream` and `vlcpose.locate_image` (a photo: M = 1) return.

    frame_indices (M,) int and times (M,) s of the frames; result: the batch `PoseResult` (M), a
    NaN pose where none was solved, its status the frame's; status (M,) str: each frame's, from
    `vlcpose.status.FRAME` (a solve's status, or why no solve was made); used: per frame the tuple
    of luminaire ids its pose was solved from; luminaires: {id: Luminaire} used; tracks: every
    luminaire tracked (`association.panels.TrackReport`); window: frames per geometry window
    (the whole capture for a region of interest); detections (M,) int: the window whose
    detection each pose was solved from (-1: none); mode: the kind of luminaire ("panel",
    "leds", "mixed" for several kinds, "beacons" for a photo); brightness (T,): where exactly
    one luminaire was used, its transmitter's summed light in every frame of the capture (NaN
    where not read), else None; photo: a photo's evidence (`locating.photos.PhotoEvidence`),
    whose names (blobs, tones, assignment, beacon, sigma_px, calibration_px, camera,
    alternative, reason, as_dict) the result answers too.

    >>> import numpy as np, vlcpose
    >>> from vlcpose.locating.located import FramePose
    >>> single = vlcpose.Located.from_frames([FramePose(0, 0.0, "no-luminaire", None)], {}, [], 16)
    >>> single.status.tolist(), single.ok.tolist(), single.result.pose.position.shape
    (['no-luminaire'], [False], (1, 3))
    """

    frame_indices: np.ndarray
    times: np.ndarray
    result: PoseResult
    status: np.ndarray
    used: list
    luminaires: dict
    tracks: list
    window: int
    detections: np.ndarray
    mode: str | None = None
    brightness: np.ndarray | None = None
    photo: Any = None

    def __len__(self) -> int:
        return int(self.frame_indices.size)

    @property
    def ok(self) -> np.ndarray:
        """(M,) bool: status "ok"."""
        return self.status == Status.OK

    @property
    def measured(self) -> np.ndarray:
        """(M,) bool: the frames whose pose is a measurement (`vlcpose.track(..., measured=)`): the
        first of each detection with its set of luminaires. The other frames of a window are
        solved from the same corners again, and repeat its pose."""
        keys = list(zip(self.detections.tolist(), map(tuple, self.used)))
        return np.array([k == 0 or keys[k] != keys[k - 1] for k in range(len(keys))], dtype=bool)

    @property
    def points(self) -> np.ndarray:
        """(M, K, 2) the image points each pose was fitted to (P1..P4 of each luminaire used)."""
        return self.result.points

    @property
    def luminaire(self):
        """The one `Luminaire` used, None where several (or none) were."""
        return next(iter(self.luminaires.values())) if len(self.luminaires) == 1 else None

    @property
    def luminaire_id(self) -> int | None:
        """The id of the one luminaire used, None where several (or none) were."""
        return next(iter(self.luminaires)) if len(self.luminaires) == 1 else None

    @property
    def packets(self) -> list:
        """Every VLC frame decoded from the luminaires used, in time order."""
        used = set(self.luminaires)
        return sorted((p for t in self.tracks if t.luminaire_id in used for p in t.packets), key=lambda p: p.time)

    def __getattr__(self, name: str):
        # A photo's evidence by its own names (`located.blobs`, `located.reason`, ...).
        photo = self.__dict__.get("photo")
        if photo is not None and not name.startswith("_") and hasattr(photo, name):
            return getattr(photo, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @classmethod
    def of_poses(
        cls,
        frame_indices,
        times,
        result: PoseResult,
        luminaire=None,
        luminaire_id: int | None = None,
        detections=None,
        mode: str | None = None,
    ) -> Located:
        """The `Located` of poses solved already: result a batch `PoseResult` (M) of frames
        frame_indices (M,) at times (M,), each from `luminaire` (id `luminaire_id`) when given;
        detections (M,): the detection each pose came from (None: each frame its own)."""
        indices = np.asarray(frame_indices, dtype=int)
        status = _status_of(result)
        used = [(luminaire_id,) if luminaire_id is not None else () for _ in indices]
        luminaires = {} if luminaire_id is None else {luminaire_id: luminaire}
        where = np.arange(indices.size) if detections is None else np.asarray(detections, dtype=int)
        window = 1
        return cls(indices, np.asarray(times, float), result, status, used, luminaires, [], window, where, mode)

    @classmethod
    def from_frames(
        cls,
        frames,
        luminaires: dict,
        tracks: list,
        window: int,
        mode: str | None = None,
        brightness: np.ndarray | None = None,
        photo: Any = None,
    ) -> Located:
        """The `Located` of a sequence of `FramePose` (in frame order), with what the run found."""
        frames = list(frames)
        status = np.array([str(f.status) for f in frames], dtype=object).astype(str).reshape(-1)
        return cls(
            np.array([f.index for f in frames], dtype=int),
            np.array([f.time for f in frames], dtype=float),
            batch([f.result for f in frames], status),
            status,
            [tuple(f.used) for f in frames],
            dict(luminaires),
            list(tracks),
            int(window),
            np.array([f.detection for f in frames], dtype=int),
            mode,
            brightness,
            photo,
        )


def _status_of(result: PoseResult) -> np.ndarray:
    return np.asarray(result.status).astype(str).reshape(-1)


def batch(results: list, status: np.ndarray) -> PoseResult:
    """One batch `PoseResult` (M) of single ones (None: no solve, a NaN pose), with `status`."""
    solved = [r for r in results if r is not None]
    width = max((r.points.shape[0] for r in solved), default=4)
    m = len(results)
    rotation, position = np.full((m, 3, 3), np.nan), np.full((m, 3), np.nan)
    rms, points = np.full(m, np.nan), np.full((m, width, 2), np.nan)
    covariance = None if all(r.covariance is None for r in solved) or not solved else np.full((m, 6, 6), np.nan)
    alternatives = any(r.alternative is not None for r in solved)
    other_rotation, other_position = np.full((m, 3, 3), np.nan), np.full((m, 3), np.nan)
    for k, r in enumerate(results):
        if r is None:
            continue
        rotation[k], position[k], rms[k] = r.pose.rotation, r.pose.position, r.reprojection_rms
        points[k, : r.points.shape[0]] = r.points
        if covariance is not None and r.covariance is not None:
            covariance[k] = r.covariance
        if r.alternative is not None:
            other_rotation[k], other_position[k] = r.alternative.rotation, r.alternative.position
    alternative = Pose._trusted(other_rotation, other_position) if alternatives else None
    method = solved[0].method if solved else "none"
    ok = status == Status.OK
    return PoseResult(Pose._trusted(rotation, position), rms, ok, status, method, points, covariance, alternative)
