"""Landmark adapter (read, NaN handling, points, render) and the audio-driven face CLI on bundled GRID clips."""
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from runner import run_cli

from mimic import MimicError, Timeline
from mimic.formats import Source, adapter_for_name, adapter_for_path
from mimic.formats.landmarks import CONTOUR44, clean_nan_frames, landmarks_from_timeline, resolve_points

GRID = Path(str(resources.files("mimic") / "data" / "face" / "grid"))
TRAIN = ["bbaf2n", "brbk7n", "lbax4n", "lwbsza", "pwij3p"]
TEST = "sbia1a"


def npz(name):
    return GRID / f"{name}_mediapipe468.npz"


def raw(name):
    with np.load(npz(name)) as z:
        return z["landmarks_px"].astype(np.float64)


def run(*args):
    return run_cli(*args)


# --------------------------------------------------------------------------- reading

def test_registry_picks_landmarks_for_npz_npy_csv():
    for s in ("a.npz", "a.npy", "a.csv"):
        assert adapter_for_path(s).name == "landmarks"
    for s in ("a.npz", "a.csv", "a.mp4"):
        assert s[-4:] in adapter_for_name("landmarks").output_suffixes


def test_read_grid_contour44_features_are_normalised_but_keep_head_motion():
    fs = adapter_for_name("landmarks").read(npz("bbaf2n"))
    assert fs.n_frames == 75 and fs.fps == 25.0 and fs.features.shape == (75, 88)
    assert fs.source["landmarks_px"].shape == (75, 44, 3)
    assert fs.label_names == ["bbaf2n_mediapipe468"] and fs.clip_names == ["bbaf2n_mediapipe468"]
    L = raw("bbaf2n")
    # point 6 is the chin (vertex 152), the last two are the eye-ring centroids
    np.testing.assert_allclose(fs.source["landmarks_px"][:, 6], L[:, 152], atol=1e-4)
    np.testing.assert_allclose(fs.source["landmarks_px"][:, 42], L[:, CONTOUR44[42]].mean(1), atol=1e-3)
    xy = fs.features.reshape(75, 44, 2)
    iod = np.linalg.norm(xy[:, 42] - xy[:, 43], axis=1)
    assert abs(np.median(iod) - 1.0) < 1e-5                  # fixed scale = median inter-ocular distance
    np.testing.assert_allclose(np.median(xy.mean(1), axis=0), 0.0, atol=1e-5)
    # centre and scale are per-clip constants: the chin's motion survives, only rescaled
    moved = xy[:, 6] * fs.source_meta["clips"][0]["scale_px"]
    np.testing.assert_allclose(np.ptp(moved, axis=0), np.ptp(L[:, 152, :2], axis=0), rtol=1e-4)
    assert np.ptp(moved, axis=0).max() > 1.0                  # the head does move a little


def test_points_subsets():
    assert resolve_points(None, 468)[0] == "contour44" and len(resolve_points(None, 468)[1]) == 44
    assert resolve_points(None, 44)[0] == "all"
    name, pts, edges = resolve_points("1, 33,263", 468)
    assert name == "indices" and pts == [[1], [33], [263]] and edges == []
    assert len(resolve_points("all", 468)[1]) == 468
    for bad, msg in (("468", "out of range"), ("1,x", "comma list"), ("1,1", "twice"), (",", "no point")):
        with pytest.raises(MimicError, match=msg):
            resolve_points(bad, 468)
    with pytest.raises(MimicError, match="468 points"):
        resolve_points("contour44", 44)
    with pytest.raises(MimicError, match="468 points"):
        resolve_points("contour44", 477)
    # MediaPipe's refined mesh (478: the 468 vertices, then 10 iris points) is the same mesh
    assert resolve_points(None, 478)[0] == "contour44" and resolve_points("contour44", 478)[1] == [list(v) for v in CONTOUR44]
    e = np.array(resolve_points("contour44", 468)[2])
    assert e.min() >= 0 and e.max() < 42                      # pupils are dots, not joined


def test_a_refined_478_point_track_reads_like_its_468_vertices(tmp_path):
    L = raw("bbaf2n")
    iris = L[:, [33, 133, 159, 145, 160, 263, 362, 386, 374, 387]] + 0.5       # any 10 more points
    p = tmp_path / "refined.npz"
    with np.load(npz("bbaf2n")) as z:
        np.savez(p, **{k: z[k] for k in z.files if k not in ("landmarks_px", "landmarks")},
                 landmarks_px=np.concatenate([L, iris], axis=1))
    a, b = adapter_for_name("landmarks").read(npz("bbaf2n")), adapter_for_name("landmarks").read(p)
    np.testing.assert_array_equal(a.features, b.features)


