"""eCA-RSSR [16], camera-assisted received-signal-strength-ratio positioning: a reconstruction.

Bai et al., "A high-coverage camera assisted received signal strength ratio algorithm for indoor
visible light positioning" (IEEE TWC 2021, arXiv 2004.06294), rebuilt from the idea its
abstract states; every modelling choice is listed in docs/reproduction.md.

Channel: each vertex LED is Lambertian, order m = -ln 2 / ln cos(semi-angle) (m = 1 at 60
degrees), facing straight down (-Z^w) whatever the luminaire's tilt, since the paper's tilt stands
for "LEDs with different heights"; the photodiode (PD) sits `pd_offset`
from the camera centre along the camera's X axis and faces along the optical axis. The received
power is P = (m + 1) / (2 pi d^2) cos^m(phi) cos(psi) times (1 + e), with e uniform in
[-delta1, delta1] (the paper's "random deviation delta1 <= 10 % of the Lambertian model").

Receiver: the camera gives each LED's angle of incidence psi_i (its ray against the optical
axis) and the angle theta_ij between two LEDs' rays. Assuming, as the algorithm must, LEDs
facing straight down at one height, cos(phi_i) = h / d_i and the ratio of two powers gives the
ratio of distances, (d_j / d_i)^(m + 2) = (P_i cos psi_j) / (P_j cos psi_i). The law of cosines
on the known LED spacing, L_ij^2 = d_i^2 + d_j^2 - 2 d_i d_j cos theta_ij, turns ratios into
distances; the three LEDs with the highest power are used, and the position is the linear
least-squares trilateration of their three spheres (the pairwise differences are linear in
the position; the remaining freedom along the LED plane's normal is fixed by one sphere, on
the side of the plane the camera sees).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...model.camera import Camera
from ...model.luminaire import Luminaire
from ...model.pose import Pose


@dataclass(frozen=True)
class EcaRssrModel:
    semi_angle_deg: float = 60.0
    pd_offset: float = 0.01
    delta1: float = 0.10

    @property
    def order(self) -> float:
        return -np.log(2.0) / np.log(np.cos(np.radians(self.semi_angle_deg)))


def received_power(poses: Pose, luminaire: Luminaire, model: EcaRssrModel, seed: int) -> np.ndarray:
    """(N, 4) powers at the PD from the four vertex LEDs (arbitrary unit), with the model deviation."""
    rng = np.random.default_rng(seed)
    pd = poses.position + poses.rotation[:, :, 0] * model.pd_offset
    to_pd = pd[:, None, :] - luminaire.vertices_world[None]
    distance = np.linalg.norm(to_pd, axis=-1)
    facing = np.array([0.0, 0.0, -1.0])
    cos_irradiance = np.clip(np.einsum("nik,k->ni", to_pd, facing) / distance, 0.0, None)
    axis = poses.rotation[:, :, 2]
    cos_incidence = np.clip(-np.einsum("nik,nk->ni", to_pd, axis) / distance, 0.0, None)
    m = model.order
    power = (m + 1) / (2 * np.pi * distance**2) * cos_irradiance**m * cos_incidence
    deviation = rng.uniform(-model.delta1, model.delta1, power.shape)
    return power * (1.0 + deviation)


def ecarssr_positions(
    power: np.ndarray, pixels: np.ndarray, camera: Camera, luminaire: Luminaire, model: EcaRssrModel
) -> np.ndarray:
    """Camera positions (N, 3) from the powers (N, 4) and the LEDs' pixels (N, 4, 2); NaN where
    the three strongest LEDs give no real solution."""
    rays = camera.rays(pixels)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    strongest = np.sort(np.argsort(-power, axis=1)[:, :3], axis=1)
    n = power.shape[0]
    idx = np.arange(n)[:, None]
    p = power[idx, strongest]
    r = rays[idx, strongest]
    leds = luminaire.vertices_world[strongest]
    cos_psi = r[..., 2]
    m = model.order
    # Distances relative to the first of the three: (d_j / d_0)^(m + 2) = P_0 cos psi_j / (P_j cos psi_0).
    ratio = ((p[:, :1] * cos_psi) / (p * cos_psi[:, :1])) ** (1.0 / (m + 2))
    distances = np.empty((n, 3))
    estimates = []
    for j in (1, 2):
        cos_theta = np.einsum("nk,nk->n", r[:, 0], r[:, j])
        spacing2 = np.sum((leds[:, 0] - leds[:, j]) ** 2, axis=-1)
        k = ratio[:, j]
        estimates.append(np.sqrt(spacing2 / (1 + k**2 - 2 * k * cos_theta)))
    distances[:, 0] = 0.5 * (estimates[0] + estimates[1])
    distances[:, 1:] = distances[:, :1] * ratio[:, 1:]
    return _trilaterate(leds, distances, -luminaire.normal)


def _trilaterate(leds: np.ndarray, distances: np.ndarray, below: np.ndarray) -> np.ndarray:
    """Position from three spheres (N, 3, 3) centres and (N, 3) radii, on the `below` side."""
    a = 2 * (leds[:, 1:] - leds[:, :1])
    b = (
        distances[:, :1] ** 2
        - distances[:, 1:] ** 2
        + np.sum(leds[:, 1:] ** 2, axis=-1)
        - np.sum(leds[:, :1] ** 2, axis=-1)
    )
    # Minimum-norm solution of the 2 x 3 system, then move along its null direction.
    normal = np.cross(a[:, 0], a[:, 1])
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    normal *= np.sign(np.einsum("nk,k->n", normal, below))[:, None]
    gram = np.einsum("nik,njk->nij", a, a)
    particular = np.einsum("nik,ni->nk", a, np.linalg.solve(gram, b[..., None])[..., 0])
    offset = particular - leds[:, 0]
    along = np.einsum("nk,nk->n", offset, normal)
    remaining = distances[:, 0] ** 2 - np.sum(offset**2, axis=-1) + along**2
    step = -along + np.sqrt(np.where(remaining >= 0, remaining, np.nan))
    return particular + step[:, None] * normal
