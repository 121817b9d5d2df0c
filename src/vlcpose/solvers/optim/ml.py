"""The maximum-likelihood pose from one luminaire's four vertices: the whole solver for a scene,
from pixels to pose, covariance and status.

A scene's four starts (`luminaire_starts`) are refined in the order of their sums of squares
(`minima.next_start`, which skips a start in a known minimum's basin) by Levenberg-Marquardt on
the reprojection error (`refinement.refine`, whose docstring states the cost, the
parametrisation, the damping and the stopping tests); the distinct minima reached are kept
(`minima.record`) and the best is the pose, "ambiguous" when a second is as plausible and
"inconsistent" when the best is not, by the chi-square law of the sum of squares
(`minima.settle`); `assessed` adds the checks `solve` makes of every method. `solve_one` runs
it for one scene; `lockstep.solve_batch` runs the same steps on a batch, several scenes at a
time; `maximum_likelihood` refines from starts given (the benchmarks' truth-started oracle).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ... import status
from ...errors import ShapeError
from ...jit.flags import COUNTING, FAST, INLINED
from ..minimal.vp4l import SceneEstimate
from ..vec3 import centroid, rows4
from .luminaire_model import start_cost, unpack_luminaire, world12
from .luminaire_starts import coefficient_tuple, empty_block, scene_starts
from .minima import (
    NO_SCENE,
    SCENE_FIELDS,
    UNBOUNDED,
    first_minimum,
    next_start,
    record,
    screen_cost,
    settle,
    starts_at,
    with_starts_at,
)
from .normal_equations import put_upper
from .refinement import AT_IMPLAUSIBLE, AT_SCREEN, DEFAULT_TUNING, refine, workspace
from .residuals import PRIOR_ROWS, prior_of, rows9
from .starts import STARTS, put_order, put_start, start_costs, start_pose
from .verdict import NO_PRIORS, assessed, chi_square_quantile, prior_dof


@njit(**INLINED)
def camera_model(camera):
    """fx, fy, cx, cy, the 12 coefficients as a tuple (`coefficient_tuple`) and whether any is
    non-zero, from `Camera.parameters`: `unpack_camera` without an array, for a kernel that
    does not count references (`lockstep._solve_lanes`)."""
    d = camera[4:16]
    # Not `distorted = False` to start: the compiler would first type that as the literal False
    # and compile every kernel it reaches twice, once for the literal and once for any bool.
    distorted = d[0] != 0.0
    for k in range(1, 12):
        distorted = distorted or d[k] != 0.0
    return camera[0], camera[1], camera[2], camera[3], coefficient_tuple(d), distorted


@njit(**COUNTING)
def unpack_camera(camera):
    """fx, fy, cx, cy, the 12 coefficients (an array) and whether any is non-zero, from
    `Camera.parameters`."""
    fx, fy, cx, cy, _, distorted = camera_model(camera)
    return fx, fy, cx, cy, camera[4:16], distorted


@njit(**INLINED)
def refine_scene(
    scene,
    starts,
    vertices_world,
    centre,
    points,
    n,
    fx,
    fy,
    cx,
    cy,
    d,
    distorted,
    sigma,
    limit,
    work,
    rotation,
    position,
    alternative_rotation,
    alternative_position,
    covariance,
    prior,
    box,
    tuning,
    branches,
):
    """Scene n: refine from each start of the one-slot scene record `scene` (its starts in the
    block `starts`) in the order of `next_start` with the scene's gravity `prior`
    (`refinement.gravity_residual`), keep the distinct minima in front of the camera
    (`record`), and `settle` into scene n of the outputs (`put_scene`), minima outside `box`
    (`minima.inside`) never winning; `tuning`: the refinement's tunables
    (`options.RefineOptions.kernel`); `branches`: whether starts 0 and 1 are the planar
    ambiguity's branches, and no gravity prior fixes the tilt they differ in (`settle`). Returns
    `settle`'s status code and sum of squares."""
    current_rotation, current_position = work[6], work[7]
    while True:
        s = next_start(scene, 0, 1, starts, centre)
        if s < 0:
            break
        q, t = start_pose(starts, starts_at(scene, 0, 1), s)
        for i in range(3):
            current_position[i] = t[i]
            for j in range(3):
                current_rotation[i, j] = q[3 * i + j]
        # A refinement stops in the first minimum's basin only: the later minima are mostly the
        # other planar branch's, and of 5,774 refinements that entered a known minimum's basin
        # (20,000 scenes, 40 cm, 20 degrees, 2 px), 6 entered another's.
        known, minimum = first_minimum(scene, 0, 1)
        cost, upper = refine(
            current_rotation,
            current_position,
            vertices_world,
            points[n],
            fx,
            fy,
            cx,
            cy,
            d,
            distorted,
            work,
            tuning[AT_IMPLAUSIBLE] * limit,
            screen_cost(scene, 0, 1, limit, tuning[AT_SCREEN]),
            known,
            minimum,
            centre,
            prior,
            tuning,
        )
        if cost < np.inf and cost >= 0.0:
            record(
                scene,
                0,
                1,
                cost,
                rows9(current_rotation),
                (current_position[0], current_position[1], current_position[2]),
                upper,
                centre,
            )
    result = settle(scene, 0, 1, limit, box, sigma * sigma, starts, centre, branches)
    put_scene(rotation, position, alternative_rotation, alternative_position, covariance, n, result, sigma * sigma)
    return result[0], result[1]


