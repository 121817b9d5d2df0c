"""The argparse types the commands share: each refuses a bad value naming its flag."""

from __future__ import annotations

import argparse
import math
from pathlib import Path


def number(kind, minimum: float = 0.0, strict: bool = True):
    """An argparse type: a finite number of `kind` above `minimum` (at least `minimum` when not
    strict); argparse's error then names the flag."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a{'n integer' if kind is int else ' number'}, got {text!r}"
            ) from None
        if not math.isfinite(value) or value < minimum or (strict and value == minimum):
            raise argparse.ArgumentTypeError(f"must be {'above' if strict else 'at least'} {minimum:g}, got {text!r}")
        return value

    return parse


POSITIVE, COUNT, NON_NEGATIVE = number(float), number(int), number(float, strict=False)


def jpeg_quality(text: str) -> int:
    """An argparse type: a JPEG quality, 1-100, or 0 for none."""
    value = number(int, strict=False)(text)
    if value > 100:
        raise argparse.ArgumentTypeError(f"must be 0 (PNG) or 1-100, got {text!r}")
    return value


def poses_file(text: str) -> str:
    """An argparse type: a .csv or .json path, refused before the work rather than after it."""
    if Path(text).suffix.lower() not in (".csv", ".json"):
        raise argparse.ArgumentTypeError(f"expected poses.csv or poses.json, got {text!r}")
    return text
