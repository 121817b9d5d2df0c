"""The starts of a luminaire: the poses the refinements of a scene of its four vertices begin
from, computed BLOCK scenes at a time (`block_starts`) into a block of starts (`starts`).

Four starts (`starts_of`): both branches of the planar two-fold ambiguity, decomposed from the
homography of the luminaire (`planar.planar_branches`); Section III's camera-frame luminaire
(eqs. (3)-(12)) aligned to the world by absolute orientation; and V-P4L (Section IV's basic
algorithm, eqs. (17)-(28), for a level luminaire, else Section V's 2D localisation, eqs.
(29)-(30)). Where Section III fails because the luminaire is seen near edge-on, the last two
come from P3P on the vertex triples instead (`_triple_starts`). Each start's sum of squares over
the four vertices fixes the order they are refined in (`starts.start_order`).

Four points, unrolled, and no branch: the loop over a block's scenes runs in SIMD instructions,
and a single scene runs the same arithmetic as a block of one.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...jit.flags import COUNTING, INLINED
from .. import soa
from ..minimal import p3p
from ..minimal.absolute_orientation import absolute_orientation
from ..minimal.camera_frame import REASON_HORIZON, REASON_NON_CONVEX, REASON_NONE, reconstruct_scene
from ..minimal.planar import planar_branches
from ..minimal.vp4l import basic_row, plan_pose
from ..minimal.vp4l_height import dh_row
from ..vec3 import row, scale
from .basins import BASIN_TRACE, near, rows_dot
from .luminaire_model import _TRIPLES, ray, start_cost, world12
from .minima import with_starts_at
from .residuals import prior_of, rows9
from .starts import BLOCK, START_FIELDS, STARTS, cost_field, put_order, put_start, start_costs, start_pose

# A block: the starts first (`starts`), then what `block_starts` computes them from: u, v of
# each vertex, the camera height (NaN when not given), x, y of each vertex's ray (z = 1),
# Section III's reason (`camera_frame`), and the scene's gravity prior (`refinement.prior_of`).
(
    _BLOCK_PIXELS,
    _BLOCK_HEIGHT,
    _BLOCK_RAYS,
    _BLOCK_REASON,
    _BLOCK_CHIRALITY,
    _BLOCK_NORMAL,
    _BLOCK_VERTICES,
    _BLOCK_PRIOR,
    BLOCK_FIELDS,
) = soa.layout(8, 1, 8, 1, 1, 3, 12, 4, first=START_FIELDS)


@njit(**INLINED)
def block_prior(block, b):
    """Block scene b's gravity prior, `refinement.gravity_residual`'s 4-tuple."""
    return soa.get3(block, _BLOCK_PRIOR, b, BLOCK) + (soa.get(block, _BLOCK_PRIOR + 3, b, BLOCK),)


@njit(**COUNTING)
def empty_block():
    return np.empty(BLOCK_FIELDS * BLOCK)


@njit(**INLINED)
def fill_block(block, points, heights, priors, first):
    """The pixels, camera heights and gravity priors of scenes first.. of `points` (N, 4, 2)
    into a block, the last scene repeated past the end of the batch; heights: (N,) metres or
    NaN, or (0,); priors: (N, 4) as `refinement.prior_of` reads them, or (0, 4)."""
    last = points.shape[0] - 1
    for b in range(BLOCK):
        n = min(first + b, last)
        for i in range(4):
            block[(_BLOCK_PIXELS + 2 * i) * BLOCK + b] = points[n, i, 0]
            block[(_BLOCK_PIXELS + 2 * i + 1) * BLOCK + b] = points[n, i, 1]
        block[_BLOCK_HEIGHT * BLOCK + b] = heights[n] if heights.shape[0] > 0 else np.nan
        prior = prior_of(priors, n)
        soa.put3(block, _BLOCK_PRIOR, b, BLOCK, prior[0:3])
        block[(_BLOCK_PRIOR + 3) * BLOCK + b] = prior[3]


@njit(**INLINED)
def _block_rays(block, b):
    """Block scene b's four rays (3-tuples), with their z of 1 a constant the compiler sees: the
    starts divide by it (`planar.planar_branches`, `camera_frame.reconstruct_scene`), and a
    division by a constant 1 is no division."""
    return (
        (block[_BLOCK_RAYS * BLOCK + b], block[(_BLOCK_RAYS + 1) * BLOCK + b], 1.0),
        (block[(_BLOCK_RAYS + 2) * BLOCK + b], block[(_BLOCK_RAYS + 3) * BLOCK + b], 1.0),
        (block[(_BLOCK_RAYS + 4) * BLOCK + b], block[(_BLOCK_RAYS + 5) * BLOCK + b], 1.0),
        (block[(_BLOCK_RAYS + 6) * BLOCK + b], block[(_BLOCK_RAYS + 7) * BLOCK + b], 1.0),
    )


@njit(**INLINED)
def _block_pixels(block, b):
    """Block scene b's pixels as an 8-tuple, u, v of each vertex."""
    return soa.get6(block, _BLOCK_PIXELS, b, BLOCK) + (
        soa.get(block, _BLOCK_PIXELS + 6, b, BLOCK),
        soa.get(block, _BLOCK_PIXELS + 7, b, BLOCK),
    )


