"""Real LEDs against rendered ones: the profiles the renderer's LED model was taken from.

    python benchmarks/photo_profiles.py [--real ../shared/real] [--out results/led_profiles.png]

The rig photo 2014-02-27--18-16-34-97 (../shared/real) is located (`locate_image`), and the same
camera at the same pose renders the rig (`sim.photo.render_photo`, its defaults: the model of
the rig's LEDs). For each of its four LEDs, real and rendered: the width of the saturated core
in the brightest band's sensor row, the glow's fall (the e-folding length of that row's light
between 10 and 150 DN), its reach above 4 DN, the dark bands' level through the core, the
bands' contrast (`fit_bands`) and the share of saturated pixels in the blob, printed side by
side; and a figure: each LED's crop, real beside rendered, with the row through its centre and
the light per sensor row. The figure holds crops of the real photo (whose licence is unknown):
it is written under results/, never into the repository.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import vlcpose
from vlcpose.cli.photos import photo_camera
from vlcpose.io import load_camera, read_photo
from vlcpose.locating.photos import locate_image
from vlcpose.sim.photo import render_photo

PHOTO = "luxapose/2014-02-27--18-16-34-97.jpg"
_HALF = 90


def sensor_window(image, centre, readout_axis):
    """The (2 * _HALF + 1)^2 window about `centre`, sensor rows as rows, as float."""
    u, v = np.rint(centre).astype(int)
    window = image[v - _HALF : v + _HALF + 1, u - _HALF : u + _HALF + 1].astype(float)
    return window if readout_axis == 0 else window.T


def measures(window, blob):
    """The figures of one LED's window (sensor rows as rows; background about 1-2 DN)."""
    rows = window.sum(axis=1)
    bright = int(np.argmax(rows))
    row = window[bright]
    saturated = np.flatnonzero(row >= 0.97 * row.max())
    core = float(saturated[-1] - saturated[0] + 1) if row.max() >= 240 else 0.0
    centre = float(saturated.mean())
    distance = np.abs(np.arange(row.size) - centre)
    fall = (row > 10) & (row < 150)
    slope = np.polyfit(distance[fall], np.log(row[fall]), 1)[0] if fall.sum() > 4 else np.nan
    reach = float(distance[row > 4].max()) if (row > 4).any() else 0.0
    middle = window[_HALF - 15 : _HALF + 16, _HALF - 5 : _HALF + 6].max(axis=1)
    dark = float(np.min(middle))
    return {
        "core px": core,
        "glow e-fold px": -1.0 / slope if slope < 0 else np.nan,
        "glow reach px": reach,
        "dark band DN": dark,
        "band contrast": blob.band_contrast,
        "saturated share": blob.saturated_fraction,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    here = Path(__file__).resolve().parent
    parser.add_argument("--real", type=Path, default=here.parent.parent / "shared" / "real")
    parser.add_argument("--out", type=Path, default=Path("results/led_profiles.png"))
    args = parser.parse_args(argv)
    path = args.real / PHOTO
    if not path.exists():
        print(f"no real photo at {path}: nothing to compare")
        return 1
    image, turns = read_photo(path)
    camera = photo_camera(load_camera(args.real / "lumia1020.json"), image.shape, turns)
    site = vlcpose.Site.load(args.real / "rig.json").with_position_sigma(0.003)
    real = locate_image(image, camera, site).photo
    sensor = load_camera(args.real / "lumia1020.json")
    # The photo's camera is the sensor's turned a quarter clockwise: the sensor's pose is the
    # same camera centre with its axes turned back.
    turn = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    pose = vlcpose.Pose(real.result.pose.rotation @ turn, real.result.pose.position)
    rendered_photo = render_photo(sensor, site, pose, colour=True, jpeg_quality=95, portrait=True, seed=1)
    rendered = locate_image(rendered_photo.image, rendered_photo.camera, site).photo
    grey = rendered_photo.image.mean(axis=2) if rendered_photo.image.ndim == 3 else rendered_photo.image
    pairs = []
    for k, beacon in enumerate(real.beacon):
        if beacon < 0:
            continue
        other = [j for j, b in enumerate(rendered.beacon) if b == beacon]
        if not other:
            continue
        j = other[0]
        pairs.append(
            (
                site.beacon_frequencies[beacon],
                sensor_window(image, real.blobs.blobs[k].centre, real.blobs.readout_axis),
                real.blobs.blobs[k],
                sensor_window(grey, rendered.blobs.blobs[j].centre, rendered.blobs.readout_axis),
                rendered.blobs.blobs[j],
            )
        )
    names = list(measures(pairs[0][1], pairs[0][2]))
    print(f"{PHOTO}: real against rendered (the same camera and pose; render_photo's defaults)\n")
    print("| LED | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for frequency, real_window, real_blob, rendered_window, rendered_blob in pairs:
        a, b = measures(real_window, real_blob), measures(rendered_window, rendered_blob)
        print(f"| {frequency:g} Hz real / rendered | " + " | ".join(f"{a[n]:.2f} / {b[n]:.2f}" for n in names) + " |")
    _figure(pairs, args.out)
    print(f"\nwrote {args.out}")
    return 0


def _figure(pairs, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(len(pairs), 4, figsize=(14, 3.2 * len(pairs)))
    for row, (frequency, real_window, _, rendered_window, _) in zip(np.atleast_2d(axes), pairs):
        for axis, window, label in ((row[0], real_window, "real"), (row[1], rendered_window, "rendered")):
            axis.imshow(np.sqrt(np.clip(window, 0, 255)), cmap="gray", interpolation="nearest")
            axis.set_title(f"{frequency:g} Hz {label} (sqrt scale; sensor rows across)", fontsize=8)
            axis.axis("off")
        for window, label in ((real_window, "real"), (rendered_window, "rendered")):
            bright = int(np.argmax(window.sum(axis=1)))
            row[2].semilogy(np.arange(window.shape[1]) - _HALF, np.maximum(window[bright], 0.5), label=label)
            row[3].plot(np.arange(window.shape[0]) - _HALF, window.sum(axis=1), label=label)
        row[2].set_title("the brightest band's row (DN, log)", fontsize=8)
        row[3].set_title("light per sensor row (DN)", fontsize=8)
        for axis in row[2:]:
            axis.legend(fontsize=7)
            axis.tick_params(labelsize=7)
    figure.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=90)
    plt.close(figure)


if __name__ == "__main__":
    raise SystemExit(main())
