"""Tone beacons in photos (vision/beacons.py): blobs, tones and assignment, exact, statistical,
as properties, in degenerate photos, and on bad input."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vlcpose
from vlcpose.association.beacons import assign
from vlcpose.sim import look_at
from vlcpose.sim.photo import luxapose_rig, render_photo, rig_scenes
from vlcpose.vision import blob_centre
from vlcpose.vision.beacons import find_blobs
from vlcpose.vision.blobs import Blob
from vlcpose.vision.tones import measure_frequency

ROW_TIME = 1 / 47_540
NOISE_FREE = dict(read_noise_dn=0.0, full_well=1e12)


def small_camera(width=1000, height=800):
    """The Luxapose phone's focal length and row time on a small sensor (fast photos)."""
    return vlcpose.Camera(5620.0, 5620.0, (width - 1) / 2, (height - 1) / 2, width, height, row_time=ROW_TIME)


def beacons_above(frequencies, offsets, distance=2.0):
    """A site of beacons `distance` m above a camera looking straight up, at `offsets` (K, 2) m
    (world x, y: the camera's -v and u)."""
    positions = [(x, y, distance) for x, y in offsets]
    site = vlcpose.Site((), frequencies, positions)
    pose = vlcpose.Pose(look_at(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]), np.zeros(1))[0], np.zeros(3))
    return site, pose


def read(photo, site, camera):
    """(blob set, tones, assignment) of a photo."""
    found = find_blobs(photo.image, photo.camera)
    tones = [measure_frequency(blob, camera.row_time) for blob in found.blobs]
    return found, tones, assign([t.frequency for t in tones], site, sigmas=[t.sigma for t in tones])


def nearest(truth, centre):
    return int(np.argmin(np.linalg.norm(truth.pixels - centre, axis=1)))


def test_a_noise_free_photo_of_the_rig_gives_centres_and_tones():
    site, camera = luxapose_rig()
    pose = rig_scenes(1, camera, distance=(2.0, 2.5), seed=3).poses[0]
    photo = render_photo(camera, site, pose, seed=3, **NOISE_FREE)
    found, tones, assignment = read(photo, site, camera)
    assert len(found.blobs) == 5 and found.readout_axis == 0 and not found.rejected
    for blob, tone, beacon in zip(found.blobs, tones, assignment.beacon):
        k = nearest(photo.truth, blob.centre)
        assert beacon == k
        # Along the sensor's rows (u) nothing weighs the light unevenly; across them (v) the
        # bands do, a little even without the core (measured: 0.025 and 0.25 px at worst of the
        # five; the statistics of the covariance are the 200 photos' test below).
        error = blob.centre - photo.truth.pixels[k]
        assert abs(error[0]) < 0.04 and abs(error[1]) < 0.35, (k, error)
        assert abs(tone.frequency - site.beacon_frequencies[k]) < max(2.5 * tone.sigma, 15.0), (k, tone)
        # A saturated core in a glow, as the real rig's LEDs (2-4 % of their pixels saturated).
        assert blob.estimator == "centroid" and 0.005 < blob.saturated_fraction < 0.2 and blob.band_contrast > 0.9
    assert np.all(assignment.status == "assigned")


@pytest.mark.slow
def test_assignment_is_right_for_nearly_every_blob_of_200_noisy_photos():
    """Seeded: photo k has seed k; the rig 2.5-4 m above a 1600 x 1600 crop of the phone's
    sensor, JPEG 70-95, noise, 20 hot pixels."""
    site, _ = luxapose_rig()
    camera = small_camera(1600, 1600)
    scenes = rig_scenes(200, camera, distance=(2.5, 4.0), max_tilt_deg=8.0, margin_px=40.0, seed=0)
    blobs, correct, failures, normalised = 0, 0, [], []
    for seed in range(200):
        rng = np.random.default_rng(seed)
        photo = render_photo(
            camera, site, scenes.poses[seed], jpeg_quality=int(rng.integers(70, 96)), hot_pixels=20, seed=seed
        )
        found, _, assignment = read(photo, site, camera)
        blobs += 5
        right = 0
        for blob, beacon in zip(found.blobs, assignment.beacon):
            k = nearest(photo.truth, blob.centre)
            right += beacon == k
            normalised.append((blob.centre - photo.truth.pixels[k]) / blob.sigma_px)
        correct += right
        if right < 5:
            failures.append(seed)
    print("seeds of photos with a blob not assigned right:", failures)
    assert correct >= 0.995 * blobs, failures
    # The per-blob sigma is an honest scale of the centroid's error: errors beyond 4 sigma are rare
    # (measured: 1.05 % of the 2 x 1000 coordinates, most of them across the rows; 3 % fails).
    assert np.mean(np.abs(np.array(normalised)) > 4) < 0.03


