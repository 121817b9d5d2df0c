"""From one rolling-shutter photo of a site's tone beacons to the camera's pose.

`locate_image` finds the beacons' blobs (`vision.beacons.find_blobs`), reads each one's tone from
its bands (`vision.tones.measure_frequency`), assigns blobs to beacons by their tones
(`vision.beacons.assign`), and solves the pose from every assignment the tones leave open
(`solve_points`): the geometry decides between them, and where it cannot either (a symmetric
layout whose tones do not tell two assignments apart) the result says "ambiguous" and carries
both poses.

Pixel noise: each blob's centre has its own standard error (`Blob.sigma_px`, from the fit of its
outline: it grows for a small blob, a saturated one, smeared band edges, JPEG noise, an outline
cut by the image's edge), and the camera its own (`Camera.calibration_px`, e.g. an uncalibrated
principal point), added in quadrature to each. The solve weighs each blob by its own sigma
(`solve_points` with sigma_px (K, 2), `vlcpose.estimation.weighted`), so a poor blob counts for less and the
covariance is that of these noises.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..association.beacons import Assignment, assign
from ..errors import DegenerateGeometryError, OptionError
from ..estimation.result import PoseResult
from ..estimation.solving_points import solve_points
from ..estimation.weighted import combined_sigmas
from ..model.camera import Camera
from ..model.pose import Pose
from ..model.site import Site
from ..vision.beacons import find_blobs
from ..vision.blobs import BlobSet
from ..vision.tones import Tone, measure_frequency
from .located import FramePose, Located

# `locate_image`'s result, under its older name.
PhotoPose = Located

# Statuses of a pose a solve can be trusted to have found, if not as "ok": an assignment whose
# solve is "inconsistent" or "degenerate" does not fit the photo.
_FITTING = ("ok", "ambiguous", "uncertain")
# A blob's sigma is taken as at least this: an outline that lies exactly on its circle (a
# noise-free render) claims no error at all, and the solve's weights must stay finite.
MIN_SIGMA_PX = 0.01
# Assignments tried at most: each blob the tones leave open multiplies them by its candidates.
MAX_ASSIGNMENTS = 256


@dataclass(frozen=True, eq=False)
class PhotoEvidence:
    """What `locate_image` found in a photo (`Located.photo`; the `Located` answers its names).

    status: "ok", or why not: a `solve_points` status of the chosen assignment, "ambiguous"
        where two assignments fit (`alternative` is the other's pose), "inconsistent" (or
        "degenerate") where assignments of three or more blobs were solved and none fits (the
        best of them is `result`), or "too-few-beacons" where fewer than three blobs could be
        assigned.
    ok: status == "ok".
    result: the chosen assignment's `PoseResult` (pose, covariance, reprojection RMS), None
        with "too-few-beacons".
    alternative: the other assignment's pose when "ambiguous", else None.
    blobs: the `BlobSet` found; tones: each blob's `Tone`; assignment: the tones' `Assignment`.
    beacon: (K,) int, each blob's beacon in the chosen assignment (an index into the site's
        beacons), -1 for a blob not used.
    sigma_px: (K, 2) each blob's pixel sigma in u and v as the solve took it: its own (its
        covariance's), the calibration's and (for a blob used) its beacon's map error projected
        through the pose, in quadrature; calibration_px: the calibration's.
    camera: the camera of the image, the one given turned where the photo is (`Camera.for_image`).
    reason: one line on why the status is what it is (what was found, what is missing, what the
        residuals say against the sigmas), for a person reading the result.
    """

    status: str
    result: PoseResult | None
    alternative: Pose | None
    blobs: BlobSet
    tones: tuple[Tone, ...]
    assignment: Assignment
    beacon: np.ndarray
    sigma_px: np.ndarray
    calibration_px: float
    camera: Camera | None = None
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def located(self) -> Located:
        """The `Located` of one frame (frame_indices [0]) that carries this evidence."""
        frame = FramePose(0, 0.0, self.status, self.result)
        return Located.from_frames([frame], {}, [], 1, "beacons", photo=self)

    def as_dict(self, site: Site) -> dict:
        """The pose as `pose.json` holds it: position (m), rotation (world_from_camera),
        covariance (6 x 6, docs/conventions.md), status, the calibration's pixel error, and each
        used beacon's frequency, the frequency measured, its pixel and the pixel sigma taken."""
        used = np.flatnonzero(self.beacon >= 0)
        pose = None if self.result is None else self.result.pose
        covariance = None if self.result is None else self.result.covariance
        return {
            "status": self.status,
            "reason": self.reason,
            "position": None if pose is None else pose.position.tolist(),
            "rotation": None if pose is None else pose.rotation.tolist(),
            "covariance": None if covariance is None else covariance.tolist(),
            "alternative": None
            if self.alternative is None
            else {"position": self.alternative.position.tolist(), "rotation": self.alternative.rotation.tolist()},
            "calibration_px": self.calibration_px,
            "beacons": [
                {
                    "frequency": float(site.beacon_frequencies[self.beacon[k]]),
                    "measured_frequency": float(self.tones[k].frequency),
                    "pixel": self.blobs.blobs[k].centre.tolist(),
                    "sigma_px": self.sigma_px[k].tolist(),
                }
                for k in used
            ],
        }


