"""Manchester line code of the paper's transmitter (Section VI-C): '0' -> '01', '1' -> '10'."""

import numpy as np


def encode_bits(bits: np.ndarray) -> np.ndarray:
    """bits (n,) of 0/1 -> chips (2n,) uint8: each bit b becomes (b, 1 - b)."""
    bits = np.asarray(bits, dtype=np.uint8)
    return np.stack((bits, 1 - bits), axis=-1).reshape(bits.shape[:-1] + (-1,))


def soft_bits(chips: np.ndarray) -> np.ndarray:
    """Soft decisions from chip levels (..., 2n): first chip minus second, positive for '1'."""
    chips = np.asarray(chips, dtype=float)
    return chips[..., 0::2] - chips[..., 1::2]