@settings(max_examples=25)
@given(frequency=st.floats(2000.0, 6000.0), distance=st.floats(1.5, 3.0), seed=st.integers(0, 2**20))
def test_any_tone_in_the_range_is_recovered(frequency, distance, seed):
    # From 2 kHz: a tone is read from three band periods across the blob or more (tones.MIN_PERIODS),
    # and a rendered LED 3 m away is some 110 rows tall, 3.5 periods at 1.5 kHz.
    site, pose = beacons_above([frequency], [(0.0, 0.0)], distance)
    photo = render_photo(small_camera(400, 400), site, pose, jpeg_quality=90, seed=seed)
    found = find_blobs(photo.image, photo.camera)
    assert len(found.blobs) == 1
    tone = measure_frequency(found.blobs[0], ROW_TIME)
    # Within its gate with 4 sigma and 1 % (assign's defaults).
    assert abs(tone.frequency - frequency) <= 4 * np.hypot(tone.sigma, 0.01 * frequency), tone


@settings(max_examples=15)
@given(frequency=st.floats(2000.0, 4000.0), seed=st.integers(0, 2**20))
def test_a_transposed_photo_gives_the_transposed_blobs_and_the_same_tones(frequency, seed):
    site, pose = beacons_above([frequency], [(0.02, -0.03)], 2.0)
    photo = render_photo(small_camera(500, 400), site, pose, jpeg_quality=85, seed=seed)
    landscape = find_blobs(photo.image, photo.camera)
    transposed = find_blobs(photo.image.T, photo.camera)
    assert landscape.readout_axis == 0 and transposed.readout_axis == 1
    assert len(landscape.blobs) == len(transposed.blobs) == 1
    a, b = landscape.blobs[0], transposed.blobs[0]
    assert np.allclose(a.centre, b.centre[::-1], atol=1e-9) and a.sigma_px == pytest.approx(b.sigma_px)
    assert measure_frequency(a, ROW_TIME).frequency == pytest.approx(measure_frequency(b, ROW_TIME).frequency)


def test_a_portrait_photo_has_its_bands_along_columns():
    site, pose = beacons_above([2500.0, 3500.0], [(0.0, 0.0), (0.08, 0.02)], 2.0)
    photo = render_photo(small_camera(), site, pose, portrait=True, jpeg_quality=80, seed=5)
    found, tones, assignment = read(photo, site, photo.camera)
    assert found.readout_axis == 1
    assert sorted(assignment.beacon.tolist()) == [0, 1]
    for blob, beacon in zip(found.blobs, assignment.beacon):
        assert np.linalg.norm(blob.centre - photo.truth.pixels[beacon]) < 0.5


def at_the_right_edge(inside_px: float, **options):
    """A photo of one beacon `inside_px` inside the right edge of a 600 x 400 camera (its u axis
    is the world's y: look_at, straight up)."""
    camera = small_camera(600, 400)
    offset = (camera.width - 1 - inside_px - camera.cx) * 2.0 / camera.fx
    site, pose = beacons_above([3000.0], [(0.0, offset)], 2.0)
    return render_photo(camera, site, pose, seed=1, **NOISE_FREE, **options)


