"""Rolling-shutter photos of tone beacons (sim/photo.py): bands, truth, portrait, speed, bad input."""

import numpy as np
import pytest

import vlcpose
from vlcpose.sim import look_at
from vlcpose.sim.photo import luxapose_rig, on_fraction, portrait_camera, render_photo, rig_scenes

ROW_TIME = 1 / 47_540


def small_camera(width=800, height=600):
    """The Luxapose phone's focal length and row time on a small sensor (fast photos)."""
    return vlcpose.Camera(5620.0, 5620.0, (width - 1) / 2, (height - 1) / 2, width, height, row_time=ROW_TIME)


def one_beacon(frequency=3000.0, distance=2.0, offset=(0.0, 0.0)):
    """A site of one beacon straight above a camera looking up, `offset` m beside its axis."""
    site = vlcpose.Site((), [frequency], [(offset[0], offset[1], distance)])
    pose = vlcpose.Pose(look_at(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]), np.zeros(1))[0], np.zeros(3))
    return site, pose


def test_on_fraction_is_the_square_wave_averaged_over_each_exposure():
    starts = np.linspace(0.0, 0.01, 2001)
    fraction = on_fraction(2500.0, 0.3, starts, 1e-4)
    assert np.all((fraction >= -1e-9) & (fraction <= 1 + 1e-9))
    # A whole number of periods is on half the time; a period later the same.
    assert np.allclose(on_fraction(2500.0, 0.3, starts, 4 / 2500.0), 0.5)
    assert np.allclose(on_fraction(2500.0, 0.3, starts + 1 / 2500.0, 1e-4), fraction)
    # A very short exposure samples the wave: on where frac(f t + phase) < 1/2.
    cycles = 2500.0 * starts + 0.3
    sampled = on_fraction(2500.0, 0.3, starts, 1e-9)
    clear = np.abs((cycles % 0.5) - 0.25) < 0.24
    assert np.array_equal(sampled[clear] > 0.5, cycles[clear] % 1.0 < 0.5)


def test_bands_are_one_over_f_row_time_rows_apart():
    site, pose = one_beacon(3000.0, distance=1.0)
    photo = render_photo(
        small_camera(),
        site,
        pose,
        read_noise_dn=0.0,
        full_well=1e12,
        glow=0.0,
        led_level=0.8,
        led_diameter=0.022,
        seed=3,
    )
    u, v = np.rint(photo.truth.pixels[0]).astype(int)
    column = photo.image[v - 40 : v + 41, u].astype(float)
    spectrum = np.abs(np.fft.rfft(column - column.mean(), 8192))
    period = 8192 / np.argmax(spectrum)
    assert period == pytest.approx(1 / (3000.0 * ROW_TIME), rel=0.02)
    # Across the bands (along a row) the light is the disc's alone: no bands.
    row = photo.image[v, u - 20 : u + 21].astype(float)
    assert row.std() < 0.1 * row.mean() or row.max() < 5


def test_truth_is_the_projection_and_cores_saturate():
    site, camera = luxapose_rig()
    scene = rig_scenes(1, camera, seed=4)
    photo = render_photo(camera, site, scene.poses[0], seed=4)
    expected = camera.project(scene.poses[0].world_to_camera(site.beacon_positions))
    assert np.array_equal(photo.truth.pixels, expected)
    assert photo.truth.in_view.all()
    assert photo.image.shape == (4352, 7712) and photo.image.dtype == np.uint8
    for u, v in np.rint(expected).astype(int):
        assert photo.image[v - 30 : v + 31, u - 30 : u + 31].max() == 255
    # The room is black: the background is a few DN.
    assert np.median(photo.image[::50, ::50]) <= 2
    # A 10.5 mm LED from 1.4-4 m: 7-21 px.
    assert 6 < photo.truth.radius_px.min() and photo.truth.radius_px.max() < 22


def test_portrait_is_the_landscape_photo_turned_clockwise():
    site, pose = one_beacon(2500.0, offset=(0.05, -0.03))
    camera = small_camera(640, 480)
    landscape = render_photo(camera, site, pose, seed=9)
    portrait = render_photo(camera, site, pose, portrait=True, seed=9)
    assert np.array_equal(portrait.image, np.rot90(landscape.image, -1))
    assert portrait.camera == portrait_camera(camera)
    # The portrait camera's frame is the sensor's turned about the optical axis: x' = -y, y' = x.
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    projected = portrait.camera.project(pose.world_to_camera(site.beacon_positions) @ turn.T)
    assert np.allclose(portrait.truth.pixels, projected, atol=1e-9)
    assert np.allclose(portrait.truth.pixels, [[479 - landscape.truth.pixels[0, 1], landscape.truth.pixels[0, 0]]])


def test_colour_jpeg_lamps_and_hot_pixels():
    site, pose = one_beacon(2000.0)
    photo = render_photo(
        small_camera(), site, pose, colour=True, jpeg_quality=75, hot_pixels=10, other_lamps=[(0.1, 0.05, 2.0)], seed=2
    )
    assert photo.image.shape == (600, 800, 3) and photo.image.dtype == np.uint8
    lamp = np.rint(photo.truth.lamp_pixels[0]).astype(int)
    grey = photo.image[..., 1].astype(float)
    core = grey[lamp[1] - 10 : lamp[1] + 11, lamp[0] - 10 : lamp[0] + 11]
    assert core.min() > 200  # a steady lamp: no dark bands
    plain = render_photo(small_camera(), site, pose, hot_pixels=10, seed=2)
    assert (plain.image == 255).sum() >= 10 + (render_photo(small_camera(), site, pose, seed=2).image == 255).sum()


@pytest.mark.parametrize(
    "change, name",
    [
        (dict(exposure=0), "exposure"),
        (dict(led_diameter=-1), "led_diameter"),
        (dict(blur_px=-1), "blur_px"),
        (dict(jpeg_quality=101), "jpeg_quality"),
        (dict(hot_pixels=-2), "hot_pixels"),
        (dict(other_lamps=[1.0, 2.0]), "other_lamps"),
        (dict(glow=np.nan), "glow"),
        (dict(glow_px=0), "glow_px"),
        (dict(off_level=1.0), "off_level"),
    ],
)
def test_bad_options_raise_our_errors_naming_them(change, name):
    site, pose = one_beacon()
    with pytest.raises(vlcpose.VlcposeError, match=name):
        render_photo(small_camera(), site, pose, **change)


def test_a_global_shutter_camera_or_a_site_without_beacons_is_refused():
    site, pose = one_beacon()
    camera = vlcpose.Camera(500.0, 500.0, 319.5, 239.5, 640, 480)
    with pytest.raises(vlcpose.VlcposeError, match="row_time"):
        render_photo(camera, site, pose)
    with pytest.raises(vlcpose.VlcposeError, match="camera"):
        render_photo("phone", site, pose)
    lamps_only = vlcpose.Site([(1, vlcpose.Luminaire.rectangle(0.4, 0.4, (0, 0, 2)))])
    with pytest.raises(vlcpose.VlcposeError, match="site"):
        render_photo(small_camera(), lamps_only, pose)
