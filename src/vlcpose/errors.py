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
    """An array argument has the wrong shape: the message names the argument, the shapes it may
    have and the one it has (N a batch axis).

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> vlcpose.Pose(np.eye(3), [0.0, 0.0])
    Traceback (most recent call last):
    ...
    vlcpose.errors.ShapeError: rotation and position must have shapes (3, 3) and (3,), ...; got (3, 3) and (2,)
    """


class NonFiniteError(VlcposeError):
    """An array argument holds NaN or infinity where a finite value is needed (a NaN row of
    `solve`'s points, a hidden vertex, is not one).

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> vlcpose.Luminaire.rectangle(1.2, 0.4, center=(np.nan, 2.5, 3.0))
    Traceback (most recent call last):
    ...
    vlcpose.errors.NonFiniteError: center must be finite, found NaN or infinity
    """


class CameraError(VlcposeError):
    """Camera intrinsics or distortion coefficients are invalid.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=0, height=480)
    Traceback (most recent call last):
    ...
    vlcpose.errors.CameraError: width must be a positive whole number of pixels, got 0
    """


class LuminaireError(VlcposeError):
    """Luminaire vertices are not a planar, non-degenerate parallelogram: (4, 3) metres, in
    boundary order.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> vlcpose.Luminaire([[0, 0, 3], [1, 0, 3], [2, 0, 3], [3, 0, 3]])
    Traceback (most recent call last):
    ...
    vlcpose.errors.LuminaireError: vertices_world is not a parallelogram: ...
    """


class PoseError(VlcposeError):
    """A rotation is not a rotation matrix ((3, 3), orthonormal, det +1), or a pose is otherwise
    malformed.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> vlcpose.Pose(np.ones((3, 3)), [0.0, 0.0, 0.0])
    Traceback (most recent call last):
    ...
    vlcpose.errors.PoseError: rotation must be a proper rotation matrix ...
    """


class SiteError(VlcposeError):
    """A site (its luminaires and tone beacons) or a site file that is missing or malformed.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> vlcpose.Site({})
    Traceback (most recent call last):
    ...
    vlcpose.errors.SiteError: a site needs at least one luminaire or beacon; it has neither
    """


class OcclusionError(VlcposeError):
    """A hidden vertex (a NaN row of (4, 2) points) cannot be recovered from the (4, 3) edge lines
    given, or none were given.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> hidden = np.vstack([points[:3], [np.nan, np.nan]])
    >>> vlcpose.solve(hidden, camera, luminaire)
    Traceback (most recent call last):
    ...
    vlcpose.errors.OcclusionError: points: vertex P4 is hidden (NaN) but no edge_lines were given to recover it
    """


class DegenerateGeometryError(VlcposeError):
    """The image points admit no pose (collinear, crossing the horizon, zero area). Raised for one
    scene; in a batch such a scene gets status "degenerate" instead.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> vlcpose.solve(np.zeros((4, 2)), camera, luminaire)
    Traceback (most recent call last):
    ...
    vlcpose.errors.DegenerateGeometryError: points: two image points coincide
    """


class OptionError(VlcposeError):
    """A solver was called with an unknown method, an option its method does not take, an option
    given twice, or an invalid option value (`SolveOptions`, `RefineOptions`): the message names it.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> vlcpose.solve(points, camera, luminaire, method="p4p")
    Traceback (most recent call last):
    ...
    vlcpose.errors.OptionError: method must be one of ['absolute', 'ml', 'vp4l', 'vp4l-basic', 'vp4l-dh'], got 'p4p'
    """


class DetectionError(VlcposeError):
    """No luminaire, or not the expected number of LEDs, in an image ((H, W) or (H, W, 3)).

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> vlcpose.vision.detect_luminaire(np.zeros((48, 64), np.uint8))
    Traceback (most recent call last):
    ...
    vlcpose.errors.DetectionError: image: nothing brighter than the background
    """


class VlcError(VlcposeError):
    """A luminaire that the frame cannot carry, or a malformed VLC argument.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> vlcpose.vlc.encode(luminaire, 70000)
    Traceback (most recent call last):
    ...
    vlcpose.errors.VlcError: luminaire_id must be an integer in [0, 65535], got 70000
    """


class ArgumentError(VlcposeError):
    """Bad or missing input blamed on named arguments. The message is a template: a `{field}`
    given a value when raised is that value (`{path!r}`), any other field is an argument's name,
    spelt by str() as Python's keyword (`name=`) and by `naming(names)` as the caller's
    interface spells it (the command line: its flags).

    Examples
    --------
    >>> from vlcpose.errors import ArgumentError
    >>> error = ArgumentError("{window} must be at least 8 frames, got {given!r}", given=3)
    >>> str(error), error.naming({"window": "--window"})
    ('window= must be at least 8 frames, got 3', '--window must be at least 8 frames, got 3')
    """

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
    """A capture or capture file that cannot be used: missing, unreadable or inconsistent.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> try:
    ...     vlcpose.locate("not a capture", camera)
    ... except vlcpose.CaptureError as error:
    ...     print(type(error).__name__)
    CaptureError
    """


class CaptureArgumentError(CaptureError, ArgumentError):
    """What a capture lacks and its caller must give, named as an argument (see ArgumentError): a
    `CaptureError` and an `ArgumentError` both.

    Examples
    --------
    >>> import vlcpose
    >>> error = vlcpose.CaptureArgumentError("the capture has no camera: give {camera}")
    >>> isinstance(error, vlcpose.CaptureError), error.naming({"camera": "--camera FILE"})
    (True, 'the capture has no camera: give --camera FILE')
    """


class SourceError(CaptureError):
    """A stream of frames (a file read as it plays, a camera device, a network URL) that cannot be
    opened or read; the message names the source.

    Examples
    --------
    >>> import vlcpose
    >>> from vlcpose.io.sources import open_source
    >>> try:
    ...     open_source("/no/such/capture.npz")
    ... except vlcpose.SourceError as error:
    ...     isinstance(error, vlcpose.CaptureError), "/no/such/capture.npz" in str(error)
    (True, True)
    """


class SourceTimeoutError(SourceError):
    """A source delivered no frame within its read timeout: it stalled or was cut; the message
    names the source, the timeout and the frames it had delivered.

    Examples
    --------
    >>> import vlcpose
    >>> issubclass(vlcpose.SourceTimeoutError, vlcpose.SourceError)
    True
    """
