"""Frame sources (io.sources, io.live) and the writers that never hold a whole capture
(model.capture.NpzWriter, io.video.VideoWriter, io.captures.write_rendering)."""

from __future__ import annotations

import json
import threading
import weakref
import zipfile

import numpy as np
import pytest

import vlcpose
from vlcpose.errors import CaptureError, SourceError, SourceTimeoutError
from vlcpose.io import load_capture, save_capture, sidecar_path, write_rendering
from vlcpose.io.live import is_live
from vlcpose.io.sources import Source, SourceInfo, open_source
from vlcpose.io.video import VideoWriter, video_frames
from vlcpose.model import capture_file
from vlcpose.model.capture import NpzWriter, camera_to_dict, iter_npz_frames, read_npz_header

from ..conftest import small_capture


@pytest.fixture(scope="module")
def capture():
    return small_capture(frames=40)


def _read(source) -> tuple[list, np.ndarray, np.ndarray]:
    frames = list(source)
    return frames, np.array([f.time for f in frames]), np.stack([f.image for f in frames])


@pytest.mark.parametrize("name", ["cap.npz", "cap.mkv", "cap.avi", "frames"])
def test_a_file_read_frame_by_frame_is_the_capture_to_the_bit(capture, tmp_path, name):
    save_capture(capture, tmp_path / name)
    source = open_source(tmp_path / name)
    assert source.info.count == 40 and source.info.camera == capture.camera
    assert source.info.chip_rate == capture.chip_rate and source.info.fps == pytest.approx(500.0)
    frames, times, images = _read(source)
    assert [f.index for f in frames] == list(range(40)) and source.status == "ended"
    np.testing.assert_array_equal(images, capture.frames)
    np.testing.assert_array_equal(times, capture.times)
    assert source.delivered == 40 and source.dropped == 0


def test_fps_overrides_the_files_times(capture, tmp_path):
    save_capture(capture, tmp_path / "cap.npz")
    _, times, _ = _read(open_source(tmp_path / "cap.npz", fps=250.0))
    np.testing.assert_allclose(times, np.arange(40) / 250.0)


def test_npz_header_and_frames_are_read_without_the_whole_array(capture, tmp_path):
    capture.save(tmp_path / "cap.npz")
    head = read_npz_header(tmp_path / "cap.npz")
    assert (head.count, head.frame_shape, head.dtype) == (40, (120, 160), np.uint8)
    frames = iter_npz_frames(tmp_path / "cap.npz")
    first = next(frames)
    # Each frame is an array of its own, not a view of one holding them all.
    assert first.base is None and first.shape == (120, 160)
    np.testing.assert_array_equal(first, capture.frames[0])


def test_a_capture_in_many_chunks_is_read_in_order_to_the_bit_on_several_threads(capture, tmp_path, monkeypatch):
    # Three frames a chunk: 14 chunks, the last of one frame, inflated two at a time.
    monkeypatch.setattr(capture_file, "CHUNK_BYTES", 3 * capture.frames[0].nbytes)
    capture.save(tmp_path / "cap.npz")
    with zipfile.ZipFile(tmp_path / "cap.npz") as archive:
        chunks = sorted(n for n in archive.namelist() if n.startswith("frames_"))
    assert chunks == [f"frames_{k:06d}.npy" for k in range(14)]
    for threads in (1, 2):
        frames = list(iter_npz_frames(tmp_path / "cap.npz", threads=threads))
        assert all(f.base is None for f in frames)
        np.testing.assert_array_equal(np.stack(frames), capture.frames)
    np.testing.assert_array_equal(vlcpose.Capture.load(tmp_path / "cap.npz").frames, capture.frames)
    _, times, images = _read(open_source(tmp_path / "cap.npz"))
    np.testing.assert_array_equal(images, capture.frames)
    np.testing.assert_array_equal(times, capture.times)
    # Stored, not deflated: the same frames, every chunk uncompressed.
    capture.save(tmp_path / "stored.npz", deflate=False)
    with zipfile.ZipFile(tmp_path / "stored.npz") as archive:
        kinds = {i.compress_type for i in archive.infolist() if i.filename.startswith("frames_")}
    assert kinds == {zipfile.ZIP_STORED}
    np.testing.assert_array_equal(np.stack(list(iter_npz_frames(tmp_path / "stored.npz"))), capture.frames)
    # A reader left after its first frame stops its threads (the test would hang otherwise).
    reader = iter_npz_frames(tmp_path / "cap.npz", threads=2)
    np.testing.assert_array_equal(next(reader), capture.frames[0])
    reader.close()


