"""Compact video models: the video stored as its file (or as uint8 frames), no PCA basis for wide frames,
``--reference-sources``; the model round-trips to the same synthesized bytes.

Runs on a fresh clone: the bundled fire_front.mp4 and tests/data/fire_short.mp4 only.
"""
import hashlib
import json
import shutil
import zipfile
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from mimic import MotionModel
from mimic.errors import MimicError
from mimic.formats import read_inputs
from mimic.formats.mp4 import write_mp4
from mimic.formats.video import read_video_frames
from mimic.modelfile import WIDE_FEATURES

pytest.importorskip("av")

DATA = Path(__file__).parents[1] / "data"
SHORT = DATA / "fire_short.mp4"                      # 240 frames, 64x60, 30 fps
BUNDLED = Path(str(resources.files("mimic") / "data" / "video" / "fire_front.mp4"))
WIDE = (48, 32)                                      # 4608 features > WIDE_FEATURES: the basis is not stored


def members(path: Path) -> dict:
    with zipfile.ZipFile(path) as z:
        return {i.filename[:-4]: i for i in z.infolist()}


def sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def fit(paths, size=WIDE, **kw):
    return MotionModel(seed=0, energy=0.9).fit(read_inputs(paths, size=size, **kw))


def synth_bytes(model: MotionModel, out: Path, seed=3, seconds=4) -> bytes:
    timeline = model.synthesize(seconds=seconds, seed=seed)
    model.render(timeline, out)
    return out.read_bytes()


@pytest.fixture(scope="module")
def short_copy(tmp_path_factory):
    d = tmp_path_factory.mktemp("src")
    return Path(shutil.copy(SHORT, d / "clip.mp4"))


def test_round_trip_gives_the_same_frames_and_the_same_video_bytes(short_copy, tmp_path):
    m = fit([short_copy])
    assert m.n_features_ > WIDE_FEATURES
    before = synth_bytes(m, tmp_path / "a.mp4")
    m.save(tmp_path / "m.npz")
    z = members(tmp_path / "m.npz")
    assert "pca_components" not in z and "source/frames" not in z
    with np.load(tmp_path / "m.npz") as f:
        assert f["source/encoded"].tobytes() == short_copy.read_bytes()
        # nothing pixel-sized is stored as floats: the largest float array is Z (frames x pose dims)
        assert all(f[k].dtype.kind != "f" or f[k].size <= f["Z"].size for k in f.files)
    short_copy.rename(short_copy.with_suffix(".gone"))          # embedded: the input is not needed
    try:
        back = MotionModel.load(tmp_path / "m.npz")
    finally:
        short_copy.with_suffix(".gone").rename(short_copy)
    np.testing.assert_array_equal(back.source_["frames"], m.source_["frames"])
    assert back.pose_space_.components_ is None
    assert synth_bytes(back, tmp_path / "b.mp4") == before
    with pytest.raises(MimicError, match="basis was not stored"):
        back.pose_space_.transform(np.zeros((1, m.n_features_), np.float32))


def test_narrow_frames_keep_their_basis(short_copy, tmp_path):
    m = fit([short_copy], size=(16, 12))
    m.save(tmp_path / "m.npz")
    back = MotionModel.load(tmp_path / "m.npz")
    np.testing.assert_array_equal(back.pose_space_.components_, m.pose_space_.components_)


