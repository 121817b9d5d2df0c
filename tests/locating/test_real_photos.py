"""Regression on the real photos of the development set (../shared/real, issue 35): every beacon
in view found with its tone, a status a person who knows the rig would give, a pose they would
believe. The photos' licence is unknown: they are read from ../shared/real, never copied here,
and the tests are skipped where that folder is absent.

What is known of each photo is the README's (../shared/real/README.md); the map errors are its
words, the rig "good to a few millimetres" (3 mm), the chandelier "a few centimetres" (3 cm).
"""

from pathlib import Path

import numpy as np
import pytest

import vlcpose
from vlcpose.cli.photos import photo_camera
from vlcpose.io import load_camera, read_photo
from vlcpose.locating.photos import locate_image

REAL = Path(__file__).resolve().parents[3] / "shared" / "real"
pytestmark = pytest.mark.skipif(
    not (REAL / "README.md").exists(), reason=f"the real photos are not here ({REAL}): they are not in the repository"
)

RIG_SIGMA, CHANDELIER_SIGMA = 0.003, 0.03


def located(name: str, site_name: str, position_sigma: float | None):
    image, turns = read_photo(REAL / "luxapose" / name)
    camera = photo_camera(load_camera(REAL / "lumia1020.json"), image.shape, turns)
    site = vlcpose.Site.load(REAL / f"{site_name}.json")
    if position_sigma is not None:
        site = site.with_position_sigma(position_sigma)
    return locate_image(image, camera, site), site


def used_tones(result, site):
    """{nominal Hz: measured Hz} of the blobs the pose used."""
    return {float(site.beacon_frequencies[b]): result.tones[k].frequency for k, b in enumerate(result.beacon) if b >= 0}


@pytest.mark.parametrize(
    "name, nominal",
    [
        ("small_blob.jpg", (2000, 2500, 3000, 3500, 4000)),
        ("2014-02-27--18-16-34-97.jpg", (2000, 3000, 3500, 4000)),
        ("2014-02-27--18-15-03-62.jpg", (3000, 3500, 4000)),
    ],
)
def test_every_rig_led_in_view_is_found_with_its_tone(name, nominal):
    result, site = located(name, "rig", RIG_SIGMA)
    tones = used_tones(result, site)
    assert sorted(tones) == list(nominal)
    # Within 2 % of nominal at the camera file's row_time (measured: 1.1 % at worst).
    for frequency, measured in tones.items():
        assert abs(measured / frequency - 1) < 0.02, (frequency, measured)
    # A steady light is no beacon, and no blob of the rig goes unused.
    assert len(result.blobs.blobs) == len(nominal)


@pytest.mark.parametrize(
    "name, nominal",
    [
        ("chandelier0/2013-05-11--02-08-21-25.jpg", (2000, 3000, 4000, 5000)),
        ("chandelier0/2013-05-11--01-25-07-75.jpg", (2000, 4000, 5000)),
    ],
)
def test_the_chandeliers_bulbs_are_found_and_its_window_and_fixtures_are_not(name, nominal):
    result, site = located(name, "chandelier0", CHANDELIER_SIGMA)
    tones = used_tones(result, site)
    assert sorted(tones) == list(nominal)
    # 5000 Hz too. The early shot's 2000 Hz bulb reads 2043-2049 Hz: its band edges counted by
    # hand are 23.2 rows apart (2050 Hz), and the same bulb reads 1985-1991 Hz in the later photo:
    # the bulb itself was 2.2 % off then. Within 2.5 % of nominal, then; the others within 1.5 %.
    for frequency, measured in tones.items():
        assert abs(measured / frequency - 1) < (0.025 if frequency == 2000 else 0.015), (frequency, measured)
    # Bulbs are even discs: their centres are their outlines'.
    assert all(result.blobs.blobs[k].estimator == "outline" for k in np.flatnonzero(result.beacon >= 0))
    # The window, the fixtures and the early shot's steady bulb are rejected, none assigned.
    assert (result.beacon >= 0).sum() == len(nominal) and result.blobs.rejected


def test_a_portrait_photo_is_located_with_the_landscape_camera_file():
    result, _ = located("chandelier0/2013-05-11--02-08-21-25.jpg", "chandelier0", CHANDELIER_SIGMA)
    assert (result.camera.width, result.camera.height) == (4352, 7712)
    # Where Luxapose's own pipeline and an independent fit put this photo (README): x 2.2-2.5,
    # y -0.3 to -0.5, z -10.8 to -10.9 m; within the pose's 3 standard deviations of that box.
    box_low, box_high = np.array([2.2, -0.5, -10.9]), np.array([2.5, -0.3, -10.8])
    position, sd = result.result.pose.position[0], np.sqrt(np.diag(result.result.covariance[0])[3:])
    assert np.all(position > box_low - 3 * sd) and np.all(position < box_high + 3 * sd), (position, sd)
    # Read to the centimetre, the position is within 10 cm of the box (measured: 5 cm in y).
    assert np.all(position > box_low - 0.1) and np.all(position < box_high + 0.1), position


def test_a_map_of_a_few_centimetres_is_uncertain_at_11_m_and_an_exact_one_inconsistent():
    """The issue's bug: 0.5 cm claimed at 11 m from a map good to centimetres. With the map's
    error the pose is honest (metres at 11 m from four bulbs 1.9 m apart); with the map taken as
    exact it is "inconsistent", never "ok"."""
    honest, _ = located("chandelier0/2013-05-11--02-08-21-25.jpg", "chandelier0", CHANDELIER_SIGMA)
    assert honest.status == "uncertain" and np.sqrt(np.trace(honest.result.covariance[0][3:, 3:])) > 1.0
    exact, _ = located("chandelier0/2013-05-11--02-08-21-25.jpg", "chandelier0", None)
    assert exact.status == "inconsistent" and "position_sigma" in exact.reason


def test_the_rig_photos_give_poses_below_the_rig_with_sensible_statuses():
    # Five beacons seen from close and aslant: ok, some 0.7 m below the rig and a metre aside.
    close, _ = located("small_blob.jpg", "rig", RIG_SIGMA)
    assert close.status == "ok"
    assert 1.0 < close.result.pose.position[0, 2] < 2.2 and np.hypot(*close.result.pose.position[0, :2]) < 1.5
    # Four from the floor: the rig is 0.7 m across at 2.4 m, its 3 mm map worth 7 px: the
    # position's standard deviation is over a tenth of the distance, "uncertain", never "ok".
    floor, _ = located("2014-02-27--18-16-34-97.jpg", "rig", RIG_SIGMA)
    assert floor.status == "uncertain" and -0.2 < floor.result.pose.position[0, 2] < 1.0
    # Three beacons fit several poses (README): "ambiguous" with both, never "ok".
    three, _ = located("2014-02-27--18-15-03-62.jpg", "rig", RIG_SIGMA)
    assert three.status == "ambiguous" and three.alternative is not None
    for result in (close, floor, three):
        # The camera looks up at the rig: its optical axis within 60 degrees of the vertical.
        axis = result.result.pose.rotation[0][:, 2]
        assert axis[2] > np.cos(np.radians(60)), axis
