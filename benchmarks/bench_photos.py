"""Rendered photos of the Luxapose rig: tone assignment, centroid error against the per-blob
sigma, and the time of detection and tones per 32-megapixel photo (issue 26, item 6).

Seeded: photo k of a run is rendered with seed + k. Each photo: the Lumia 1020 1-4 m below the
rig (sim.photo.rig_scenes: seen within 30 degrees of straight up), JPEG quality uniform in
70-95, colour or grey, landscape or portrait, 0-2 steady lamps on the ceiling nearby (at
least 0.2 m from a beacon) and 20 hot pixels, photon and read noise. The pose from the blobs waits for solve_points.

    python benchmarks/bench_photos.py --photos 200 --seed 0
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from vlcpose.sim.photo import luxapose_rig, render_photo, rig_scenes
from vlcpose.vision.beacons import assign, find_blobs
from vlcpose.vision.tones import measure_frequency


def photo_options(rng: np.random.Generator, beacons: np.ndarray) -> dict:
    """The random conditions of one photo (module docstring); beacons (B, 3) m."""
    count = int(rng.integers(0, 3))
    lamps = np.empty((0, 3))
    while lamps.shape[0] < count:
        # A lamp on the ceiling within 1.2 m of the rig's centre, at least 0.2 m from a beacon
        # (nearer, its blob would be merged with the beacon's: a photo no detector can read).
        lamp = beacons.mean(axis=0) + np.append(rng.uniform(-1.2, 1.2, 2), 0.0)
        if np.linalg.norm(beacons - lamp, axis=1).min() >= 0.2:
            lamps = np.vstack((lamps, lamp))
    return dict(jpeg_quality=int(rng.integers(70, 96)), colour=bool(rng.integers(2)),
                portrait=bool(rng.integers(2)), other_lamps=lamps.reshape(-1, 3), hot_pixels=20)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--photos", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    # The time per photo is one core's: OpenCV would otherwise spread its filters over all.
    cv2.setNumThreads(1)
    site, camera = luxapose_rig()
    scenes = rig_scenes(args.photos, camera, seed=args.seed)
    beacons, correct, wrong, missed, times = 0, 0, 0, 0, []
    errors, sigmas, failures, statuses = [], [], [], {}
    for k in range(args.photos):
        seed = args.seed + k
        options = photo_options(np.random.default_rng(seed), site.beacon_positions)
        photo = render_photo(camera, site, scenes.poses[k], seed=seed, **options)
        start = time.perf_counter()
        found = find_blobs(photo.image, photo.camera)
        tones = [measure_frequency(blob, camera.row_time) for blob in found.blobs]
        times.append(time.perf_counter() - start)
        result = assign([t.frequency for t in tones], site, sigmas=[t.sigma for t in tones])
        truth = photo.truth
        seen = np.flatnonzero(truth.in_view)
        beacons += seen.size
        matched = set()
        for blob, beacon, status in zip(found.blobs, result.beacon, result.status):
            statuses[status] = statuses.get(status, 0) + 1
            distance = np.linalg.norm(truth.pixels - blob.centre, axis=1)
            true = int(np.argmin(distance))
            if distance[true] > truth.radius_px[true]:
                if beacon >= 0:
                    wrong += 1
                    failures.append(seed)
                continue
            matched.add(true)
            errors.append(blob.centre - truth.pixels[true])
            sigmas.append(blob.sigma_px)
            if beacon == true:
                correct += 1
            elif beacon >= 0:
                wrong += 1
                failures.append(seed)
            else:
                failures.append(seed)
        missed += len(set(seen.tolist()) - matched)
        if len(set(seen.tolist()) - matched):
            failures.append(seed)
    errors, sigmas = np.array(errors), np.array(sigmas)
    print(f"{args.photos} photos of the Luxapose rig (7712 x 4352, JPEG 70-95), seeds {args.seed}.."
          f"{args.seed + args.photos - 1}, camera {np.ptp(scenes.poses.position[:, 2]):.2f} m range of heights")
    print(f"tone assignment correct: {correct} of {beacons} beacons in view ({correct / beacons:.2%}); "
          f"wrongly assigned {wrong}, blobs not found {missed}")
    print("blob statuses:", ", ".join(f"{name} {count}" for name, count in sorted(statuses.items())))
    rms = np.sqrt(np.mean(errors**2, axis=0))
    print(f"centroid error RMS (u, v): {rms[0]:.3f}, {rms[1]:.3f} px; per-blob sigma RMS {np.sqrt(np.mean(sigmas**2)):.3f}"
          f" px (median {np.median(sigmas):.3f})")
    normalised = errors / sigmas[:, None]
    print(f"error / sigma: RMS (u, v) {np.sqrt(np.mean(normalised**2, axis=0)).round(2).tolist()}, "
          f"within 3 sigma {np.mean(np.abs(normalised) <= 3):.1%}")
    print(f"detection + tones per photo, one core: median {1000 * np.median(times):.0f} ms, max {1000 * np.max(times):.0f} ms")
    if failures:
        print("seeds of photos with a wrong, missing or unassigned blob:", sorted(set(failures)))


if __name__ == "__main__":
    main()
