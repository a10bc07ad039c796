"""The video adapter: reading (PyAV, image folders), features, rendering, CLI, bad inputs, determinism.

Runs on a fresh clone: it uses only the bundled fire_front.mp4 (MIT) and tests/data clips cut from it.
"""
import hashlib
import shutil
import subprocess
import sys
from fractions import Fraction
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from mimic.errors import MimicError
from mimic.formats import Source, adapter_for_path, read_inputs
from mimic.formats.mp4 import write_mp4
from mimic.formats.video import (VideoAdapter, compose_frames, frames_to_features, parse_size,
                                 probe_video, read_image_folder, read_video_frames)
from mimic.timeline import Timeline

av = pytest.importorskip("av")

DATA = Path(__file__).parents[1] / "data"
SHORT = DATA / "fire_short.mp4"                      # 240 real frames, 64x60, 30 fps
BUNDLED = Path(str(resources.files("mimic") / "data" / "video" / "fire_front.mp4"))   # 720 frames, 128x122


@pytest.fixture(scope="module")
def short():
    frames, fps, meta = read_video_frames(SHORT)
    return frames


def write_video(path, frames, fps=30, codec="libx264", faststart=True):
    """Encode real frames with PyAV (test helper; not the code under test)."""
    opts = {"movflags": "+faststart"} if faststart and str(path).endswith(".mp4") else {}
    oc = av.open(str(path), "w", options=opts)
    st = oc.add_stream(codec, rate=fps)
    st.width, st.height, st.pix_fmt = frames.shape[2], frames.shape[1], "yuv420p"
    for i, img in enumerate(frames):
        vf = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")
        vf.pts, vf.time_base = i, Fraction(1, fps)
        for p in st.encode(vf):
            oc.mux(p)
    for p in st.encode():
        oc.mux(p)
    oc.close()
    return Path(path)


def decode(path):
    with av.open(str(path)) as c:
        return np.stack([f.to_ndarray(format="rgb24") for f in c.decode(c.streams.video[0])])


def make_timeline(n_src, pos, prev=None, blend=None, fps=30.0, clip_stops=None):
    pos = np.asarray(pos, dtype=np.float64)
    T = len(pos)
    prev = np.full(T, np.nan) if prev is None else np.asarray(prev, dtype=np.float64)
    blend = np.zeros(T, np.float32) if blend is None else np.asarray(blend, dtype=np.float32)
    stops = np.array([n_src] if clip_stops is None else clip_stops)
    starts = np.concatenate([[0], stops[:-1]])
    return Timeline(fps=fps, pos=pos, prev_pos=prev, blend=blend, cluster=np.zeros(T, np.int32),
                    label=np.zeros(T, np.int32), command=np.full(T, -1, np.int32), label_names=["x"],
                    clip_names=[f"c{i}" for i in range(len(stops))], clip_starts=starts, clip_stops=stops)


def no_temp_files(folder: Path) -> bool:
    return not [p for p in folder.iterdir() if p.name.startswith(".")]


# --------------------------------------------------------------------------- registry / data

def test_registry_and_bundled_data():
    assert isinstance(adapter_for_path("a.MP4"), VideoAdapter)
    for s in (".avi", ".mpg", ".mpeg", ".mov", ".mkv", ".webm", ".gif"):
        assert adapter_for_path("x" + s).name == "video"
    assert adapter_for_path("out.mp4", output=True).name == "video"
    assert isinstance(adapter_for_path(DATA), VideoAdapter)          # a folder: image sequence
    assert BUNDLED.is_file() and BUNDLED.stat().st_size < 2_000_000
    lic = BUNDLED.with_name("fire_front.LICENSE.txt")
    assert "MIT License" in lic.read_text() and "Daryn Sagel" in lic.read_text()
    assert "fire_front" in (BUNDLED.parent / "README.md").read_text()
    assert SHORT.stat().st_size < 200_000


def test_mocap_users_never_import_av():
    code = ("import sys, mimic.formats as f; f.adapter_for_path('x.bvh'); f.adapter_for_path('x.mp4'); "
            "import mimic.inputs.quantise; assert 'av' not in sys.modules, 'av imported'; "
            "assert 'PIL' not in sys.modules, 'PIL imported'")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


