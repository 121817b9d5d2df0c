"""The luminaire: four vertices P1..P4 of a planar parallelogram, in the VLC broadcast order."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..checks import finite, positive_scalar, trailing_shape
from ..errors import LuminaireError, VlcError
from . import rotation as rot

# Geometric tolerance: absolute metres, or this fraction of the longest diagonal if larger.
# 2 mm absorbs the 1 mm coordinate resolution of the VLC broadcast (docs/conventions.md).
DEFAULT_TOLERANCE = 2e-3
RELATIVE_TOLERANCE = 2e-3


@dataclass(frozen=True, eq=False)
class Luminaire:
    """A rectangular (in general, parallelogram) luminaire.

    vertices_world: (4, 3) float, metres, world frame, P1..P4 in the order the VLC broadcast
    gives; P1 is the transmitting vertex and P1-P2-P3-P4 runs around the boundary.
    tolerance: how far, in metres, the vertices may be from a planar parallelogram (default: the
    larger of 2 mm and 0.2 % of the longest diagonal). Also decides `is_level`.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> luminaire.vertices_world.shape  # P1..P4, world metres
    (4, 3)
    >>> luminaire.center.tolist()
    [2.5, 2.5, 3.0]
    """

    vertices_world: np.ndarray
    tolerance: float | None = None

    def __post_init__(self):
        vertices = finite(trailing_shape(self.vertices_world, "vertices_world", (4, 3), batch=False), "vertices_world")
        vertices = vertices.copy()
        vertices.setflags(write=False)
        object.__setattr__(self, "vertices_world", vertices)
        diagonal = max(np.linalg.norm(vertices[2] - vertices[0]), np.linalg.norm(vertices[3] - vertices[1]))
        if self.tolerance is None:
            tolerance = max(DEFAULT_TOLERANCE, RELATIVE_TOLERANCE * diagonal)
        else:
            tolerance = positive_scalar(self.tolerance, "tolerance")
        object.__setattr__(self, "tolerance", tolerance)
        edges = np.linalg.norm(np.roll(vertices, -1, axis=0) - vertices, axis=1)
        if edges.min() <= tolerance:
            raise LuminaireError(
                f"vertices_world: edge {int(edges.argmin()) + 1} is {edges.min():.4g} m long,"
                f" not longer than the tolerance {tolerance:.3g} m"
            )
        skew = np.linalg.norm(vertices[0] - vertices[1] + vertices[2] - vertices[3])
        if skew > tolerance:
            raise LuminaireError(
                f"vertices_world is not a parallelogram: |P1 - P2 + P3 - P4| = {skew:.4g} m exceeds the"
                f" tolerance {tolerance:.3g} m (are the vertices in boundary order?)"
            )
        if self.area <= tolerance * diagonal:
            raise LuminaireError(f"vertices_world is degenerate: its area is {self.area:.4g} m^2")
        out_of_plane = abs(np.dot(vertices[3] - vertices[0], self.order_normal))
        if out_of_plane > tolerance:
            raise LuminaireError(
                f"vertices_world is not planar: P4 is {out_of_plane:.4g} m from the plane of P1, P2, P3"
            )

    @classmethod
    def rectangle(cls, length, width, center, tilt_deg=0.0, tilt_axis=(0, 1, 0), tolerance=None) -> Luminaire:
        """A `length` x `width` rectangle, length along X^w and width along Y^w before tilting.

        Vertex order as the paper's experiment: P1 = center + (-L/2, -W/2, 0), P2 = (-L/2, +W/2),
        P3 = (+L/2, +W/2), P4 = (+L/2, -W/2). `tilt_deg` rotates it about `tilt_axis` through its
        centre (the paper's Table II models different LED heights by a tilt about Y^w).
        """
        length, width = positive_scalar(length, "length"), positive_scalar(width, "width")
        center = finite(trailing_shape(center, "center", (3,), batch=False), "center")
        axis = finite(trailing_shape(tilt_axis, "tilt_axis", (3,), batch=False), "tilt_axis")
        axis_norm = np.linalg.norm(axis)
        if axis_norm == 0:
            raise LuminaireError("tilt_axis must be a non-zero vector")
        half = np.array([[-1, -1, 0], [-1, 1, 0], [1, 1, 0], [1, -1, 0]]) * (length / 2, width / 2, 0)
        tilt = rot.from_rotvec(axis / axis_norm * np.radians(float(tilt_deg)))
        return cls(center + half @ tilt.T, tolerance)

    @cached_property
    def area(self) -> float:
        """Area S of the quadrilateral, m^2: half the norm of the cross product of its diagonals."""
        v = self.vertices_world
        return 0.5 * float(np.linalg.norm(np.cross(v[2] - v[0], v[3] - v[1])))

    @cached_property
    def order_normal(self) -> np.ndarray:
        """Unit normal by the right-hand rule of the order P1 -> P2 -> P3, (3,)."""
        v = self.vertices_world
        n = np.cross(v[2] - v[0], v[3] - v[1])
        n = n / np.linalg.norm(n)
        n.setflags(write=False)
        return n

    @cached_property
    def normal(self) -> np.ndarray:
        """Unit normal n_LED^w, (3,), on the +Z side as the paper's (0, 0, 1) for a level luminaire.

        A vertical luminaire (normal in the XY plane) keeps `order_normal`.
        """
        normal = self.order_normal * self.order_sign
        normal.setflags(write=False)
        return normal

    @cached_property
    def order_sign(self) -> float:
        """+1.0 when the order normal faces up (or sideways, z = 0), -1.0 when down: the sign
        that turns `order_normal` into `normal`."""
        return 1.0 if self.order_normal[2] >= 0 else -1.0

    @cached_property
    def center(self) -> np.ndarray:
        return self.vertices_world.mean(axis=0)

    @cached_property
    def world_from_luminaire(self) -> np.ndarray:
        """(3, 3), columns e1, e2, e3 of the luminaire's own frame: e1 along P1 -> P2, e3 the
        order normal, e2 = e3 x e1; its origin is `center`."""
        e3 = self.order_normal
        e1 = self.vertices_world[1] - self.vertices_world[0]
        e1 = e1 - np.dot(e1, e3) * e3
        e1 = e1 / np.linalg.norm(e1)
        frame = np.column_stack((e1, np.cross(e3, e1), e3))
        frame.setflags(write=False)
        return frame

    @cached_property
    def vertices_luminaire(self) -> np.ndarray:
        """(4, 2) metres: P1..P4 in the luminaire's frame (their third coordinate is zero)."""
        local = np.ascontiguousarray((self.vertices_world - self.center) @ self.world_from_luminaire[:, :2])
        local.setflags(write=False)
        return local

    @cached_property
    def is_level(self) -> bool:
        """All four vertices at one height within `tolerance` (Algorithm 1, line 11)."""
        z = self.vertices_world[:, 2]
        return bool(z.max() - z.min() <= self.tolerance)

    @cached_property
    def parameters(self) -> np.ndarray:
        """(35,): the luminaire in one array as compiled solvers take it: vertices_world (4, 3),
        order_normal (3,), world_from_luminaire (3, 3), vertices_luminaire (4, 2), area,
        is_level (1 or 0), and `order_sign`."""
        parameters = np.concatenate(
            (
                self.vertices_world.ravel(),
                self.order_normal,
                self.world_from_luminaire.ravel(),
                self.vertices_luminaire.ravel(),
                (self.area, float(self.is_level), self.order_sign),
            )
        )
        parameters.setflags(write=False)
        return parameters

    def __repr__(self) -> str:
        return f"Luminaire(vertices_world={self.vertices_world.tolist()})"


# The VLC frame's luminaire id field (docs/vlc-frame.md): the ids a site can key its luminaires by.
ID_BITS = 16


def checked_id(luminaire_id) -> int:
    """`luminaire_id` as an int, if the frame's 16-bit field can carry it; else VlcError."""
    if (
        isinstance(luminaire_id, bool)
        or not isinstance(luminaire_id, (int, np.integer))
        or not 0 <= luminaire_id < 1 << ID_BITS
    ):
        raise VlcError(f"luminaire_id must be an integer in [0, {(1 << ID_BITS) - 1}], got {luminaire_id!r}")
    return int(luminaire_id)
