"""Vertex order and direction: which image vertex is which of P1..P4 once the transmitter is
known. One luminaire's vertices follow its image's cyclic order from the transmitter
(`cyclic`, `align`, `lines_for`), in the direction whose pose is trustworthy and on the lit
side (`reversed_is_better`); a ceiling's panels run counter-clockwise in the image (`oriented`,
`shift_to`) and P1..P4 follow the turn a camera on the lit side sees (`turn_of`, `p_order`)."""

from __future__ import annotations

import numpy as np

from ..errors import VlcposeError
from ..estimation.solving import solve
from ..model.luminaire import Luminaire
from ..vision.luminaires import Panel


def cyclic(order_shift: int, reverse: bool) -> np.ndarray:
    return (order_shift - np.arange(4)) % 4 if reverse else (order_shift + np.arange(4)) % 4


def align(previous: np.ndarray, current: np.ndarray) -> np.ndarray:
    """The cyclic relabelling of `current` (4, 2) closest to `previous` (4, 2)."""
    best = min(
        ((s, r) for s in range(4) for r in (False, True)),
        key=lambda sr: np.linalg.norm(current[cyclic(*sr)] - previous),
    )
    return cyclic(*best)


def lines_for(order: np.ndarray, lines):
    """Edge lines l12, l23, l34, l41 for vertices relabelled by `order` (line k joins k, k + 1)."""
    if lines is None:
        return None
    out = np.empty_like(lines)
    for i in range(4):
        a, b = order[i], order[(i + 1) % 4]
        out[i] = lines[a] if (a + 1) % 4 == b else lines[b]
    return out


def reversed_is_better(vertices, lines, hidden, transmitter, camera, luminaire, method, options) -> bool:
    """Which way round the image cycle P2 follows P1: the correspondence whose pose is ok and on
    the luminaire's lit side. The other direction is a mirrored correspondence, whose pose is
    never ok for a rectangle that is not a square (tests/solvers/minimal/test_vp4l.py); for a square the lit side
    decides. Returns True for the reversed direction."""
    scores = []
    for reverse in (False, True):
        order = cyclic(transmitter, reverse)
        points = np.where(hidden[order][:, None], np.nan, vertices[order])
        try:
            result = solve(points, camera, luminaire, method=method, edge_lines=lines_for(order, lines), **options)
        except VlcposeError:
            # A direction whose points admit no pose loses to the other.
            scores.append((0, 0, -np.inf))
            continue
        lit = float(np.dot(result.pose.position - luminaire.center, luminaire.normal)) < 0
        scores.append((int(result.ok), int(lit), -result.reprojection_rms))
    return scores[1] > scores[0]


def oriented(panel: Panel) -> np.ndarray:
    """The panel's corners turned, if need be, to run counter-clockwise in (u, v) (positive
    shoelace area): one orientation for every window, whatever order the outline gave."""
    # The turn of each pair of known corners that are neighbours on the panel (slots k, k + 1,
    # the last and the first included) about the region's centre: with four corners their sum is
    # twice the shoelace area; with some unknown, the pairs that remain still tell the turn.
    around = panel.corners - panel.centre
    following = np.roll(around, -1, axis=0)
    turn = np.nansum(around[:, 0] * following[:, 1] - around[:, 1] * following[:, 0])
    return panel.corners if turn >= 0 else panel.corners[::-1]


def shift_to(previous: np.ndarray, current: np.ndarray) -> int:
    """The cyclic shift s for which np.roll(current, -s) best matches `previous` (4, 2), or -1
    when no shift leaves a corner known in both."""
    best, shift = np.inf, -1
    for s in range(4):
        d = np.linalg.norm(np.roll(current, -s, axis=0) - previous, axis=1)
        if np.isfinite(d).any() and np.nanmean(d) < best:
            best, shift = float(np.nanmean(d)), s
    return shift


def turn_of(luminaire: Luminaire) -> int:
    """+1 when a camera on the luminaire's lit side sees P1 -> P2 -> P3 counter-clockwise in (u,
    v), else -1. The image of a plane keeps the turn its order has seen from the camera's side;
    with v down, a counter-clockwise image is an order whose normal points away from the camera."""
    return 1 if float(np.dot(luminaire.order_normal, luminaire.normal)) > 0 else -1


def p_order(luminaire: Luminaire) -> np.ndarray:
    """The slots (counter-clockwise from the transmitter) of P1..P4."""
    return np.arange(4) if turn_of(luminaire) > 0 else (-np.arange(4)) % 4
