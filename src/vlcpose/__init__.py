"""vlcpose: 6-DoF camera pose from one VLC-broadcasting rectangular LED luminaire (V-P4L).

Frames, units and conventions: docs/conventions.md. The paper's equations, mapped to the code:
docs/paper.md.
"""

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
    VlcposeError,
)
from .luminaire import Luminaire
from .pose import Pose
from .solvers import SOLVERS
from .solving import LuminaireInCamera, PoseResult, luminaire_in_camera, solve
from .uncertainty import crlb

__version__ = "0.1.0"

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
    "VlcposeError",
    "crlb",
    "luminaire_in_camera",
    "solve",
]
