"""Several luminaires in view: the one path of `locate` (`Locator`), under its older names.
`locate_site` is `locate` with a site and the corners' noise of a ceiling's solve; its result is
a `Located` (`CeilingLocated` is the same class)."""

from __future__ import annotations

from ..association.panels import CONFLICTING, DISAGREES, IDENTIFIED, NOT_DECODED, NOT_IN_SITE, USED
from ..model.camera import Camera
from ..model.capture import Capture
from ..model.site import Site
from ..status import Status
from .frames import locate
from .located import Located
from .locator import WINDOW
from .views_pose import POINTS_SIGMA_PX

CeilingLocated = Located
# A frame's status when no solve was made (`Located.status`); else the pose's.
NO_LUMINAIRE, UNKNOWN_LUMINAIRE = Status.NO_LUMINAIRE, Status.UNKNOWN_LUMINAIRE

__all__ = [
    "CONFLICTING",
    "DISAGREES",
    "IDENTIFIED",
    "NOT_DECODED",
    "NOT_IN_SITE",
    "USED",
    "WINDOW",
    "CeilingLocated",
    "locate_site",
]


def locate_site(
    capture: Capture,
    camera: Camera | None = None,
    site: Site | None = None,
    chip_rate: float | None = None,
    window: int = WINDOW,
    sigma_px: float = POINTS_SIGMA_PX,
    progress=None,
) -> Located:
    """`locate(capture, camera, site, chip_rate=, window=, sigma_px=, progress=)`: poses from a
    capture of several luminaires (panels and four-LED arrays), sigma_px the corners' noise."""
    return locate(capture, camera, site, chip_rate=chip_rate, window=window, progress=progress, sigma_px=sigma_px)
