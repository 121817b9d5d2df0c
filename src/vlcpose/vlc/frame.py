"""The on-air VLC frame (docs/vlc-frame.md): fields, CRC-32C, encoding and parsing.

Bits go MSB first; integers are two's complement; coordinates are millimetres. The payload is
version (4 bits), luminaire id (16), P1 (3 x 22), P2 - P1 (3 x 14), P4 - P1 (3 x 14): 170 bits,
followed by a CRC-32C of those bits (32), Manchester-coded after an 8-chip start-of-frame
delimiter: 412 chips in all.
"""

from __future__ import annotations

import numpy as np

from ..errors import VlcError, VlcposeError

# `checked_id` is the model's (a site keys its luminaires by id): imported from here too, as before.
from ..model.luminaire import Luminaire, checked_id
from .manchester import encode_bits

VERSION = 1
SFD = np.array([1, 1, 1, 1, 0, 0, 0, 0], dtype=np.uint8)
FIELDS = (
    ("version", 4),
    ("luminaire_id", 16),
    ("p1", 22),
    ("p1", 22),
    ("p1", 22),
    ("e2", 14),
    ("e2", 14),
    ("e2", 14),
    ("e4", 14),
    ("e4", 14),
    ("e4", 14),
)
PAYLOAD_BITS = sum(width for _, width in FIELDS)
CRC_BITS = 32
FRAME_BITS = PAYLOAD_BITS + CRC_BITS
FRAME_CHIPS = SFD.size + 2 * FRAME_BITS
CRC_POLY = 0x1EDC6F41  # CRC-32C (Castagnoli), MSB-first, init and final xor 0xFFFFFFFF


def _to_bits(value: int, width: int) -> list[int]:
    return [(value >> (width - 1 - k)) & 1 for k in range(width)]


def crc32c_bits(bits) -> int:
    """CRC-32C of a bit sequence, bit by bit, MSB first (the reference the C firmware mirrors)."""
    crc = 0xFFFFFFFF
    for bit in bits:
        top = ((crc >> 31) & 1) ^ int(bit)
        crc = (crc << 1) & 0xFFFFFFFF
        if top:
            crc ^= CRC_POLY
    return crc ^ 0xFFFFFFFF


def _crc_matrix():
    """CRC-32C is affine over GF(2): crc(bits) = A bits + c. A (PAYLOAD_BITS, 32), c (32,)."""
    zero = crc32c_bits([0] * PAYLOAD_BITS)
    c = np.array(_to_bits(zero, CRC_BITS), dtype=np.uint8)
    a = np.empty((PAYLOAD_BITS, CRC_BITS), dtype=np.uint8)
    for k in range(PAYLOAD_BITS):
        unit = [0] * PAYLOAD_BITS
        unit[k] = 1
        a[k] = np.array(_to_bits(crc32c_bits(unit) ^ zero, CRC_BITS), dtype=np.uint8)
    return a, c


_CRC_A, _CRC_C = _crc_matrix()


def _decoded(p1, e2, e4) -> Luminaire:
    """The luminaire a receiver rebuilds from the broadcast millimetres (P3 = P1 + e2 + e4, so an
    exact parallelogram), with the default tolerance: a receiver does not know the sender's."""
    p1, e2, e4 = (np.asarray(v, dtype=float) / 1000.0 for v in (p1, e2, e4))
    return Luminaire(np.stack((p1, p1 + e2, p1 + e2 + e4, p1 + e4)))


