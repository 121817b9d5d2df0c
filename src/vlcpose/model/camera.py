"""The pinhole camera with OpenCV's lens distortion model (frames and units: docs/conventions.md)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit

from ..checks import as_float_array, finite, positive_scalar
from ..errors import CameraError, ShapeError
from ..jit.flags import INLINED

# OpenCV's coefficient vector lengths: (k1, k2, p1, p2[, k3[, k4, k5, k6[, s1, s2, s3, s4]]]).
_DIST_LENGTHS = (4, 5, 8, 12)
_UNDISTORT_ITERATIONS = 30
_UNDISTORT_TOLERANCE = 1e-15


@dataclass(frozen=True)
class Camera:
    """A calibrated pinhole camera.

    fx, fy: focal lengths in pixels; cx, cy: principal point in pixels (OpenCV's origin, the
    centre of the top-left pixel is (0, 0)); width, height: image size in pixels; dist: OpenCV
    distortion coefficients (4, 5, 8 or 12 of them) or None for an ideal pinhole; row_time:
    seconds between the readouts of consecutive sensor rows (a rolling shutter reads row r at
    r * row_time after row 0), 0 for a global shutter; calibration_px: how well the calibration
    is known, the standard deviation in pixels of a point's projection from the calibration's own
    errors (e.g. a principal point taken as the image centre rather than calibrated), which a
    photo's pose adds in quadrature to each point's own noise (`vlcpose.locate_image`); 0 for a
    calibration whose errors are negligible beside the points'.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> camera.project(np.array([[0.1, 0.0, 1.0]]))  # a camera-frame point, m -> pixels (N, 2)
    array([[400., 240.]])
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    dist: tuple[float, ...] | None = None
    row_time: float = 0.0
    calibration_px: float = 0.0

    def __post_init__(self):
        for name in ("fx", "fy"):
            object.__setattr__(self, name, positive_scalar(getattr(self, name), name))
        for name in ("cx", "cy"):
            value = as_float_array(getattr(self, name), name)
            if value.shape != () or not np.isfinite(value):
                raise CameraError(f"{name} must be a finite number, got {getattr(self, name)!r}")
            object.__setattr__(self, name, float(value))
        for name in ("width", "height"):
            value = getattr(self, name)
            number = _number_or_nan(value)
            if isinstance(value, bool) or not number.is_integer() or number <= 0:
                raise CameraError(f"{name} must be a positive whole number of pixels, got {value!r}")
            object.__setattr__(self, name, int(number))
        row_time = _number_or_nan(self.row_time)
        if isinstance(self.row_time, bool) or not (np.isfinite(row_time) and row_time >= 0):
            raise CameraError(
                f"row_time must be a finite number of seconds >= 0 (0 for a global shutter), got {self.row_time!r}"
            )
        object.__setattr__(self, "row_time", row_time)
        calibration_px = _number_or_nan(self.calibration_px)
        if isinstance(self.calibration_px, bool) or not (np.isfinite(calibration_px) and calibration_px >= 0):
            raise CameraError(f"calibration_px must be a finite number of pixels >= 0, got {self.calibration_px!r}")
        object.__setattr__(self, "calibration_px", calibration_px)
        if self.dist is not None:
            coefficients = as_float_array(self.dist, "dist").ravel()
            if coefficients.size not in _DIST_LENGTHS:
                raise CameraError(
                    f"dist must hold 4, 5, 8 or 12 OpenCV coefficients, got {coefficients.size}"
                    " (the 14-coefficient tilted-sensor model is not supported)"
                )
            finite(coefficients, "dist")
            padded = np.zeros(12)
            padded[: coefficients.size] = coefficients
            object.__setattr__(self, "dist", None if not padded.any() else tuple(float(v) for v in padded))

    @classmethod
    def from_matrix(cls, K, size, dist=None, row_time=0.0) -> Camera:
        """From OpenCV's 3x3 camera matrix `K` and `size` = (width, height) in pixels."""
        fx, fy, cx, cy = intrinsics_from_matrix(K)
        try:
            width, height = size
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"size must be (width, height), got {size!r}") from exc
        return cls(fx, fy, cx, cy, width, height, dist, row_time)

    @classmethod
    def from_pixel_size(cls, f, dx, dy, u0, v0, width, height, dist=None) -> Camera:
        """The paper's Table III form: focal length `f` and pixel pitch `dx`, `dy` in one unit.

        The focal ratios are fu = f/dx and fv = f/dy, eq. (1).
        """
        f, dx, dy = (positive_scalar(v, n) for v, n in ((f, "f"), (dx, "dx"), (dy, "dy")))
        return cls(f / dx, f / dy, u0, v0, width, height, dist)

    def turned(self, quarter_turns: int) -> Camera:
        """The camera of its image turned by `quarter_turns` quarter turns clockwise (1, 2, 3 or a
        negative count): turned once, image pixel (u, v) becomes (height - 1 - v, u), the
        sensor's rows its columns read from right to left, as a phone held upright stores a
        photo (and as EXIF orientation 6 asks a viewer to show one). The focal lengths swap,
        the principal point turns with the pixels, `row_time` stays the sensor's. Radial
        distortion is unchanged by a turn; a camera with tangential or thin-prism terms is
        refused (CameraError). docs/conventions.md ("Photos"): which turn, and why the position
        does not depend on it."""
        if isinstance(quarter_turns, bool) or not isinstance(quarter_turns, int | np.integer):
            raise CameraError(f"quarter_turns must be a whole number, got {quarter_turns!r}")
        turns = int(quarter_turns) % 4
        if turns and self.dist is not None and any(self.coefficients[[2, 3, 8, 9, 10, 11]]):
            raise CameraError(
                "a turned camera: tangential or thin-prism distortion is not supported; give a"
                " camera with radial distortion only"
            )
        camera = self
        for _ in range(turns):
            camera = Camera(
                camera.fy,
                camera.fx,
                camera.height - 1 - camera.cy,
                camera.cx,
                camera.height,
                camera.width,
                camera.dist,
                camera.row_time,
                camera.calibration_px,
            )
        return camera

    def for_image(self, shape) -> Camera:
        """The camera of an image of `shape` (H, W, ...): this one where it is width x height, the
        camera turned a quarter clockwise (`turned(1)`) where it is height x width (a portrait
        photo from a camera file of the landscape sensor); else CameraError naming both sizes."""
        height, width = (int(n) for n in tuple(shape)[:2])
        if (width, height) == (self.width, self.height):
            return self
        if (width, height) == (self.height, self.width):
            return self.turned(1)
        raise CameraError(
            f"the image is {width} x {height} px, the camera {self.width} x {self.height} px: it fits"
            " the camera in neither orientation (a photo scaled or cropped needs its own camera file)"
        )

    @property
    def matrix(self) -> np.ndarray:
        """OpenCV's camera matrix K, (3, 3)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @cached_property
    def coefficients(self) -> np.ndarray:
        """The 12 OpenCV distortion coefficients, zero-padded (all zero for an ideal pinhole)."""
        coefficients = np.zeros(12) if self.dist is None else np.array(self.dist)
        coefficients.setflags(write=False)
        return coefficients

    @cached_property
    def parameters(self) -> np.ndarray:
        """(16,): fx, fy, cx, cy and the 12 `coefficients`, the camera in one array as compiled
        solvers take it (one argument passes faster than sixteen)."""
        parameters = np.concatenate(((self.fx, self.fy, self.cx, self.cy), self.coefficients))
        parameters.setflags(write=False)
        return parameters

    def project(self, points_camera) -> np.ndarray:
        """Pixels of camera-frame points.

        points_camera: (..., 3) float, metres, camera frame. Returns (..., 2) float pixels; a point
        with z <= 0 (behind or on the camera's plane) has no image and gives NaN.
        """
        points = as_float_array(points_camera, "points_camera")
        if points.ndim < 1 or points.shape[-1] != 3:
            raise ShapeError(f"points_camera must have shape (..., 3), got {points.shape}")
        flat = np.ascontiguousarray(points.reshape(-1, 3))
        pixels = np.empty((flat.shape[0], 2))
        _project_batch(flat, self.fx, self.fy, self.cx, self.cy, self.coefficients, pixels)
        return pixels.reshape(points.shape[:-1] + (2,))

    def rays(self, pixels) -> np.ndarray:
        """Viewing rays of pixels, undistorted when `dist` is set.

        pixels: (..., 2) float. Returns (..., 3) float, camera frame, each ray scaled to z = 1 (a
        point on the ray is any positive multiple). A pixel whose undistortion does not converge
        (outside the region where the distortion model is invertible) gives NaN.
        """
        pix = as_float_array(pixels, "pixels")
        if pix.ndim < 1 or pix.shape[-1] != 2:
            raise ShapeError(f"pixels must have shape (..., 2), got {pix.shape}")
        flat = np.ascontiguousarray(pix.reshape(-1, 2))
        out = np.empty((flat.shape[0], 3))
        _rays_batch(flat, self.fx, self.fy, self.cx, self.cy, self.coefficients, self.dist is not None, out)
        return out.reshape(pix.shape[:-1] + (3,))


def intrinsics_from_matrix(K, name: str = "K") -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) of OpenCV's camera matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]; errors
    name it `name` (a calibration file's field)."""
    matrix = as_float_array(K, name)
    if matrix.shape != (3, 3):
        raise ShapeError(f"{name} must have shape (3, 3), got {matrix.shape}")
    finite(matrix, name)
    pattern_ok = matrix[1, 0] == 0.0 and np.array_equal(matrix[2], (0.0, 0.0, 1.0))
    if not pattern_ok or abs(matrix[0, 1]) > 1e-9 * abs(matrix[0, 0]):
        raise CameraError(f"{name} must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew), got {matrix.tolist()}")
    return float(matrix[0, 0]), float(matrix[1, 1]), float(matrix[0, 2]), float(matrix[1, 2])


def _number_or_nan(value) -> float:
    """float(value), or NaN where it has none (a list, None, text that is not a number), so that
    one finiteness test refuses them all."""
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return np.nan


@njit(**INLINED)
def distort(x, y, d):
    """OpenCV's lens model on one normalised point (x, y); d: the 12 coefficients
    (k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4). Returns (xd, yd)."""
    r2 = x * x + y * y
    r4 = r2 * r2
    radial = (1 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]))) / (1 + r2 * (d[5] + r2 * (d[6] + r2 * d[7])))
    xd = x * radial + 2 * d[2] * x * y + d[3] * (r2 + 2 * x * x) + d[8] * r2 + d[9] * r4
    yd = y * radial + d[2] * (r2 + 2 * y * y) + 2 * d[3] * x * y + d[10] * r2 + d[11] * r4
    return xd, yd