def locate_image(
    image, camera: Camera, site: Site, *, calibration_px: float | None = None, centre: str = "auto"
) -> Located:
    """The camera's pose from one photo of `site`'s tone beacons: a `Located` of one frame
    (frame_indices [0], `result` a batch of one), with the photo's evidence (`Located.photo`:
    `PhotoEvidence`) answered by its names (blobs, tones, assignment, beacon, sigma_px,
    calibration_px, camera, alternative, reason, as_dict).

    image: (H, W) or (H, W, 3) uint8 (BGR), a rolling-shutter photo whose short exposure shows
        each beacon as a banded blob; camera: its `Camera`, with `row_time` > 0, of the image as
        given or of the image turned a quarter (a portrait photo with a camera file of the
        landscape sensor: the camera is turned to match, `Camera.for_image`); site: a `Site`
        with at least three beacons, its map error (`Site.beacon_position_sigmas`) projected
        into each blob's sigma; calibration_px: the camera's own error in pixels (added in
        quadrature to each blob's sigma), by default `camera.calibration_px`; centre: the blobs'
        centre estimator (`find_blobs`'s; "auto" chooses one per blob).

    >>> import numpy as np, vlcpose
    >>> from vlcpose.sim.photo import luxapose_rig, render_photo, rig_scenes
    >>> site, phone = luxapose_rig()
    >>> camera = vlcpose.Camera(5620.0, 5620.0, 799.5, 799.5, 1600, 1600, row_time=phone.row_time)
    >>> pose = rig_scenes(1, camera, distance=(2.5, 4.0), max_tilt_deg=8.0, margin_px=40.0).poses[0]
    >>> photo = render_photo(camera, site, pose, seed=0)
    >>> located = vlcpose.locate_image(photo.image, photo.camera, site)
    >>> located.status.tolist(), located.frame_indices.tolist(), int((located.beacon >= 0).sum())
    (['ok'], [0], 5)
    >>> bool(np.linalg.norm(located.result.pose.position[0] - pose.position) < 0.02)
    True
    """
    if not isinstance(camera, Camera):
        raise OptionError(f"camera must be a vlcpose.Camera, got {type(camera).__name__}")
    if not camera.row_time > 0:
        raise OptionError("camera.row_time must be > 0 (seconds between sensor rows) to read tones from a photo")
    if not isinstance(site, Site) or site.beacon_frequencies.size < 3:
        raise OptionError("site must be a vlcpose.Site with at least three beacons")
    if calibration_px is None:
        calibration_px = camera.calibration_px
    try:
        value = math.nan if isinstance(calibration_px, bool) else float(calibration_px)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and value >= 0):
        raise OptionError(f"calibration_px must be a finite number >= 0, got {calibration_px!r}")
    calibration_px = value
    camera = camera.for_image(np.shape(image))
    blobs = find_blobs(image, camera, centre=centre)
    tones = tuple(measure_frequency(blob, camera.row_time) for blob in blobs.blobs)
    assignment = assign(
        np.array([t.frequency for t in tones], float),
        site,
        sigmas=np.array([t.sigma if math.isfinite(t.sigma) else 0.0 for t in tones]),
    )
    none = np.full(len(tones), -1)
    # Each coordinate at its own standard error: across the bands (u of a landscape photo) a
    # centre is often far better known than along them.
    own = np.array([np.sqrt(np.diag(b.covariance)) for b in blobs.blobs]).reshape(-1, 2)
    sigmas = np.sqrt(np.maximum(own, MIN_SIGMA_PX) ** 2 + calibration_px**2)
    fits, misfits = [], []
    for beacon in _assignments(assignment):
        used = np.flatnonzero(beacon >= 0)
        if used.size < 3:
            continue
        world_sigmas = site.beacon_position_sigmas[beacon[used]]
        try:
            result = solve_points(
                blobs.centres[used],
                camera,
                site.beacon_positions[beacon[used]],
                sigma_px=sigmas[used],
                world_sigma_m=world_sigmas,
            )
        except DegenerateGeometryError:
            continue
        if result.status in _FITTING:
            fits.append((used.size, result.reprojection_rms, beacon, result))
        else:
            misfits.append((used.size, result.reprojection_rms, beacon, result))
    if not fits and misfits:
        # Assignments were solved and none fits at the blobs' sigmas: say so with the best of
        # them (the most blobs, then the lowest RMS), not as if the beacons were missing. A
        # camera whose calibration is worse than its `calibration_px` says ends here.
        most = max(f[0] for f in misfits)
        _, _, beacon, result = min((f for f in misfits if f[0] == most), key=lambda f: f[1])
        sigmas = _at_pose(sigmas, beacon, result, camera, site)
        return PhotoEvidence(
            _scene_status(result),
            result,
            None,
            blobs,
            tones,
            assignment,
            beacon,
            sigmas,
            calibration_px,
            camera,
            _misfit_reason(result, beacon, sigmas, site, calibration_px),
        ).located()
    if not fits:
        return PhotoEvidence(
            "too-few-beacons",
            None,
            None,
            blobs,
            tones,
            assignment,
            none,
            sigmas,
            calibration_px,
            camera,
            _missing_reason(blobs, tones, assignment, site),
        ).located()
    # An assignment that drops a blob fits wherever the whole one does: the most blobs win.
    most = max(f[0] for f in fits)
    best = sorted((f for f in fits if f[0] == most), key=lambda f: f[1])
    _, _, beacon, result = best[0]
    sigmas = _at_pose(sigmas, beacon, result, camera, site)
    count = int((beacon >= 0).sum())
    if len(best) > 1:
        return PhotoEvidence(
            "ambiguous",
            result,
            best[1][3].pose,
            blobs,
            tones,
            assignment,
            beacon,
            sigmas,
            calibration_px,
            camera,
            f"{count} beacons whose tones fit two assignments to the site's"
            " beacons, each with a pose: the photo cannot tell them apart",
        ).located()
    alternative = result.alternative if result.status == "ambiguous" else None
    return PhotoEvidence(
        _scene_status(result),
        result,
        alternative,
        blobs,
        tones,
        assignment,
        beacon,
        sigmas,
        calibration_px,
        camera,
        _fit_reason(result, count, camera),
    ).located()


