"""The modules that moved when the package was laid out by the pipeline's stages (issue 37), by
their old names: `import vlcpose.pipeline` (or `from vlcpose.capture import Capture`) keeps
working, giving the module at its new place (the same module object), with a DeprecationWarning
naming that place. The map of the package: README.md, "The package"."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from types import FrameType

# Old name -> new name, both under `vlcpose.`.
MOVED = {
    "_checks": "checks",
    "_files": "model.documents",
    "assessment": "estimation.assessment",
    "baselines": "paper.baselines",
    "baselines.ecarssr": "paper.baselines.ecarssr",
    "baselines.p4l": "paper.baselines.p4l",
    "camera": "model.camera",
    "capture": "model.capture",
    "ceiling": "locating.ceiling",
    "ceiling_cli": "cli.site",
    "compiled": "jit.flags",
    "demo": "paper.demo",
    "firmware": "vlc.firmware",
    "jit_cache": "jit.cache",
    "lines": "vision.lines",
    "luminaire": "model.luminaire",
    "occlusion": "estimation.occlusion",
    "photo_cli": "cli.photos",
    "photo_plot": "cli.photo_plot",
    "photos": "locating.photos",
    "pipeline": "locating.frames",
    "point_bound": "estimation.bounds",
    "estimation.point_bound": "estimation.bounds",
    "pose": "model.pose",
    "priors": "estimation.priors",
    "progress": "cli.progress",
    "reproduce": "paper.reproduce",
    "rotation": "model.rotation",
    "service.command": "cli.serve",
    "site": "model.site",
    "solvers.absolute_orientation": "solvers.minimal.absolute_orientation",
    "solvers.camera_frame": "solvers.minimal.camera_frame",
    "solvers.lockstep": "solvers.optim.lockstep",
    "solvers.luminaire_starts": "solvers.optim.luminaire_starts",
    "solvers.minima": "solvers.optim.minima",
    "solvers.ml": "solvers.optim.ml",
    "solvers.normal_equations": "solvers.optim.normal_equations",
    "solvers.p3p": "solvers.minimal.p3p",
    "solvers.planar": "solvers.minimal.planar",
    "solvers.point_starts": "solvers.optim.point_starts",
    "solvers.points": "solvers.optim.points",
    "solvers.refinement": "solvers.optim.refinement",
    "solvers.starts": "solvers.optim.starts",
    "solvers.vp4l": "solvers.minimal.vp4l",
    "solving": "estimation.solving",
    "uncertainty": "estimation.bounds",
    "weighted": "estimation.weighted",
}


class _Alias(importlib.abc.Loader):
    """Loads an old name as the module at its new place."""

    def __init__(self, new: str):
        self.new = new

    def create_module(self, spec):
        module = importlib.import_module(self.new)
        self.spec = module.__spec__
        return module

    def exec_module(self, module):
        # The import system gave the module the old name's spec: it keeps its own, so that its
        # package and its relative imports stay what they are.
        module.__spec__ = self.spec


def _importer() -> str:
    """The name of the module whose import statement is being served: the first frame outside the
    import system. The package's own modules are not warned about (none imports an old name
    today; one merged from a branch of before might), so that `import vlcpose` warns of nothing."""
    frame: FrameType | None = sys._getframe(2)
    while frame is not None and "importlib" in frame.f_code.co_filename:
        frame = frame.f_back
    return "" if frame is None else str(frame.f_globals.get("__name__", ""))


class MovedFinder(importlib.abc.MetaPathFinder):
    """Finds `vlcpose.<old>` for every old name of MOVED, and for no other name."""

    def find_spec(self, fullname, path=None, target=None):
        old = fullname.removeprefix("vlcpose.")
        if not fullname.startswith("vlcpose.") or old not in MOVED:
            return None
        new = f"vlcpose.{MOVED[old]}"
        if not _importer().startswith("vlcpose"):
            warnings.warn(f"{fullname} moved to {new}", DeprecationWarning, stacklevel=2)
        return importlib.machinery.ModuleSpec(fullname, _Alias(new))


def install() -> None:
    """Puts MovedFinder first among the import system's finders, once: an old package name must not
    be found again under its new folder as a second copy of its modules."""
    if not any(isinstance(finder, MovedFinder) for finder in sys.meta_path):
        sys.meta_path.insert(0, MovedFinder())
