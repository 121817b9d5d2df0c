"""Rendered frames through the pipeline: corner and LED accuracy, end-to-end pose error, throughput.

Run: .venv/bin/python benchmarks/bench_pipeline.py [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import vlcpose
from vlcpose.association.transmitter import vertex_brightness
from vlcpose.locating.frames import locate
from vlcpose.sim import look_at, table3_camera
from vlcpose.sim.paper import experiment_luminaire, experiment_scenes
from vlcpose.sim.render import render
from vlcpose.vision import detect_leds, detect_luminaire
from vlcpose.vlc import encode

CAMERA = table3_camera()
PANEL = vlcpose.Luminaire.rectangle(0.6, 0.6, (0.2, 0.2, 1.75))


def _poses(luminaire, n, seed):
    rng = np.random.default_rng(seed)
    centre = luminaire.center
    position = np.column_stack(
        (centre[0] + rng.uniform(-0.15, 0.15, n), centre[1] + rng.uniform(-0.15, 0.15, n), np.full(n, 0.45))
    )
    target = centre + np.column_stack((rng.uniform(-0.05, 0.05, (n, 2)), np.zeros(n)))
    return vlcpose.Pose(look_at(position, target, rng.uniform(-np.pi, np.pi, n)), position)


def corner_accuracy(noise_dn, blur, n, seed):
    errors = []
    poses = _poses(PANEL, n, seed)
    for k in range(n):
        truth = CAMERA.project(poses[k].world_to_camera(PANEL.vertices_world))
        frame = render(
            CAMERA,
            PANEL,
            poses[k],
            [0.0],
            np.ones(412, np.uint8),
            600.0,
            mode="panel",
            read_noise_dn=noise_dn,
            blur_px=blur,
            seed=seed + k,
        ).frames[0]
        found = detect_luminaire(frame)
        errors += list(np.linalg.norm(found.corners[:, None] - truth[None], axis=-1).min(axis=1))
    return float(np.sqrt(np.mean(np.square(errors))))


def led_accuracy(noise_dn, blur, n, seed):
    scenes = experiment_scenes(False, n // 9 + 1, seed)
    errors = []
    for k in range(n):
        frame = render(
            scenes.camera,
            scenes.luminaire,
            scenes.poses[k],
            [0.0],
            np.ones(412, np.uint8),
            600.0,
            read_noise_dn=noise_dn,
            blur_px=blur,
            seed=seed + k,
        ).frames[0]
        found = detect_leds(frame)
        errors += list(np.linalg.norm(found[:, None] - scenes.pixels[k][None], axis=-1).min(axis=1))
    return float(np.sqrt(np.mean(np.square(errors))))


def end_to_end(n, seed):
    """Pose error of locate() on ROI captures against the solver alone given the truth plus the
    measured LED noise."""
    scenes = experiment_scenes(False, n // 9 + 1, seed)
    luminaire = experiment_luminaire(False)
    errors, solver_only, decoded = [], [], 0
    sigma = led_accuracy(2.0, 0.8, 18, seed + 99) / np.sqrt(2)
    rng = np.random.default_rng(seed)
    for k in range(n):
        p1 = scenes.pixels[k, 0]
        row0, col0 = int(p1[1]) - 30, int(p1[0]) - 64
        times = np.arange(2400) / 1500.0
        capture = render(
            scenes.camera,
            luminaire,
            scenes.poses[k],
            times,
            encode(luminaire, 1),
            600.0,
            roi=(row0, row0 + 60, col0, col0 + 128),
            seed=seed + k,
        )
        located = locate(capture, sigma_px=sigma)
        decoded += np.allclose(located.luminaire.vertices_world, luminaire.vertices_world)
        errors.append(np.linalg.norm(located.result.pose.position[-1] - scenes.poses.position[k]))
        noisy = scenes.pixels[k] + rng.normal(0, sigma, (4, 2))
        alone = vlcpose.solve(noisy, scenes.camera, luminaire, sigma_px=sigma)
        solver_only.append(np.linalg.norm(alone.pose.position - scenes.poses.position[k]))
    return float(np.sqrt(np.mean(np.square(errors)))), float(np.sqrt(np.mean(np.square(solver_only)))), decoded, sigma


def throughput(seed):
    scenes = experiment_scenes(False, 1, seed)
    luminaire = experiment_luminaire(False)
    pose = scenes.poses[4]
    p1 = scenes.pixels[4, 0]
    row0 = int(p1[1]) - 30
    roi = render(
        scenes.camera,
        luminaire,
        pose,
        np.arange(3000) / 1500.0,
        encode(luminaire, 1),
        600.0,
        roi=(row0, row0 + 60, 0, 1920),
        seed=seed,
    )
    start = time.perf_counter()
    located = locate(roi, sigma_px=0.05)
    roi_rate = roi.frames.shape[0] / (time.perf_counter() - start)
    # All chips on, so that every frame shows the four LEDs (locate detects on a window's brightest image).
    full = render(scenes.camera, luminaire, pose, np.arange(32) / 165.0, np.ones(412, np.uint8), 66.0, seed=seed)
    start = time.perf_counter()
    for frame in full.frames:
        detect_leds(frame)
    detect_rate = full.frames.shape[0] / (time.perf_counter() - start)
    start = time.perf_counter()
    vertex_brightness(full.frames, scenes.pixels[4], (0, 0))
    read_rate = full.frames.shape[0] / (time.perf_counter() - start)
    panel = render(
        CAMERA,
        PANEL,
        _poses(PANEL, 1, seed)[0],
        np.arange(16) / 165.0,
        np.ones(412, np.uint8),
        66.0,
        mode="panel",
        seed=seed,
    )
    start = time.perf_counter()
    for frame in panel.frames:
        detect_luminaire(frame)
    panel_rate = panel.frames.shape[0] / (time.perf_counter() - start)
    return roi_rate, detect_rate, read_rate, panel_rate, len(located.packets)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenes", type=int, default=18)
    args = parser.parse_args()
    print("RMS corner error of a panel (Table III camera, 8-bit), px, against read noise and blur:")
    print("  noise DN  " + "  ".join(f"blur {b:.1f}" for b in (0.5, 0.8, 1.5)))
    for noise in (1.0, 2.0, 4.0):
        cells = [corner_accuracy(noise, b, args.scenes // 3, args.seed) for b in (0.5, 0.8, 1.5)]
        print(f"  {noise:8.1f}  " + "  ".join(f"{c:8.3f}" for c in cells))
    print("RMS point-LED centroid error, px, against read noise and blur:")
    print("  noise DN  " + "  ".join(f"blur {b:.1f}" for b in (0.5, 0.8, 1.5)))
    for noise in (1.0, 2.0, 4.0):
        cells = [led_accuracy(noise, b, args.scenes, args.seed) for b in (0.5, 0.8, 1.5)]
        print(f"  {noise:8.1f}  " + "  ".join(f"{c:8.3f}" for c in cells))
    e2e, alone, decoded, sigma = end_to_end(args.scenes // 2, args.seed + 5)
    print(
        f"end to end on {args.scenes // 2} ROI captures of the experiment: RMS position error {100 * e2e:.3f} cm;"
        f" the solver alone with the measured LED noise ({sigma:.3f} px per coordinate) {100 * alone:.3f} cm;"
        f" ratio {e2e / alone:.2f}; luminaire decoded equal to the broadcast one in {decoded} of {args.scenes // 2}"
    )
    roi_rate, detect_rate, read_rate, panel_rate, packets = throughput(args.seed)
    print(
        f"throughput, one core: ROI frames 1920 x 60 located at {roi_rate:,.0f} frames/s ({packets} VLC frames);"
        f" full frames 1920 x 1200: LED detection {detect_rate:,.0f} frames/s, panel detection {panel_rate:,.0f}"
        f" frames/s, reading the four vertices' light {read_rate:,.0f} frames/s (locate detects once per window"
        f" of 16 frames and reads the light of every frame)"
    )


if __name__ == "__main__":
    main()
