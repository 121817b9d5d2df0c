"""io.video: each lossless codec, into each container that takes it, and the refusals."""

import av
import numpy as np
import pytest

from vlcpose.errors import CaptureError
from vlcpose.io.video import CODECS, VideoWriter, video_frames, video_rate


def _noisy(count=6, shape=(48, 64), seed=5):
    """Frames like a capture's: a dim noisy background and a bright block (the hardest and the easiest)."""
    rng = np.random.default_rng(seed)
    frames = np.clip(rng.normal(13, 2.2, (count, *shape)), 0, 255).astype(np.uint8)
    frames[:, 10:20, 30:50] = 240
    return frames


def _written_codec(path):
    with av.open(str(path)) as container:
        return container.streams.video[0].codec_context.name


@pytest.mark.parametrize(
    "name, codec, written",
    [
        ("auto.avi", "auto", "magicyuv"),
        ("auto.mov", "auto", "magicyuv"),
        ("auto.mkv", "auto", "ffv1"),
        ("auto.mp4", "auto", "ffv1"),
        ("ffv1.avi", "ffv1", "ffv1"),
        ("magicyuv.mov", "magicyuv", "magicyuv"),
    ],
)
def test_every_codec_is_lossless_to_the_bit(tmp_path, name, codec, written):
    frames = _noisy()
    with VideoWriter(tmp_path / name, frames.shape[1:], np.uint8, 165.0, codec=codec) as writer:
        for image in frames:
            writer.write(image)
    assert writer.codec == written and _written_codec(tmp_path / name) == written
    np.testing.assert_array_equal(np.stack(list(video_frames(tmp_path / name))), frames)
    assert video_rate(tmp_path / name) == pytest.approx(165.0)


def test_deep_frames_go_to_ffv1_and_magicyuv_refuses_them(tmp_path):
    with VideoWriter(tmp_path / "deep.avi", (8, 8), np.uint16, 30.0) as writer:
        writer.write(np.full((8, 8), 3000, np.uint16))
    assert writer.codec == "ffv1"
    with pytest.raises(CaptureError, match="'magicyuv' writes 8-bit frames"):
        VideoWriter(tmp_path / "deep2.avi", (8, 8), np.uint16, 30.0, codec="magicyuv")
    assert not (tmp_path / "deep2.avi").exists()


def test_a_codec_the_container_does_not_take_is_refused_naming_both(tmp_path):
    with pytest.raises(CaptureError, match=r"x.mkv'.*codec 'magicyuv' does not go into matroska.*use ffv1"):
        VideoWriter(tmp_path / "x.mkv", (8, 8), np.uint8, 30.0, codec="magicyuv")
    assert not (tmp_path / "x.mkv").exists()
    with pytest.raises(CaptureError, match="codec must be one of auto, magicyuv, ffv1, got 'h264'"):
        VideoWriter(tmp_path / "y.avi", (8, 8), np.uint8, 30.0, codec="h264")
    assert set(CODECS) == {"auto", "magicyuv", "ffv1"}


def test_an_avi_faster_than_its_muxer_keeps_is_refused_before_a_frame(tmp_path):
    with pytest.raises(CaptureError, match=r"at most 1000 frames/s, these are 1500.*\.mov"):
        VideoWriter(tmp_path / "roi.avi", (8, 8), np.uint8, 1500.0)
    assert not (tmp_path / "roi.avi").exists()
    # The same rate into a container that keeps it.
    with VideoWriter(tmp_path / "roi.mov", (8, 8), np.uint8, 1500.0) as writer:
        for k in range(3):
            writer.write(np.full((8, 8), k, np.uint8))
    assert [int(image[0, 0]) for image in video_frames(tmp_path / "roi.mov")] == [0, 1, 2]
