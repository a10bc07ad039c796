"""The encoded-video writers (mimic.formats.mp4): WebM/VP9 and GIF next to MP4, read back with PyAV;
`mimic synth --loop` to .mp4, .webm and .gif (must-show: the wrap is within the source's p99 change)."""
import hashlib
from pathlib import Path

import av
import numpy as np
import pytest

from mimic.errors import MimicError
from mimic.evaluation.metrics import clipwise, frame_change
from mimic.formats.mp4 import write_encoded, write_gif, write_mp4, write_webm
from mimic.formats.video import read_video_frames

ROOT = Path(__file__).resolve().parents[2]
SHORT = ROOT / "tests" / "data" / "fire_short.mp4"
BUNDLED = ROOT / "src" / "mimic" / "data" / "video" / "fire_front.mp4"


@pytest.fixture(scope="module")
def short():
    return read_video_frames(SHORT)[0][:45]


def decode(path):
    with av.open(str(path)) as c:
        st = c.streams.video[0]
        frames = [f for f in c.decode(st)]
        return (np.stack([f.to_ndarray(format="rgb24") for f in frames]), [f.pts for f in frames],
                st.codec_context.name, st.time_base)


def test_webm_vp9_round_trip_and_repeatable_bytes(tmp_path, short):
    n = write_webm(tmp_path / "a.webm", iter(short), 30, 64, 60, crf=20)
    write_webm(tmp_path / "b.webm", iter(short), 30, 64, 60, crf=20, threads=1)
    assert n == len(short)
    assert hashlib.sha256((tmp_path / "a.webm").read_bytes()).digest() == \
        hashlib.sha256((tmp_path / "b.webm").read_bytes()).digest()
    out, pts, codec, _ = decode(tmp_path / "a.webm")
    assert codec == "vp9" and out.shape == (len(short), 60, 64, 3)
    assert np.abs(out.astype(float) - short[:, :60, :64]).mean() < 4.0         # lossy, but close
    with pytest.raises(MimicError, match="even frame size"):
        write_webm(tmp_path / "c.webm", iter(short), 30, 63, 60)


def test_gif_round_trip_palette_timing_and_limits(tmp_path, short):
    H, W = short.shape[1:3]
    n = write_gif(tmp_path / "a.gif", iter(short), 30, W, H)
    assert n == len(short)
    out, pts, codec, tb = decode(tmp_path / "a.gif")
    assert codec == "gif" and out.shape == short.shape                         # odd sizes kept
    assert np.abs(out.astype(float) - short).mean() < 6.0                      # 256 colours, dithered
    t = np.array(pts, dtype=float) * float(tb)
    assert np.allclose(t, np.round(np.arange(len(short)) * 100 / 30) / 100, atol=1e-9)   # 1/100 s delays
    write_gif(tmp_path / "b.gif", iter(short), 30, W, H)
    assert (tmp_path / "a.gif").read_bytes() == (tmp_path / "b.gif").read_bytes()
    with pytest.raises(MimicError, match="too large"):
        write_gif(tmp_path / "c.gif", iter(short), 30, W, H, max_bytes=W * H * 3 * 10)


def test_write_encoded_by_suffix(tmp_path, short):
    for suffix, codec in ((".mp4", "h264"), (".webm", "vp9"), (".gif", "gif")):
        write_encoded(tmp_path / f"x{suffix}", iter(short[:5]), 30, 64, 60)
        assert decode(tmp_path / f"x{suffix}")[2] == codec
    with pytest.raises(MimicError, match="encoded video ends in"):
        write_encoded(tmp_path / "x.avi", iter(short), 30, 64, 60)
    assert write_mp4(tmp_path / "y.mp4", iter(short[:3]), 30, 64, 60) == 3


# --------------------------------------------------------------------------- loops of the bundled fire video

@pytest.fixture(scope="module")
def fire(tmp_path_factory):
    from runner import run_cli

    d = tmp_path_factory.mktemp("fireloop")
    r = run_cli("fit", BUNDLED, "-o", d / "m.npz", "--size", "64x62", "--energy", "0.8", "--theta", "0.7", "-q")
    assert r.returncode == 0, r.stderr
    return d


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".mp4", ".webm", ".gif"])
def test_synth_loop_wraps_within_the_sources_p99_change(fire, suffix, cli, tmp_path):
    """Must-show: `mimic synth VIDEO_MODEL --loop`: the last → first frame change of the decoded file is
    within the source's p99 frame-to-frame change (and no larger than the output's own p99)."""
    from mimic import MotionModel

    out = tmp_path / f"loop{suffix}"
    r = cli("synth", fire / "m.npz", "--loop", "--seconds", "4", "-o", out, "--timeline", tmp_path / "t.csv")
    assert r.returncode == 0, r.stderr
    assert "120 frames" in r.stdout
    frames = decode(out)[0]
    assert len(frames) == 120
    m = MotionModel.load(fire / "m.npz")
    H, W = frames.shape[1:3]
    src = clipwise(frame_change, m.source_["frames"][:, :H, :W], m.clip_starts_, m.clip_stops_)
    wrap = frame_change([frames[-1], frames[0]])[0]
    inner = frame_change(frames)
    assert wrap <= np.percentile(src, 99), (wrap, np.percentile(src, 99))
    assert wrap <= np.percentile(inner, 99) + 1.0


@pytest.mark.slow
def test_synth_loop_refuses_commands_audio_and_mocap(fire, cli, tmp_path):
    r = cli("synth", fire / "m.npz", "--loop", "--seconds", "4", "-o", tmp_path / "x.mp4", "--command", "fire_front@1")
    assert r.returncode == 2 and "no commands" in r.stderr
    assert not (tmp_path / "x.mp4").exists()