def test_a_glow_cut_by_the_border_keeps_its_centre_from_what_the_edge_leaves_symmetric():
    # The core (radius 15 px, saturated to about 18) 45 px inside the edge; the glow reaches 60.
    photo = at_the_right_edge(45.0)
    found = find_blobs(photo.image, photo.camera)
    assert len(found.blobs) == 1
    blob = found.blobs[0]
    assert blob.touches_border and blob.estimator == "centroid"
    error = blob.centre - photo.truth.pixels[0]
    assert np.all(np.abs(error) < 3 * np.sqrt(np.diag(blob.covariance))), error


def test_a_core_cut_by_the_border_is_rejected_and_a_cut_disc_keeps_its_outline():
    found = find_blobs(at_the_right_edge(15.0).image, small_camera(600, 400))
    assert not found.blobs and [r.reason for r in found.rejected] == ["cut by the image's edge"]
    # An even disc (a frosted bulb, radius 31 px) 15 px inside: its outline's rest is a circle.
    photo = at_the_right_edge(15.0, led_diameter=0.022, led_level=4.0, glow=0.0)
    found = find_blobs(photo.image, photo.camera)
    assert len(found.blobs) == 1
    blob = found.blobs[0]
    assert blob.touches_border and blob.estimator == "outline"
    assert np.linalg.norm(blob.centre - photo.truth.pixels[0]) < max(3 * blob.sigma_px, 0.5)
    assert blob.radius_px == pytest.approx(photo.truth.radius_px[0], abs=2.5)


def test_two_touching_blobs_are_not_taken_for_one():
    # 0.02 m apart along u at 2 m: 56 px between centres, the discs (radius 31 px) overlap by 6 px.
    # (Two that overlap by most of their width, 0.012 m apart, pass for one wide disc.)
    site, pose = beacons_above([2500.0, 3500.0], [(0.0, 0.0), (0.0, 0.02)], 2.0)
    photo = render_photo(small_camera(), site, pose, seed=2, **NOISE_FREE)
    found = find_blobs(photo.image, photo.camera)
    assert not found.blobs
    # The pair is no disc, or its profile (two tones at once) no bands.
    assert len(found.rejected) == 1 and found.rejected[0].reason in ("not a disc", "no bands")


def test_lamps_and_hot_pixels_are_rejected_and_beacons_kept():
    site, pose = beacons_above([3000.0], [(0.0, 0.0)], 2.0)
    photo = render_photo(
        small_camera(), site, pose, other_lamps=[(0.05, 0.03, 2.0)], hot_pixels=30, jpeg_quality=70, colour=True, seed=4
    )
    found = find_blobs(photo.image, photo.camera)
    assert len(found.blobs) == 1
    # The lamp's glow, 140 px away, adds its light to the beacon's side nearest it: measured
    # 0.77 px (a limit of a light's centroid, docs/photos.md).
    assert np.linalg.norm(found.blobs[0].centre - photo.truth.pixels[0]) < 1.0
    reasons = [r.reason for r in found.rejected]
    assert reasons.count("no bands") == 1 and set(reasons) <= {"no bands", "too small", "not a disc"}
    lamp = [r for r in found.rejected if r.reason == "no bands"][0]
    assert np.linalg.norm(lamp.centre - photo.truth.lamp_pixels[0]) < 2


def test_a_blob_without_bands_has_no_tone():
    site, pose = beacons_above([3000.0], [(0.0, 0.0)], 2.0)
    photo = render_photo(small_camera(), site, pose, other_lamps=[(0.05, 0.03, 2.0)], seed=4)
    # A global-shutter camera keeps the lamp (no band test), and the lamp has no tone.
    found = find_blobs(photo.image, vlcpose.Camera(5620.0, 5620.0, 499.5, 399.5, 1000, 800))
    lamp = min(found.blobs, key=lambda b: np.linalg.norm(b.centre - photo.truth.lamp_pixels[0]))
    tone = measure_frequency(lamp, ROW_TIME)
    assert np.isnan(tone.frequency) and tone.reason in ("no bands", "too few periods", "at the range's edge")


