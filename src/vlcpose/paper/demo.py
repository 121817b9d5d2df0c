"""The bundled default: the paper's experiment (Table III camera, the 40 cm four-LED array at
175 cm, a receiver at 27 cm), rendered as the paper's receiver captured it, then located."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import ArgumentError
from ..locating.frames import locate
from ..locating.located import Located
from ..model import rotation as rot
from ..model.capture import Capture
from ..model.pose import Pose
from ..sim.paper import experiment_luminaire, experiment_scenes
from ..sim.render import Rendering, render_frames
from ..vlc import FRAME_CHIPS, encode

ROI_RATE, FULL_RATE = 1500.0, 165.0
SAMPLES_PER_CHIP = 2.5
RECEIVER = 4  # the centre point (25, 25) cm of Fig. 10's grid
SIGMA_PX = 0.05  # the LED centroid noise of the default render (benchmarks/bench_pipeline.py)
ROI_ROWS = 60
CHIPS_SHOWN = 40  # the chips drawn over the transmitter's light: the delimiter and the first bits


def chip_rate(roi: bool) -> float:
    """Chips per second of the default capture: SAMPLES_PER_CHIP camera frames per chip."""
    return (ROI_RATE if roi else FULL_RATE) / SAMPLES_PER_CHIP


def shortest_seconds(roi: bool) -> float:
    """The shortest default capture that holds a whole VLC frame wherever the transmitter's
    cycle starts: two frames and one camera frame, rounded up to a hundredth of a second."""
    rate = ROI_RATE if roi else FULL_RATE
    return math.ceil(100 * (2 * FRAME_CHIPS / chip_rate(roi) + 1 / rate)) / 100


def default_seconds(roi: bool) -> float:
    """The default capture's length: the shortest, rounded up to a tenth of a second."""
    return math.ceil(10 * shortest_seconds(roi)) / 10


def default_capture(
    seed: int = 1, seconds: float | None = None, mode: str = "leds", roi: bool = True, progress=None
) -> Capture:
    """The experiment's receiver at the centre of the grid, static. roi: 1920 x 60 rows around
    the transmitting LED at 1500 fps plus one full key frame (the paper's receiver); else full
    frames at 165 fps. seconds: at least `shortest_seconds(roi)` (default `default_seconds(roi)`);
    progress: as for `render`."""
    return default_rendering(seed, seconds, mode, roi).collect(progress)


def default_rendering(seed: int = 1, seconds: float | None = None, mode: str = "leds", roi: bool = True) -> Rendering:
    """`default_capture` as it renders (`sim.render.Rendering`): its frames made one at a time,
    for a writer that holds none of them (`vlcpose render`)."""
    seconds = default_seconds(roi) if seconds is None else seconds
    least = shortest_seconds(roi)
    if not seconds >= least:
        raise ArgumentError(
            "a capture of {given:g} s cannot be decoded: at {rate:g} chips/s a VLC frame takes"
            " {period:.2f} s, and a whole one lies in the capture wherever the transmitter's cycle"
            " starts only if it spans two: {seconds} must be at least {least:g}",
            given=seconds,
            rate=chip_rate(roi),
            period=FRAME_CHIPS / chip_rate(roi),
            least=least,
        )
    scenes = experiment_scenes(False, 1, seed)
    luminaire = experiment_luminaire(False)
    pose = scenes.poses[RECEIVER]
    rate = ROI_RATE if roi else FULL_RATE
    times = np.arange(int(round(seconds * rate))) / rate
    region = None
    if roi:
        row = int(round(scenes.pixels[RECEIVER, 0, 1]))
        row0 = min(max(row - ROI_ROWS // 2, 0), scenes.camera.height - ROI_ROWS)
        region = (row0, row0 + ROI_ROWS, 0, scenes.camera.width)
    return render_frames(
        scenes.camera, luminaire, pose, times, encode(luminaire, 1), chip_rate(roi), mode=mode, roi=region, seed=seed
    )


def run_demo(seed: int = 1, out: str | Path = "results/demo_scene.png") -> int:
    capture = default_capture(seed)
    print(
        f"rendered the paper's experiment: {capture.frames.shape[0]} frames of {capture.frames.shape[2]} x"
        f" {capture.frames.shape[1]} px at {ROI_RATE:g} fps plus a full key frame; chip rate {capture.chip_rate:g}/s"
    )
    located = locate(capture, sigma_px=SIGMA_PX)
    # A rendered capture carries its true poses, and "ml" gives every pose a covariance.
    assert capture.truth is not None and located.result.covariance is not None
    truth = capture.truth[int(located.frame_indices[-1])]
    estimate = located.result.pose[-1]
    print(
        f"decoded luminaire {located.luminaire_id}: {np.round(100 * located.luminaire.vertices_world, 1).tolist()} cm"
        f" from {len(located.packets)} VLC frame(s), transmitter at P1"
    )
    for label, pose in (("true pose", truth), ("estimated", estimate)):
        phi, theta, psi = np.degrees(pose.euler())
        x, y, z = 100 * pose.position
        print(
            f"{label:10s} position ({x:7.2f}, {y:7.2f}, {z:7.2f}) cm  euler ({phi:7.2f}, {theta:7.2f}, {psi:7.2f}) deg"
        )
    error = 100 * np.linalg.norm(estimate.position - truth.position)
    angle = np.degrees(rot.angle_between(estimate.rotation, truth.rotation))
    sigma = 100 * np.sqrt(np.diag(located.result.covariance[-1])[3:])
    print(
        f"error {error:.2f} cm, {angle:.3f} deg; status {located.result.status[-1]};"
        f" reported standard deviations ({sigma[0]:.2f}, {sigma[1]:.2f}, {sigma[2]:.2f}) cm"
    )
    picture(capture, located, truth, out)
    print(f"figure (key frame, transmitter's light and chips, scene, 3-sigma ellipsoid): {out}")
    return 0


def ellipsoid(covariance: np.ndarray, scale: float = 3.0, steps: int = 24) -> np.ndarray:
    """(3, steps, steps) points of the surface {x : x^T covariance^-1 x = scale^2}, about the origin."""
    values, vectors = np.linalg.eigh(covariance)
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, steps), np.linspace(0, np.pi, steps))
    sphere = np.stack((np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)))
    return np.einsum("ij,j,jkl->ikl", vectors, scale * np.sqrt(np.clip(values, 0, None)), sphere)