@njit(**INLINED)
def distort_jacobian(x, y, d):
    """The 2 x 2 derivative of `distort` at (x, y): (dxd/dx, dxd/dy, dyd/dx, dyd/dy)."""
    r2 = x * x + y * y
    a = 1 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]))
    b = 1 + r2 * (d[5] + r2 * (d[6] + r2 * d[7]))
    da = d[0] + r2 * (2 * d[1] + 3 * r2 * d[4])
    db = d[5] + r2 * (2 * d[6] + 3 * r2 * d[7])
    radial = a / b
    dradial = (da * b - a * db) / (b * b)
    xx = radial + 2 * x * x * dradial + 2 * d[2] * y + 6 * d[3] * x + 2 * d[8] * x + 4 * d[9] * r2 * x
    xy = 2 * x * y * dradial + 2 * d[2] * x + 2 * d[3] * y + 2 * d[8] * y + 4 * d[9] * r2 * y
    yx = 2 * x * y * dradial + 2 * d[2] * x + 2 * d[3] * y + 2 * d[10] * x + 4 * d[11] * r2 * x
    yy = radial + 2 * y * y * dradial + 6 * d[2] * y + 2 * d[3] * x + 2 * d[10] * y + 4 * d[11] * r2 * y
    return xx, xy, yx, yy


