"""Every status vlcpose reports, in one vocabulary: `Status`, whose values are the strings the
results carry (a `Status` is a `str`: `result.status == Status.OK` and `== "ok"` agree), each with
its meaning in `MEANINGS`; the groups say which result carries which (`SOLVE`, `PHOTO`, `FRAME`,
`LUMINAIRE`, `ASSIGNMENT`, `TRACK`). The compiled solvers carry a solve's status as a small
integer code (`OK` ... `OUT_OF_BOUNDS`), named by `NAMES`.

>>> Status.UNCERTAIN == "uncertain"
True
>>> Status("too-few-beacons") in PHOTO
True
"""

from enum import StrEnum


class Status(StrEnum):
    """A status of a solve, a photo, a ceiling's frame or luminaire, a blob's tone or a track's frame."""

    # A solve's (`PoseResult.status`), and so a photo's or a ceiling frame's when a pose was solved.
    OK = "ok"
    DEGENERATE = "degenerate"
    BEHIND_CAMERA = "behind-camera"
    NOT_LEVEL = "not-level"
    SEARCH_EDGE = "search-edge"
    INCONSISTENT = "inconsistent"
    AMBIGUOUS = "ambiguous"
    MIRRORED = "mirrored"
    UNCERTAIN = "uncertain"
    OUT_OF_BOUNDS = "out-of-bounds"
    # A photo's where no pose was solved (`PhotoPose.status`).
    TOO_FEW_BEACONS = "too-few-beacons"
    # A located frame's where no solve was made (`Located.status`, `FramePose.status`); NOT_DECODED
    # is a luminaire's too.
    NO_LUMINAIRE = "no-luminaire"
    UNKNOWN_LUMINAIRE = "unknown-luminaire"
    NOT_DECODED = "not-decoded"
    # A luminaire's (`TrackReport.status`).
    USED = "used"
    NOT_IN_SITE = "not-in-site"
    DISAGREES = "disagrees-with-site"
    CONFLICTING = "conflicting-frames"
    IDENTIFIED = "identified-by-site"
    # A blob's assignment to a beacon (`Assignment.status`).
    ASSIGNED = "assigned"
    NO_TONE = "no-tone"
    UNKNOWN_TONE = "unknown-tone"
    DUPLICATE = "duplicate"
    # A track's frame (`Track.status`, `TrackedPose.status`).
    WAITING = "waiting"
    TRACKED = "tracked"
    PREDICTED = "predicted"
    REJECTED = "rejected"
    RESTARTED = "restarted"
    LOST = "lost"

    @property
    def meaning(self) -> str:
        """What the status means (`MEANINGS`)."""
        return MEANINGS[self]


S = Status
# Which result carries which statuses.
SOLVE = (S.OK, S.DEGENERATE, S.BEHIND_CAMERA, S.NOT_LEVEL, S.SEARCH_EDGE, S.INCONSISTENT, S.AMBIGUOUS, S.MIRRORED,
         S.UNCERTAIN, S.OUT_OF_BOUNDS)  # fmt: skip
PHOTO = (*SOLVE, S.TOO_FEW_BEACONS)
FRAME = (*SOLVE, S.NO_LUMINAIRE, S.UNKNOWN_LUMINAIRE, S.NOT_DECODED)
LUMINAIRE = (S.USED, S.NOT_DECODED, S.NOT_IN_SITE, S.DISAGREES, S.CONFLICTING, S.IDENTIFIED)
ASSIGNMENT = (S.ASSIGNED, S.NO_TONE, S.UNKNOWN_TONE, S.AMBIGUOUS, S.DUPLICATE)
TRACK = (S.WAITING, S.TRACKED, S.PREDICTED, S.REJECTED, S.RESTARTED, S.AMBIGUOUS, S.LOST)