def test_a_capture_of_one_frames_array_as_numpy_writes_it_still_streams(capture, tmp_path):
    # The layout before the chunks: the frames one (T, H, W) array, as numpy.savez writes it.
    meta = {"camera": camera_to_dict(capture.camera), "chip_rate": capture.chip_rate}
    np.savez_compressed(
        tmp_path / "old.npz", frames=capture.frames, times=capture.times, meta=np.array(json.dumps(meta))
    )
    head = read_npz_header(tmp_path / "old.npz")
    assert (head.count, head.frame_shape, head.camera) == (40, (120, 160), capture.camera)
    _, times, images = _read(open_source(tmp_path / "old.npz"))
    np.testing.assert_array_equal(images, capture.frames)
    np.testing.assert_array_equal(times, capture.times)
    assert len(list(vlcpose.stream(tmp_path / "old.npz"))) == 40


def test_a_truncated_npz_raises_our_error_naming_it(capture, tmp_path):
    capture.save(tmp_path / "cap.npz")
    data = (tmp_path / "cap.npz").read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(CaptureError, match="cut.npz"):
        list(open_source(tmp_path / "cut.npz"))


def test_npz_writer_writes_what_save_writes_and_removes_a_partial_file(capture, tmp_path):
    with NpzWriter(tmp_path / "w.npz", 40, (120, 160), np.uint8) as writer:
        for image in capture.frames:
            writer.write(image)
        writer.finish(capture.times, capture.camera, capture.chip_rate, truth=capture.truth)
    back = vlcpose.Capture.load(tmp_path / "w.npz")
    np.testing.assert_array_equal(back.frames, capture.frames)
    np.testing.assert_array_equal(back.truth.position, capture.truth.position)
    with pytest.raises(KeyboardInterrupt), NpzWriter(tmp_path / "partial.npz", 40, (120, 160), np.uint8) as writer:
        writer.write(capture.frames[:3])
        raise KeyboardInterrupt
    assert not (tmp_path / "partial.npz").exists()
    with pytest.raises(CaptureError, match="frame 0 is"), NpzWriter(tmp_path / "bad.npz", 2, (120, 160), np.uint8) as w:
        w.write(np.zeros((10, 10), np.uint8))


def test_sixteen_bit_video_is_lossless_too(tmp_path):
    rng = np.random.default_rng(3)
    frames = rng.integers(0, 4096, (5, 48, 64), dtype=np.uint16)
    with VideoWriter(tmp_path / "deep.mkv", (48, 64), np.uint16, 100.0) as writer:
        for image in frames:
            writer.write(image)
    back = np.stack(list(video_frames(tmp_path / "deep.mkv")))
    assert back.dtype == np.uint16
    np.testing.assert_array_equal(back, frames)


