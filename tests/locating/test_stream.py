"""vlcpose.stream: the Locator fed frame by frame from a source, one result per frame."""

from __future__ import annotations

import weakref

import numpy as np
import pytest

import vlcpose
from vlcpose.errors import CaptureArgumentError
from vlcpose.locating.stream import Stream

from ..conftest import small_capture


@pytest.fixture(scope="module")
def capture():
    return small_capture()


@pytest.fixture(scope="module")
def located(capture):
    return vlcpose.locate(capture, sigma_px=0.1)


def _decoded(streamed) -> list:
    return [s for s in streamed if s.decoded]


def test_a_stream_of_a_file_is_locate_of_it(capture, located, tmp_path):
    capture.save(tmp_path / "cap.npz")
    streamed = list(Stream(tmp_path / "cap.npz", sigma_px=0.1))
    # One result per frame, in frame order.
    assert [s.frame.index for s in streamed] == list(range(capture.frames.shape[0]))
    decoded = _decoded(streamed)
    assert [s.frame.index for s in decoded] == located.frame_indices.tolist()
    assert [str(s.located.status[0]) for s in decoded] == located.status.tolist()
    positions = np.concatenate([s.located.result.pose.position for s in decoded])
    np.testing.assert_array_equal(positions, located.result.pose.position)
    covariances = np.concatenate([s.located.result.covariance for s in decoded])
    np.testing.assert_array_equal(covariances, located.result.covariance)
    assert decoded[-1].located.luminaire_id == located.luminaire_id == 5


def test_stream_yields_a_located_per_frame_and_the_frames_before_a_decode_say_so(capture, located):
    results = list(vlcpose.stream(capture, sigma_px=0.1))
    assert len(results) == capture.frames.shape[0] and all(isinstance(r, vlcpose.Located) for r in results)
    first = int(located.frame_indices[0])
    assert {str(r.status[0]) for r in results[: first - 16]} == {"not-decoded"}
    np.testing.assert_array_equal(results[-1].result.pose.position, located.result.pose.position[-1:])


def test_previous_geometry_gives_each_frame_at_its_arrival(capture):
    run = Stream(capture, sigma_px=0.1, geometry="previous")
    pushed = 0
    for streamed in run:
        pushed = run.source.delivered
        # The result of the frame just delivered, not of a window before it.
        assert streamed.frame.index == pushed - 1
    assert run.frames == capture.frames.shape[0]


def test_the_stream_holds_at_most_a_window_and_the_queue_of_frames(capture):
    alive: list = []

    def fresh():
        for k in range(capture.frames.shape[0]):
            image = capture.frames[k].copy()
            alive.append(weakref.ref(image))
            yield float(capture.times[k]), image

    run = Stream(fresh(), capture.camera, chip_rate=capture.chip_rate, sigma_px=0.1, window=16, queue=8)
    most = 0
    for _ in run:
        most = max(most, sum(ref() is not None for ref in alive))
    # The locator's window, the source's queue, and the frames in hand between them.
    assert most <= 16 + 8 + 3
    assert run.frames == capture.frames.shape[0]


def test_the_camera_and_chip_rate_must_come_from_somewhere(capture):
    frames = ((float(t), image) for t, image in zip(capture.times, capture.frames))
    with pytest.raises(CaptureArgumentError, match="no camera and no chip rate"):
        list(vlcpose.stream(frames))
