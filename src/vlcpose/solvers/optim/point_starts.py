"""The starts of a set of K >= 3 known points: the poses the refinements of such a scene begin
from, into a block of starts (`starts`).

P3P (`p3p.poses`: up to four poses from three points) on a few triples of the points seen. A
minimal solver, because it fits every set, coplanar or not, and for a planar or near-planar set
its solutions include both branches of the two-fold ambiguity, each of which then has a start:
a planar homography would need the points coplanar, and a non-minimal closed form (DLT, EPnP)
gives one pose, which loses accuracy as the set flattens. The triples are TRIPLES distinct ones
of the m points seen: the i-th, (i + 1)-th and (i + 1 + (m - 1) // 2)-th, modulo m (one triple
for m = 3; for m = 4 the four that leave one point out, as a luminaire's edge-on starts). Every
P3P pose is ranked by its sum of squares over all the points seen (`refinement.evaluate`); the
starts are the least, then in turn the least outside the basin test's reach of every start
taken (`luminaire_starts.apart`), up to `starts.STARTS`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...jit.flags import COUNTING, INLINED
from ..minimal import p3p
from ..vec3 import row
from .luminaire_model import ray
from .luminaire_starts import apart
from .minima import with_starts_at
from .residuals import evaluate, prior_cost, rows9
from .starts import STARTS, put_order, put_start, start_costs, start_pose

TRIPLES = 4
_NO_ROTATION, _NO_POSITION = (math.nan,) * 9, (math.nan,) * 3


@njit(**COUNTING)
def seen_points(points):
    """The rows of points (K, 2) that are not NaN, as an index array, and how many there are."""
    seen = np.empty(points.shape[0], np.int64)
    count = 0
    for i in range(points.shape[0]):
        if not (math.isnan(points[i, 0]) or math.isnan(points[i, 1])):
            seen[count] = i
            count += 1
    return seen, count


@njit(**INLINED)
def _apart_from_taken(block, taken, q, t, centre):
    """Whether pose (q, t) is `apart` from every one of the first `taken` starts of scene 0."""
    for s in range(taken):
        taken_q, taken_t = start_pose(block, 0, s)
        if not apart(taken_q, taken_t, q, t, centre):
            return False
    return True


@njit(cache=True, error_model="numpy")
def point_starts(world, points, seen, count, fx, fy, cx, cy, d, distorted, centre, work, block, scene, prior) -> bool:
    """The starts of one scene into scene 0 of `block`, and the one-slot scene record `scene`
    emptied of minima with them. world: (K, 3) metres; points: (K, 2) pixels, NaN rows not seen;
    `seen`, `count` from `seen_points`; `centre` the seen points' centre; `work` from
    `refinement.workspace`; `prior` the scene's gravity prior, whose cost the starts' sums of
    squares include as the refinement's do. False when fewer than three points are seen or no P3P pose puts
    every point seen in front of the camera."""
    for s in range(STARTS):
        put_start(block, 0, s, _NO_ROTATION, _NO_POSITION, np.inf)
    with_starts_at(scene, 0, 1, 0)
    if count < 3:
        return False
    rotation, position = np.empty((TRIPLES * p3p.MAX_POSES, 3, 3)), np.empty((TRIPLES * p3p.MAX_POSES, 3))
    costs = np.full(TRIPLES * p3p.MAX_POSES, np.inf)
    step = max(1, (count - 1) // 2)
    found = 0
    for i in range(1 if count == 3 else TRIPLES):
        a, b, c = seen[i % count], seen[(i + 1) % count], seen[(i + 1 + step) % count]
        rays = (
            ray(points[a, 0], points[a, 1], fx, fy, cx, cy, d, distorted),
            ray(points[b, 0], points[b, 1], fx, fy, cx, cy, d, distorted),
            ray(points[c, 0], points[c, 1], fx, fy, cx, cy, d, distorted),
        )
        poses = p3p.poses(rays, (row(world, a), row(world, b), row(world, c)), rotation[found:], position[found:])
        for m in range(found, found + poses):
            cost, front = evaluate(
                rotation[m], position[m], world, points, fx, fy, cx, cy, d, distorted, work[0], work[1]
            )
            cost += prior_cost(rows9(rotation[m]), prior)
            costs[m] = cost if front and math.isfinite(cost) else np.inf
        found += poses
    taken = 0
    for s in range(STARTS):
        least = -1
        for m in range(found):
            if (
                costs[m] < np.inf
                and (least < 0 or costs[m] < costs[least])
                and _apart_from_taken(block, taken, rows9(rotation[m]), row(position, m), centre)
            ):
                least = m
        if least < 0:
            break
        put_start(block, 0, s, rows9(rotation[least]), row(position, least), costs[least])
        taken += 1
    put_order(block, 0, start_costs(block, 0))
    return taken > 0
