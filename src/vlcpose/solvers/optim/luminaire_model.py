"""A luminaire as the starts see it: its world vertices and frame (`luminaire_geometry`), a
pixel's ray, and a start's cost over the four vertices (`pose_cost`, `start_cost`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...jit.flags import COUNTING, INLINED, INLINED_FAST
from ...model.camera import undistort
from ..minimal.planar import adjugate, square_to_quad
from ..vec3 import centroid, row, rows4
from .residuals import prior_cost, project_vertex

# Vertex triples for P3P starts: each leaves one vertex out.
_TRIPLES = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))


@njit(**INLINED)
def world12(world):
    """The world vertices as a 12-tuple, x, y, z of each, from four 3-tuples (`vec3.rows4`, the
    first of `luminaire_geometry`)."""
    return world[0] + world[1] + world[2] + world[3]


@njit(**INLINED)
def luminaire_geometry(luminaire):
    """What the starts need from `Luminaire.parameters`, as a tuple of tuples (`starts_of`'
    geometry): the world vertices as four 3-tuples and their centre, the order normal,
    world_from_luminaire (rows), the vertices in the luminaire's own frame, the area, whether it
    is level, its up sign, and the projective map from the unit square to the luminaire's frame
    that `planar.planar_branches` takes."""
    vertices_world = luminaire[0:12].reshape(4, 3)
    vertices_luminaire = luminaire[24:32].reshape(4, 2)
    x = (vertices_luminaire[0, 0], vertices_luminaire[1, 0], vertices_luminaire[2, 0], vertices_luminaire[3, 0])
    y = (vertices_luminaire[0, 1], vertices_luminaire[1, 1], vertices_luminaire[2, 1], vertices_luminaire[3, 1])
    world_from_luminaire = luminaire[15:24].reshape(3, 3)
    world = rows4(vertices_world)
    return (
        world,
        centroid(world),
        (luminaire[12], luminaire[13], luminaire[14]),
        (row(world_from_luminaire, 0), row(world_from_luminaire, 1), row(world_from_luminaire, 2)),
        ((x[0], y[0]), (x[1], y[1]), (x[2], y[2]), (x[3], y[3])),
        luminaire[32],
        luminaire[33] != 0.0,
        luminaire[34],
        adjugate(square_to_quad(x, y)),
    )


@njit(**COUNTING)
def unpack_luminaire(luminaire):
    """From `Luminaire.parameters`: the world vertices (4, 3), and its `luminaire_geometry`."""
    return luminaire[0:12].reshape(4, 3), luminaire_geometry(luminaire)


@njit(**INLINED)
def ray(u, v, fx, fy, cx, cy, d, distorted):
    """The viewing ray (3-tuple, z = 1) of pixel (u, v)."""
    # The focal lengths' reciprocals, which the compiler computes once for a block's loop.
    x, y = (u - cx) * (1.0 / fx), (v - cy) * (1.0 / fy)
    if distorted:
        x, y = undistort(x, y, d)
    return x, y, 1.0


@njit(**INLINED_FAST)
def _vertex_cost(sums, i, q, t, w, pixels, fx, fy, cx, cy, d, distorted):
    """`pose_cost`'s sums with vertex i added."""
    cost, front = sums
    ahead, ru, rv, _, _, _, _, _, _ = project_vertex(
        q, t, w[3 * i], w[3 * i + 1], w[3 * i + 2], pixels[2 * i], pixels[2 * i + 1], fx, fy, cx, cy, d, distorted
    )
    return cost + (ru * ru + rv * rv), front & ahead


@njit(**INLINED_FAST)
def pose_cost(q, t, w, pixels, fx, fy, cx, cy, d, distorted):
    """`evaluate`'s (sum of squares, all vertices in front) without derivatives, for the pose
    (q, t) as tuples, the world vertices `w` as a 12-tuple and their pixels as an 8-tuple.
    Four vertices, unrolled and without a branch, for `block_starts`' SIMD loop (which a loop
    over K points would stop)."""
    sums = (0.0, True)
    sums = _vertex_cost(sums, 0, q, t, w, pixels, fx, fy, cx, cy, d, distorted)
    sums = _vertex_cost(sums, 1, q, t, w, pixels, fx, fy, cx, cy, d, distorted)
    sums = _vertex_cost(sums, 2, q, t, w, pixels, fx, fy, cx, cy, d, distorted)
    return _vertex_cost(sums, 3, q, t, w, pixels, fx, fy, cx, cy, d, distorted)


@njit(**INLINED_FAST)
def start_cost(q, t, w, pixels, fx, fy, cx, cy, d, distorted, prior):
    """A start's sum of squares (`pose_cost`, plus the gravity prior's `refinement.prior_cost`,
    as the refinement's cost), +inf for a start that is not finite or has a vertex behind the
    camera (a NaN in the pose gives a NaN sum)."""
    cost, front = pose_cost(q, t, w, pixels, fx, fy, cx, cy, d, distorted)
    cost += prior_cost(q, prior)
    return cost if front & math.isfinite(cost) else np.inf