# --------------------------------------------------------------------------- reading

def test_read_video_frames_and_features(short):
    fs = VideoAdapter().read(SHORT)
    assert fs.format == "video" and fs.fps == 30.0 and fs.n_frames == 240
    fr = fs.source["frames"]
    assert fr.shape == (240, 60, 64, 3) and fr.dtype == np.uint8
    np.testing.assert_array_equal(fr, short)
    assert fs.features.dtype == np.float32 and fs.features.shape == (240, 60 * 64 * 3)
    np.testing.assert_allclose(fs.features, fr.reshape(240, -1) / 255.0, atol=1e-7)
    assert fs.label_names == ["fire_short"] and np.all(fs.labels == 0)
    assert fs.source_meta["width"] == 64 and fs.source_meta["height"] == 60
    assert fs.source_meta["codec"] == "h264" and fs.source_meta["kind"] == "video"
    # the frames are real, not constant
    assert np.abs(np.diff(fr.astype(np.int16), axis=0)).mean() > 1


def test_frames_to_features_blockwise_matches_direct(short):
    f = frames_to_features(short, block=7)
    np.testing.assert_array_equal(f, (short.reshape(len(short), -1) * np.float32(1 / 255)).astype(np.float32))
    assert f.min() >= 0 and f.max() <= 1


def test_resize_option_and_size_parsing(short):
    fs = VideoAdapter().read(SHORT, size="33x21")
    assert fs.source["frames"].shape == (240, 21, 33, 3) and fs.features.shape[1] == 21 * 33 * 3
    assert VideoAdapter().read(SHORT, size=(32, 30)).source["frames"].shape[1:3] == (30, 32)
    small = fs.source["frames"].astype(np.float64)
    # area averaging: the small frames' mean brightness matches the original's
    assert abs(small.mean() - short.mean()) < 2.0
    assert parse_size("185x140") == (185, 140) and parse_size(" 64 X 48 ") == (64, 48)
    for bad in ["185", "x140", "0x10", "10x1", "9000x10", "axb"]:
        with pytest.raises(MimicError):
            parse_size(bad)


def test_fps_resampling_picks_nearest_frames(short):
    f15, fps, _ = read_video_frames(SHORT, fps=15)
    assert fps == 15 and len(f15) == 120
    np.testing.assert_array_equal(f15, short[::2])
    f10, _, _ = read_video_frames(SHORT, fps=10)
    np.testing.assert_array_equal(f10, short[::3])
    f12, _, _ = read_video_frames(SHORT, fps=12)                 # 2.5 source frames per output frame
    k = np.arange(len(f12))
    assert len(f12) == int(np.floor(239 / 30 * 12)) + 1
    np.testing.assert_array_equal(f12, short[np.floor(2.5 * k + 0.5).astype(int)])
    f60, _, _ = read_video_frames(SHORT, fps=60)                 # each frame shown twice
    assert len(f60) == 479
    np.testing.assert_array_equal(f60[::2], short)
    np.testing.assert_array_equal(f60[1::2], short[1:])
    same, fps, _ = read_video_frames(SHORT, fps=30.0)
    assert fps == 30.0 and len(same) == 240


@pytest.mark.parametrize("ext,codec", [(".mkv", "libx264"), (".avi", "mpeg4"), (".webm", "libvpx-vp9"),
                                       (".mov", "libx264"), (".mpg", "mpeg1video")])
def test_other_containers(tmp_path, short, ext, codec):
    if codec not in av.codecs_available:
        pytest.skip(f"{codec} not in this PyAV build")
    p = write_video(tmp_path / f"clip{ext}", short[:30], codec=codec)
    fs = VideoAdapter().read(p)
    assert fs.n_frames == 30 and fs.fps == 30.0
    assert np.abs(fs.source["frames"].astype(int) - short[:30]).mean() < 16     # lossy codecs, same picture


def test_gif_input(tmp_path, short):
    from PIL import Image
    ims = [Image.fromarray(f) for f in short[:12]]
    ims[0].save(tmp_path / "flame.gif", save_all=True, append_images=ims[1:], duration=40, loop=0)
    fs = VideoAdapter().read(tmp_path / "flame.gif")
    assert fs.n_frames == 12 and abs(fs.fps - 25) < 1e-6 and fs.source["frames"].shape[1:] == (60, 64, 3)