@njit(cache=True, error_model="numpy", _nrt=False)
def put_scene(rotation, position, alternative_rotation, alternative_position, covariance, n, result, scale):
    """`settle`'s result into scene n of the outputs (N, 3, 3), (N, 3), (N, 3, 3), (N, 3) and
    (N, 6, 6), the covariance times `scale`."""
    _, _, q, t, alternative_q, alternative_t, inverse = result
    _put_output_pose(rotation, position, n, q, t)
    _put_output_pose(alternative_rotation, alternative_position, n, alternative_q, alternative_t)
    put_upper(inverse, scale, covariance, n)


@njit(**INLINED)
def _put_output_pose(rotation, position, n, q, t):
    for i in range(3):
        position[n, i] = t[i]
        for j in range(3):
            rotation[n, i, j] = q[3 * i + j]


def empty_outputs(n: int):
    """Rotation, position, alternative rotation and position, covariance and status codes for n scenes."""
    return (
        np.empty((n, 3, 3)),
        np.empty((n, 3)),
        np.empty((n, 3, 3)),
        np.empty((n, 3)),
        np.empty((n, 6, 6)),
        np.empty(n, dtype=np.int8),
    )


@njit(cache=True, error_model="numpy")
def _solve_one(
    points, camera, luminaire, height, priors, sigma, limit, max_reprojection, box, poses, covariance, tuning
):
    """Scene 0 of `points` (1, 4, 2), with the gravity prior `priors` ((1, 4) or (0, 4) for none,
    `refinement.prior_of`) and the position's `box` (`minima.inside`): `scene_starts`,
    `refine_scene`, `assessed`; writes the pose and the alternative into poses (1, 8, 3), the
    covariance into (1, 6, 6), and returns (status code, reprojection RMS). A batch (`lockstep.solve_batch`)
    runs the same steps with its
    refinements in lockstep, and gives the same results to rounding."""
    rotation, position, alternative_rotation, alternative_position = (
        poses[:, 0:3],
        poses[:, 3],
        poses[:, 4:7],
        poses[:, 7],
    )
    fx, fy, cx, cy, d, distorted = unpack_camera(camera)
    vertices_world, geometry = unpack_luminaire(luminaire)
    centre = geometry[1]
    work = workspace(2 * vertices_world.shape[0] + PRIOR_ROWS)
    scene, block = np.empty(SCENE_FIELDS), empty_block()
    prior = prior_of(priors, 0)
    if not scene_starts(points, height, priors, geometry, fx, fy, cx, cy, d, distorted, block, scene):
        put_scene(rotation, position, alternative_rotation, alternative_position, covariance, 0, NO_SCENE, 1.0)
        return status.DEGENERATE, np.nan
    code, cost = refine_scene(
        scene,
        block,
        vertices_world,
        centre,
        points,
        0,
        fx,
        fy,
        cx,
        cy,
        d,
        distorted,
        sigma,
        limit,
        work,
        rotation,
        position,
        alternative_rotation,
        alternative_position,
        covariance,
        prior,
        box,
        tuning,
        # A gravity prior fixes the tilt the two branches differ in: their valley is not the MAP's.
        priors.shape[0] == 0,
    )
    return assessed(code, cost, points, rotation, position, covariance, 0, centre, max_reprojection, prior)


def solve_one(
    points,
    camera,
    luminaire,
    height: float,
    sigma_px: float,
    probability: float,
    max_reprojection: float,
    priors=None,
    box=UNBOUNDED,
    options=None,
):
    """`lockstep.solve_batch` for one scene, points (1, 4, 2) pixels and camera height `height` (NaN when
    not given); priors (1, 4) (`refinement.prior_of`; None for none), box (`minima.inside`)
    and options (`options.RefineOptions`; None for the defaults) as there. Returns a `vp4l.SceneEstimate`; its
    rotation and position are read-only views of one (1, 8, 3) array that also holds the
    alternative pose: a single call makes two arrays for its results, where a batch of one
    makes seven."""
    poses, covariance = np.empty((1, 8, 3)), np.empty((1, 6, 6))
    sigma = float(sigma_px)
    priors = NO_PRIORS if priors is None else priors
    # Contiguous, as the build compiled it (`precompile`): a view of a batch's scene (the mirror
    # check's re-solve) would otherwise compile a second solver at its first call, for a minute.
    limit = chi_square_quantile(probability, 2 + prior_dof(priors)) * sigma * sigma
    code, rms = _solve_one(
        np.ascontiguousarray(points),
        camera.parameters,
        luminaire.parameters,
        height,
        priors,
        sigma,
        limit,
        max_reprojection,
        box,
        poses,
        covariance,
        DEFAULT_TUNING if options is None else options.kernel(),
    )
    poses.setflags(write=False)
    if code == status.AMBIGUOUS:
        return SceneEstimate(poses[0, 0:3], poses[0, 3], code, covariance[0], poses[0, 4:7], poses[0, 7], rms)
    return SceneEstimate(poses[0, 0:3], poses[0, 3], code, covariance[0], None, None, rms)