MEANINGS = {
    S.OK: "a pose the solver trusts",
    S.DEGENERATE: "the image points admit no pose; the pose is NaN",
    S.BEHIND_CAMERA: "the pose puts a luminaire vertex on or behind the camera's plane",
    S.NOT_LEVEL: "vp4l-basic was asked to solve a luminaire that is not level; its model does not hold",
    S.SEARCH_EDGE: "the height search of eqs. (34)-(36) found its minimum at an end of its range",
    S.INCONSISTENT: "the pose does not explain the image points: reprojection RMS above max_reprojection"
    " times the luminaire's image diagonal, or (ml) a residual beyond the chi-square bound at sigma_px",
    S.AMBIGUOUS: "two explanations fit as well as the noise allows. A solve's (ml): a second, distinct pose fits"
    " the image points; both are returned. A blob's: two or more beacons' tones within the gate, the tone cannot"
    " tell them apart. A track's frame: no hypothesis leads clearly (the likeliest one's probability is below the"
    " Tracker's confidence), or since an ambiguous frame the track could not place (both poses inside its gate,"
    " or a valley's two ends) too few ok frames have been taken in: no confident pose; the pose is the likeliest"
    " one's, `alternative` the next one's, and"
    " the covariance spans both",
    S.MIRRORED: "the points fit the luminaire only in the reversed order p1, p4, p3, p2: the vertex order is"
    " mirrored (check how P1..P4 were matched)",
    S.UNCERTAIN: "(ml) the pose fits, but its position standard deviation exceeds a tenth of its distance to"
    " the luminaire: the first-order covariance, and so the pose's error bars, cannot be trusted there",
    S.OUT_OF_BOUNDS: "(ml with bounds=) every minimum found puts the camera outside the bounds given; the pose"
    " is the best of them",
    S.TOO_FEW_BEACONS: "fewer than three of the photo's blobs could be beacons: no pose",
    S.NO_LUMINAIRE: "no decoded luminaire in view in the frame: no pose",
    S.UNKNOWN_LUMINAIRE: "only luminaires the site does not hold (or disagrees with) in view: no pose",
    S.USED: "decoded (and, with a site, the site's): its corners are used",
    S.NOT_DECODED: "a luminaire's: its transmitter's stream was never decoded (nor the site named it): not used."
    " A frame's: luminaires in view, but none whose first VLC frame was received by the frame's time (or no"
    " window's geometry yet): no pose",
    S.NOT_IN_SITE: "its decoded id is not the site's: not used",
    S.DISAGREES: "its broadcast vertices, or the kind it was seen as, disagree with the site's: not used",
    S.CONFLICTING: "its frames decoded to different ids or vertices: not used",
    S.IDENTIFIED: "not decoded, but its corners fit one of the site's luminaires through the others' pose: used",
    S.ASSIGNED: "one beacon's tone within the gate, and no other blob's: `beacon` is it",
    S.NO_TONE: "the blob's frequency is NaN (no bands measured): no beacon",
    S.UNKNOWN_TONE: "no beacon's tone within the gate: a light of a tone the site does not hold",
    S.DUPLICATE: "another blob's tone names the same one beacon: neither is taken",
    S.WAITING: "no pose yet: the filter starts at the first frame with one; the pose is NaN",
    S.TRACKED: "the frame's pose was taken in by the likeliest hypothesis, which leads the others clearly"
    " (probability at least the Tracker's confidence)",
    S.PREDICTED: "the frame has no pose (out of view, not decoded, not ok): the motion model alone,"
    " with the gyroscope and gravity when given",
    S.REJECTED: "the likeliest hypothesis took none of the frame's poses (beyond its chi-square gate, or"
    " less likely than an outlier): predicted only",
    S.RESTARTED: "poses were rejected for longer than restart_after: the filter started again from this one",
    S.LOST: "predicted (or rejected) for so long that the position's standard deviation exceeds the"
    " Tracker's lost_sigma: the pose is a guess; the next pose that passes the gate takes over",
}

# A solve's statuses as the compiled solvers carry them.
OK = 0
DEGENERATE = 1
BEHIND_CAMERA = 2
NOT_LEVEL = 3
SEARCH_EDGE = 4
INCONSISTENT = 5
AMBIGUOUS = 6
MIRRORED = 7
UNCERTAIN = 8
OUT_OF_BOUNDS = 9

# The statuses whose pose fits its points, whether or not it is trusted: an ambiguous scene's
# two poses both do.
FITTING = (OK, UNCERTAIN, AMBIGUOUS)

# Each code's name, as a plain str (the solvers' tables of names are NumPy strings).
NAMES = {code: str(name.value) for code, name in enumerate(SOLVE)}