def test_csv_long_and_wide_and_npy_read_like_the_npz(tmp_path):
    L = raw("brbk7n")[:, :5]                                  # 5 points, x y z
    np.save(tmp_path / "t.npy", L)
    with open(tmp_path / "long.csv", "w") as fh:
        fh.write("frame,point,x,y,z\n")
        for f in range(L.shape[0]):
            for p in range(5):
                fh.write(f"{f},{p},{float(L[f, p, 0])!r},{float(L[f, p, 1])!r},{float(L[f, p, 2])!r}\n")
    with open(tmp_path / "wide.csv", "w") as fh:
        fh.write("frame," + ",".join(f"x{p},y{p}" for p in range(5)) + "\n")
        for f in range(L.shape[0]):
            fh.write(f"{f}," + ",".join(f"{float(L[f, p, 0])!r},{float(L[f, p, 1])!r}" for p in range(5)) + "\n")
    ad = adapter_for_name("landmarks")
    a = ad.read(tmp_path / "t.npy", fps=25)
    b = ad.read(tmp_path / "long.csv", fps=25)
    c = ad.read(tmp_path / "wide.csv", fps=25)
    assert a.source_meta["point_set"] == "all" and a.features.shape == (75, 10)
    np.testing.assert_allclose(a.features, b.features, atol=1e-5)
    np.testing.assert_allclose(a.features, c.features, atol=1e-5)
    assert c.source["landmarks_px"].shape == (75, 5, 2)
    for f in ("t.npy", "long.csv"):
        with pytest.raises(MimicError, match="give --fps"):
            ad.read(tmp_path / f)
    (tmp_path / "bad.csv").write_text("a,b,c\n1,2,3\n")
    with pytest.raises(MimicError, match="unrecognised landmark CSV header"):
        ad.read(tmp_path / "bad.csv", fps=25)
    (tmp_path / "bad2.csv").write_text("frame,point,x,y\n0,0,1,oops\n")
    with pytest.raises(MimicError, match="not a number"):
        ad.read(tmp_path / "bad2.csv", fps=25)
    np.save(tmp_path / "flat.npy", np.zeros((10, 4)))
    with pytest.raises(MimicError, match="n_points, 2 or 3"):
        ad.read(tmp_path / "flat.npy", fps=25)


def test_nan_gaps_interpolated_edges_dropped_long_gap_keeps_longest_stretch(capsys):
    t = np.arange(40, dtype=np.float64)
    X = np.stack([np.stack([t, 2 * t + 1], -1)] * 3, axis=1)   # (40, 3, 2), linear in time
    Y = X.copy()
    Y[:3] = np.nan                    # leading edge
    Y[10:12] = np.nan                 # short gap: filled exactly (linear data)
    Y[20:30] = np.nan                 # long gap
    Y[38:] = np.nan                   # trailing edge
    Z, kept, notes = clean_nan_frames(Y, fps=25.0, max_gap_s=0.12)
    np.testing.assert_array_equal(kept, np.arange(3, 20))     # 3..19 (17 frames) beats 30..37 (8)
    np.testing.assert_allclose(Z, X[3:20])
    assert any("leading" in n for n in notes) and any("longest" in n for n in notes)
    Y2 = X.copy()
    Y2[5, 1, 0] = np.nan              # one coordinate missing makes the frame missing
    Z2, kept2, notes2 = clean_nan_frames(Y2, 25.0)
    np.testing.assert_allclose(Z2, X)
    assert len(kept2) == 40 and notes2
    with pytest.raises(MimicError, match="every frame"):
        clean_nan_frames(np.full((5, 3, 2), np.nan), 25.0)


def test_reader_warns_about_dropped_frames(tmp_path, capsys):
    L = raw("bbaf2n")
    L[:4] = np.nan
    np.savez(tmp_path / "g.npz", landmarks_px=L, fps=25.0)
    fs = adapter_for_name("landmarks").read(tmp_path / "g.npz")
    assert fs.n_frames == 71
    np.testing.assert_allclose(fs.source["frame_time"][0], 4 / 25)
    assert "dropped 4 leading" in capsys.readouterr().err


# --------------------------------------------------------------------------- rendering

def small_source():
    fs = adapter_for_name("landmarks").read(npz("bbaf2n"))
    return Source.of(fs), fs


