"""vlcpose: 6-DoF camera pose from one VLC-broadcasting rectangular LED luminaire (V-P4L).

Frames, units and conventions: docs/conventions.md. The paper's equations, mapped to the code:
docs/paper.md.
"""

from . import _moved

_moved.install()

# Before any compiled function is decorated: Numba picks its cache locator then (vlcpose.jit.cache).
from .jit import cache as _jit_cache

_jit_cache.announce_compiles()

from . import sim, vlc  # subpackages used as vlcpose.sim..., vlcpose.vlc...
from .errors import (
    ArgumentError,
    CameraError,
    CaptureArgumentError,
    CaptureError,
    DegenerateGeometryError,
    DetectionError,
    LuminaireError,
    NonFiniteError,
    OcclusionError,
    OptionError,
    PoseError,
    ShapeError,
    SiteError,
    SourceError,
    SourceTimeoutError,
    VlcError,
    VlcposeError,
)
from .estimation.bounds import crlb
from .estimation.options import SolveOptions
from .estimation.result import LuminaireInCamera, PoseResult
from .estimation.solving import luminaire_in_camera, solve
from .estimation.solving_points import solve_points
from .model.camera import Camera
from .model.luminaire import Luminaire
from .model.pose import Pose
from .model.site import Site
from .solvers import SOLVERS, RefineOptions
from .tracking import Track, TrackedPose, Tracker, TrackerOptions, track

__version__ = "0.1.0"

# After the imports above: the first function they compile takes Numba's compiler lock to set up
# its target once, at import, which loads nothing. Reads and writes nothing itself.
_jit_cache.check_before_first_compile()

# Image work needs OpenCV; it is imported on first use so that `import vlcpose` stays light.
_LAZY = {
    "locate": ("locating.frames", "locate"),
    "Capture": ("model.capture", "Capture"),
    "vision": ("vision", None),
    "io": ("io", None),
    "locate_image": ("locating.photos", "locate_image"),
    "PhotoPose": ("locating.photos", "PhotoPose"),
    "Located": ("locating.located", "Located"),
    "Locator": ("locating.locator", "Locator"),
    "stream": ("locating.stream", "stream"),
}


def __getattr__(name):
    import importlib

    if name not in _LAZY:
        if name in _moved.MOVED:
            # `vlcpose.rotation` and the other modules that moved, as attributes too, with the
            # DeprecationWarning their import gives.
            import warnings

            warnings.warn(f"vlcpose.{name} moved to vlcpose.{_moved.MOVED[name]}", DeprecationWarning, stacklevel=2)
            return importlib.import_module(f".{name}", __name__)
        raise AttributeError(f"module 'vlcpose' has no attribute {name!r}")
    module_name, attribute = _LAZY[name]
    module = importlib.import_module(f".{module_name}", __name__)
    return module if attribute is None else getattr(module, attribute)


__all__ = [
    "ArgumentError",
    "CaptureArgumentError",
    "CaptureError",
    "DetectionError",
    "VlcError",
    "sim",
    "vlc",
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
    "RefineOptions",
    "SOLVERS",
    "ShapeError",
    "Site",
    "SiteError",
    "SolveOptions",
    "SourceError",
    "SourceTimeoutError",
    "Track",
    "TrackedPose",
    "Tracker",
    "TrackerOptions",
    "VlcposeError",
    "crlb",
    "locate",
    "stream",
    "locate_image",
    "PhotoPose",
    "Located",
    "Locator",
    "Capture",
    "luminaire_in_camera",
    "solve",
    "solve_points",
    "track",
]
