"""The API's JSON, as Pydantic models: /v1/solve's request is validated by its model; the
answers' models describe them in the OpenAPI schema (/openapi.json). Frames and units are the
library's (docs/conventions.md): world Z up, metres, radians, rotation world_from_camera, the
covariance 6 x 6 over the world-frame rotation vector (rad) then the position (m)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

Matrix = list[list[float]]
# A missing value (no pose, a point not seen, a NaN of the library) is null.
Row = list[float | None]


class CameraModel(BaseModel):
    """A camera as vlcpose's camera files hold it (`vlcpose.Camera`'s fields)."""

    model_config = ConfigDict(extra="forbid")
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    dist: list[float] | None = Field(None, description="OpenCV's 4, 5, 8 or 12 distortion coefficients")
    row_time: float | None = Field(None, description="s between sensor rows, 0 for a global shutter")
    calibration_px: float | None = Field(None, description="the calibration's own error, px")


class SolveRequest(BaseModel):
    """`vlcpose.solve_points`' arguments; a field left out (or null) takes solve_points' default."""

    model_config = ConfigDict(extra="forbid")
    points: list[Row] | list[list[Row]] = Field(
        description="(K, 2) pixels (u right, v down) of the K known points, or (N, K, 2) for a batch of N scenes;"
        " a row of nulls for a point not seen"
    )
    world_points: Matrix = Field(description="(K, 3) the points in the world, m, K >= 3")
    camera: CameraModel | None = Field(None, description="the camera (default: the service's camera file)")
    sigma_px: float | list[float] | Matrix | None = Field(
        None, description="pixel noise: one number, (K,) one a point or (K, 2) one a point and coordinate"
    )
    max_reprojection: float | None = Field(
        None,
        description="a pose whose reprojection RMS exceeds this fraction of the seen points' bounding box"
        " diagonal is inconsistent",
    )
    gravity: list[float] | Matrix | None = Field(
        None,
        description="(3,) or (N, 3) unit: the direction of gravity (down) in the camera frame, as an IMU"
        " at rest measures it",
    )
    gravity_sigma: float | None = Field(None, description="gravity's standard deviation, rad")
    bounds: Matrix | None = Field(None, description="the room, [[xmin, ymin, zmin], [xmax, ymax, zmax]], m")
    world_sigma_m: float | list[float] | None = Field(None, description="the points' own position error, m")


class Alternative(BaseModel):
    position: list | None
    rotation: list | None


class SolveAnswer(BaseModel):
    """A `PoseResult`: for a batch each field has the batch's leading axis N."""

    method: str
    status: str | list[str] = Field(description='"ok" or why not (vlcpose.status.MEANINGS)')
    ok: bool | list[bool]
    position: list = Field(description="(3,) or (N, 3), m")
    rotation: list = Field(description="(3, 3) or (N, 3, 3), world_from_camera")
    quaternion_xyzw: list = Field(description="the rotation as ROS writes it, (x, y, z, w)")
    reprojection_rms: float | list[float | None] | None = Field(description="px")
    covariance: list | None = Field(description="(6, 6): the rotation vector's (rad) then the position's (m)")
    ros_covariance: list | None = Field(description="the same in geometry_msgs/PoseWithCovariance's order")
    alternative: Alternative | None = Field(description="the other pose of an ambiguous scene")
    points: list = Field(description="the pixels the pose was fitted to")
    timings: dict[str, float]


class BeaconUse(BaseModel):
    frequency: float = Field(description="the site's tone of the beacon, Hz")
    measured_frequency: float = Field(description="the tone measured in the photo, Hz")
    pixel: list[float] = Field(description="the blob's centre (u, v), px")
    sigma_px: list[float] = Field(description="the pixel sigma (u, v) the solve took")


class PhotoCamera(BaseModel):
    width: int
    height: int
    turns: int = Field(description="quarter turns clockwise of the EXIF orientation applied to the stored pixels")


class LocateAnswer(BaseModel):
    """`vlcpose locate PHOTO --out pose.json`'s pose, with the request's device, the id of the
    record the service keeps of it (null when it has no position) and timings (s)."""

    status: str = Field(description='"ok", or why not: ambiguous, uncertain, inconsistent, too-few-beacons, ...')
    reason: str = Field(description="one line on why the status")
    position: list[float] | None = Field(description="m, world frame; null without a pose")
    rotation: Matrix | None = Field(description="world_from_camera")
    covariance: Matrix | None
    alternative: Alternative | None
    calibration_px: float
    beacons: list[BeaconUse]
    camera: PhotoCamera
    device: str | None
    id: int | None
    timings: dict[str, float] = Field(description="receive_s, queue_s, read_s, locate_s, total_s")


class PoseRecord(BaseModel):
    """A located pose as the service keeps and feeds it."""

    id: int
    device: str | None
    time: float = Field(description="when it was located, Unix time, s")
    status: str
    reason: str | None
    position: list[float]
    rotation: Matrix
    covariance: Matrix | None


class DeviceEntry(PoseRecord):
    trail: list[list[float]] = Field(description="the device's recent positions, oldest first, the last its own")


class DevicesAnswer(BaseModel):
    devices: list[DeviceEntry]
    last_id: int = Field(description="the newest record's id: GET /v1/feed?after=last_id follows from here")


class Bounds(BaseModel):
    min: list[float]
    max: list[float]
    given: bool = Field(
        description="true for the room given to the service (--bounds), false for the site's"
        " extent padded by half a metre"
    )


class SiteAnswer(BaseModel):
    site: dict = Field(description="the site file's content (vlcpose.Site.to_dict)")
    bounds: Bounds
    camera: dict = Field(description="the service's camera (vlcpose.Camera's fields)")


class Health(BaseModel):
    status: str = Field(description="ok, degraded (a solver process is being replaced) or starting")
    version: str
    store: str = Field(description="memory, or sqlite (--db)")
    workers: int
    ready: int
    busy: int
    queued: int
    queue_size: int
    replaced: int = Field(description="solver processes replaced since the start (crashed or timed out)")
    dropped: int = Field(description="requests dropped unsolved because their client went away while they waited")
    pids: list[int]


class Refusal(BaseModel):
    detail: str = Field(description="one line on what is wrong")
