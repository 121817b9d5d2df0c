"""Rendered photos of the Luxapose rig located (`vlcpose.locate_image`): tone assignment, wrong
assignments against "ok", the centroid error against the per-blob sigma, the position error
against the bound from the measured centroid noise, and the time per 32-megapixel photo (issue
26, item 6).

Seeded: photo k of a run is rendered with seed + k. Each photo: the Lumia 1020 1-4 m below the
rig (sim.photo.rig_scenes: seen within 30 degrees of straight up), JPEG quality uniform in
70-95, colour or grey, landscape or portrait, 0-2 steady lamps on the ceiling nearby (at
least 0.2 m from a beacon) and 20 hot pixels, photon and read noise. The time is that of
`locate_image` whole (blobs, tones, assignment, every solve), on one core.

    python benchmarks/bench_photos.py --photos 1000 --seed 0
"""

from __future__ import annotations

import argparse
import sys
import time

import cv2
import numpy as np

from vlcpose.estimation.bounds import point_crlb
from vlcpose.locating.photos import locate_image
from vlcpose.sim.photo import luxapose_rig, render_photo, rig_scenes
from vlcpose.vision.beacons import CENTRES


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
    return dict(
        jpeg_quality=int(rng.integers(70, 96)),
        colour=bool(rng.integers(2)),
        portrait=bool(rng.integers(2)),
        other_lamps=lamps.reshape(-1, 3),
        hot_pixels=20,
    )


class Tally:
    """The figures of the photos so far."""

    def __init__(self):
        self.beacons = self.correct = self.tones_correct = self.wrong = self.missed = 0
        self.photos = self.wrong_photos = self.wrong_ok = 0
        self.statuses, self.failures = {}, set()
        self.errors, self.sigmas, self.axis_sigmas, self.times, self.render_times = [], [], [], [], []
        # Per "ok" photo: the position error (3,), the reported covariance's position block,
        # the true pose's index and the beacons used (for the bound).
        self.ok = []

    def add(self, seed, k, photo, located):
        truth = photo.truth
        self.photos += 1
        self.statuses[located.status] = self.statuses.get(located.status, 0) + 1
        seen = set(np.flatnonzero(truth.in_view).tolist())
        self.beacons += len(seen)
        matched, wrong_here = set(), False
        for i, blob in enumerate(located.blobs.blobs):
            distance = np.linalg.norm(truth.pixels - blob.centre, axis=1)
            true = int(np.argmin(distance))
            beacon, tone_beacon = located.beacon[i], located.assignment.beacon[i]
            if distance[true] > truth.radius_px[true]:
                wrong_here |= beacon >= 0
                continue
            matched.add(true)
            self.errors.append(blob.centre - truth.pixels[true])
            self.sigmas.append(blob.sigma_px)
            self.axis_sigmas.append(np.sqrt(np.diag(blob.covariance)))
            self.tones_correct += tone_beacon == true
            if beacon == true:
                self.correct += 1
            elif beacon >= 0:
                wrong_here = True
            else:
                self.failures.add(seed)
        missed = seen - matched
        self.missed += len(missed)
        if missed:
            self.failures.add(seed)
        if wrong_here:
            self.wrong += 1
            self.wrong_photos += 1
            self.failures.add(seed)
            self.wrong_ok += located.ok
        if located.ok:
            self.ok.append((k, located.result.pose.position, located.result.covariance[3:, 3:], site_indices(located)))

    def report(self, site, camera, scenes):
        errors, sigmas = np.array(self.errors), np.array(self.sigmas)
        print(f"{self.photos} photos: statuses {dict(sorted(self.statuses.items()))}")
        print(
            f"beacons in view {self.beacons}: assigned to their beacon {self.correct}"
            f" ({self.correct / self.beacons:.2%}),"
            f" by the tones alone {self.tones_correct} ({self.tones_correct / self.beacons:.2%}); photos with a wrong"
            f" assignment {self.wrong_photos}, of them ok {self.wrong_ok}; blobs not found {self.missed}"
        )
        if not self.errors:
            print("no blob of a beacon was centred: nothing more to report")
            sys.stdout.flush()
            return
        rms = np.sqrt(np.mean(errors**2, axis=0))
        measured = float(np.sqrt(np.mean(errors**2)))
        print(
            f"centroid error RMS (u, v): {rms[0]:.3f}, {rms[1]:.3f} px (both {measured:.3f}); per-blob sigma RMS"
            f" {np.sqrt(np.mean(sigmas**2)):.3f} px (median {np.median(sigmas):.3f})"
        )
        normalised = errors / sigmas[:, None]
        by_axis = errors / np.array(self.axis_sigmas)
        print(
            f"centroid error / sigma: RMS (u, v) {np.sqrt(np.mean(normalised**2, axis=0)).round(2).tolist()},"
            f" within 3 sigma {np.mean(np.abs(normalised) <= 3):.1%}; over each axis's own sd (the blob's"
            f" covariance) {np.sqrt(np.mean(by_axis**2, axis=0)).round(2).tolist()}"
        )
        if self.ok:
            position_errors, bounds, reported, axes = [], [], [], []
            for k, position, covariance, used in self.ok:
                error = position - scenes.poses.position[k]
                position_errors.append(error @ error)
                bound = point_crlb(camera, site.beacon_positions[used], scenes.poses[k], measured)
                bounds.append(np.trace(bound[3:, 3:]))
                reported.append(np.trace(covariance))
                axes.append(error / np.sqrt(np.diag(covariance)))
            actual, bound, spread = (float(np.sqrt(np.mean(v))) for v in (position_errors, bounds, reported))
            axes = np.array(axes)
            print(
                f"ok photos {len(self.ok)}: position error RMS {1000 * actual:.3f} mm; the bound at the measured"
                f" centroid noise {1000 * bound:.3f} mm (ratio {actual / bound:.2f}); reported sd RMS"
                f" {1000 * spread:.3f} mm; error / reported sd, RMS per axis"
                f" {np.sqrt(np.mean(axes**2, axis=0)).round(2).tolist()},"
                f" within 3 sd {np.mean(np.abs(axes) <= 3):.1%}"
            )
        times = np.array(self.times)
        print(f"render_photo per 32-megapixel photo: median {1000 * np.median(self.render_times):.0f} ms")
        print(
            f"locate_image per 32-megapixel photo, one core: median {1000 * np.median(times):.0f} ms, 90th percentile"
            f" {1000 * np.percentile(times, 90):.0f} ms, max {1000 * np.max(times):.0f} ms;"
            f" over 1 s: {int(np.sum(times > 1.0))}"
        )
        if self.failures:
            print("seeds of photos with a wrong, missing or unused blob:", sorted(self.failures))
        sys.stdout.flush()


