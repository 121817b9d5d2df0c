"""A solver process of the service's pool: the CPU-bound work, one request at a time.

The process loads the site and the camera from their files (as each process of the service does:
nothing is passed but their paths), loads the compiled solvers with one solve, says it is ready,
then answers each message of its pipe: ("locate", {"photo": bytes, "name": str, "camera": (name,
bytes) or None}) or ("solve", {solve_points' arguments as JSON}), and None to stop. Its answers:
("ok", value, timings), ("refused", reason) for input the library refuses (an HTTP 422), or
("failed", reason) for anything else (a 500). A photo or a camera file is written to the
service's temporary folder for the readers that take a path, and removed at once.
"""

from __future__ import annotations

import math
import os
import signal
import time
import uuid
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class WorkerConfig:
    """What a solver process needs: the files it reads and the folder it may write in."""

    site: str
    camera: str
    folder: str
    position_sigma: float | None = None
    calibration_px: float | None = None


def serve(connection, config: WorkerConfig) -> None:
    """The process's main loop (`multiprocessing` target)."""
    # The service's process is the one that stops on Ctrl-C; it stops this one by its pipe.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        state = _State(config)
    except Exception as exc:  # reported to the pool, which refuses to start without its workers
        connection.send(("failed", _one_line(exc)))
        return
    connection.send(("ready", os.getpid()))
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):
            return  # the service is gone
        if message is None:
            return
        kind, payload = message
        connection.send(state.answer(kind, payload))


class _State:
    def __init__(self, config: WorkerConfig):
        import cv2

        import vlcpose
        from vlcpose.io import load_camera

        # One core per process: the pool runs as many processes as the machine has cores.
        cv2.setNumThreads(1)
        self.folder = Path(config.folder)
        site = vlcpose.Site.load(config.site)
        if config.position_sigma is not None:
            site = site.with_position_sigma(config.position_sigma)
        self.site, self.camera, self.calibration_px = site, load_camera(config.camera), config.calibration_px
        self._uploads: dict[str, str] = {}
        _warm_up(self.camera)

    def answer(self, kind: str, payload: dict) -> tuple:
        from vlcpose import VlcposeError

        try:
            if kind == "locate":
                value, timings = self.locate(**payload)
            elif kind == "solve":
                started = time.perf_counter()
                value = solve(payload, self.camera)
                timings = {"solve_s": time.perf_counter() - started}
            else:
                return ("failed", f"unknown job {kind!r}")
        except VlcposeError as exc:
            return ("refused", self._named(_one_line(exc)))
        except Exception as exc:  # answered as a 500 with its reason, not swallowed
            return ("failed", self._named(f"{type(exc).__name__}: {_one_line(exc)}"))
        finally:
            self._uploads.clear()
        return ("ok", value, timings)

    def locate(self, photo: bytes, name: str, camera=None) -> tuple[dict, dict]:
        import vlcpose
        from vlcpose.io import read_photo

        started = time.perf_counter()
        own = self.camera if camera is None else self._camera_file(*camera)
        path = self._write(photo, ".img", name)
        try:
            image, turns = read_photo(path)
        finally:
            path.unlink(missing_ok=True)
        # The camera of the stored pixels, turned as the photo's EXIF orientation turns them.
        stored = image.shape[:2] if turns % 2 == 0 else image.shape[1::-1]
        own = own.for_image(stored).turned(turns)
        read = time.perf_counter()
        located = vlcpose.locate_image(image, own, self.site, calibration_px=self.calibration_px)
        done = time.perf_counter()
        answer = located.as_dict(self.site)
        answer["camera"] = {"width": own.width, "height": own.height, "turns": turns}
        return answer, {"read_s": read - started, "locate_s": done - read}

    def _camera_file(self, name: str, content: bytes):
        from vlcpose.io import load_camera

        suffix = Path(name).suffix.lower()
        if suffix not in (".json", ".yaml", ".yml", ".xml"):
            suffix = ".json" if content.lstrip().startswith(b"{") else ".yaml"
        path = self._write(content, suffix, name)
        try:
            return load_camera(path)
        finally:
            path.unlink(missing_ok=True)

    def _write(self, content: bytes, suffix: str, name: str) -> Path:
        """`content` in the temporary folder, under a name of its own; errors about the file name
        the upload instead (`_named`)."""
        path = self.folder / f"{uuid.uuid4().hex}{suffix}"
        path.write_bytes(content)
        self._uploads[str(path)] = name
        return path

    def _named(self, message: str) -> str:
        """A reader's message about a file of the temporary folder, about the upload it holds."""
        for path, name in self._uploads.items():
            message = message.replace(path, name)
        return message


def solve(arguments: dict, default_camera) -> dict:
    """`solve_points` on the JSON's arguments (None for a point not seen: NaN); the camera is the
    request's or the service's. The `PoseResult` as JSON."""
    import numpy as np

    import vlcpose

    arguments = dict(arguments)
    camera = arguments.pop("camera", None)
    camera = default_camera if camera is None else vlcpose.Camera(**camera)
    for name in ("points", "world_points", "sigma_px", "gravity", "bounds", "world_sigma_m"):
        if arguments.get(name) is not None:
            arguments[name] = np.array(arguments[name], dtype=float)
    points, world = arguments.pop("points"), arguments.pop("world_points")
    return result_json(vlcpose.solve_points(points, camera, world, **arguments))


def result_json(result) -> dict:
    """A `PoseResult` (one scene or a batch) as JSON: its fields, the quaternion (x, y, z, w) and
    ROS's covariance beside them, NaN as null."""
    pose, alternative = result.pose, result.alternative
    return {
        "method": result.method,
        "status": _plain(result.status),
        "ok": _plain(result.ok),
        "position": _plain(pose.position),
        "rotation": _plain(pose.rotation),
        "quaternion_xyzw": _plain(pose.quaternion()),
        "reprojection_rms": _plain(result.reprojection_rms),
        "covariance": _plain(result.covariance),
        "ros_covariance": _plain(result.ros_covariance()),
        "alternative": None
        if alternative is None
        else {"position": _plain(alternative.position), "rotation": _plain(alternative.rotation)},
        "points": _plain(result.points),
    }


def _plain(value):
    """Numbers, arrays and NumPy scalars as JSON's lists and numbers, NaN and infinity as null."""
    import numpy as np

    if value is None:
        return None
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _warm_up(camera) -> None:
    """One solve of each kind a photo takes (one sigma, then one per point and coordinate), so
    that the first request does not wait for the compiled code to load."""
    import numpy as np

    import vlcpose

    corners = np.array([[-0.4, -0.3, 3.0], [0.4, -0.3, 3.0], [0.4, 0.3, 3.0], [-0.3, 0.3, 3.2]])
    # A camera at the origin looking straight up (world_from_camera the identity).
    scale = min(camera.width, camera.height) / (4.0 * max(camera.fx, camera.fy))
    world = corners * [scale, scale, 1.0]
    pixels = camera.project(world)
    vlcpose.solve_points(pixels, camera, world, sigma_px=1.0)
    vlcpose.solve_points(pixels, camera, world, sigma_px=np.full((4, 2), 1.0), world_sigma_m=0.001)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