def _scene_status(result: PoseResult) -> str:
    """The status of a one-scene result (a batch's is an array)."""
    assert isinstance(result.status, str)
    return result.status


def _fit_reason(result: PoseResult, used: int, camera: Camera) -> str:
    """The reason line of a pose that fits: ok, ambiguous (two poses of one assignment) or
    uncertain."""
    if result.status == "ambiguous":
        return f"{used} beacons fit two poses (as three points often do): the photo cannot tell them apart"
    assert result.covariance is not None  # solve_points gives every pose one
    sd = float(np.sqrt(np.trace(result.covariance[3:, 3:])))
    if result.status == "uncertain":
        return (
            f"{used} beacons fit, but the position's standard deviation, {100 * sd:.1f} cm, is more than a"
            " tenth of the distance to them: too few, too close together or too far for their sigmas"
        )
    return f"{used} beacons, reprojection RMS {result.reprojection_rms:.2f} px, position sd {100 * sd:.1f} cm"


def _misfit_reason(
    result: PoseResult, beacon: np.ndarray, sigmas: np.ndarray, site: Site, calibration_px: float
) -> str:
    """The reason line where no assignment's pose fits the blobs at their sigmas."""
    used = np.flatnonzero(beacon >= 0)
    map_sigma = site.beacon_position_sigmas[beacon[used]]
    return (
        f"the {used.size} beacons' residuals (RMS {result.reprojection_rms:.2f} px) are beyond their sigmas"
        f" ({sigmas[used].min():.2f}-{sigmas[used].max():.2f} px): the map or the camera is less exact than"
        f" the site's position_sigma ({map_sigma.max():g} m) and calibration_px ({calibration_px:g} px) say,"
        " or a blob is not its beacon"
    )


