"""The statuses a pose result can carry, as small integer codes inside the solvers."""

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

NAMES = {
    OK: "ok",
    DEGENERATE: "degenerate",
    BEHIND_CAMERA: "behind-camera",
    NOT_LEVEL: "not-level",
    SEARCH_EDGE: "search-edge",
    INCONSISTENT: "inconsistent",
    AMBIGUOUS: "ambiguous",
    MIRRORED: "mirrored",
    UNCERTAIN: "uncertain",
    OUT_OF_BOUNDS: "out-of-bounds",
}

MEANINGS = {
    "ok": "a pose the solver trusts",
    "degenerate": "the image points admit no pose; the pose is NaN",
    "behind-camera": "the pose puts a luminaire vertex on or behind the camera's plane",
    "not-level": "vp4l-basic was asked to solve a luminaire that is not level; its model does not hold",
    "search-edge": "the height search of eqs. (34)-(36) found its minimum at an end of its range",
    "inconsistent": "the pose does not explain the image points: reprojection RMS above max_reprojection"
    " times the luminaire's image diagonal, or (ml) a residual beyond the chi-square bound at sigma_px",
    "ambiguous": "(ml) a second, distinct pose fits the image points as well as the noise allows; both are returned",
    "mirrored": "the points fit the luminaire only in the reversed order p1, p4, p3, p2: the vertex order is"
    " mirrored (check how P1..P4 were matched)",
    "uncertain": "(ml) the pose fits, but its position standard deviation exceeds a tenth of its distance to"
    " the luminaire: the first-order covariance, and so the pose's error bars, cannot be trusted there",
    "out-of-bounds": "(ml with bounds=) every minimum found puts the camera outside the bounds given; the pose"
    " is the best of them",
}
