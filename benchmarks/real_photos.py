"""The development set of real photos (../shared/real, issue 35) through the photo path, and the
centre estimators compared on them.

    python benchmarks/real_photos.py [--real ../shared/real] [--rig-sigma 0.003]
        [--chandelier-sigma 0.03] [--calibration-px 0]

For each photo: the blobs found (and rejected), each tone against its beacon's nominal one, the
status, the position with its standard deviations and each beacon's reprojection residual, and
the time `locate_image` took. The site files' map errors are the README's: the rig "good to a
few millimetres" (--rig-sigma, m), the chandelier's coordinates "a few centimetres"
(--chandelier-sigma); the camera file's principal point is not calibrated (--calibration-px).

Then, for each centre estimator of `find_blobs(centre=...)`, the leave-one-beacon-out test of
the photos with four beacons or more: the pose fitted to the others (each point at its own sigma:
the blob's, the calibration's and its map error projected, in quadrature), the left-out beacon
projected through it, and its error over the standard deviation the fit predicts (the point's
own sigma and the pose's covariance projected): an honest sigma gives an RMS of 1. With four
beacons the other three fit several poses: the one nearest the pose of all four is taken.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import vlcpose
from vlcpose.cli.photos import photo_camera
from vlcpose.estimation.weighted import combined_sigmas
from vlcpose.io import load_camera, read_photo
from vlcpose.locating.photos import locate_image
from vlcpose.vision.beacons import CENTRES, find_blobs

PHOTOS = (
    ("luxapose/small_blob.jpg", "rig"),
    ("luxapose/2014-02-27--18-16-34-97.jpg", "rig"),
    ("luxapose/2014-02-27--18-15-03-62.jpg", "rig"),
    ("luxapose/chandelier0/2013-05-11--02-08-21-25.jpg", "chandelier0"),
    ("luxapose/chandelier0/2013-05-11--01-25-07-75.jpg", "chandelier0"),
)


def site_with_sigma(path: Path, sigma: float) -> vlcpose.Site:
    site = vlcpose.Site.load(path)
    values = site.to_dict()
    values["position_sigma"] = sigma
    return vlcpose.Site.from_dict(values, str(path))


def photo_table(real: Path, sites: dict, camera_file: Path, calibration_px: float):
    """Prints each photo's row; returns {photo: (image, camera, site, located)}."""
    located_photos = {}
    print(
        "| photo | blobs (rejected) | tones measured / nominal, Hz | status | position, m | sd, cm |"
        " residuals, px | time, s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, site_name in PHOTOS:
        path = real / name
        if not path.exists():
            print(f"| {name} | missing | | | | | | |")
            continue
        image, turns = read_photo(path)
        camera = photo_camera(load_camera(camera_file), image.shape, turns)
        site = sites[site_name]
        start = time.perf_counter()
        located = locate_image(image, camera, site, calibration_px=calibration_px).photo
        seconds = time.perf_counter() - start
        used = np.flatnonzero(located.beacon >= 0)
        tones = ", ".join(
            f"{located.tones[k].frequency:.0f}/{site.beacon_frequencies[located.beacon[k]]:.0f}" for k in used
        )
        if located.result is None:
            position = sd = residuals = "-"
        else:
            pose = located.result.pose
            position = ", ".join(f"{v:.3f}" for v in pose.position)
            sd = ", ".join(f"{100 * v:.1f}" for v in np.sqrt(np.diag(located.result.covariance)[3:]))
            projected = camera.project(pose.world_to_camera(site.beacon_positions[located.beacon[used]]))
            residuals = ", ".join(f"{v:.1f}" for v in np.hypot(*(projected - located.blobs.centres[used]).T))
        print(
            f"| {Path(name).name} | {len(located.blobs.blobs)} ({len(located.blobs.rejected)}) | {tones} |"
            f" {located.status} | {position} | {sd} | {residuals} | {seconds:.2f} |"
        )
        located_photos[name] = (image, camera, site, located)
    return located_photos


def tone_scatter(located: dict) -> None:
    """Each beacon seen on two photos or more: its tones measured, their standard errors, and
    their scatter about their weighted mean in units of those (chi-square over its degrees of
    freedom, 1 for an honest sigma)."""
    tones = {}
    for name, (_, _, site, result) in located.items():
        site_name = "chandelier0" if "chandelier" in name else "rig"
        for k, beacon in enumerate(result.beacon):
            if beacon >= 0:
                tone = result.tones[k]
                tones.setdefault((site_name, float(site.beacon_frequencies[beacon])), []).append(
                    (tone.frequency, tone.sigma)
                )
    print("\n| beacon | tones measured (sd), Hz | chi-square / dof |")
    print("|---|---|---|")
    for (site_name, nominal), values in sorted(tones.items()):
        if len(values) < 2:
            continue
        frequency, sigma = np.array(values).T
        mean = np.sum(frequency / sigma**2) / np.sum(1 / sigma**2)
        chi2 = float(np.sum(((frequency - mean) / sigma) ** 2)) / (len(values) - 1)
        listed = ", ".join(f"{f:.0f} ({s:.0f})" for f, s in values)
        print(f"| {site_name} {nominal:g} Hz | {listed} | {chi2:.1f} |")


def leave_one_out(image, camera, site, located, centre: str, calibration_px: float):
    """(per-beacon error over its predicted sd, (L, 2)), (equal-weight fit RMS, px) for one
    estimator, on the blobs `located` assigned."""
    found = find_blobs(image, camera, centre=centre)
    used = np.flatnonzero(located.beacon >= 0)
    points, sigmas, beacons = [], [], []
    for k in used:
        reference = located.blobs.blobs[k].centre
        distances = [np.linalg.norm(b.centre - reference) for b in found.blobs]
        if not distances or min(distances) > 10:
            continue
        blob = found.blobs[int(np.argmin(distances))]
        points.append(blob.centre)
        sigmas.append(np.hypot(np.maximum(np.sqrt(np.diag(blob.covariance)), 0.01), calibration_px))
        beacons.append(located.beacon[k])
    if len(points) < 4:
        return None, None
    points, sigmas = np.array(points), np.array(sigmas)
    world, world_sigma = site.beacon_positions[beacons], site.beacon_position_sigmas[beacons]
    whole = vlcpose.solve_points(points, camera, world, sigma_px=sigmas, world_sigma_m=world_sigma)
    equal = vlcpose.solve_points(points, camera, world, sigma_px=1.0)
    normalised = []
    for k in range(len(points)):
        keep = np.arange(len(points)) != k
        try:
            fit = vlcpose.solve_points(
                points[keep], camera, world[keep], sigma_px=sigmas[keep], world_sigma_m=world_sigma[keep]
            )
        except vlcpose.DegenerateGeometryError:
            continue
        poses = [fit.pose] + ([fit.alternative] if fit.status == "ambiguous" else [])
        pose = min(poses, key=lambda p: np.linalg.norm(p.position - whole.pose.position))
        predicted, jacobian = _projection(camera, pose, world[k])
        own = combined_sigmas(
            pose.rotation, pose.position, world[k : k + 1], camera, sigmas[k : k + 1], world_sigma[k : k + 1]
        )[0]
        spread = jacobian @ fit.covariance @ jacobian.T + np.diag(own**2)
        normalised.append((predicted - points[k]) / np.sqrt(np.diag(spread)))
    return np.array(normalised), equal.reprojection_rms


def _projection(camera, pose, point):
    """(pixel (2,), d pixel / d (rotation perturbation, position) (2, 6)) of a world point, by
    central differences on the pose's parametrisation (docs/conventions.md)."""

    def pixel(delta):
        angle = np.linalg.norm(delta[:3])
        axis = delta[:3] / angle if angle > 0 else np.zeros(3)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        turn = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
        moved = vlcpose.Pose(turn @ pose.rotation, pose.position + delta[3:])
        return camera.project(moved.world_to_camera(point[None]))[0]

    step = 1e-6
    columns = [(pixel(step * e) - pixel(-step * e)) / (2 * step) for e in np.eye(6)]
    return pixel(np.zeros(6)), np.array(columns).T


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    here = Path(__file__).resolve().parent
    parser.add_argument(
        "--real",
        type=Path,
        default=here.parent.parent / "shared" / "real",
        help="the folder of real photos (default ../shared/real beside the project)",
    )
    parser.add_argument("--rig-sigma", type=float, default=0.003, help="the rig's map error, m (default 0.003)")
    parser.add_argument(
        "--chandelier-sigma", type=float, default=0.03, help="the chandelier's map error, m (default 0.03)"
    )
    parser.add_argument("--calibration-px", type=float, default=0.0, help="the camera's own error, px (default 0)")
    args = parser.parse_args(argv)
    if not args.real.is_dir():
        print(f"no real photos at {args.real}: nothing to measure")
        return 1
    sites = {
        "rig": site_with_sigma(args.real / "rig.json", args.rig_sigma),
        "chandelier0": site_with_sigma(args.real / "chandelier0.json", args.chandelier_sigma),
    }
    print(
        f"map errors: rig {args.rig_sigma} m, chandelier {args.chandelier_sigma} m; calibration"
        f" {args.calibration_px} px\n"
    )
    located = photo_table(args.real, sites, args.real / "lumia1020.json", args.calibration_px)
    tone_scatter(located)
    print("\n| centre | photos | left-out beacons | RMS error / predicted sd (u, v) | equal-weight fit RMS, px |")
    print("|---|---|---|---|---|")
    for centre in CENTRES:
        errors, rms, photos = [], [], 0
        for image, camera, site, result in located.values():
            normalised, fit_rms = leave_one_out(image, camera, site, result, centre, args.calibration_px)
            if normalised is None:
                continue
            photos += 1
            errors.append(normalised)
            rms.append(f"{fit_rms:.2f}")
        if not errors:
            print(f"| {centre} | 0 | | | |")
            continue
        z = np.concatenate(errors)
        ratio = np.sqrt(np.mean(z**2, axis=0))
        print(f"| {centre} | {photos} | {len(z)} | {ratio[0]:.2f}, {ratio[1]:.2f} | {', '.join(rms)} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