def quantise(luminaire: Luminaire):
    """(p1, e2, e4) integer millimetres: P1, P2 - P1 and P4 - P1 rounded to 1 mm. Raises
    `VlcError` unless they fit the frame's fields and a receiver would accept the luminaire
    they describe (`parse`), so that nothing is broadcast that no receiver can use."""
    v = luminaire.vertices_world * 1000.0
    p1 = np.rint(v[0]).astype(np.int64)
    e2 = np.rint(v[1] - v[0]).astype(np.int64)
    e4 = np.rint(v[3] - v[0]).astype(np.int64)
    for name, values, width in (("P1", p1, 22), ("P2 - P1", e2, 14), ("P4 - P1", e4, 14)):
        limit = 1 << (width - 1)
        if np.any(values < -limit) or np.any(values >= limit):
            raise VlcError(
                f"luminaire: {name} = {values.tolist()} mm does not fit in {width}-bit fields"
                f" (range +-{limit / 1000:g} m)"
            )
    try:
        _decoded(p1, e2, e4)
    except VlcposeError as exc:
        raise VlcError(f"luminaire: a receiver would refuse it as broadcast (1 mm, default tolerance): {exc}") from exc
    return p1, e2, e4


def payload_bits(luminaire: Luminaire, luminaire_id: int = 0) -> np.ndarray:
    """The 170 payload bits of a luminaire, (170,) uint8."""
    luminaire_id = checked_id(luminaire_id)
    p1, e2, e4 = quantise(luminaire)
    values = [VERSION, luminaire_id, *p1.tolist(), *e2.tolist(), *e4.tolist()]
    bits = []
    for value, (_, width) in zip(values, FIELDS):
        bits += _to_bits(value & ((1 << width) - 1), width)
    return np.array(bits, dtype=np.uint8)


def frame_bits(luminaire: Luminaire, luminaire_id: int = 0) -> np.ndarray:
    """Payload then CRC-32C: (202,) uint8."""
    payload = payload_bits(luminaire, luminaire_id)
    crc = crc32c_bits(payload.tolist())
    return np.concatenate((payload, np.array(_to_bits(crc, CRC_BITS), dtype=np.uint8)))


def encode(luminaire: Luminaire, luminaire_id: int = 0) -> np.ndarray:
    """The complete on-air chip sequence of one frame, (412,) uint8 of 0/1 (1 = LED on), which a
    transmitter repeats back to back."""
    if not isinstance(luminaire, Luminaire):
        raise VlcError(f"luminaire must be a vlcpose.Luminaire, got {type(luminaire).__name__}")
    return np.concatenate((SFD, encode_bits(frame_bits(luminaire, luminaire_id))))


def crc_ok(bits: np.ndarray) -> np.ndarray:
    """Which candidate frames (..., 202) of hard bits carry a valid CRC and version, vectorised."""
    bits = np.asarray(bits, dtype=np.uint8)
    payload = bits[..., :PAYLOAD_BITS].astype(np.int32)
    expected = (payload @ _CRC_A.astype(np.int32)) % 2 ^ _CRC_C
    good_crc = np.all(expected == bits[..., PAYLOAD_BITS:], axis=-1)
    version = bits[..., :4] @ (8, 4, 2, 1)
    return good_crc & (version == VERSION)


_UNSIGNED = ("version", "luminaire_id")


def _unsigned(bits: np.ndarray) -> int:
    return int(np.dot(bits.astype(np.int64), 1 << np.arange(bits.size - 1, -1, -1, dtype=np.int64)))


def _signed(bits: np.ndarray) -> int:
    value = _unsigned(bits)
    return value - (1 << bits.size) if value >= 1 << (bits.size - 1) else value


def parse(bits: np.ndarray):
    """(luminaire_id, Luminaire) from 202 hard bits whose CRC is valid; None if the geometry is
    not a valid luminaire (a CRC collision or a transmitter bug: never a luminaire from garbage)."""
    values, offset = [], 0
    for name, width in FIELDS:
        field = bits[offset : offset + width]
        values.append(_unsigned(field) if name in _UNSIGNED else _signed(field))
        offset += width
    _, luminaire_id, *coordinates = values
    try:
        return luminaire_id, _decoded(coordinates[0:3], coordinates[3:6], coordinates[6:9])
    except VlcposeError:
        return None