def test_a_tiny_blob_has_no_tone_or_is_rejected():
    site, pose = beacons_above([3000.0], [(0.0, 0.0)], 2.0)
    for diameter in (0.003, 0.006):  # radius 4 and 8 px, without a glow to widen them
        photo = render_photo(small_camera(), site, pose, led_diameter=diameter, glow=0.0, seed=1, **NOISE_FREE)
        found = find_blobs(photo.image, photo.camera)
        tones = [measure_frequency(b, ROW_TIME) for b in found.blobs]
        assert [t.reason for t in tones] == ["too few rows"] or [r.reason for r in found.rejected] in (
            ["too small"],
            ["no bands"],
        )
        assert all(np.isnan(t.frequency) for t in tones)
        assert found.blobs or found.rejected


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: find_blobs(np.zeros(100), small_camera()), "image"),
        (lambda: find_blobs(np.zeros((100, 100)), small_camera(), readout_axis=2), "readout_axis"),
        (lambda: find_blobs(np.zeros((100, 100)), "phone"), "camera"),
        (lambda: find_blobs(np.zeros((100, 100)), small_camera(), min_frequency=0), "min_frequency"),
        (lambda: measure_frequency("blob", ROW_TIME), "blob"),
        (lambda: assign([[2000.0]], luxapose_rig()[0]), "measured_frequencies"),
        (lambda: assign([2000.0], luxapose_rig()[0], sigmas=[1.0, 2.0]), "sigmas"),
        (lambda: assign([-5.0], luxapose_rig()[0]), "measured_frequencies"),
        (lambda: assign([2000.0], "site"), "site"),
        (lambda: assign([2000.0], luxapose_rig()[0], tolerance_sigmas=0), "tolerance_sigmas"),
    ],
)
def test_bad_input_raises_our_errors_naming_the_argument(call, name):
    with pytest.raises(vlcpose.VlcposeError, match=name):
        call()


def test_bad_row_time_or_frequency_range_is_named():
    site, pose = beacons_above([3000.0], [(0.0, 0.0)], 2.0)
    blob = find_blobs(render_photo(small_camera(), site, pose, seed=0).image, small_camera()).blobs[0]
    assert isinstance(blob, Blob)
    with pytest.raises(vlcpose.VlcposeError, match="row_time"):
        measure_frequency(blob, 0.0)
    with pytest.raises(vlcpose.VlcposeError, match="frequency_range"):
        measure_frequency(blob, ROW_TIME, frequency_range=(4000.0, 2000.0))
    tone = measure_frequency(blob, ROW_TIME, frequency_range=(2000.0, 4000.0))
    assert tone.frequency == pytest.approx(3000.0, abs=4 * tone.sigma)
    # row_time from a photo of one known tone: the bands' cycles per row over the tone.
    assert tone.cycles_per_row / 3000.0 == pytest.approx(ROW_TIME, rel=0.02)


def test_centre_error_across_the_rows_ignores_shifts_common_to_a_row():
    """An outline whose rows' two ends move together (a band's brightness widens or narrows the
    whole row) has its centre across the rows as exact as the ends' own, independent noise
    allows: the fit's standard error of that coordinate follows the scatter of the centre over
    seeded outlines, not the (ten times larger) scatter of the outline about its circle."""
    centre, radius = np.array([50.3, 60.7]), 30.0
    rows = np.arange(33, 89).astype(float)
    half = np.sqrt(radius**2 - (rows - centre[1]) ** 2)
    rng = np.random.default_rng(3)
    errors, sigmas = [], []
    for _ in range(300):
        common = rng.normal(0.0, 0.3, rows.size)
        left = centre[0] - half - common + rng.normal(0.0, 0.03, rows.size)
        right = centre[0] + half + common + rng.normal(0.0, 0.03, rows.size)
        fit = blob_centre._fit_circle(np.concatenate((left, right)), np.concatenate((rows, rows)))
        errors.append(fit[0][0] - centre[0])
        sigmas.append(math.sqrt(fit[2][0, 0]))
    ratio = np.sqrt(np.mean(np.square(errors))) / np.sqrt(np.mean(np.square(sigmas)))
    assert 0.75 < ratio < 1.33, ratio
