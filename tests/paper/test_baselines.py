"""The paper's baselines (baselines/): P4L [32] and the eCA-RSSR [16] reconstruction."""

import numpy as np

import vlcpose
from vlcpose.paper.baselines import EcaRssrModel, ecarssr_positions, p4l_poses, received_power
from vlcpose.sim import observe, random_scenes, table2_luminaire


def test_ecarssr_is_exact_without_noise_and_model_error_on_a_level_luminaire():
    lum = table2_luminaire(0.4, 0.0)
    s = random_scenes(500, luminaire=lum, seed=41)
    model = EcaRssrModel(delta1=0.0, pd_offset=0.0)
    positions = ecarssr_positions(received_power(s.poses, lum, model, 1), s.pixels, s.camera, lum, model)
    np.testing.assert_allclose(positions, s.poses.position, atol=1e-9)


def test_ecarssr_degrades_with_tilt_and_model_error():
    s0 = random_scenes(1000, luminaire=table2_luminaire(0.4, 0.0), seed=42)
    s20 = random_scenes(1000, luminaire=table2_luminaire(0.4, 20.0), seed=42)
    errors = []
    for s in (s0, s20):
        model = EcaRssrModel()
        positions = ecarssr_positions(
            received_power(s.poses, s.luminaire, model, 2),
            observe(s.pixels, 2.0, 20, seed=3),
            s.camera,
            s.luminaire,
            model,
        )
        errors.append(np.nanmean(np.linalg.norm(positions - s.poses.position, axis=1)))
    # Paper: about 70 cm (same height) and over 100 cm (different heights); our reconstruction
    # gives 59 and 88 cm at seed 42. An algorithm that broke would leave this band.
    assert 0.35 < errors[0] < 0.9 and errors[1] > errors[0] * 1.2, errors


def test_p4l_is_exact_when_its_correspondences_are_right():
    lum = table2_luminaire(0.4, 20.0)
    s = random_scenes(2000, luminaire=lum, seed=43)
    result, wrong = p4l_poses(s.pixels, s.camera, lum, seed=4)
    error = np.linalg.norm(result.pose.position - s.poses.position, axis=1)
    assert error[~wrong].max() < 1e-9
    assert 0.02 < wrong.mean() < 0.08
    assert np.median(error[wrong]) > 0.3


def test_p4l_correspondence_errors_are_seeded():
    s = random_scenes(300, seed=44)
    a, wa = p4l_poses(s.pixels, s.camera, s.luminaire, seed=5)
    b, wb = p4l_poses(s.pixels, s.camera, s.luminaire, seed=5)
    np.testing.assert_array_equal(wa, wb)
    np.testing.assert_array_equal(a.pose.position, b.pose.position)
    assert isinstance(a, vlcpose.PoseResult)