@njit(**INLINED)
def undistort(xd, yd, d):
    """Invert `distort` by Newton's method (OpenCV's undistortPoints takes a few fixed-point
    steps, which stop short of machine precision under strong distortion). NaN if it fails."""
    x, y = xd, yd
    for _ in range(_UNDISTORT_ITERATIONS):
        ex, ey = distort(x, y, d)
        ex -= xd
        ey -= yd
        if abs(ex) < _UNDISTORT_TOLERANCE and abs(ey) < _UNDISTORT_TOLERANCE:
            return x, y
        jxx, jxy, jyx, jyy = distort_jacobian(x, y, d)
        det = jxx * jyy - jxy * jyx
        if not abs(det) > 1e-12:
            return np.nan, np.nan
        x -= (jyy * ex - jxy * ey) / det
        y -= (-jyx * ex + jxx * ey) / det
    ex, ey = distort(x, y, d)
    if abs(ex - xd) < 1e-10 and abs(ey - yd) < 1e-10:
        return x, y
    return np.nan, np.nan


@njit(**INLINED)
def project_point(p, fx, fy, cx, cy, d):
    """Pixel (u, v) of one camera-frame point p (3-tuple); NaN when p is not in front."""
    if not p[2] > 0:
        return np.nan, np.nan
    xd, yd = distort(p[0] / p[2], p[1] / p[2], d)
    return fx * xd + cx, fy * yd + cy


@njit(cache=True)
def _project_batch(points, fx, fy, cx, cy, d, out):
    for i in range(points.shape[0]):
        out[i, 0], out[i, 1] = project_point((points[i, 0], points[i, 1], points[i, 2]), fx, fy, cx, cy, d)


@njit(cache=True)
def _rays_batch(pixels, fx, fy, cx, cy, d, distorted, out):
    for i in range(pixels.shape[0]):
        x, y = (pixels[i, 0] - cx) / fx, (pixels[i, 1] - cy) / fy
        if distorted:
            x, y = undistort(x, y, d)
        out[i, 0], out[i, 1], out[i, 2] = x, y, 1.0