def _missing_reason(blobs: BlobSet, tones, assignment: Assignment, site: Site) -> str:
    """The reason line of "too-few-beacons": what the photo held instead."""
    if not blobs.blobs and not blobs.rejected:
        return "no light in the photo bright enough above its background to be a beacon"
    rejected: dict[str, int] = {}
    for region in blobs.rejected:
        rejected[region.reason] = rejected.get(region.reason, 0) + 1
    parts = [f"{count} {reason}" for reason, count in sorted(rejected.items())]
    if "no bands" in rejected:
        parts[[r for r, _ in sorted(rejected.items())].index("no bands")] += (
            " (steady light; from beacons, an exposure too long for their bands)"
        )
    assigned = int((assignment.status == "assigned").sum())
    measured = [f"{t.frequency:.0f}" for t in tones if math.isfinite(t.frequency)]
    lines = [f"{len(blobs.blobs)} banded blobs, {assigned} of them assigned to the site's beacons (3 needed)"]
    if measured and assigned == 0:
        tones_text = ", ".join(f"{f:g}" for f in site.beacon_frequencies)
        lines.append(
            f"their tones ({', '.join(measured)} Hz) are none of the site's ({tones_text} Hz): a photo of"
            " another site, or a camera file whose row_time is wrong"
        )
    if parts:
        lines.append("rejected: " + ", ".join(parts))
    return "; ".join(lines)


def _at_pose(sigmas: np.ndarray, beacon: np.ndarray, result: PoseResult, camera: Camera, site: Site) -> np.ndarray:
    """(K,) the blobs' sigmas with, for each blob used, its beacon's map error projected through
    the pose (what the solve weighed it by)."""
    used = np.flatnonzero(beacon >= 0)
    combined = sigmas.copy()
    combined[used] = combined_sigmas(
        result.pose.rotation,
        result.pose.position,
        site.beacon_positions[beacon[used]],
        camera,
        sigmas[used],
        site.beacon_position_sigmas[beacon[used]],
    )
    return combined


def _assignments(assignment: Assignment):
    """Every assignment of blobs to beacons the tones allow, no beacon twice: a blob "assigned"
    keeps its beacon, one "ambiguous" or "duplicate" takes each of its candidates or none, the
    others none. (K,) int arrays, -1 for a blob not used; at most MAX_ASSIGNMENTS."""
    options: list[tuple[int, ...]] = []
    for k, status in enumerate(assignment.status):
        if status == "assigned":
            options.append((int(assignment.beacon[k]),))
        elif status in ("ambiguous", "duplicate"):
            options.append(tuple(np.flatnonzero(assignment.candidates[k]).tolist()) + (-1,))
        else:
            options.append((-1,))
    for choice in itertools.islice(itertools.product(*options), MAX_ASSIGNMENTS):
        taken = [b for b in choice if b >= 0]
        if len(taken) == len(set(taken)):
            yield np.array(choice, dtype=int)
