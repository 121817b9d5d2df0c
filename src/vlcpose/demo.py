"""The bundled default: the paper's experiment (Table III camera, the 40 cm four-LED array at
175 cm, a receiver at 27 cm), rendered as the paper's receiver captured it, then located."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import rotation as rot
from .capture import Capture
from .pipeline import locate
from .pose import Pose
from .sim.paper import experiment_luminaire, experiment_scenes
from .sim.render import render
from .vlc import encode

ROI_RATE, FULL_RATE = 1500.0, 165.0
SAMPLES_PER_CHIP = 2.5
RECEIVER = 4  # the centre point (25, 25) cm of Fig. 10's grid
SIGMA_PX = 0.05  # the LED centroid noise of the default render (benchmarks/bench_pipeline.py)


def default_capture(seed: int = 1, seconds: float = 1.6, mode: str = "leds", roi: bool = True) -> Capture:
    """The experiment's receiver at the centre of the grid, static. roi: 1920 x 60 rows around
    the transmitting LED at 1500 fps plus one full key frame (the paper's receiver); else full
    frames at 165 fps (then `seconds` should cover a VLC frame: 412 chips at 66 chips/s)."""
    scenes = experiment_scenes(False, 1, seed)
    luminaire = experiment_luminaire(False)
    pose = scenes.poses[RECEIVER]
    rate = ROI_RATE if roi else FULL_RATE
    chip_rate = rate / SAMPLES_PER_CHIP
    times = np.arange(int(seconds * rate)) / rate
    region = None
    if roi:
        row = int(round(scenes.pixels[RECEIVER, 0, 1]))
        row0 = min(max(row - 30, 0), scenes.camera.height - 60)
        region = (row0, row0 + 60, 0, scenes.camera.width)
    return render(scenes.camera, luminaire, pose, times, encode(luminaire, 1), chip_rate, mode=mode, roi=region,
                  seed=seed)


def run_demo(seed: int = 1, out: str | Path = "results/demo_scene.png") -> int:
    capture = default_capture(seed)
    print(f"rendered the paper's experiment: {capture.frames.shape[0]} frames of {capture.frames.shape[2]} x"
          f" {capture.frames.shape[1]} px at {ROI_RATE:g} fps plus a full key frame; chip rate {capture.chip_rate:g}/s")
    located = locate(capture, sigma_px=SIGMA_PX)
    truth = capture.truth[int(located.frame_indices[-1])]
    estimate = located.result.pose[-1]
    print(f"decoded luminaire {located.luminaire_id}: {np.round(100 * located.luminaire.vertices_world, 1).tolist()} cm"
          f" from {len(located.packets)} VLC frame(s), transmitter at P1")
    for label, pose in (("true pose", truth), ("estimated", estimate)):
        phi, theta, psi = np.degrees(pose.euler())
        x, y, z = 100 * pose.position
        print(f"{label:10s} position ({x:7.2f}, {y:7.2f}, {z:7.2f}) cm  euler ({phi:7.2f}, {theta:7.2f}, {psi:7.2f}) deg")
    error = 100 * np.linalg.norm(estimate.position - truth.position)
    angle = np.degrees(rot.angle_between(estimate.rotation, truth.rotation))
    sigma = 100 * np.sqrt(np.diag(located.result.covariance[-1])[3:])
    print(f"error {error:.2f} cm, {angle:.3f} deg; status {located.result.status[-1]};"
          f" reported standard deviations ({sigma[0]:.2f}, {sigma[1]:.2f}, {sigma[2]:.2f}) cm")
    picture(located.luminaire, truth, estimate, out)
    print(f"scene picture: {out}")
    return 0


def picture(luminaire, truth: Pose, estimate: Pose, out) -> None:
    """The room's corner, the luminaire, and the true and estimated cameras with their axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(6.4, 5.6))
    ax = fig.add_subplot(projection="3d")
    v = 100 * np.vstack((luminaire.vertices_world, luminaire.vertices_world[:1]))
    ax.plot(v[:, 0], v[:, 1], v[:, 2], color="orange", lw=2, label="luminaire (P1 transmits)")
    ax.scatter(*v[0], color="red", s=30)
    for pose, colour, label in ((truth, "green", "true camera"), (estimate, "blue", "estimated camera")):
        c = 100 * pose.position
        ax.scatter(*c, color=colour, s=25, label=label)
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
    ax.set_title("vlcpose demo: the paper's experiment")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
