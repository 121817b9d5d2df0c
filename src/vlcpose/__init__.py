"""vlcpose: 6-DoF camera pose from one VLC-broadcasting rectangular LED luminaire (V-P4L).

Frames, units and conventions: docs/conventions.md. The paper's equations, mapped to the code:
docs/paper.md.
"""

from . import jit_cache

# Before any compiled function loads from the cache: see jit_cache.
jit_cache.drop_stale_cache()
jit_cache.announce_compiles()

from .camera import Camera
from .errors import (
    CameraError,
    DegenerateGeometryError,
    LuminaireError,
    NonFiniteError,
    OcclusionError,
    OptionError,
    PoseError,
    ShapeError,
    SiteError,
    VlcposeError,
)
from .luminaire import Luminaire
from .pose import Pose
from .site import Site
from .solvers import SOLVERS
from .solving import LuminaireInCamera, PoseResult, luminaire_in_camera, solve, solve_points
from .uncertainty import crlb
from .tracking import Track, TrackedPose, Tracker, track
from . import sim, vlc  # noqa: E402  (subpackages used as vlcpose.sim..., vlcpose.vlc...)

__version__ = "0.1.0"

# Image work needs OpenCV; it is imported on first use so that `import vlcpose` stays light.
_LAZY = {"locate": ("pipeline", "locate"), "Capture": ("capture", "Capture"), "vision": ("vision", None),
         "io": ("io", None), "locate_image": ("photos", "locate_image"), "PhotoPose": ("photos", "PhotoPose")}


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'vlcpose' has no attribute {name!r}")
    import importlib

    module_name, attribute = _LAZY[name]
    module = importlib.import_module(f".{module_name}", __name__)
    return module if attribute is None else getattr(module, attribute)

__all__ = [
    "Camera",
    "CameraError",
    "DegenerateGeometryError",
    "Luminaire",
    "LuminaireError",
    "LuminaireInCamera",
    "NonFiniteError",
    "OcclusionError",
    "OptionError",
    "Pose",
    "PoseError",
    "PoseResult",
    "SOLVERS",
    "ShapeError",
    "Site",
    "SiteError",
    "Track",
    "TrackedPose",
    "Tracker",
    "VlcposeError",
    "crlb",
    "locate",
    "locate_image",
    "PhotoPose",
    "Capture",
    "luminaire_in_camera",
    "solve",
    "solve_points",
    "track",
]