@njit(**INLINED)
def _block_vertices(block, b):
    """Block scene b's camera-frame vertices (four 3-tuples) of Section III."""
    return (
        soa.get3(block, _BLOCK_VERTICES, b, BLOCK),
        soa.get3(block, _BLOCK_VERTICES + 3, b, BLOCK),
        soa.get3(block, _BLOCK_VERTICES + 6, b, BLOCK),
        soa.get3(block, _BLOCK_VERTICES + 9, b, BLOCK),
    )


@njit(cache=True, error_model="numpy", _nrt=False)
def _rays_stage(block, count, fx, fy, cx, cy, coefficients, distorted):
    """The rays of the first `count` scenes' pixels (undistortion iterates: a loop of its own)."""
    for b in range(count):
        for i in range(4):
            r = ray(
                block[(_BLOCK_PIXELS + 2 * i) * BLOCK + b],
                block[(_BLOCK_PIXELS + 2 * i + 1) * BLOCK + b],
                fx,
                fy,
                cx,
                cy,
                coefficients,
                distorted,
            )
            block[(_BLOCK_RAYS + 2 * i) * BLOCK + b] = r[0]
            block[(_BLOCK_RAYS + 2 * i + 1) * BLOCK + b] = r[1]


@njit(cache=True, error_model="numpy", _nrt=False)
def _camera_frame_stage(block, count, area):
    """Section III (eqs. (3)-(12)) of the first `count` scenes: the reason, chirality, normal
    and camera-frame vertices."""
    for b in range(count):
        reason, chirality, normal, vertices = reconstruct_scene(_block_rays(block, b), area)
        block[_BLOCK_REASON * BLOCK + b] = reason
        block[_BLOCK_CHIRALITY * BLOCK + b] = chirality
        soa.put3(block, _BLOCK_NORMAL, b, BLOCK, normal)
        soa.put3(block, _BLOCK_VERTICES, b, BLOCK, vertices[0])
        soa.put3(block, _BLOCK_VERTICES + 3, b, BLOCK, vertices[1])
        soa.put3(block, _BLOCK_VERTICES + 6, b, BLOCK, vertices[2])
        soa.put3(block, _BLOCK_VERTICES + 9, b, BLOCK, vertices[3])


@njit(cache=True, error_model="numpy", _nrt=False)
def _branch_stage(block, count, geometry):
    """Starts 0 and 1 of the first `count` scenes: both planar branches of the homography."""
    _, centre, _, world_from_luminaire, vertices_luminaire, _, _, _, luminaire_from_square = geometry
    for b in range(count):
        _, q0, t0, q1, t1 = planar_branches(
            _block_rays(block, b), vertices_luminaire, luminaire_from_square, world_from_luminaire, centre
        )
        put_start(block, b, 0, q0, t0, np.nan)
        put_start(block, b, 1, q1, t1, np.nan)


@njit(cache=True, error_model="numpy", _nrt=False)
def _aligned_stage(block, count, geometry):
    """Starts 2 and 3 of the first `count` scenes from Section III's luminaire: aligned to the
    world by absolute orientation, and V-P4L (the basic algorithm for a level luminaire, else
    V-P4L-DH 2D at the scene's camera height or, where that is NaN, at the absolute pose's)."""
    world, _, order_normal_world, _, _, _, level, up, _ = geometry
    for b in range(count):
        chirality = block[_BLOCK_CHIRALITY * BLOCK + b]
        normal = soa.get3(block, _BLOCK_NORMAL, b, BLOCK)
        vertices = _block_vertices(block, b)
        height = block[_BLOCK_HEIGHT * BLOCK + b]
        q2, t2 = absolute_orientation(scale(normal, chirality), vertices, order_normal_world, world)
        # `vp4l.basic_scene` or `vp4l.dh_plan_scene`, as one `plan_pose` from the third row either
        # estimates: written as a branch, the SIMD loop would compute both whole
        # (docs/performance.md, "Behind the comments" 4).
        dh_height = height if math.isfinite(height) else t2[2]
        third_row = basic_row(normal, chirality, up) if level else dh_row(vertices, world, dh_height)
        q3, t3 = plan_pose(third_row, vertices, world, height if level else dh_height)
        put_start(block, b, 2, q2, t2, np.nan)
        put_start(block, b, 3, q3, t3, np.nan)