@njit(**INLINED)
def scene_pixels(points, n):
    """Scene n of `points` (N, 4, 2) as an 8-tuple, u then v of each vertex."""
    return (
        points[n, 0, 0],
        points[n, 0, 1],
        points[n, 1, 0],
        points[n, 1, 1],
        points[n, 2, 0],
        points[n, 2, 1],
        points[n, 3, 0],
        points[n, 3, 1],
    )


@njit(cache=True, fastmath=FAST, error_model="numpy")
def given_starts(start_rotation, start_position, n, w, points, fx, fy, cx, cy, d, distorted, prior, block, scene):
    """The starts given for scene n (start_rotation[n] (K, 3, 3), start_position[n] (K, 3),
    K <= STARTS), their `start_cost`s and `start_order` into scene 0 of `block`, and the
    one-slot scene record `scene` emptied of minima with those starts; w: the world vertices as
    a 12-tuple."""
    pixels = scene_pixels(points, n)
    for s in range(STARTS):
        k = min(s, start_rotation.shape[1] - 1)
        q = rows9(start_rotation[n, k])
        t = start_position[n, k, 0], start_position[n, k, 1], start_position[n, k, 2]
        cost = start_cost(q, t, w, pixels, fx, fy, cx, cy, d, distorted, prior)
        put_start(block, 0, s, q, t, cost if s < start_rotation.shape[1] else np.inf)
    put_order(block, 0, start_costs(block, 0))
    with_starts_at(scene, 0, 1, 0)


@njit(cache=True, error_model="numpy")
def _ml_batch(
    start_rotation,
    start_position,
    vertices_world,
    points,
    camera,
    priors,
    sigma,
    limit,
    rotation,
    position,
    alternative_rotation,
    alternative_position,
    covariance,
    codes,
    tuning,
):
    fx, fy, cx, cy, d, distorted = unpack_camera(camera)
    work = workspace(2 * vertices_world.shape[0] + PRIOR_ROWS)
    scene, block = np.empty(SCENE_FIELDS), empty_block()
    world = rows4(vertices_world)
    centre, w = centroid(world), world12(world)
    for n in range(start_rotation.shape[0]):
        prior = prior_of(priors, n)
        given_starts(start_rotation, start_position, n, w, points, fx, fy, cx, cy, d, distorted, prior, block, scene)
        codes[n], _ = refine_scene(
            scene,
            block,
            vertices_world,
            centre,
            points,
            n,
            fx,
            fy,
            cx,
            cy,
            d,
            distorted,
            sigma,
            limit,
            work,
            rotation,
            position,
            alternative_rotation,
            alternative_position,
            covariance,
            prior,
            UNBOUNDED,
            tuning,
            False,
        )


def maximum_likelihood(starts, points, camera, vertices_world, sigma_px, probability, priors=None, options=None):
    """Refine every scene from each start given and keep the best pose in front of the camera:
    the maximum a posteriori pose with the gravity prior `priors` (N, 4) (`refinement.prior_of`,
    as `vlcpose.estimation.priors.gravity_priors` makes it; None for none).

    starts: (rotations (N, K, 3, 3), positions (N, K, 3)), 1 <= K <= STARTS, NaN for a start a
    scene lacks.
    points: (N, 4, 2) pixels. A second, distinct minimum whose sum of squares is within the
    chi-square quantile (2 degrees of freedom, 4 with a prior; upper tail `probability`) at
    `sigma_px` makes the scene "ambiguous"; a best minimum beyond it makes it "inconsistent".
    options: the refinement's tunables (`options.RefineOptions`; None for the defaults).
    Returns rotation, position, alternative rotation, alternative position, covariance
    (N, 6, 6), status codes (N,).
    """
    start_rotation, start_position = starts
    if not 1 <= start_rotation.shape[1] <= STARTS:
        raise ShapeError(f"starts: 1 to {STARTS} starts per scene, got {start_rotation.shape[1]}")
    outputs = empty_outputs(points.shape[0])
    sigma = float(sigma_px)
    priors = NO_PRIORS if priors is None else np.ascontiguousarray(priors, dtype=float)
    _ml_batch(
        np.ascontiguousarray(start_rotation),
        np.ascontiguousarray(start_position),
        vertices_world,
        np.ascontiguousarray(points),
        camera.parameters,
        priors,
        sigma,
        chi_square_quantile(probability, 2 + prior_dof(priors)) * sigma * sigma,
        *outputs,
        DEFAULT_TUNING if options is None else options.kernel(),
    )
    return outputs
