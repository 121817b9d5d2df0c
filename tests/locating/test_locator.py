"""The one path frame by frame (locating/locator.py): `Locator.push`/`finish`, what it holds, its
two geometries, the statuses of frames without a pose; `locate` is it collected."""

import numpy as np
import pytest

import vlcpose
from vlcpose.locating.frames import locate
from vlcpose.locating.locator import Locator
from vlcpose.status import FRAME, Status

from ..conftest import SMALL_POSITION, small_capture


@pytest.fixture(scope="module")
def capture():
    return small_capture()


def _run(capture, **options):
    locator = Locator(capture.camera, chip_rate=capture.chip_rate, sigma_px=0.1, **options)
    frames, held = [], []
    for k, image in enumerate(capture.frames):
        frames += locator.push(k, capture.times[k], image)
        held.append(locator.held)
    return locator, frames + locator.finish(), held


def test_every_frame_gets_one_result_in_order_and_at_most_two_windows_of_images_are_held(capture):
    locator, frames, held = _run(capture)
    assert [f.index for f in frames] == list(range(capture.frames.shape[0]))
    # The window being filled and the one being detected on the worker.
    assert max(held) == 2 * locator.window - 1 and locator.held == 0
    assert {f.status for f in frames} <= set(FRAME)
    decoded = locator.tracks[0].decoded_at
    before = [f for f in frames if f.time < decoded]
    # The luminaire is in view from the start: frames before its decode wait for it, no pose.
    assert before and {f.status for f in before} == {Status.NOT_DECODED} and all(f.result is None for f in before)
    after = [f for f in frames if f.time >= decoded]
    assert np.mean([f.ok for f in after]) > 0.95 and {f.used for f in after} == {(5,)}


def test_detecting_ahead_on_the_worker_gives_the_results_of_detecting_in_line(capture):
    ahead, ahead_frames, _ = _run(capture)
    inline, inline_frames, held = _run(capture, detect_ahead=False)
    assert max(held) == inline.window - 1 and not inline.detect_ahead and ahead.detect_ahead
    assert [f.index for f in ahead_frames] == [f.index for f in inline_frames]
    assert [f.status for f in ahead_frames] == [f.status for f in inline_frames]
    assert [f.detection for f in ahead_frames] == [f.detection for f in inline_frames]
    for a, b in zip(ahead_frames, inline_frames):
        if a.result is not None or b.result is not None:
            np.testing.assert_array_equal(a.result.pose.position, b.result.pose.position)
            np.testing.assert_array_equal(a.result.pose.rotation, b.result.pose.rotation)


def test_locate_is_the_locator_collected_from_the_first_decode_on(capture):
    locator, frames, _ = _run(capture)
    decoded = locator.tracks[0].decoded_at
    collected = locator.located([f for f in frames if f.time >= decoded], frame_count=capture.frames.shape[0])
    located = locate(capture, sigma_px=0.1)
    np.testing.assert_array_equal(collected.frame_indices, located.frame_indices)
    np.testing.assert_array_equal(collected.result.pose.position, located.result.pose.position)
    np.testing.assert_array_equal(collected.status, located.status)
    assert located.luminaire_id == 5 and located.mode == "leds" and len(located.packets) >= 1
    # The transmitter's light, read in every frame of the capture it was numbered in.
    assert located.brightness.shape == (capture.frames.shape[0],) and np.isfinite(located.brightness).mean() > 0.9
    assert np.abs(located.result.pose.position[located.ok] - SMALL_POSITION).max() < 0.015


def test_previous_geometry_answers_each_frame_as_it_arrives_from_the_last_window():
    # Long enough for the decode to be tried on its light while frames still arrive (6 s).
    capture = small_capture(frames=3000)
    own, own_frames, _ = _run(capture)
    locator = Locator(capture.camera, chip_rate=capture.chip_rate, sigma_px=0.1, geometry="previous")
    answered = []
    for k, image in enumerate(capture.frames):
        out = locator.push(k, capture.times[k], image)
        assert [f.index for f in out] == [k]
        answered += out
    assert locator.finish() == []
    window = locator.window
    assert all(f.status == Status.NOT_DECODED for f in answered[:window])
    by_index = {f.index: f for f in own_frames}
    compared = 0
    for f in answered:
        if f.ok and f.detection >= 0:
            # Its corners are the previous window's: its pose is that window's own pose.
            assert f.detection == f.index // window - 1
            reference = by_index[f.detection * window + window - 1]
            if reference.ok:
                np.testing.assert_array_equal(f.result.pose.position, reference.result.pose.position)
                compared += 1
    assert compared > 100


def test_previous_geometry_detecting_ahead_serves_each_window_as_detecting_in_line_does():
    capture = small_capture(frames=3000)
    runs = {}
    for ahead in (False, True):
        locator = Locator(
            capture.camera, chip_rate=capture.chip_rate, sigma_px=0.1, geometry="previous", detect_ahead=ahead
        )
        answered, held = [], []
        for k, image in enumerate(capture.frames):
            out = locator.push(k, capture.times[k], image)
            assert [f.index for f in out] == [k]
            answered += out
            held.append(locator.held)
        assert locator.finish() == [] and locator.detect_ahead is ahead
        runs[ahead] = answered, max(held)
    (inline, inline_held), (ahead, ahead_held) = runs[False], runs[True]
    window = locator.window
    assert inline_held == window - 1 and window <= ahead_held <= 2 * window - 1
    # A frame is solved from a window at most one older than in line, and from a given window
    # the pose is the same either way.
    by_window = {f.detection: f for f in inline if f.ok}
    compared = 0
    for f in ahead:
        if f.ok:
            assert f.index // window - 2 <= f.detection <= f.index // window - 1
            if f.detection in by_window:
                np.testing.assert_array_equal(f.result.pose.position, by_window[f.detection].result.pose.position)
                compared += 1
    assert compared > 500


def test_frames_without_a_luminaire_say_so(capture):
    frames = capture.frames.copy()
    frames[:320] = np.median(frames[0])  # the first twenty windows: nothing in view
    locator = Locator(capture.camera, chip_rate=capture.chip_rate)
    out = []
    for k, image in enumerate(frames):
        out += locator.push(k, capture.times[k], image)
    out += locator.finish()
    assert {f.status for f in out[:320]} == {Status.NO_LUMINAIRE} and all(f.detection == -1 for f in out[:320])
    assert Status.NOT_DECODED in {f.status for f in out[320:]}


def test_bad_arguments_are_named(capture):
    camera = capture.camera
    with pytest.raises(vlcpose.VlcposeError, match="window"):
        Locator(camera, chip_rate=200.0, window=4)
    with pytest.raises(vlcpose.VlcposeError, match="geometry"):
        Locator(camera, chip_rate=200.0, geometry="later")
    with pytest.raises(vlcpose.VlcposeError, match="mode"):
        Locator(camera, chip_rate=200.0, mode="tubes")
    with pytest.raises(vlcpose.VlcposeError, match="camera"):
        Locator("camera", chip_rate=200.0)
    with pytest.raises(vlcpose.VlcposeError, match="chip_rate"):
        Locator(camera, chip_rate=-1.0)
    with pytest.raises(vlcpose.VlcposeError, match="image"):
        Locator(camera, chip_rate=200.0).push(0, 0.0, np.zeros((4, 4, 3)))