def test_render_npz_plays_source_frames_in_pixel_units_and_blends_linearly(tmp_path):
    src, fs = small_source()
    T = 10
    pos = np.arange(20, 20 + T, dtype=np.float64)
    pos[3] = 40.5                                  # half-way between frames 40 and 41
    prev = np.full(T, np.nan)
    blend = np.zeros(T, np.float32)
    prev[5], blend[5] = 60.0, 0.25                 # 1/4 of frame 60 blended in
    tl = Timeline(fps=25.0, pos=pos, prev_pos=prev, blend=blend, cluster=np.zeros(T, np.int32),
                  label=np.zeros(T, np.int32), command=np.full(T, -1, np.int32), label_names=["x"],
                  clip_names=["bbaf2n"], clip_starts=np.array([0]), clip_stops=np.array([75]))
    S = fs.source["landmarks_px"].astype(np.float64)
    L = landmarks_from_timeline(src, tl)
    np.testing.assert_allclose(L[0], S[20])
    np.testing.assert_allclose(L[3], 0.5 * S[40] + 0.5 * S[41], atol=1e-4)
    np.testing.assert_allclose(L[5], 0.25 * S[60] + 0.75 * S[25], atol=1e-4)
    ad = adapter_for_name("landmarks")
    ad.render(src, tl, tmp_path / "o.npz")
    with np.load(tmp_path / "o.npz", allow_pickle=False) as z:
        assert z["landmarks_px"].shape == (T, 44, 3) and float(z["fps"]) == 25.0
        np.testing.assert_allclose(z["landmarks_px"], L, atol=1e-3)
        assert str(z["point_set"]) == "contour44" and list(z["frame_size"]) == [360, 288]
    # the output reads back as a landmark input (44 points -> "all")
    back = ad.read(tmp_path / "o.npz")
    assert back.n_frames == T and back.source_meta["point_set"] == "all"
    ad.render(src, tl, tmp_path / "o.csv")
    lines = (tmp_path / "o.csv").read_text().splitlines()
    assert lines[0] == "frame,point,x,y,z" and len(lines) == 1 + T * 44
    np.testing.assert_allclose(ad.read(tmp_path / "o.csv", fps=25).source["landmarks_px"], L, atol=2e-3)


# --------------------------------------------------------------------------- CLI: fit + synth --audio

@pytest.fixture(scope="module")
def face_model(tmp_path_factory):
    d = tmp_path_factory.mktemp("face")
    model = d / "face.npz"
    args = ["fit", *[npz(n) for n in TRAIN]]
    for n in TRAIN:
        args += ["--audio", GRID / f"{n}.wav"]
    r = run(*args, "-o", model, "-q")
    assert r.returncode == 0, r.stderr
    return model


@pytest.mark.slow
def test_cli_fit_and_synth_with_audio_give_mp4_with_matching_audio_and_npz(face_model, tmp_path):
    import av

    from mimic.model import MotionModel

    m = MotionModel.load(face_model)
    assert m.format_ == "landmarks" and m.label_names_[0] == "a00" and len(m.label_names_) == 25
    assert m.source_["audio_centres"].shape == (25, 13)
    assert m.source_meta_["audio"]["mfcc"]["frame_length_ms"] == 20.0
    wav = GRID / f"{TEST}.wav"
    info = sf.info(str(wav))
    dur = info.frames / info.samplerate
    mp4, out_npz, tl = tmp_path / "listener.mp4", tmp_path / "listener.npz", tmp_path / "tl.csv"
    r = run("synth", face_model, "--audio", wav, "-o", mp4, "--timeline", tl)
    assert r.returncode == 0, r.stderr
    with av.open(str(mp4)) as c:
        a = [s for s in c.streams if s.type == "audio"]
        v = [s for s in c.streams if s.type == "video"]
        assert len(a) == 1 and len(v) == 1
        a_dur = float(a[0].duration * a[0].time_base)
        n_video = sum(1 for _ in c.decode(video=0))
    assert abs(a_dur - dur) <= 1 / 25 + 1e-6                  # audio stream lasts as long as the wav
    assert abs(n_video - dur * 25) <= 1                       # and so does the video
    # the timeline carries the audio classes as commands
    rows = tl.read_text().splitlines()
    assert len(rows) == 1 + n_video and any(",a" in r for r in rows[1:])
    r = run("synth", face_model, "--audio", wav, "-o", out_npz)
    assert r.returncode == 0, r.stderr
    with np.load(out_npz, allow_pickle=False) as z:
        assert z["landmarks_px"].shape[1:] == (44, 3)
        assert abs(z["landmarks_px"].shape[0] - dur * 25) <= 1
        assert np.all(np.isfinite(z["landmarks_px"]))
    # without audio, --seconds gives the unconstrained model (and a silent mp4)
    r = run("synth", face_model, "--seconds", "2", "-o", tmp_path / "free.mp4")
    assert r.returncode == 0, r.stderr
    with av.open(str(tmp_path / "free.mp4")) as c:
        assert [s.type for s in c.streams] == ["video"]