def test_image_folder_natural_order_and_fps(tmp_path, short):
    from PIL import Image
    folder = tmp_path / "seq"
    folder.mkdir()
    for i in range(12):                                    # frame_2 must come before frame_10
        Image.fromarray(short[i]).save(folder / f"frame_{i}.png")
    (folder / "notes.txt").write_text("not a frame")
    (folder / ".hidden.png").write_bytes(b"junk")
    fs = VideoAdapter().read(folder)
    np.testing.assert_array_equal(fs.source["frames"], short[:12])     # PNG is lossless
    assert fs.fps == 25.0 and fs.source_meta["kind"] == "images" and fs.label_names == ["seq"]
    assert VideoAdapter().read(folder, fps=12).fps == 12.0
    fs = VideoAdapter().read(folder, size="32x30")
    assert fs.source["frames"].shape == (12, 30, 32, 3)
    # JPEG too, and read_inputs accepts the folder
    jf = tmp_path / "jpg"
    jf.mkdir()
    for i in range(9):
        Image.fromarray(short[i]).save(jf / f"{i:03d}.jpg", quality=95)
    fs = read_inputs([jf])
    assert fs.n_frames == 9 and np.abs(fs.source["frames"].astype(int) - short[:9]).mean() < 6


def test_image_folder_errors(tmp_path, short):
    from PIL import Image
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(MimicError, match="no frames"):
        read_image_folder(empty)
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    Image.fromarray(short[0]).save(mixed / "a.png")
    Image.fromarray(short[1, :30, :40]).save(mixed / "b.png")
    with pytest.raises(MimicError, match="give --size"):
        read_image_folder(mixed)
    assert read_image_folder(mixed, size="20x20")[0].shape == (2, 20, 20, 3)
    (mixed / "c.png").write_bytes(b"not a png")
    with pytest.raises(MimicError, match="c.png: not a readable image"):
        read_image_folder(mixed, size="20x20")


def test_auto_labels_at_read_time(short):
    from mimic.inputs.quantise import brightness_levels, flame_lean
    fs = VideoAdapter().read(SHORT, auto_labels="brightness:3")
    assert set(fs.label_names) <= {"level0", "level1", "level2"}
    want = brightness_levels(short, 3)
    assert [fs.label_names[i] for i in fs.labels] == [f"level{k}" for k in want]
    fs = VideoAdapter().read(SHORT, auto_labels="lean")
    assert [fs.label_names[i] for i in fs.labels] == [("left", "centre", "right")[c] for c in flame_lean(short)]
    with pytest.raises(MimicError, match="auto-labels"):
        VideoAdapter().read(SHORT, auto_labels="sector")
    with pytest.raises(MimicError, match="unknown video option"):
        VideoAdapter().read(SHORT, up="z")


def test_multi_clip_sizes_must_agree(tmp_path, short):
    other = write_video(tmp_path / "other.mp4", short[:40, :40, :48])
    with pytest.raises(MimicError, match="give --size"):
        read_inputs([SHORT, other])
    fs = read_inputs([SHORT, other], size="48x40")
    assert fs.n_clips == 2 and fs.source["frames"].shape == (280, 40, 48, 3)


# --------------------------------------------------------------------------- bad input