def site_indices(located):
    """The site's beacons the pose used, in blob order."""
    return located.beacon[located.beacon >= 0]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--photos", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--every", type=int, default=100, help="print the figures so far every this many photos")
    parser.add_argument("--centre", default="auto", choices=CENTRES, help="the blobs' centre estimator (default auto)")
    args = parser.parse_args(argv)
    # The time per photo is one core's: OpenCV would otherwise spread its filters over all.
    cv2.setNumThreads(1)
    site, camera = luxapose_rig()
    scenes = rig_scenes(args.photos, camera, seed=args.seed)
    print(
        f"{args.photos} photos of the Luxapose rig (7712 x 4352, JPEG 70-95), centres {args.centre},"
        f" seeds {args.seed}.."
        f"{args.seed + args.photos - 1}, camera {2.46 - scenes.poses.position[:, 2].max():.2f}-"
        f"{2.46 - scenes.poses.position[:, 2].min():.2f} m below the rig"
    )
    tally = Tally()
    for k in range(args.photos):
        seed = args.seed + k
        options = photo_options(np.random.default_rng(seed), site.beacon_positions)
        start = time.perf_counter()
        photo = render_photo(camera, site, scenes.poses[k], seed=seed, **options)
        tally.render_times.append(time.perf_counter() - start)
        start = time.perf_counter()
        located = locate_image(photo.image, photo.camera, site, centre=args.centre).photo
        tally.times.append(time.perf_counter() - start)
        tally.add(seed, k, photo, located)
        if (k + 1) % args.every == 0 and k + 1 < args.photos:
            print(f"--- after {k + 1} photos")
            tally.report(site, camera, scenes)
    print("--- all")
    tally.report(site, camera, scenes)


if __name__ == "__main__":
    main()
