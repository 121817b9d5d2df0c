"""The exceptions of vlcpose, every one of them here: every bad input raises a subclass of
:class:`VlcposeError` (itself a ValueError)."""


class VlcposeError(ValueError):
    """Base of every exception vlcpose raises for bad input or unusable geometry.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> try:
    ...     vlcpose.solve(points[:3], camera, luminaire)
    ... except vlcpose.ShapeError as error:  # a VlcposeError, itself a ValueError
    ...     print(error)
    points must have shape (4, 2) or (N, 4, 2), got (3, 2)
    """


class ShapeError(VlcposeError):
    """An array argument has the wrong shape."""


class NonFiniteError(VlcposeError):
    """An array argument holds NaN or infinity where a finite value is needed."""


class CameraError(VlcposeError):
    """Camera intrinsics or distortion coefficients are invalid."""


class LuminaireError(VlcposeError):
    """Luminaire vertices are not a planar, non-degenerate parallelogram."""


class PoseError(VlcposeError):
    """A rotation is not a rotation matrix, or a pose is otherwise malformed."""


class SiteError(VlcposeError):
    """A site (its luminaires and tone beacons) or a site file that is missing or malformed."""


class OcclusionError(VlcposeError):
    """A hidden vertex cannot be recovered from the edge lines given."""


class DegenerateGeometryError(VlcposeError):
    """The image points admit no pose (collinear, crossing the horizon, zero area)."""


class OptionError(VlcposeError):
    """A solver was called with an unknown method or an invalid option."""


class DetectionError(VlcposeError):
    """No luminaire, or not the expected number of LEDs, in an image."""


class VlcError(VlcposeError):
    """A luminaire that the frame cannot carry, or a malformed VLC argument."""


class ArgumentError(VlcposeError):
    """Bad or missing input blamed on named arguments. The message is a template: a `{field}`
    given a value when raised is that value (`{path!r}`), any other field is an argument's name,
    spelt by str() as Python's keyword (`name=`) and by `naming(names)` as the caller's
    interface spells it (the command line: its flags)."""

    def __init__(self, template: str, **values):
        self.template, self.values = template, values
        super().__init__(self.naming({}))

    def naming(self, names: dict[str, str]) -> str:
        return self.template.format_map(_Spelling(names, **self.values))


class _Spelling(dict):
    """A name without a spelling of its own reads as the Python keyword."""

    def __missing__(self, name: str) -> str:
        return f"{name}="


class CaptureError(VlcposeError):
    """A capture or capture file that cannot be used: missing, unreadable or inconsistent."""


class CaptureArgumentError(CaptureError, ArgumentError):
    """What a capture lacks and its caller must give, named as an argument (see ArgumentError)."""


class SourceError(CaptureError):
    """A stream of frames (a file read as it plays, a camera device, a network URL) that cannot be
    opened or read; the message names the source."""


class SourceTimeoutError(SourceError):
    """A source delivered no frame within its read timeout: it stalled or was cut; the message
    names the source, the timeout and the frames it had delivered."""