@pytest.mark.slow
def test_several_clips_and_an_image_folder(short_copy, tmp_path):
    """Two videos are stored as their files, one after the other; a folder as its uint8 frames."""
    frames = read_video_frames(short_copy, size=WIDE)[0]
    folder = tmp_path / "pngs"
    folder.mkdir()
    from PIL import Image
    for i, f in enumerate(frames[:30]):
        Image.fromarray(f).save(folder / f"{i}.png")
    other = tmp_path / "other.mp4"
    write_mp4(other, frames[::-1], 30.0, *WIDE)                 # a second, different video file
    m = fit([short_copy, folder, other], fps=30.0)
    before = synth_bytes(m, tmp_path / "a.mp4", seconds=6)
    m.save(tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz") as f:
        assert f["source/encoded"].tobytes() == short_copy.read_bytes() + other.read_bytes()
        assert f["source/frames"].shape == (30, WIDE[1], WIDE[0], 3) and f["source/frames"].dtype == np.uint8
        meta = json.loads(f["meta_json"].tobytes())
    assert [c["stored"] for c in meta["source_meta"]["clips"]] == ["encoded", "frames", "encoded"]
    back = MotionModel.load(tmp_path / "m.npz")
    np.testing.assert_array_equal(back.source_["frames"], m.source_["frames"])
    assert synth_bytes(back, tmp_path / "b.mp4", seconds=6) == before


def test_a_video_changed_after_reading_is_stored_as_frames(tmp_path):
    src = Path(shutil.copy(SHORT, tmp_path / "v.mp4"))
    m = fit([src])
    src.write_bytes(b"not the video any more")
    m.save(tmp_path / "m.npz")
    z = members(tmp_path / "m.npz")
    assert "source/encoded" not in z and "source/frames" in z
    np.testing.assert_array_equal(MotionModel.load(tmp_path / "m.npz").source_["frames"], m.source_["frames"])


def test_other_pixels_on_decoding_warn_but_load(short_copy, tmp_path, capsys):
    m = fit([short_copy])
    m.source_meta_["clips"][0]["frames_sha256"] = "0" * 64
    m.save(tmp_path / "m.npz")
    back = MotionModel.load(tmp_path / "m.npz")
    assert "decodes to slightly different pixels" in capsys.readouterr().err
    np.testing.assert_array_equal(back.source_["frames"], m.source_["frames"])


def test_a_clip_that_decodes_to_other_frames_is_refused(short_copy, tmp_path):
    m = fit([short_copy])
    m.save(tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz") as f:
        data = {k: f[k] for k in f.files}
    meta = json.loads(data["meta_json"].tobytes())
    clip = meta["source_meta"]["clips"][0]
    clip["read_fps"] = 15.0                        # decoded again at half the rate: half the frames
    data["meta_json"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    np.savez(tmp_path / "bad.npz", **data)
    with pytest.raises(MimicError, match=r"^bad.npz: clip.mp4 decodes to 120 frames, not the 240"):
        MotionModel.load(tmp_path / "bad.npz")


# --------------------------------------------------------------------------- --reference-sources

@pytest.mark.slow
def test_reference_sources(cli, tmp_path):
    src = Path(shutil.copy(SHORT, tmp_path / "in.mp4"))
    embedded, ref = tmp_path / "e.npz", tmp_path / "r.npz"
    args = ["--size", "48x32", "--energy", "0.9", "-q"]
    assert cli("fit", src, "-o", embedded, *args).returncode == 0
    r = cli("fit", src, "-o", ref, "--reference-sources", *args)
    assert r.returncode == 0, r.stderr
    assert "source/encoded" not in members(ref) and "source/frames" not in members(ref)
    assert ref.stat().st_size < embedded.stat().st_size - src.stat().st_size * 0.9
    outs = {}
    for name, model in (("e", embedded), ("r", ref)):
        o = tmp_path / f"{name}.mp4"
        r = cli("synth", model, "-o", o, "--seconds", 3, "--seed", 5, "-q")
        assert r.returncode == 0, r.stderr
        outs[name] = sha(o)
    assert outs["e"] == outs["r"]

    # moved with the model into another folder: found beside it
    away = tmp_path / "away"
    away.mkdir()
    shutil.copy(ref, away / "r.npz")
    src.rename(away / "in.mp4")
    r = cli("synth", away / "r.npz", "-o", away / "o.mp4", "--seconds", 3, "--seed", 5, "-q")
    assert r.returncode == 0, r.stderr and sha(away / "o.mp4") == outs["r"]

    # missing
    (away / "in.mp4").rename(tmp_path / "elsewhere.mp4")
    r = cli("synth", away / "r.npz", "-o", tmp_path / "x.mp4", "--seconds", 3)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "in.mp4 is missing" in r.stderr, r.stderr
    assert not (tmp_path / "x.mp4").exists()

    # changed (same size, one byte different)
    data = bytearray((tmp_path / "elsewhere.mp4").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (away / "in.mp4").write_bytes(bytes(data))
    r = cli("info", away / "r.npz")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "has changed since the fit (SHA-256" in r.stderr


def test_reference_sources_is_for_video_only(cli, tmp_path):
    bvh = Path(str(resources.files("mimic") / "data" / "cmu")).glob("*.bvh")
    r = cli("fit", next(bvh), "-o", tmp_path / "m.npz", "--reference-sources", "-q")
    assert r.returncode == 2 and "video inputs only" in r.stderr and not (tmp_path / "m.npz").exists()


# --------------------------------------------------------------------------- sizes

@pytest.mark.slow
def test_bundled_fire_model_is_at_most_10_mb(cli, tmp_path):
    m = tmp_path / "fire.npz"
    r = cli("fit", BUNDLED, "-o", m, "-q")
    assert r.returncode == 0, r.stderr
    assert m.stat().st_size <= 10e6, m.stat().st_size


@pytest.mark.slow
def test_a_3000_frame_video_model_is_at_most_5x_the_video(tmp_path):
    """3,000 frames made from the bundled fire (played forward and back), fitted with default options."""
    frames = read_video_frames(BUNDLED, size=(64, 62))[0]
    n = len(frames)
    order = [i % (2 * n - 2) for i in range(3000)]
    order = [i if i < n else 2 * n - 2 - i for i in order]
    video = tmp_path / "v3000.mp4"
    write_mp4(video, (frames[i] for i in order), 30.0, 64, 62)
    m = MotionModel(seed=0).fit(read_inputs([video]))
    assert m.Z_.shape[0] == 3000
    m.save(tmp_path / "m.npz")
    ratio = (tmp_path / "m.npz").stat().st_size / video.stat().st_size
    assert ratio <= 5.0, ratio


def test_reversed_clips_are_stored_once(short_copy, tmp_path):
    """``--reverse`` adds each clip played backwards; the model stores the video once and rebuilds the rest."""
    m = fit([short_copy], reverse=True)
    assert m.clip_names_ == ["clip", "clip~reversed"]
    before = synth_bytes(m, tmp_path / "a.mp4")
    m.save(tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz") as f:
        assert f["source/encoded"].tobytes() == short_copy.read_bytes() and "source/frames" not in f.files
    back = MotionModel.load(tmp_path / "m.npz")
    np.testing.assert_array_equal(back.source_["frames"], m.source_["frames"])
    np.testing.assert_array_equal(back.source_["frames"][240:], m.source_["frames"][:240][::-1])
    assert synth_bytes(back, tmp_path / "b.mp4") == before


@pytest.mark.parametrize("suffix, stages", [(".mp4", ["rendering and encoding MP4"]),
                                            (".gif", ["rendering GIF frames", "encoding GIF"])])
def test_render_progress_counts_every_frame_and_changes_no_byte(short_copy, tmp_path, suffix, stages):
    m = fit([short_copy], size=(16, 14))
    tl = m.synthesize(seconds=3, seed=1)
    calls = []
    m.render(tl, tmp_path / f"a{suffix}")
    m.render(tl, tmp_path / f"b{suffix}", progress=lambda s, d=None, t=None: calls.append((s, d, t)))
    assert sha(tmp_path / f"a{suffix}") == sha(tmp_path / f"b{suffix}")
    assert list(dict.fromkeys(s for s, _, _ in calls)) == stages
    for stage in stages:
        assert [d for s, d, _ in calls if s == stage and d is not None] == list(range(1, len(tl) + 1))
        assert {t for s, d, t in calls if s == stage and d is not None} == {len(tl)}


@pytest.mark.slow
def test_lazily_read_videos_join_without_decoding_and_show_the_same_frames(tmp_path):
    """Two videos read lazily (frames left in their files) join into one frame set whose payload is still
    lazy; every frame it shows is the eagerly read one, and a model fits on it."""
    from mimic import MotionModel
    from mimic.formats import read_inputs
    from mimic.formats.video import LazyFrames, read_video_lazily
    from mimic.frames import concat_clips

    data = Path(__file__).resolve().parents[2] / "src" / "mimic" / "data" / "video"
    paths = [data / "water_stream_mdn_cc0.webm", data / "flower_bloom_mdn_cc0.webm"]
    lazy = concat_clips([read_video_lazily(p, size=(24, 16)) for p in paths])
    frames = lazy.source["frames"]
    assert isinstance(frames, LazyFrames) and not frames._cache             # nothing decoded by the join
    eager = read_inputs(paths, size=(24, 16))
    assert len(frames) == eager.n_frames and list(lazy.clip_stops) == list(eager.clip_stops)
    for i in (0, int(eager.clip_stops[0]) - 1, int(eager.clip_stops[0]), eager.n_frames - 1):
        np.testing.assert_array_equal(frames[i], eager.source["frames"][i])
    m = MotionModel(seed=0, energy=0.9).fit(lazy)
    assert m.info()["frames"] == eager.n_frames
