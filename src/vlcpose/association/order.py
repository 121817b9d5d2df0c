"""Vertex order and direction: which image vertex is which of P1..P4 once the transmitter is
known. One luminaire's vertices follow its image's cyclic order from the transmitter
(`cyclic`, `align`, `lines_for`); a luminaire's corners run counter-clockwise in the image
(`oriented`, `shift_to`) and P1..P4 follow the turn a camera on the luminaire's lit side sees
(`turn_of`, `p_order`)."""

from __future__ import annotations

import numpy as np

from ..model.luminaire import Luminaire
from ..vision.luminaires import Panel


def cyclic(order_shift: int, reverse: bool) -> np.ndarray:
    return (order_shift - np.arange(4)) % 4 if reverse else (order_shift + np.arange(4)) % 4


def align(previous: np.ndarray, current: np.ndarray) -> np.ndarray:
    """The cyclic relabelling of `current` (4, 2) closest to `previous` (4, 2), over the vertices
    known (not NaN) in both."""

    def distance(sr) -> float:
        d = np.linalg.norm(current[cyclic(*sr)] - previous, axis=1)
        return float(np.nanmean(d)) if np.isfinite(d).any() else np.inf

    best = min(((s, r) for s in range(4) for r in (False, True)), key=distance)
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