@pytest.mark.parametrize("case", ["text", "empty", "truncated_front", "truncated_moov_end", "no_frames"])
def test_bad_inputs_raise_mimic_error(tmp_path, short, case):
    p = tmp_path / "bad.mp4"
    if case == "text":
        p.write_text("this is not a video\n")
    elif case == "empty":
        p.write_bytes(b"")
    elif case == "truncated_front":                        # moov first (faststart): frames missing
        data = SHORT.read_bytes()
        p.write_bytes(data[: len(data) // 2])
    elif case == "truncated_moov_end":                     # moov last: the index is gone
        full = write_video(tmp_path / "full.mp4", short[:60], faststart=False)
        data = full.read_bytes()
        p.write_bytes(data[: len(data) // 2])
    else:                                                  # a container with no video frames
        oc = av.open(str(p), "w")
        st = oc.add_stream("libx264", rate=30)
        st.width, st.height = 64, 60
        oc.start_encoding()
        oc.close()
    with pytest.raises(MimicError) as ei:
        VideoAdapter().read(p)
    msg = str(ei.value)
    assert "bad.mp4" in msg and "\n" not in msg


def test_cli_bad_inputs_exit_2_without_output(cli, tmp_path):
    bad = tmp_path / "bad.mp4"
    data = SHORT.read_bytes()
    bad.write_bytes(data[: len(data) // 3])
    text = tmp_path / "notes.mp4"
    text.write_text("hello")
    empty = tmp_path / "frames"
    empty.mkdir()
    few = tmp_path / "few.mp4"
    write_video(few, read_video_frames(SHORT)[0][:12])
    cases = [
        ([bad, "-o", tmp_path / "m.npz"], "truncated"),
        ([text, "-o", tmp_path / "m.npz"], "not a readable video"),
        ([empty, "-o", tmp_path / "m.npz"], "no frames"),
        ([few, "-o", tmp_path / "m.npz", "--medoids", "20"], "medoids"),
        ([SHORT, "-o", tmp_path / "m.npz", "--size", "64"], "--size"),
        ([SHORT, "-o", tmp_path / "m.npz", "--auto-labels", "tilt"], "--auto-labels"),
        ([tmp_path / "walk.bvh", "-o", tmp_path / "m.npz", "--size", "64x60"], "video inputs only"),
        ([SHORT, "-o", tmp_path / "m.npz", "--auto-labels", "lean", "--labels", tmp_path / "l.csv"], "--labels"),
    ]
    for args, needle in cases:
        r = cli("fit", *args)
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("mimic: error:") and needle in lines[0], r.stderr
        assert not (tmp_path / "m.npz").exists()
    assert no_temp_files(tmp_path)


# --------------------------------------------------------------------------- rendering

def test_compose_frames_copies_and_blends_exactly(short):
    n = len(short)
    pos = [10, 11, 12.5, 40, 41, 42, 43, 100]
    prev = [np.nan, np.nan, np.nan, 13, 14, 15.25, np.nan, np.nan]
    blend = [0, 0, 0, 0.75, 0.5, 0.25, 0, 0]
    tl = make_timeline(n, pos, prev, blend)
    out = list(compose_frames(short, tl))
    assert len(out) == 8 and all(o.dtype == np.uint8 and o.shape == short.shape[1:] for o in out)
    for t in (0, 1, 6, 7):                                  # plain frames: the source frame itself
        assert np.shares_memory(out[t], short) and np.array_equal(out[t], short[int(pos[t])])
    F = short.astype(np.float64)
    np.testing.assert_allclose(out[2], np.rint(0.5 * F[12] + 0.5 * F[13]), atol=1)
    np.testing.assert_allclose(out[3], np.rint(0.25 * F[40] + 0.75 * F[13]), atol=1)
    np.testing.assert_allclose(out[4], np.rint(0.5 * F[41] + 0.5 * F[14]), atol=1)
    np.testing.assert_allclose(out[5], np.rint(0.75 * F[42] + 0.25 * (0.75 * F[15] + 0.25 * F[16])), atol=1)
    assert not np.array_equal(out[3], short[40]) and not np.array_equal(out[3], short[13])


def test_compose_clamps_fractional_positions_inside_clips(short):
    tl = make_timeline(240, [99.5, 100.0], clip_stops=[100, 240])    # 99.5: last frame of clip 0, not 100
    out = list(compose_frames(short, tl))
    np.testing.assert_array_equal(out[0], short[99])
    np.testing.assert_array_equal(out[1], short[100])


def test_render_writes_playable_mp4_of_the_frames(tmp_path, short):
    src = Source("video", 30.0, {"frames": short}, {}, np.array([0]), np.array([240]), ["fire_short"])
    pos = np.r_[np.arange(50, 110), np.arange(20, 80)].astype(float)
    tl = make_timeline(240, pos)
    out = tmp_path / "o.mp4"
    VideoAdapter().render(src, tl, out)
    info = probe_video(out)
    assert info == {"frames": 120, "fps": 30.0, "width": 64, "height": 60, "codec": "h264", "pix_fmt": "yuv420p"}
    got = decode(out).astype(int)
    want = short[pos.astype(int)].astype(int)
    err = np.abs(got - want).mean(axis=(1, 2, 3))
    assert err.max() < 8.0                                 # H.264 at crf 18, 4:2:0 chroma: close to the source
    # and it is not just any fire frame: the matching frame is much closer than a shuffled one
    assert err.mean() * 3 < np.abs(got - want[::-1]).mean()
    assert no_temp_files(tmp_path)
    with av.open(str(out)) as c:
        assert c.format.name.startswith("mov,mp4") and c.streams.video[0].codec_context.name == "h264"


def test_render_odd_size_crops_one_pixel_and_pngs_keep_full_size(tmp_path):
    fs = VideoAdapter().read(SHORT, size="45x31")
    frames = fs.source["frames"]
    src = Source.of(fs)
    tl = make_timeline(len(frames), [5, 6, 7, 30, 31], [np.nan, np.nan, np.nan, 8, np.nan], [0, 0, 0, 0.5, 0])
    out, pngs = tmp_path / "odd.mp4", tmp_path / "pngs"
    VideoAdapter().render(src, tl, out, frames_dir=pngs)
    info = probe_video(out)
    assert (info["width"], info["height"], info["frames"]) == (44, 30, 5)
    from PIL import Image
    files = sorted(pngs.iterdir())
    assert [f.name for f in files] == [f"frame_{i:06d}.png" for i in range(5)]
    want = list(compose_frames(frames, tl))
    for f, w in zip(files, want):
        a = np.asarray(Image.open(f))
        assert a.shape == (31, 45, 3)
        np.testing.assert_array_equal(a, w)
    got = decode(out).astype(int)
    assert np.abs(got - np.stack(want)[:, :30, :44].astype(int)).mean() < 8
    assert no_temp_files(tmp_path)


def test_render_fractional_fps(tmp_path, short):
    src = Source("video", 30.0, {"frames": short}, {}, np.array([0]), np.array([240]), ["c"])
    tl = make_timeline(240, np.arange(30).astype(float), fps=30000 / 1001)
    VideoAdapter().render(src, tl, tmp_path / "ntsc.mp4")
    with av.open(str(tmp_path / "ntsc.mp4")) as c:
        assert c.streams.video[0].average_rate == Fraction(30000, 1001)


def test_render_errors_leave_nothing(tmp_path, short):
    src = Source("video", 30.0, {"frames": short}, {}, np.array([0]), np.array([240]), ["c"])
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "keep.txt").write_text("x")
    tl = make_timeline(240, [1.0, 2.0])
    with pytest.raises(MimicError, match="new or empty"):
        VideoAdapter().render(src, tl, tmp_path / "a.mp4", frames_dir=busy)
    with pytest.raises(MimicError, match="frames the model does not have"):
        VideoAdapter().render(src, make_timeline(240, [1.0, 400.0]), tmp_path / "a.mp4")
    with pytest.raises(MimicError, match="crf"):
        VideoAdapter().render(src, tl, tmp_path / "a.mp4", crf=99, frames_dir=tmp_path / "new")
    with pytest.raises(MimicError, match="unknown video render option"):
        VideoAdapter().render(src, tl, tmp_path / "a.mp4", audio="x.wav")
    nosrc = Source("video", 30.0, {}, {}, np.array([0]), np.array([240]), ["c"])
    with pytest.raises(MimicError, match="no video frames"):
        VideoAdapter().render(nosrc, tl, tmp_path / "a.mp4")
    assert not (tmp_path / "a.mp4").exists() and not (tmp_path / "new").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy"]


def test_encode_rejects_odd_size(tmp_path, short):
    with pytest.raises(MimicError, match="even"):
        write_mp4(tmp_path / "x.mp4", iter(short[:2]), 30, 63, 60)


# --------------------------------------------------------------------------- CLI end to end

# Small size and 80 % PCA energy keep the fit at a few seconds (the full-size default fit of
# docs/video.md takes about half a minute); theta 0.7 gives this non-repeating fire enough cut points.
FIT_ARGS = ["--size", "64x62", "--energy", "0.8", "--theta", "0.7", "-q"]


@pytest.fixture(scope="module")
def fire_model(tmp_path_factory):
    """`mimic fit` on the bundled fire video."""
    from mimic.cli import main
    d = tmp_path_factory.mktemp("fire")
    model = d / "m.npz"
    old = sys.argv
    sys.argv = ["mimic", "fit", str(BUNDLED), "-o", str(model), *FIT_ARGS]
    try:
        main()
    finally:
        sys.argv = old
    return model


@pytest.mark.slow
def test_cli_fit_synth_bundled_fire(cli, fire_model, tmp_path):
    out, csv, pngs = tmp_path / "out.mp4", tmp_path / "t.csv", tmp_path / "pngs"
    r = cli("synth", fire_model, "-o", out, "--seconds", 20, "--timeline", csv, "--frames", pngs)
    assert r.returncode == 0, r.stderr
    info = probe_video(out)
    assert info["frames"] == round(20 * 30) and (info["width"], info["height"]) == (64, 62)
    assert info["codec"] == "h264" and info["pix_fmt"] == "yuv420p" and info["fps"] == 30.0
    assert len(list(pngs.glob("frame_*.png"))) == 600
    rows = csv.read_text().splitlines()
    assert rows[0].split(",")[:5] == ["frame", "time_s", "source_clip", "source_frame", "blend"]
    assert len(rows) == 601
    head = rows[0].split(",")
    blended = [r for r in rows[1:] if r.split(",")[head.index("blend_frame")] != ""]
    assert len(blended) > 0                               # the timeline shows blended transitions
    src_frames = [int(r.split(",")[3]) for r in rows[1:]]
    assert max(src_frames) < 720 and len(set(src_frames)) > 30
    if shutil.which("ffprobe"):
        p = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
                            "stream=codec_name,width,height,nb_read_frames", "-of", "csv=p=0", str(out)],
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 0 and p.stdout.strip() == "h264,64,62,600"


@pytest.mark.slow
def test_cli_model_is_self_contained_and_deterministic(cli, fire_model, tmp_path):
    with np.load(fire_model, allow_pickle=False) as z:   # the video is embedded as its file
        assert "source/frames" not in z.files and z["source/encoded"].tobytes() == BUNDLED.read_bytes()
    moved = tmp_path / "moved.npz"
    shutil.copy(fire_model, moved)                        # no reference back to the input video
    a, b, c = tmp_path / "a.mp4", tmp_path / "b.mp4", tmp_path / "c.mp4"
    for out, seed in ((a, 3), (b, 3), (c, 4)):
        r = cli("synth", moved, "-o", out, "--seconds", 6, "--seed", seed, "-q")
        assert r.returncode == 0, r.stderr
    digest = lambda p: hashlib.sha256(p.read_bytes()).hexdigest()  # noqa: E731
    assert digest(a) == digest(b)
    np.testing.assert_array_equal(decode(a), decode(b))
    assert digest(a) != digest(c)


@pytest.mark.slow
def test_cli_fit_is_deterministic(cli, fire_model, tmp_path):
    """A second fit with the same arguments and seed gives the same model and the same video bytes."""
    m = tmp_path / "again.npz"
    assert cli("fit", BUNDLED, "-o", m, *FIT_ARGS).returncode == 0
    with np.load(fire_model) as a, np.load(m) as b:
        for k in ("cut_frames", "cut_cluster", "transition", "Z"):
            np.testing.assert_array_equal(a[k], b[k])
    outs = []
    for model in (fire_model, m):
        o = tmp_path / f"{model.stem}.mp4"
        r = cli("synth", model, "-o", o, "--seconds", 4, "--seed", 7, "-q")
        assert r.returncode == 0, r.stderr
        outs.append(o.read_bytes())
    assert outs[0] == outs[1]


def test_cli_synth_frames_errors(cli, fire_model, tmp_path):
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "x").write_text("x")
    r = cli("synth", fire_model, "-o", tmp_path / "o.mp4", "--seconds", 2, "--frames", busy)
    assert r.returncode == 2 and "new or empty" in r.stderr
    assert not (tmp_path / "o.mp4").exists()
    r = cli("synth", fire_model, "-o", tmp_path / "o.bvh", "--seconds", 2)
    assert r.returncode == 2 and ".mp4" in r.stderr
    assert no_temp_files(tmp_path)


@pytest.mark.slow
def test_cli_auto_labels_and_commands(cli, tmp_path):
    m = tmp_path / "m.npz"
    r = cli("fit", BUNDLED, "-o", m, "--size", "48x46", "--energy", "0.8", "--theta", "0.7",
            "--auto-labels", "brightness:2")
    assert r.returncode == 0, r.stderr
    assert "level0" in r.stdout and "level1" in r.stdout
    from mimic.model import MotionModel
    model = MotionModel.load(m)
    assert model.label_names_ == ["level0", "level1"]
    want = [n for n in model.label_names_ if np.any(model.symbol_probs_[model.label_names_.index(n)] > 0)]
    assert want, "no level has a cut point"
    r = cli("synth", m, "-o", tmp_path / "o.mp4", "--seconds", 8, "--command", f"{want[-1]}@0.5", "-q")
    assert r.returncode == 0, r.stderr


# --------------------------------------------------------------------------- --reverse and the bundled CC0 clips

def test_reverse_adds_every_clip_backwards_with_its_labels(tmp_path, short):
    write_video(tmp_path / "a.mp4", short[:40])
    write_video(tmp_path / "b.mp4", short[40:70])
    labels = tmp_path / "l.csv"
    labels.write_text("file,start_s,end_s,label\na.mp4,0,0.5,early\na.mp4,0.5,9,late\n")
    fs = read_inputs([tmp_path / "a.mp4", tmp_path / "b.mp4"], labels_csv=labels, reverse=True)
    assert fs.clip_names == ["a", "b", "a~reversed", "b~reversed"]
    assert fs.clip_stops.tolist() == [40, 70, 110, 140]
    f = fs.source["frames"]
    assert np.array_equal(f[70:110], f[0:40][::-1]) and np.array_equal(f[110:140], f[40:70][::-1])
    assert np.array_equal(fs.features[70:110], fs.features[0:40][::-1])
    names = [fs.label_names[i] for i in fs.labels]
    assert names[:15] == ["early"] * 15 and names[15:40] == ["late"] * 25
    assert names[70:110] == names[0:40][::-1]                 # the reversed clip ends early
    from fixture_models import walk_bvh
    (tmp_path / "w.bvh").write_text(walk_bvh(60, 1.0, 20.0, 5.0))
    with pytest.raises(MimicError, match="video inputs only"):
        read_inputs([tmp_path / "w.bvh"], reverse=True)


def test_bundled_cc0_clips_and_their_provenance():
    root = BUNDLED.parent
    for name, sha in (("water_stream_mdn_cc0.webm", "01d2998c4aadbf5db322694b9e79367cfde88028af24ba2f1753dc39b65ec000"),
                      ("flower_bloom_mdn_cc0.webm", "c6f8a348953395598a9a73b9bab1676436410797bce9f398f4be1531d6e76dda")):
        assert hashlib.sha256((root / name).read_bytes()).hexdigest() == sha       # byte for byte
        src = (root / name.replace(".webm", ".SOURCE.txt")).read_text()
        assert sha in src and "CC0" in src
    assert (root / "mdn_interactive-examples.LICENSE.txt").read_text().startswith("CC0 1.0 Universal")


@pytest.mark.slow
def test_flower_steers_open_and_closed(cli, tmp_path):
    """The bundled flower read with --reverse and its labels: open and bud are reached both ways."""
    import json

    root = BUNDLED.parent
    m = tmp_path / "flower.npz"
    r = cli("fit", root / "flower_bloom_mdn_cc0.webm", "--size", "192x108", "--reverse",
            "--labels", root / "flower_bloom.labels.csv", "-o", m, "-q")
    assert r.returncode == 0, r.stderr
    cmds = [a for c in ("open@0", "bud@5", "open@10", "bud@15") for a in ("--command", c)]
    r = cli("synth", m, "-o", tmp_path / "f.mp4", "--seconds", "20", "--timeline", tmp_path / "f.csv", *cmds, "-q")
    assert r.returncode == 0, r.stderr
    rep = json.loads(cli("evaluate", m, tmp_path / "f.mp4", "--timeline", tmp_path / "f.csv", "--json").stdout)
    lat = [d["latency_s"] for d in rep["responsiveness"]["per_command"]]
    assert all(x is not None and x <= 3.0 for x in lat), lat
    assert rep["responsiveness"]["on_label_share"] > 0.7
