"""Photos of the Luxapose rig by a camera whose principal point is 30 px right of and 20 px above
the image centre, located with the centre for it, at calibration_px 0 and 2: each photo's
status and its largest normalised error in position and rotation (docs/photos.md, "Taking a
usable photo"). The whole sensor (7712 x 4352, the rig seen within 30 degrees) and a 1600 x 1600
crop (within 8 degrees); grey photos without JPEG, seeded.

    python benchmarks/photo_principal_point.py --photos 4
"""

from __future__ import annotations

import argparse

import numpy as np

import vlcpose
from vlcpose.locating.photos import locate_image
from vlcpose.model import rotation as rot
from vlcpose.sim.photo import luxapose_rig, render_photo, rig_scenes


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--photos", type=int, default=4)
    parser.add_argument("--seed", type=int, default=4)
    args = parser.parse_args(argv)
    site, phone = luxapose_rig()
    for name, width, height, distance, tilt, margin in (
        ("whole sensor", 7712, 4352, (1.5, 3.5), 30, 80),
        ("1600 x 1600 crop", 1600, 1600, (2.5, 3.5), 8, 40),
    ):
        true = vlcpose.Camera(
            phone.fx, phone.fy, (width - 1) / 2 + 30, (height - 1) / 2 - 20, width, height, row_time=phone.row_time
        )
        assumed = vlcpose.Camera(
            phone.fx, phone.fy, (width - 1) / 2, (height - 1) / 2, width, height, row_time=phone.row_time
        )
        scenes = rig_scenes(args.photos, true, distance=distance, max_tilt_deg=tilt, margin_px=margin, seed=args.seed)
        photos = [render_photo(true, site, scenes.poses[k], seed=k).image for k in range(args.photos)]
        for calibration in (0.0, 2.0):
            cells = []
            for k, image in enumerate(photos):
                located = locate_image(image, assumed, site, calibration_px=calibration).photo
                if located.result is None:
                    cells.append(located.status)
                    continue
                sd = np.sqrt(np.diag(located.result.covariance))
                position = located.result.pose.position - scenes.poses[k].position
                omega = rot.to_rotvec(located.result.pose.rotation @ scenes.poses[k].rotation.T)
                cells.append(
                    f"{located.status} (position {np.abs(position / sd[3:]).max():.1f} sd,"
                    f" rotation {np.abs(omega / sd[:3]).max():.1f} sd)"
                )
            print(f"{name}, calibration_px {calibration:g}: " + "; ".join(cells))


if __name__ == "__main__":
    main()