def chip_waveform(located: Located, chip_rate: float, count: int = CHIPS_SHOWN):
    """(times (2 count,), chips (2 count,)): the first `count` chips of the first decoded VLC frame
    as a step line, re-encoded from the decoded luminaire and id and placed at the time the
    receiver found its start."""
    assert located.luminaire_id is not None  # the demo's luminaire is decoded
    chips = encode(located.luminaire, located.luminaire_id)[:count]
    start = located.packets[0].time + np.arange(count) / chip_rate
    return np.column_stack((start, start + 1 / chip_rate)).ravel(), np.repeat(chips, 2)


def picture(capture: Capture, located: Located, truth: Pose, out) -> None:
    """One figure of what the demo did: the key frame with the detected vertices, the
    transmitter's light with the decoded chips, the scene, and the position's 3-sigma ellipsoid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(14, 9.5))
    grid = fig.add_gridspec(2, 3, height_ratios=(1.25, 1.0))
    _key_frame(fig.add_subplot(grid[0, 0]), capture, located)
    _scene(fig.add_subplot(grid[0, 1], projection="3d"), located, truth)
    _ellipsoid(fig.add_subplot(grid[0, 2], projection="3d"), located, truth)
    _light(fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1:]), capture, located)
    fig.suptitle("vlcpose demo: the paper's experiment (Table III camera, four LEDs at 175 cm, receiver at 27 cm)")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def _key_frame(ax, capture: Capture, located: Located) -> None:
    key_frame, roi_origin = capture.key_frame, capture.roi_origin
    assert key_frame is not None and roi_origin is not None  # the demo reads a region of interest
    points = located.points[-1]
    low, high = np.floor(points.min(axis=0)) - 80, np.ceil(points.max(axis=0)) + 80
    c0, r0 = np.maximum(low, 0).astype(int)
    c1, r1 = np.minimum(high, key_frame.shape[::-1]).astype(int)
    image = key_frame[r0:r1, c0:c1]
    # The LEDs are a few pixels wide: a brightness cap well under their peak keeps them visible.
    ax.imshow(image, cmap="gray", vmax=0.4 * float(image.max()), extent=(c0 - 0.5, c1 - 0.5, r1 - 0.5, r0 - 0.5))
    row = roi_origin[0]
    ax.axhspan(
        row - 0.5,
        row + capture.frames.shape[1] - 0.5,
        color="tab:orange",
        alpha=0.15,
        label=f"rows read at {ROI_RATE:g} fps",
    )
    for i, (u, v) in enumerate(points):
        ax.scatter(u, v, s=160, facecolors="none", edgecolors="red" if i == 0 else "tab:cyan", lw=1.5)
        ax.annotate(
            "P1, transmitting" if i == 0 else f"P{i + 1}",
            (u, v),
            xytext=(10, -10),
            textcoords="offset points",
            color="red" if i == 0 else "tab:cyan",
            fontsize=10,
        )
    ax.set_title("key frame: detected vertices")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    ax.legend(loc="lower left", fontsize=8)


def _light(overview, zoom, capture: Capture, located: Located) -> None:
    times, light, chip_rate = capture.times, located.brightness, capture.chip_rate
    assert light is not None and chip_rate is not None  # a capture's, rendered at a chip rate
    period = FRAME_CHIPS / chip_rate
    overview.plot(times, light, lw=0.4, color="0.3")
    for packet in located.packets:
        overview.axvspan(packet.time, packet.time + period, color="tab:green", alpha=0.2)
    overview.set_title(f"transmitter's light:\n{len(located.packets)} VLC frame(s) decoded (green)")
    overview.set_xlabel("time (s)")
    overview.set_ylabel("summed brightness (DN)")
    chip_times, chips = chip_waveform(located, chip_rate)
    shown = (times >= chip_times[0]) & (times <= chip_times[-1])
    low, high = np.nanpercentile(light[shown], (2, 98))
    zoom.plot(times[shown], light[shown], "o-", ms=3, lw=0.8, color="0.3", label="camera frames")
    zoom.plot(chip_times, low + chips * (high - low), color="tab:green", lw=1.5, label="decoded chips")
    zoom.set_title(
        f"the first {CHIPS_SHOWN} chips of the first frame decoded: the start-of-frame delimiter,\n"
        f"then the version and the id, Manchester coded ({chip_rate:g} chips/s, {ROI_RATE:g} fps)"
    )
    zoom.set_xlabel("time (s)")
    zoom.legend(loc="upper right", fontsize=8)


def _scene(ax, located: Located, truth: Pose) -> None:
    """The luminaire and the true and estimated cameras with their axes, in cm."""
    estimate = located.result.pose[-1]
    v = 100 * np.vstack((located.luminaire.vertices_world, located.luminaire.vertices_world[:1]))
    ax.plot(v[:, 0], v[:, 1], v[:, 2], color="orange", lw=2, label="luminaire (decoded)")
    ax.scatter(*v[0], color="red", s=30, label="P1, transmitting")
    # The two cameras are a millimetre apart: the truth is a ring around the estimate's dot.
    for pose, colour, label, size in ((truth, "green", "true camera", 90), (estimate, "blue", "estimated camera", 20)):
        c = 100 * pose.position
        ax.scatter(
            *c,
            s=size,
            label=label,
            **({"facecolors": "none", "edgecolors": colour} if size > 20 else {"color": colour}),
        )
        for axis, style in zip(pose.rotation.T, ("-", "--", ":")):
            end = c + 15 * axis
            ax.plot([c[0], end[0]], [c[1], end[1]], [c[2], end[2]], style, color=colour, lw=1)
    ax.set_xlim(0, 50)
    ax.set_ylim(0, 50)
    ax.set_zlim(0, 180)
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    ax.set_zlabel("z (cm)")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("scene (camera axes: x solid, y dashed, z dotted)")


def _ellipsoid(ax, located: Located, truth: Pose) -> None:
    """The estimate and its 3-sigma ellipsoid, in mm from the true position."""
    covariance = located.result.covariance
    assert covariance is not None  # "ml" gives every pose one
    estimate = 1000 * (located.result.pose[-1].position - truth.position)
    surface = ellipsoid(1e6 * covariance[-1][3:, 3:])  # m^2 to mm^2
    ax.plot_wireframe(*(surface + estimate[:, None, None]), color="tab:blue", lw=0.4, alpha=0.5)
    ax.scatter(0, 0, 0, color="green", s=40, label="true position")
    ax.scatter(*estimate, color="blue", s=40, label="estimated position")
    reach = np.abs(surface).max() + np.abs(estimate).max()
    for set_limits in (ax.set_xlim, ax.set_ylim, ax.set_zlim):
        set_limits(-reach, reach)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.set_box_aspect(None, zoom=0.85)  # room for the z label
    ax.legend(loc="upper left", fontsize=8)
    three_sigma = 3e3 * np.sqrt(np.diag(covariance[-1])[3:])
    ax.set_title(
        "position, from the truth: 3-sigma ellipsoid\n(3 sigma = "
        + ", ".join(f"{v:.1f}" for v in three_sigma)
        + " mm in x, y, z)"
    )
