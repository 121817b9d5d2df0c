"""Finding the luminaire in camera images (OpenCV does the pixel work)."""

from .detect import DetectionError, LuminaireDetection, detect_leds, detect_luminaire

__all__ = ["DetectionError", "LuminaireDetection", "detect_leds", "detect_luminaire"]
