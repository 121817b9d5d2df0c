"""`vlcpose render`'s video codec (--codec): what it writes, and what it refuses."""

import av
import numpy as np
import pytest

import vlcpose
from vlcpose.cli.commands import main
from vlcpose.io import load_capture
from vlcpose.paper import demo
from vlcpose.sim import look_at
from vlcpose.sim.render import render_frames
from vlcpose.vlc import encode

CAMERA = vlcpose.Camera(300.0, 300.0, 79.5, 59.5, 160, 120)
LUMINAIRE = vlcpose.Luminaire.rectangle(0.5, 0.4, (2.5, 2.5, 3.0))


@pytest.fixture
def small_scene(monkeypatch):
    """`render`'s bundled scene made small: 12 full frames of 160 x 120 at 165 fps (an .avi's rate)."""

    def small(seed=1, seconds=None, mode="leds", roi=True):
        position = np.array([2.55, 2.46, 1.0])
        pose = vlcpose.Pose(look_at(position[None], LUMINAIRE.center[None], np.array([0.3]))[0], position)
        times = np.arange(12) / 165.0
        return render_frames(CAMERA, LUMINAIRE, pose, times, encode(LUMINAIRE, 5), 66.0, mode=mode, seed=seed)

    monkeypatch.setattr(demo, "default_rendering", small)
    return small


def _codec(path):
    with av.open(str(path)) as container:
        return container.streams.video[0].codec_context.name


@pytest.mark.parametrize(
    "flags, written", [([], "magicyuv"), (["--codec", "magicyuv"], "magicyuv"), (["--codec", "ffv1"], "ffv1")]
)
def test_codec_chooses_what_the_video_holds_and_both_are_lossless(tmp_path, small_scene, flags, written):
    out = tmp_path / "cap.avi"
    assert main(["render", "--out", str(out), "--full-frames", "--quiet", *flags]) == 0
    assert _codec(out) == written
    rendering = small_scene()
    np.testing.assert_array_equal(load_capture(out).frames, np.stack(list(rendering.frames)))


def test_codec_is_refused_where_it_cannot_apply(tmp_path, small_scene, capsys):
    assert main(["render", "--out", str(tmp_path / "c.npz"), "--codec", "ffv1", "--quiet"]) == 2
    assert "--codec chooses a video's codec: --out must be a video" in capsys.readouterr().err
    assert main(["render", "--out", str(tmp_path / "c.mkv"), "--codec", "magicyuv", "--quiet"]) == 2
    assert "codec 'magicyuv' does not go into matroska" in capsys.readouterr().err
    assert not (tmp_path / "c.mkv").exists() and not (tmp_path / "c.npz").exists()