@njit(cache=True, error_model="numpy", _nrt=False)
def _cost_stage(block, count, w, fx, fy, cx, cy, coefficients, distorted):
    """The four starts' sums of squares (`start_cost`) of the first `count` scenes, and the
    order they are refined in. The loop over the scenes is the inner one, so that it runs in
    SIMD, and `start_cost` is compiled once, not once per start."""
    for s in range(STARTS):
        for b in range(count):
            q, t = start_pose(block, b, s)
            block[cost_field(s) * BLOCK + b] = start_cost(
                q, t, w, _block_pixels(block, b), fx, fy, cx, cy, coefficients, distorted, block_prior(block, b)
            )
    for b in range(count):
        put_order(block, b, start_costs(block, b))


@njit(cache=True, error_model="numpy", _nrt=False)
def block_starts(block, count, geometry, w, fx, fy, cx, cy, coefficients, distorted):
    """The four starts of the first `count` scenes of a block (`fill_block` gave their pixels
    and heights) and their sums of squares: both planar branches of the homography
    (`planar.planar_branches`); Section III's camera-frame luminaire (eqs. (3)-(12)) aligned to
    the world by absolute orientation; and V-P4L. One stage at a time over the block, each a
    loop with no branch that the compiler runs in SIMD instructions and compiles on its own
    (one loop of them all took two thirds of the single-scene solver's compile). w: the world
    vertices as a 12-tuple; coefficients: the lens's 12 as a tuple. A single scene and a batch
    both take their starts from here, so the starts are compiled once."""
    _rays_stage(block, count, fx, fy, cx, cy, coefficients, distorted)
    _camera_frame_stage(block, count, geometry[5])
    _branch_stage(block, count, geometry)
    _aligned_stage(block, count, geometry)
    _cost_stage(block, count, w, fx, fy, cx, cy, coefficients, distorted)
    for b in range(count):
        if edge_on(block[_BLOCK_REASON * BLOCK + b]):
            _triple_starts(block, b, w, geometry[1], fx, fy, cx, cy, coefficients, distorted)


@njit(**INLINED)
def apart(q_a, t_a, q_b, t_b, centre):
    """Whether pose b lies outside the basin test's reach of pose a (`basins.in_basin`'s
    bounds on rotation and position): a second start that could only descend to the first's
    minimum is no second start."""
    trace = rows_dot(q_a, 0, q_b, 0) + rows_dot(q_a, 1, q_b, 1) + rows_dot(q_a, 2, q_b, 2)
    return not (near(t_b, t_a, centre) and trace >= BASIN_TRACE)


@njit(**INLINED)
def _least_apart(q, t, rotation, position, costs, triples, count, triple, centre):
    """Of the first `count` poses (rotation (K, 3, 3), position (K, 3), their `costs`, and
    `triples` saying which triple each is of), the one of least cost that is `apart` from
    pose q, t, among those of `triple` (all for -1); -1 for none."""
    least = -1
    for m in range(count):
        if (
            costs[m] < np.inf
            and (least < 0 or costs[m] < costs[least])
            and (triple < 0 or triples[m] == triple)
            and apart(q, t, rows9(rotation[m]), row(position, m), centre)
        ):
            least = m
    return least