def test_a_video_cut_short_ends_at_its_last_whole_frame(capture, tmp_path):
    save_capture(capture, tmp_path / "cap.mkv")
    data = (tmp_path / "cap.mkv").read_bytes()
    (tmp_path / "cut.mkv").write_bytes(data[: len(data) // 2])
    (tmp_path / "cut.mkv.json").write_text(sidecar_path(tmp_path / "cap.mkv").read_text())
    source = open_source(tmp_path / "cut.mkv")
    frames, _, images = _read(source)
    assert 0 < len(frames) < 40 and source.status == "ended"
    np.testing.assert_array_equal(images, capture.frames[: len(frames)])


@pytest.mark.slow
def test_render_writes_frame_by_frame_what_render_makes_in_memory(tmp_path):
    from vlcpose.paper.demo import default_capture, default_rendering

    rendering = default_rendering(seed=3, seconds=1.4)
    # The frames are made as they are read: nothing is rendered before the writer asks.
    assert write_rendering(rendering, tmp_path / "roi.mkv") == rendering.times.size
    written = load_capture(tmp_path / "roi.mkv")
    made = default_capture(seed=3, seconds=1.4)
    np.testing.assert_array_equal(written.frames, made.frames)
    np.testing.assert_array_equal(written.key_frame, made.key_frame)
    assert written.roi_origin == made.roi_origin


def test_a_stalled_source_times_out_naming_it():
    release = threading.Event()

    def stalled():
        yield 0.0, np.zeros((4, 4), np.uint8)
        release.wait(5.0)
        yield 0.1, np.zeros((4, 4), np.uint8)

    source = Source(SourceInfo("the-stalled-camera", "frames"), stalled, timeout=0.2)
    frames = iter(source)
    assert next(frames).index == 0
    with pytest.raises(SourceTimeoutError, match="'the-stalled-camera' delivered no frame for 0.2 s .after 1 frames"):
        next(frames)
    assert source.status == "timeout"
    release.set()


def test_a_live_source_drops_the_oldest_frames_when_the_reader_lags_and_counts_them():
    produced = 200
    done = threading.Event()

    def burst():
        for k in range(produced):
            yield k / 1000.0, np.full((2, 2), k % 256, np.uint8)
        done.set()

    source = Source(SourceInfo("burst", "frames", live=True), burst, queue=4)
    frames = iter(source)
    first = next(frames)
    done.wait(5.0)
    rest = list(frames)
    indices = [first.index] + [f.index for f in rest]
    assert source.delivered + source.dropped == produced and source.dropped > 0
    # What is delivered is in order, the newest kept: the last frame always arrives.
    assert indices == sorted(indices) and indices[-1] == produced - 1


def test_a_file_read_as_fast_as_it_can_waits_for_its_reader_and_drops_nothing(capture):
    source = open_source(capture, queue=2)
    frames = list(source)
    assert len(frames) == 40 and source.dropped == 0


def test_realtime_plays_the_frames_no_faster_than_their_times(capture):
    frames = list(open_source(capture, realtime=True, fps=2000.0))
    arrivals = np.array([f.arrival for f in frames])
    # Each frame is handed over no earlier than its time after the first's.
    assert np.all(arrivals - arrivals[0] >= np.arange(40) / 2000.0 - 1e-4)


def test_the_reader_holds_no_more_than_its_queue():
    alive: list = []

    def fresh():
        for k in range(100):
            image = np.zeros((8, 8), np.uint8)
            alive.append(weakref.ref(image))
            yield k / 100.0, image

    source = Source(SourceInfo("fresh", "frames"), fresh, queue=3)
    most = 0
    for frame in source:
        del frame
        most = max(most, sum(ref() is not None for ref in alive))
    # The queue, the frame being put and the one just taken.
    assert most <= 3 + 2


def test_sources_are_told_apart_and_bad_ones_refused(tmp_path):
    assert is_live("/dev/video0") and is_live(0) and is_live("2") and is_live("rtsp://camera/stream")
    assert not is_live("cap.mkv") and not is_live(tmp_path) and not is_live(True)
    with pytest.raises(SourceError, match="does not exist"):
        open_source(tmp_path / "nothing.npz")
    with pytest.raises(SourceError, match="controls .* apply to a device only"):
        open_source(tmp_path / "nothing.npz", exposure=1.0)
    with pytest.raises(SourceError, match="pass fps"):
        list(open_source([np.zeros((4, 4), np.uint8)]))
    with pytest.raises(SourceError, match="timeout must be positive"):
        open_source([np.zeros((4, 4), np.uint8)], fps=10.0, timeout=0)
    with pytest.raises(SourceError, match="no such device"):
        open_source("/dev/video99")
    with pytest.raises(SourceError, match="unknown camera controls"):
        open_source("/dev/video99", shutter=1.0)
