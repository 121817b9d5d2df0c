"""The command line's photo side: `vlcpose locate PHOTO|FOLDER|VIDEO --site SITE` (poses from
rolling-shutter photos of tone beacons, `vlcpose.locate_image`) and `vlcpose render --beacons
SITE` (such photos rendered, `vlcpose.sim.photo.render_photo`, with their camera file and truth).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..errors import ArgumentError
from ..io.poses import photo_row, write_photo_poses
from .format import format_pose


def locate_photos(args) -> int:
    """One photo: its blobs, tones, beacons and pose in words, `--out pose.json`, `--plot FILE`.
    A folder of photos or a video: one pose per photo or frame, `--out poses.csv|poses.json`."""
    from ..io import IMAGE_SUFFIXES, VIDEO_SUFFIXES, load_camera, read_photo
    from ..model.site import Site

    if not args.camera:
        raise ArgumentError("a photo needs its camera, with its row_time: give {camera}")
    if args.track:
        raise ArgumentError(
            "{track} filters a capture's poses; photos located with --site are not tracked"
            " (vlcpose.track takes their PoseResults in Python)"
        )
    source = Path(args.input)
    many = source.is_dir() or source.suffix.lower() in VIDEO_SUFFIXES
    out = Path(args.out) if args.out else None
    if many:
        if args.plot:
            raise ArgumentError("{plot} draws one photo; {input!r} is a folder or a video", input=args.input)
        if out and out.suffix.lower() not in (".csv", ".json"):
            raise ArgumentError(
                "the poses of a folder or a video are written as CSV or JSON: {out} must end in"
                " .csv or .json, got {given!r}",
                given=args.out,
            )
    elif out and out.suffix.lower() != ".json":
        raise ArgumentError("a photo's pose is written as JSON: {out} must end in .json, got {given!r}", given=args.out)
    elif source.suffix.lower() not in IMAGE_SUFFIXES and source.exists():
        raise ArgumentError(
            "{input!r} is not a photo ({suffixes}), a folder of photos or a video ({videos})",
            input=args.input,
            suffixes=", ".join(IMAGE_SUFFIXES),
            videos=", ".join(VIDEO_SUFFIXES),
        )
    site = Site.load(args.site)
    if args.position_sigma is not None:
        site = site.with_position_sigma(args.position_sigma)
    camera = load_camera(args.camera)
    if many:
        return _locate_frames(source, camera, site, args, out)
    image, turns = read_photo(source)
    located = _locate(image, photo_camera(camera, image.shape, turns), site, args.calibration_px)
    # The printout and the plot read the photo's evidence: its single pose and its status.
    _print_photo(located.photo, site, camera)
    if out:
        out.write_text(json.dumps(located.as_dict(site), indent=1))
        print(f"wrote {out}")
    if args.plot:
        from .photo_plot import plot_photo

        plot_photo(args.plot, image, located.camera, site, located.photo)
        print(f"wrote {args.plot}")
    return 0


def photo_camera(camera, shape, turns: int):
    """The camera of a photo shown `turns` quarter turns clockwise from its stored pixels (its
    EXIF orientation): the camera file's, fitted to the stored pixels' size (`Camera.for_image`:
    a portrait photo from a landscape sensor's file is turned a quarter clockwise), then turned
    as the pixels were."""
    stored = tuple(shape[:2]) if turns % 2 == 0 else (shape[1], shape[0])
    return camera.for_image(stored).turned(turns)


def _locate(image, camera, site, calibration_px):
    from ..locating.photos import locate_image

    return locate_image(image, camera, site, calibration_px=calibration_px)


def _print_photo(located, site, camera_file) -> None:
    camera = located.camera
    if (camera.width, camera.height) != (camera_file.width, camera_file.height):
        print(
            f"photo {camera.width} x {camera.height} px, camera file {camera_file.width} x {camera_file.height}:"
            ' the camera turned a quarter clockwise to match (docs/conventions.md, "Photos")'
        )
    for k, blob in enumerate(located.blobs.blobs):
        beacon = located.beacon[k]
        assigned = f"beacon {beacon} ({site.beacon_frequencies[beacon]:g} Hz)" if beacon >= 0 else "not used"
        print(
            f"blob at ({blob.centre[0]:.1f}, {blob.centre[1]:.1f}) px ({blob.estimator}), sigma"
            f" {blob.sigma_px:.2f} px: {located.tones[k].frequency:.0f} Hz measured,"
            f" {located.assignment.status[k]}, {assigned}"
        )
    if located.result is None:
        print(f"no pose: status {located.status}")
    else:
        sigma = 100 * np.sqrt(np.diag(located.result.covariance)[3:])
        used = located.sigma_px[located.beacon >= 0]
        print(
            f"pose: {format_pose(located.result.pose)} status {located.status}; standard deviations"
            f" ({sigma[0]:.2f}, {sigma[1]:.2f}, {sigma[2]:.2f}) cm at {used.min():.2f}-{used.max():.2f} px"
            f" (calibration {located.calibration_px:g} px)"
        )
    if located.alternative is not None:
        print(f"alternative: {format_pose(located.alternative)}")
    print(f"why: {located.reason}")


def _frames(source: Path):
    """(index, file name or None, time in s or NaN, image) for each photo of a folder (sorted by
    name) or each frame of a video (its time as OpenCV reports it), one at a time: a video of
    32-megapixel frames does not fit in memory whole."""
    from ..errors import CaptureError
    from ..io import IMAGE_SUFFIXES, read_photo

    if source.is_dir():
        files = sorted(p for p in source.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise CaptureError(f"folder {str(source)!r} holds no images ({', '.join(IMAGE_SUFFIXES)})")
        for index, file in enumerate(files):
            image, turns = read_photo(file)
            yield index, file.name, math.nan, image, turns
        return
    import cv2

    video = cv2.VideoCapture(str(source))
    if not video.isOpened():
        raise CaptureError(f"video {str(source)!r} cannot be opened (unsupported codec or not a video)")
    try:
        index = 0
        while True:
            ok, image = video.read()
            if not ok:
                break
            yield index, None, video.get(cv2.CAP_PROP_POS_MSEC) / 1000.0, image, 0
            index += 1
    finally:
        video.release()
    if index == 0:
        raise CaptureError(f"video {str(source)!r} holds no readable frames")


def _locate_frames(source, camera, site, args, out) -> int:
    rows = []
    for index, name, time, image, turns in _frames(source):
        located = _locate(image, photo_camera(camera, np.shape(image), turns), site, args.calibration_px)
        row = photo_row(index, name, time, located, site)
        rows.append(row)
        where = name if name is not None else f"{time:.3f} s"
        photo = located.photo
        pose = "no pose" if photo.result is None else format_pose(photo.result.pose)
        print(f"frame {index} ({where}): {pose} status {photo.status}, {row['beacons_used']} beacons")
    statuses = [row["status"] for row in rows]
    kinds = sorted(set(statuses))
    print(f"{len(rows)} frames: {', '.join(f'{statuses.count(kind)} {kind}' for kind in kinds)}")
    if out:
        write_photo_poses(rows, out)
        print(f"wrote {out}")
    return 0


def render_beacons(args) -> int:
    """`vlcpose render --beacons SITE --out OUT`: rendered photos of a site's tone beacons, with
    the camera file of the photos (OUT.camera.json, what `locate --camera` reads) and their truth
    (OUT.truth.json: each photo's pose and each beacon's true pixel). OUT is a photo (.jpg, .png)
    for one, a folder of NNNN.jpg (NNNN.png with --jpeg-quality 0) for --photos N."""
    import cv2

    from ..io import load_camera
    from ..model.capture import camera_to_dict
    from ..model.site import Site
    from ..sim.photo import beacon_scenes, luxapose_rig, render_photo

    out = Path(args.out)
    single = out.suffix.lower() in (".jpg", ".jpeg", ".png")
    if single and (out.suffix.lower() == ".png") != (args.jpeg_quality == 0):
        raise ArgumentError(
            "{out} {given!r}: a .png photo is written with {jpeg_quality} 0 (no JPEG), a .jpg one"
            " with a quality of 1-100",
            given=args.out,
        )
    if args.photos > 1 and single:
        raise ArgumentError(
            "{photos} above 1 writes a folder: {out} must be a folder name (no suffix), got {given!r}", given=args.out
        )
    if not single and out.suffix:
        raise ArgumentError(
            "{out} must be a photo (.jpg, .jpeg, .png) or a folder name (no suffix), got {given!r}", given=args.out
        )
    low, high = args.distance
    if low > high:
        raise ArgumentError("{distance}: the lower distance comes first, got {low:g} {high:g}", low=low, high=high)
    if args.tilt >= 90:
        raise ArgumentError(
            "{tilt} must be below 90 degrees (the beacons seen from below), got {given:g}", given=args.tilt
        )
    site = Site.load(args.beacons)
    camera = load_camera(args.camera) if args.camera else luxapose_rig()[1]
    if not camera.row_time > 0:
        raise ArgumentError(
            "{camera} must give row_time > 0 (seconds between sensor rows) for a rolling-shutter photo, got {row_time}",
            row_time=camera.row_time,
        )
    poses = beacon_scenes(
        args.photos,
        camera,
        site,
        distance=tuple(args.distance),
        max_tilt_deg=args.tilt,
        seed=args.seed,
        margin_px=args.margin,
    )
    # JPEG's coding is the photo's last step (render_photo's model): done here, by the file's own
    # writer, once; 0 writes PNG, without it.
    quality = None if args.jpeg_quality == 0 else args.jpeg_quality
    if not single:
        out.mkdir(parents=True, exist_ok=True)
    truths, written_camera = [], camera
    for k in range(args.photos):
        photo = render_photo(
            camera,
            site,
            poses[k],
            exposure=args.exposure,
            portrait=args.portrait,
            colour=args.colour,
            hot_pixels=args.hot_pixels,
            other_lamps=_lamps(site, args.lamps, args.seed + k),
            seed=args.seed + k,
        )
        written_camera = photo.camera
        name = out if single else out / f"{k:04d}{'.png' if quality is None else '.jpg'}"
        if not cv2.imwrite(str(name), photo.image, [] if quality is None else [cv2.IMWRITE_JPEG_QUALITY, quality]):
            raise ArgumentError("{out}: cannot write {given!r}", given=str(name))
        truths.append(
            {
                "file": name.name,
                "position": poses[k].position.tolist(),
                "rotation": poses[k].rotation.tolist(),
                "beacons": [
                    {"frequency": float(f), "pixel": pixel.tolist(), "in_view": bool(seen)}
                    for f, pixel, seen in zip(site.beacon_frequencies, photo.truth.pixels, photo.truth.in_view)
                ],
                "lamps": [
                    {"pixel": pixel.tolist(), "in_view": bool(_inside(pixel, written_camera))}
                    for pixel in photo.truth.lamp_pixels
                ],
            }
        )
    camera_file, truth_file = (out.with_name(out.name + suffix) for suffix in (".camera.json", ".truth.json"))
    camera_file.write_text(json.dumps(camera_to_dict(written_camera), indent=1))
    truth_file.write_text(json.dumps({"site": str(args.beacons), "seed": args.seed, "photos": truths}, indent=1))
    print(
        f"wrote {args.photos} photo(s) of {site.beacon_frequencies.size} beacons, {written_camera.width} x"
        f" {written_camera.height} px, to {out}; their camera {camera_file}, their truth {truth_file}"
    )
    return 0


def _inside(pixel, camera) -> bool:
    return bool(
        np.isfinite(pixel).all() and -0.5 <= pixel[0] <= camera.width - 0.5 and -0.5 <= pixel[1] <= camera.height - 0.5
    )


def _lamps(site, count: int, seed: int) -> np.ndarray:
    """`count` steady lamps on the beacons' ceiling, within 1.2 m of their centre and at least
    0.2 m from each (nearer, a lamp's blob would merge with a beacon's)."""
    rng = np.random.default_rng([seed, 1])
    lamps = np.empty((0, 3))
    centre = site.beacon_positions.mean(axis=0)
    for _ in range(1000 * max(count, 1)):
        if lamps.shape[0] >= count:
            break
        lamp = centre + np.append(rng.uniform(-1.2, 1.2, 2), 0.0)
        if np.linalg.norm(site.beacon_positions - lamp, axis=1).min() >= 0.2:
            lamps = np.vstack((lamps, lamp))
    return lamps
