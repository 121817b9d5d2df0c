"""How fast a real photo is located: `locate_image` on one core, and the whole command line.

    python benchmarks/photo_speed.py [--real ../shared/real] [--runs 5]

For each development photo (../shared/real): the time to read it (`io.read_photo`) and the
median over --runs of `locate_image` with OpenCV held to one thread; then the whole process of
`vlcpose locate PHOTO --camera ... --site ...` (import, reading, locating, printing), median
over --runs, for the rig's four-beacon photo. The load average is printed with the figures:
on two cores, other work moves them by tens of percent.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import cv2

import vlcpose
from vlcpose.cli.photos import photo_camera
from vlcpose.io import load_camera, read_photo
from vlcpose.locating.photos import locate_image

PHOTOS = (
    ("luxapose/small_blob.jpg", "rig"),
    ("luxapose/2014-02-27--18-16-34-97.jpg", "rig"),
    ("luxapose/2014-02-27--18-15-03-62.jpg", "rig"),
    ("luxapose/chandelier0/2013-05-11--02-08-21-25.jpg", "chandelier0"),
    ("luxapose/chandelier0/2013-05-11--01-25-07-75.jpg", "chandelier0"),
)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    here = Path(__file__).resolve().parent
    parser.add_argument("--real", type=Path, default=here.parent.parent / "shared" / "real")
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args(argv)
    if not args.real.is_dir():
        print(f"no real photos at {args.real}: nothing to time")
        return 1
    cv2.setNumThreads(1)
    print(f"load average {os.getloadavg()[0]:.2f}; medians of {args.runs} runs\n")
    print("| photo | read, s | locate_image, one core, s |")
    print("|---|---|---|")
    located = []
    for name, site_name in PHOTOS:
        start = time.perf_counter()
        image, turns = read_photo(args.real / name)
        read = time.perf_counter() - start
        camera = photo_camera(load_camera(args.real / "lumia1020.json"), image.shape, turns)
        site = vlcpose.Site.load(args.real / f"{site_name}.json")
        times = []
        for _ in range(args.runs):
            start = time.perf_counter()
            locate_image(image, camera, site)
            times.append(time.perf_counter() - start)
        located.append(statistics.median(times))
        print(f"| {Path(name).name} | {read:.2f} | {statistics.median(times):.2f} |")
    print(f"\nlocate_image, median over the photos: {statistics.median(located):.2f} s")
    command = [
        sys.executable,
        "-m",
        "vlcpose.cli",
        "locate",
        str(args.real / PHOTOS[1][0]),
        "--camera",
        str(args.real / "lumia1020.json"),
        "--site",
        str(args.real / "rig.json"),
    ]
    processes = []
    for _ in range(args.runs):
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        processes.append(time.perf_counter() - start)
    print(
        f"the whole `vlcpose locate {Path(PHOTOS[1][0]).name} ...` process: median"
        f" {statistics.median(processes):.2f} s (min {min(processes):.2f}); load average {os.getloadavg()[0]:.2f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
