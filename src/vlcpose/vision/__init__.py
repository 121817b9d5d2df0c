"""Finding the luminaire in camera images (OpenCV does the pixel work)."""

from ..errors import DetectionError
from .detect import LuminaireDetection, detect_leds, detect_luminaire

__all__ = ["DetectionError", "LuminaireDetection", "detect_leds", "detect_luminaire"]