def test_audio_drives_the_choice_of_subsequences(face_model):
    from mimic.inputs.audio import audio_commands
    from mimic.model import MotionModel

    m = MotionModel.load(face_model)
    dur, cmds = audio_commands(m, GRID / f"{TEST}.wav")
    assert cmds[0][0] == 0.0 and all(b[0] > a[0] for a, b in zip(cmds, cmds[1:]))
    assert all(a[1] != b[1] for a, b in zip(cmds, cmds[1:]))          # only changes are listed
    driven = [m.synthesize(dur, cmds, seed=s, strict=False).pos for s in range(6)]
    free = [m.synthesize(dur, None, seed=s).pos for s in range(6)]
    assert any(not np.array_equal(a, b) for a, b in zip(driven, free))
    with pytest.raises(MimicError):                                    # strict mode still refuses
        m.synthesize(dur, [(0.0, "no-such-class")])


@pytest.mark.parametrize("case", ["all_nan", "length_mismatch", "short_wav", "silent_training", "count_mismatch",
                                  "fps_mismatch"])
def test_cli_bad_face_inputs_exit_2_with_one_line_and_no_output(case, tmp_path, cli):
    out = tmp_path / "m.npz"
    lm, wav = npz("bbaf2n"), GRID / "bbaf2n.wav"
    extra = []
    if case == "all_nan":
        L = raw("bbaf2n")
        L[:] = np.nan
        np.savez(tmp_path / "nan.npz", landmarks_px=L, fps=25.0)
        lm = tmp_path / "nan.npz"
    elif case == "length_mismatch":
        x, sr = sf.read(str(wav))
        sf.write(tmp_path / "long.wav", np.concatenate([x, x]), sr)
        wav = tmp_path / "long.wav"
    elif case == "short_wav":
        sf.write(tmp_path / "short.wav", np.zeros(100), 16000)
        wav = tmp_path / "short.wav"
    elif case == "silent_training":
        sf.write(tmp_path / "silent.wav", np.zeros(int(2.98 * 44100)), 44100)
        wav = tmp_path / "silent.wav"
    elif case == "count_mismatch":
        extra = ["--audio", GRID / "brbk7n.wav"]
    elif case == "fps_mismatch":                 # a 25 fps track declared as 30 fps no longer spans its audio
        np.save(tmp_path / "t.npy", raw("bbaf2n"))
        lm, extra = tmp_path / "t.npy", ["--fps", "20"]
    r = cli("fit", lm, "--audio", wav, *extra, "-o", out)
    assert r.returncode == 2, (r.returncode, r.stderr)
    err = [ln for ln in r.stderr.splitlines() if ln.startswith("mimic: error:")]
    assert len(err) == 1 and "Traceback" not in r.stderr, r.stderr
    assert not out.exists() and not list(tmp_path.glob(".m.npz*"))


def test_cli_synth_bad_audio_exit_2_and_leaves_no_file(face_model, tmp_path, cli):
    sf.write(tmp_path / "short.wav", np.zeros(100), 44100)
    out = tmp_path / "o.mp4"
    r = cli("synth", face_model, "--audio", tmp_path / "short.wav", "-o", out)
    assert r.returncode == 2 and "shorter than one" in r.stderr and not out.exists()
    r = cli("synth", face_model, "-o", out)
    assert r.returncode == 2 and "--seconds" in r.stderr and not out.exists()
    # silent driving audio is allowed, with a warning
    sf.write(tmp_path / "silent.wav", np.zeros(16000), 16000)
    r = cli("synth", face_model, "--audio", tmp_path / "silent.wav", "-o", tmp_path / "s.npz")
    assert r.returncode == 0 and "warning" in r.stderr and "silent" in r.stderr
    assert not list(tmp_path.glob(".o.mp4*"))


def test_face_video_progress_counts_every_frame_and_changes_no_byte(tmp_path):
    src, fs = small_source()
    T = 40
    tl = Timeline(fps=25.0, pos=np.arange(T, dtype=np.float64), prev_pos=np.full(T, np.nan),
                  blend=np.zeros(T, np.float32), cluster=np.zeros(T, np.int32), label=np.zeros(T, np.int32),
                  command=np.full(T, -1, np.int32), label_names=["x"], clip_names=["bbaf2n"],
                  clip_starts=np.array([0]), clip_stops=np.array([75]))
    ad = adapter_for_name("landmarks")
    calls = []
    ad.render(src, tl, tmp_path / "a.mp4")
    ad.render(src, tl, tmp_path / "b.mp4", progress=lambda s, d=None, t=None: calls.append((s, d, t)))
    assert (tmp_path / "a.mp4").read_bytes() == (tmp_path / "b.mp4").read_bytes()
    assert list(dict.fromkeys(s for s, _, _ in calls)) == ["rendering frames", "drawing and encoding video"]
    assert [(d, t) for s, d, t in calls if d is not None] == [(k, T) for k in range(1, T + 1)]