# Its own reference counting (`_nrt=True`): it allocates, and `lockstep._solve_lanes`, which
# calls it through `block_starts`, runs without.
@njit(cache=True, error_model="numpy", _nrt=True)
def _triple_starts(block, b, w, centre, fx, fy, cx, cy, coefficients, distorted):
    """Starts 2 and 3 of block scene b, which Section III leaves empty for a scene seen edge-on
    (`edge_on`), from P3P on each vertex triple (`p3p.poses`): the pose of least sum of squares
    over all four points (`start_cost`), and the least of the other solutions of its triple
    apart from it (`apart`), else the least of all those apart from it. The planar branches
    alone can both put a vertex behind the camera on such a view, or lead a refinement at a high
    noise to the minimum at the luminaire's far end."""
    rays = _block_rays(block, b)
    pixels = soa.get6(block, _BLOCK_PIXELS, b, BLOCK) + (
        soa.get(block, _BLOCK_PIXELS + 6, b, BLOCK),
        soa.get(block, _BLOCK_PIXELS + 7, b, BLOCK),
    )
    world = ((w[0], w[1], w[2]), (w[3], w[4], w[5]), (w[6], w[7], w[8]), (w[9], w[10], w[11]))
    rotation, position = np.empty((4 * p3p.MAX_POSES, 3, 3)), np.empty((4 * p3p.MAX_POSES, 3))
    costs = np.full(4 * p3p.MAX_POSES, np.inf)
    # Which triple each pose is of.
    triples = np.empty(4 * p3p.MAX_POSES, np.int64)
    count = 0
    for index, triple in enumerate(_TRIPLES):
        i, j, k = triple
        found = p3p.poses(
            (rays[i], rays[j], rays[k]), (world[i], world[j], world[k]), rotation[count:], position[count:]
        )
        for m in range(count, count + found):
            costs[m] = start_cost(
                rows9(rotation[m]),
                row(position, m),
                w,
                pixels,
                fx,
                fy,
                cx,
                cy,
                coefficients,
                distorted,
                block_prior(block, b),
            )
            triples[m] = index
        count += found
    best = np.argmin(costs[:count]) if count > 0 else 0
    if count == 0 or not costs[best] < np.inf:
        return
    q, t = rows9(rotation[best]), row(position, best)
    put_start(block, b, 2, q, t, costs[best])
    # The other solutions of the best pose's triple fit its three points as exactly: on an
    # edge-on view, one lies at each end of the luminaire, and the one that fits the fourth point
    # best can sit at the wrong end. The poses of the other triples near it are its copies.
    second = _least_apart(q, t, rotation, position, costs, triples, count, triples[best], centre)
    if second < 0:
        second = _least_apart(q, t, rotation, position, costs, triples, count, -1, centre)
    if second >= 0:
        put_start(block, b, 3, rows9(rotation[second]), row(position, second), costs[second])
    put_order(block, b, start_costs(block, b))


@njit(**INLINED)
def edge_on(reason):
    """Whether Section III failed only because the luminaire is seen near edge-on: a ray within
    0.1 degree of its plane, or an image quadrilateral so thin that noise made it non-convex.
    The points still fix the pose there: the homography gives the planar branches without
    Section III, and P3P its two other starts (`_triple_starts`)."""
    return (reason == REASON_HORIZON) | (reason == REASON_NON_CONVEX)


@njit(**INLINED)
def take_starts(starts, at, scene, slot, stride) -> bool:
    """The block scene at `at` (in `starts`, an array of blocks) into the scene record in
    `slot` (`with_starts_at`). False when the points admit no pose: Section III found two of
    them coincident or all collinear, or a point without a ray."""
    with_starts_at(scene, slot, stride, at)
    reason = starts[_BLOCK_REASON * BLOCK + at]
    return (reason == REASON_NONE) | edge_on(reason)


@njit(**INLINED)
def coefficient_tuple(d):
    """The lens's 12 coefficients as a tuple: what `block_starts` and `lockstep`'s lanes take
    (the compiler cannot tell that an array does not overlap the arrays they write)."""
    return (d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8], d[9], d[10], d[11])


@njit(**COUNTING)
def scene_starts(points, height, priors, geometry, fx, fy, cx, cy, d, distorted, block, scene) -> bool:
    """Scene 0 of `points` (1, 4, 2) pixels, camera height `height` (NaN when not given) and
    gravity prior `priors` ((1, 4) or (0, 4), `refinement.prior_of`): its
    starts and their sums of squares into scene 0 of `block` by `block_starts` as a batch's,
    and the one-slot scene record `scene` emptied of minima with those starts; `geometry` from
    `unpack_luminaire`, the rest from `ml.unpack_camera`. False when the points admit no pose
    (`take_starts`)."""
    fill_block(block, points, np.full(1, height), priors, 0)
    # points.shape[0] (1), not a literal 1: a literal would compile a second `block_starts`.
    block_starts(
        block, points.shape[0], geometry, world12(geometry[0]), fx, fy, cx, cy, coefficient_tuple(d), distorted
    )
    return take_starts(block, 0, scene, 0, 1)
