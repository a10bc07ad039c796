"""The bad-input corpus: each case is built from the bundled files by a small function.

A case writes its input files into a fresh folder and returns the ``mimic`` command line to run
(outputs go to ``out/`` inside it).  Bad cases must exit 2 with one ``mimic: error:`` line, no
traceback, and leave nothing behind; valid variants (``valid=True``) must succeed and write
``expect``.  Model-file cases come from the schema tables (:mod:`badinputs.modelcases`); viewer
message cases are :data:`MESSAGES`.
"""
from __future__ import annotations

import functools
import json
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

import fixture_models
from badinputs import modelcases, models
from mimic.modelfile import FORMAT_VERSION


@dataclass
class Env:
    """Where a case runs: ``d`` holds its inputs, ``out`` (empty, existing) its outputs."""

    d: Path

    @property
    def out(self) -> Path:
        return self.d / "out"

    def write(self, name: str, data) -> Path:
        p = self.d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, str):
            data = data.encode("utf-8")
        p.write_bytes(data)
        return p

    def model(self, fmt: str = "bvh") -> Path:
        return models.model_path(fmt)


@dataclass(frozen=True)
class Case:
    group: str
    name: str
    build: Callable[[Env], list]
    valid: bool = False
    slow: bool = False
    expect: tuple = ()
    warnings: int = 0

    @property
    def id(self) -> str:
        return f"{self.group}:{self.name}"


CASES: list[Case] = []


def case(group, name, build, **kw) -> None:
    CASES.append(Case(group, name, build, **kw))


# --------------------------------------------------------------------------- small edits

def truncate(data: bytes, k: int) -> bytes:
    return data[:k]


def flip(data: bytes, seed: int, n: int = 64, start: int = 0) -> bytes:
    """``n`` random bytes written over ``data`` at a random place after ``start``."""
    rng = np.random.default_rng(seed)
    b = bytearray(data)
    at = start + int(rng.integers(0, max(1, len(b) - start - n)))
    b[at:at + n] = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
    return bytes(b)


@functools.lru_cache(maxsize=None)
def bvh_text(n: int = 120) -> str:
    return fixture_models.walk_bvh(n, 1.0, 25.0, 8.0, seed=0)


def motion_lines(text: str) -> tuple[list[str], int]:
    """The file's lines and the index of its first frame line."""
    lines = text.split("\n")
    i = next(k for k, ln in enumerate(lines) if ln.startswith("Frame Time")) + 1
    return lines, i


def edit_frames(fn) -> Callable[[str], str]:
    def edit(text):
        lines, i = motion_lines(text)
        fn(lines, i)
        return "\n".join(lines)
    return edit


def set_value(row: int, col: int, value: str):
    def fn(lines, i):
        vals = lines[i + row].split()
        vals[col] = value
        lines[i + row] = " ".join(vals)
    return edit_frames(fn)


def fit_bvh(text_or_edit, name="in.bvh", extra=()) -> Callable[[Env], list]:
    def build(env: Env):
        t = text_or_edit(bvh_text()) if callable(text_or_edit) else text_or_edit
        p = env.write(name, t)
        return ["fit", p, "-o", env.out / "m.npz", *extra]
    return build


# --------------------------------------------------------------------------- BVH

def _bvh_cases():
    t = bvh_text()
    raw = t.encode()
    case("bvh", "empty", fit_bvh(""))
    for k in (10, 100, 300, 620, len(raw) // 2, len(raw) - 25):
        case("bvh", f"truncated-at-{k}", fit_bvh(lambda _, k=k: raw[:k].decode("utf-8", "ignore")))
    case("bvh", "no-motion", fit_bvh(lambda s: s.split("MOTION")[0]))
    case("bvh", "no-hierarchy", fit_bvh(lambda s: "MOTION" + s.split("MOTION")[1]))
    for name, v in {"frames-missing": None, "frames-word": "many", "frames-negative": "-3", "frames-zero": "0",
                    "frames-huge": "1000000000000", "frames-400-digits": "9" * 400, "frames-5000-digits": "9" * 5000,
                    "frames-float": "120.5"}.items():
        if v is None:
            case("bvh", name, fit_bvh(lambda s: s.replace("Frames: 120\n", "")))
        else:
            case("bvh", name, fit_bvh(lambda s, v=v: s.replace("Frames: 120", f"Frames: {v}")))
    for name, v in {"frame-time-zero": "0", "frame-time-negative": "-1", "frame-time-1e6": "1e6",
                    "frame-time-1e-300": "1e-300", "frame-time-nan": "nan", "frame-time-inf": "inf",
                    "frame-time-word": "fast", "frame-time-2s": "2"}.items():
        case("bvh", name, fit_bvh(lambda s, v=v: s.replace("Frame Time: 0.03333333", f"Frame Time: {v}")))
    case("bvh", "frame-time-missing", fit_bvh(lambda s: s.replace("Frame Time: 0.03333333\n", "")))

    def misalign(lines, i):          # one value too many next to one too few: the total still matches
        a, b = lines[i + 3].split(), lines[i + 4].split()
        b.insert(0, a.pop())
        lines[i + 3], lines[i + 4] = " ".join(a), " ".join(b)
    case("bvh", "misaligned-frame-lines", fit_bvh(edit_frames(misalign)))
    case("bvh", "short-frame-line", fit_bvh(edit_frames(lambda L, i: L.__setitem__(i + 5, " ".join(L[i + 5].split()[:-1])))))
    case("bvh", "extra-frame-line", fit_bvh(edit_frames(lambda L, i: L.insert(i + 2, L[i + 1]))))
    case("bvh", "missing-frame-line", fit_bvh(edit_frames(lambda L, i: L.pop(i + 2))))
    for name, v in {"value-nan": "nan", "value-inf": "inf", "value-1e308": "1e308", "value-word": "abc",
                    "value-1e400": "1e400", "value-comma": "1,5"}.items():
        case("bvh", name, fit_bvh(set_value(7, 4, v)))
    case("bvh", "duplicate-joint-names", fit_bvh(lambda s: s.replace("JOINT RightLeg", "JOINT LeftLeg")))
    case("bvh", "extra-brace", fit_bvh(lambda s: s.replace("MOTION", "}\nMOTION")))
    case("bvh", "missing-brace", fit_bvh(lambda s: s.replace("  }\n}\nMOTION", "  }\nMOTION")))
    case("bvh", "channels-7", fit_bvh(lambda s: s.replace("CHANNELS 3 Zrotation Xrotation Yrotation",
                                                          "CHANNELS 7 Zrotation Xrotation Yrotation", 1)))
    case("bvh", "channels-negative", fit_bvh(lambda s: s.replace("CHANNELS 3", "CHANNELS -1", 1)))
    case("bvh", "channels-word", fit_bvh(lambda s: s.replace("CHANNELS 3", "CHANNELS three", 1)))
    case("bvh", "channel-unknown", fit_bvh(lambda s: s.replace("Xrotation Yrotation\n", "Wrotation Yrotation\n", 1)))
    case("bvh", "channel-repeated", fit_bvh(lambda s: s.replace("Zrotation Xrotation Yrotation\n    JOINT Head",
                                                                "Zrotation Zrotation Yrotation\n    JOINT Head")))
    case("bvh", "offset-two-numbers", fit_bvh(lambda s: s.replace("OFFSET 0 5 0", "OFFSET 0 5", 1)))
    case("bvh", "offset-nan", fit_bvh(lambda s: s.replace("OFFSET 0 5 0", "OFFSET 0 nan 0", 1)))
    case("bvh", "offset-1e300", fit_bvh(lambda s: s.replace("OFFSET 0 5 0", "OFFSET 0 1e300 0", 1)))
    case("bvh", "two-roots", fit_bvh(lambda s: s.replace("MOTION", "ROOT B\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION")))
    case("bvh", "joint-outside-root", fit_bvh(lambda s: s.replace("MOTION", "JOINT X\n{\nOFFSET 0 0 0\n}\nMOTION")))
    case("bvh", "end-site-channels", fit_bvh(lambda s: s.replace("      End Site\n      {\n",
                                                                 "      End Site\n      {\n CHANNELS 1 Xrotation\n", 1)))
    case("bvh", "no-channels", fit_bvh(lambda s: "\n".join(
        ln if "CHANNELS" not in ln else ln.split("CHANNELS")[0] + "CHANNELS 0" for ln in s.split("\n"))))
    case("bvh", "random-bytes", fit_bvh(lambda s: np.random.default_rng(1).integers(0, 256, 3000, dtype=np.uint8)
                                        .tobytes().decode("latin-1")))
    case("bvh", "utf16", lambda env: ["fit", env.write("in.bvh", bvh_text().encode("utf-16")), "-o", env.out / "m.npz"])
    case("bvh", "nul-bytes", fit_bvh(lambda s: s[:400] + "\x00" * 50 + s[400:]))
    case("bvh", "a-folder", lambda env: ["fit", (env.d / "dir.bvh").mkdir() or env.d / "dir.bvh", "-o",
                                         env.out / "m.npz"])
    case("bvh", "too-few-frames", fit_bvh(lambda s: fixture_models.walk_bvh(4, 1.0, 25.0, 8.0)))
    case("bvh", "mixed-skeletons", lambda env: ["fit", env.write("a.bvh", bvh_text()), env.write(
        "b.bvh", bvh_text().replace("JOINT Head", "JOINT Neck")), "-o", env.out / "m.npz"])
    case("bvh", "same-name-twice", lambda env: ["fit", env.write("a/w.bvh", bvh_text()), env.write("b/w.bvh", bvh_text()),
                                                "-o", env.out / "m.npz"])


# --------------------------------------------------------------------------- C3D

def _c3d_bytes() -> bytes:
    return models.inputs()["c3d"][0].read_bytes()


def fit_c3d(edit) -> Callable[[Env], list]:
    def build(env):
        return ["fit", env.write("in.c3d", edit(_c3d_bytes())), "-o", env.out / "m.npz"]
    return build


def _put(data: bytes, at: int, fmt: str, *values) -> bytes:
    b = bytearray(data)
    struct.pack_into(fmt, b, at, *values)
    return bytes(b)


def _c3d_cases():
    case("c3d", "random-bytes", fit_c3d(lambda b: np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8).tobytes()))
    case("c3d", "truncated-half", fit_c3d(lambda b: b[:len(b) // 2]))
    case("c3d", "header-only", fit_c3d(lambda b: b[:600]))
    case("c3d", "two-bytes", fit_c3d(lambda b: b"\x02\x50"))
    case("c3d", "text", fit_c3d(lambda b: b"HIERARCHY\n" * 100))
    for seed in range(6):
        case("c3d", f"parameter-section-64-random-bytes-{seed}",
             fit_c3d(lambda b, seed=seed: _flip_params(b, seed)))
    case("c3d", "header-65535-frames", fit_c3d(lambda b: _put(b, 6, "<HH", 1, 65535)))
    case("c3d", "header-65535-points", fit_c3d(lambda b: _put(b, 2, "<H", 65535)))
    case("c3d", "processor-type-99", fit_c3d(lambda b: _put(b, (b[0] - 1) * 512 + 3, "<B", 99)))
    case("c3d", "zero-parameter-blocks", fit_c3d(lambda b: _put(b, (b[0] - 1) * 512 + 2, "<B", 0)))
    case("c3d", "parameter-blocks-past-end", fit_c3d(lambda b: _put(b, (b[0] - 1) * 512 + 2, "<B", 250)))
    case("c3d", "data-block-past-end", fit_c3d(lambda b: _put(b, 16, "<H", 60000)))
    case("c3d", "parameter-start-past-end", fit_c3d(lambda b: bytes([200]) + b[1:]))


def _flip_params(b: bytes, seed: int) -> bytes:
    start = (b[0] - 1) * 512 + 4
    rng = np.random.default_rng(seed)
    at = start + int(rng.integers(0, 400))
    out = bytearray(b)
    out[at:at + 64] = rng.integers(0, 256, 64, dtype=np.uint8).tobytes()
    return bytes(out)


# --------------------------------------------------------------------------- video

def _video_bytes() -> bytes:
    return models.SHORT_VIDEO.read_bytes()


def fit_video(edit=None, extra=(), name="in.mp4") -> Callable[[Env], list]:
    def build(env):
        p = models.SHORT_VIDEO if edit is None else env.write(name, edit(_video_bytes()))
        return ["fit", p, "-o", env.out / "m.npz", *extra]
    return build


def _image_folder(env: Env, name: str, sizes, bad: bool = False) -> Path:
    from PIL import Image

    d = env.d / name
    d.mkdir()
    for i, (w, h) in enumerate(sizes):
        p = d / f"f{i:03d}.png"
        if bad and i == 1:
            p.write_bytes(b"not a png")
        else:
            Image.fromarray(np.full((h, w, 3), 40 * i % 255, np.uint8)).save(p)
    return d


def _video_cases():
    case("video", "random-bytes", fit_video(lambda b: np.random.default_rng(2).integers(0, 256, 5000, dtype=np.uint8).tobytes()))
    for k in (100, 2000, 20000):
        case("video", f"truncated-at-{k}", fit_video(lambda b, k=k: b[:k]))
    case("video", "empty-file", fit_video(lambda b: b""))
    case("video", "text-file", fit_video(lambda b: b"hello world\n" * 50))
    case("video", "corrupt-middle", fit_video(lambda b: b[:len(b) // 3] + bytes(4096) + b[len(b) // 3 + 4096:]))
    for name, size in {"size-8192x8192": "8192x8192", "size-zero": "0x10", "size-incomplete": "10x",
                       "size-float": "1e3x2", "size-too-large": "99999x2", "size-word": "big"}.items():
        case("video", name, fit_video(extra=("--size", size)))
    for name, fps in {"fps-1e6": "1e6", "fps-zero": "0", "fps-nan": "nan", "fps-negative": "-5", "fps-inf": "inf"}.items():
        case("video", name, fit_video(extra=("--fps", fps)))
    case("video", "auto-labels-sector-0", fit_video(extra=("--auto-labels", "sector:0")))
    case("video", "auto-labels-sector-huge", fit_video(extra=("--auto-labels", "sector:100000")))
    case("video", "auto-labels-word", fit_video(extra=("--auto-labels", "nonsense")))
    case("video", "auto-labels-and-labels", lambda env: ["fit", models.SHORT_VIDEO, "-o", env.out / "m.npz",
                                                         "--auto-labels", "lean", "--labels",
                                                         env.write("l.csv", "file,start_s,end_s,label\n")])
    case("video", "empty-folder", lambda env: ["fit", _image_folder(env, "frames", []), "-o", env.out / "m.npz"])
    case("video", "folder-bad-image", lambda env: ["fit", _image_folder(env, "frames", [(8, 8)] * 3, bad=True),
                                                   "-o", env.out / "m.npz"])
    case("video", "folder-mixed-sizes", lambda env: ["fit", _image_folder(env, "frames", [(8, 8), (9, 8), (8, 8)]),
                                                     "-o", env.out / "m.npz"])
    case("video", "frames-on-bvh-model", lambda env: ["synth", env.model("bvh"), "-o", env.out / "o.bvh",
                                                      "--seconds", "2", "--frames", env.out / "png"])


# --------------------------------------------------------------------------- landmarks

def _long_csv(rows) -> str:
    return "frame,point,x,y\n" + "".join(f"{f},{p},{x},{y}\n" for f, p, x, y in rows)


def _lm_track(n=40, P=6, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = rng.uniform(50, 150, size=(P, 2))
    t = np.arange(n)[:, None, None]
    return base[None] + 5 * np.sin(0.3 * t + np.arange(P)[None, :, None]) + rng.normal(scale=0.3, size=(n, P, 2))


def fit_lm(name, data, extra=("--fps", "25")) -> Callable[[Env], list]:
    def build(env):
        return ["fit", env.write(name, data() if callable(data) else data), "-o", env.out / "m.npz", *extra]
    return build


def _npy_bytes(a) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=True)
    return buf.getvalue()


def _npz_bytes(**arrays) -> bytes:
    import io

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _lying_npy() -> bytes:
    """An .npy header declaring a (50000000, 468, 3) float64 array, followed by 64 bytes."""
    head = "{'descr': '<f8', 'fortran_order': False, 'shape': (50000000, 468, 3), }"
    head = head + " " * (63 - (10 + len(head)) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(head)) + head.encode() + bytes(64)


def _landmark_cases():
    case("landmarks", "csv-45-bytes-huge-index", fit_lm("t.csv", "frame,point,x,y\n0,0,10,20\n49999999,0,110,210\n"))
    case("landmarks", "csv-inf", fit_lm("t.csv", _long_csv([(f, p, "inf" if f == 3 else 10 + p, 5 + f)
                                                             for f in range(20) for p in range(3)])))
    case("landmarks", "csv-1e308", fit_lm("t.csv", _long_csv([(f, p, 1e308, 5) for f in range(20) for p in range(3)])))
    case("landmarks", "csv-all-missing", fit_lm("t.csv", _long_csv([(f, p, "nan", "") for f in range(20)
                                                                     for p in range(3)])))
    case("landmarks", "csv-bad-header", fit_lm("t.csv", "a,b,c\n1,2,3\n"))
    case("landmarks", "csv-binary", fit_lm("t.csv", bytes(range(256)) * 4))
    case("landmarks", "csv-nul", fit_lm("t.csv", "frame,point,x,y\n0,0,1\x002\n"))
    case("landmarks", "csv-point-gap", fit_lm("t.csv", _long_csv([(f, p, 1 + p, 2) for f in range(20) for p in (0, 2)])))
    case("landmarks", "csv-negative-frame", fit_lm("t.csv", "frame,point,x,y\n-1,0,1,2\n"))
    case("landmarks", "csv-fraction-frame", fit_lm("t.csv", "frame,point,x,y\n0.5,0,1,2\n"))
    case("landmarks", "csv-column-count", fit_lm("t.csv", "frame,point,x,y\n0,0,1\n"))
    case("landmarks", "csv-word", fit_lm("t.csv", "frame,point,x,y\n0,0,one,2\n"))
    case("landmarks", "csv-header-only", fit_lm("t.csv", "frame,point,x,y\n"))
    case("landmarks", "wide-csv-bad-header", fit_lm("t.csv", "x0,y0,x2\n1,2,3\n"))
    case("landmarks", "csv-without-fps", fit_lm("t.csv", _long_csv([(f, p, 1 + p, 2 + f) for f in range(20)
                                                                     for p in range(3)]), extra=()))
    case("landmarks", "npy-object-array", fit_lm("t.npy", lambda: _npy_bytes(np.array([{"a": 1}] * 3, dtype=object))))
    case("landmarks", "npy-wrong-shape", fit_lm("t.npy", lambda: _npy_bytes(np.zeros((10, 4)))))
    case("landmarks", "npy-header-lies", fit_lm("t.npy", _lying_npy))
    case("landmarks", "npy-complex", fit_lm("t.npy", lambda: _npy_bytes(np.zeros((10, 3, 2), complex))))
    case("landmarks", "npy-strings", fit_lm("t.npy", lambda: _npy_bytes(np.full((10, 3, 2), "a"))))
    case("landmarks", "npz-no-landmarks", fit_lm("t.npz", lambda: _npz_bytes(points=np.zeros((10, 3, 2)))))
    for name, fps in {"npz-fps-zero": 0.0, "npz-fps-negative": -25.0, "npz-fps-nan": np.nan, "npz-fps-1e9": 1e9}.items():
        case("landmarks", name, fit_lm("t.npz", lambda fps=fps: _npz_bytes(landmarks_px=_lm_track(), fps=np.float64(fps)),
                                       extra=()))
    case("landmarks", "npz-fps-text", fit_lm("t.npz", lambda: _npz_bytes(landmarks_px=_lm_track(), fps=np.str_("25")),
                                             extra=()))
    case("landmarks", "npz-frame-size-huge", fit_lm("t.npz", lambda: _npz_bytes(
        landmarks_px=_lm_track(), fps=np.float64(25), frame_size=np.array([100000, 100000])), extra=()))
    case("landmarks", "npz-coordinates-1e308", fit_lm("t.npz", lambda: _npz_bytes(
        landmarks_px=np.full((30, 5, 2), 1e308), fps=np.float64(25)), extra=()))
    case("landmarks", "npz-is-a-model", lambda env: ["fit", env.model("none"), "-o", env.out / "m.npz", "--fps", "25"])
    case("landmarks", "npz-truncated", fit_lm("t.npz", lambda: _npz_bytes(landmarks_px=_lm_track())[:300]))
    case("landmarks", "points-out-of-range", fit_lm("t.npy", lambda: _npy_bytes(_lm_track()),
                                                    extra=("--fps", "25", "--points", "9999")))
    case("landmarks", "points-words", fit_lm("t.npy", lambda: _npy_bytes(_lm_track()),
                                             extra=("--fps", "25", "--points", "a,b")))
    case("landmarks", "points-contour44-on-6-points", fit_lm("t.npy", lambda: _npy_bytes(_lm_track()),
                                                             extra=("--fps", "25", "--points", "contour44")))
    case("landmarks", "points-on-bvh", fit_bvh(bvh_text(), extra=("--points", "all")))
    case("bvh", "feet-unknown-joint", fit_bvh(bvh_text(), extra=("--feet", "Nope,Nada")))
    case("bvh", "feet-no-names", fit_bvh(bvh_text(), extra=("--feet", " , ")))
    case("landmarks", "coincident-points", fit_lm("t.npy", lambda: _npy_bytes(np.ones((30, 4, 2))), extra=("--fps", "25")))
    case("landmarks", "output-is-the-input", lambda env: ["fit", env.write("t.npz", _npz_bytes(
        landmarks_px=_lm_track(), fps=np.float64(25))), "-o", env.d / "t.npz"])


# --------------------------------------------------------------------------- WAV

def _wav(env: Env, name: str, x: np.ndarray, rate: int, subtype: str | None = None) -> Path:
    import soundfile as sf

    p = env.d / name
    sf.write(str(p), x, rate, subtype=subtype)
    return p


def _grid_audio() -> tuple[np.ndarray, int]:
    import soundfile as sf

    x, sr = sf.read(str(models.inputs()["wav"][0]), dtype="float64")
    return x, sr


def fit_audio(make_wav, extra=()) -> Callable[[Env], list]:
    def build(env):
        lm = models.inputs()["landmarks"][0]
        return ["fit", lm, "--audio", make_wav(env), "-o", env.out / "m.npz", *extra]
    return build


def _wav_cases():
    case("wav", "text", fit_audio(lambda env: env.write("a.wav", "not audio\n" * 100)))
    case("wav", "truncated-header", fit_audio(lambda env: env.write("a.wav", models.inputs()["wav"][0].read_bytes()[:30])))
    case("wav", "zero-samples", fit_audio(lambda env: _wav(env, "a.wav", np.zeros(0), 16000)))
    case("wav", "float-nan", fit_audio(lambda env: _wav(env, "a.wav", np.full(16000 * 3, np.nan), 16000, "FLOAT")))
    case("wav", "float-1e30", fit_audio(lambda env: _wav(env, "a.wav", np.full(16000 * 3, 1e30), 16000, "FLOAT")))
    case("wav", "silent", fit_audio(lambda env: _wav(env, "a.wav", np.zeros(_grid_audio()[0].shape), _grid_audio()[1])))
    case("wav", "wrong-duration", fit_audio(lambda env: _wav(env, "a.wav", _grid_audio()[0][:8000], _grid_audio()[1])))
    case("wav", "random-bytes", fit_audio(lambda env: env.write("a.wav", b"RIFF" + bytes(range(256)) * 8)))
    case("wav", "one-wav-for-two-tracks", lambda env: ["fit", *models.inputs()["landmarks"], "--audio",
                                                        models.inputs()["wav"][0], "-o", env.out / "m.npz"])
    case("wav", "audio-with-bvh", lambda env: ["fit", env.write("w.bvh", bvh_text()), "--audio",
                                               models.inputs()["wav"][0], "-o", env.out / "m.npz"])
    case("wav", "audio-classes-1", fit_audio(lambda env: models.inputs()["wav"][0], extra=("--audio-classes", "1")))
    case("wav", "audio-classes-huge", fit_audio(lambda env: models.inputs()["wav"][0],
                                                extra=("--audio-classes", "100000")))
    case("wav", "audio-classes-without-audio", fit_bvh(bvh_text(), extra=("--audio-classes", "5")))
    case("wav", "audio-and-labels", fit_audio(lambda env: models.inputs()["wav"][0],
                                              extra=("--labels", models.inputs()["wav"][0])))
    case("wav", "synth-audio-on-bvh-model", lambda env: ["synth", env.model("bvh"), "-o", env.out / "o.bvh",
                                                         "--audio", models.inputs()["wav"][0]])
    case("wav", "synth-bad-audio", lambda env: ["synth", env.model("landmarks"), "-o", env.out / "o.npz",
                                                "--audio", env.write("a.wav", b"RIFF1234WAVE")])
    case("wav", "synth-audio-and-command", lambda env: ["synth", env.model("landmarks"), "-o", env.out / "o.npz",
                                                        "--audio", models.inputs()["wav"][0], "--command", "a00@1"])


# --------------------------------------------------------------------------- labels CSV

def fit_labels(content) -> Callable[[Env], list]:
    def build(env):
        b = env.write("w.bvh", bvh_text())
        return ["fit", b, "--labels", env.write("l.csv", content), "-o", env.out / "m.npz"]
    return build


def _labels_cases():
    h = "file,start_s,end_s,label\n"
    case("labels", "binary", fit_labels(bytes(range(256)) * 3))
    case("labels", "nul", fit_labels(h + "w.bvh,0,1,a\x00b\n"))
    case("labels", "bad-header", fit_labels("a,b\n"))
    case("labels", "three-columns", fit_labels(h + "w.bvh,0,1\n"))
    case("labels", "start-after-end", fit_labels(h + "w.bvh,3,1,a\n"))
    case("labels", "negative-start", fit_labels(h + "w.bvh,-1,1,a\n"))
    case("labels", "nan", fit_labels(h + "w.bvh,nan,1,a\n"))
    case("labels", "inf-end", fit_labels(h + "w.bvh,0,inf,a\n"))
    case("labels", "word-time", fit_labels(h + "w.bvh,soon,1,a\n"))
    case("labels", "empty-label", fit_labels(h + "w.bvh,0,1,\n"))
    case("labels", "label-200-chars", fit_labels(h + f"w.bvh,0,1,{'x' * 200}\n"))
    case("labels", "names-no-input", fit_labels(h + "zzz.bvh,0,1,a\n"))
    case("labels", "utf16", fit_labels((h + "w.bvh,0,1,a\n").encode("utf-16")))
    case("labels", "missing-file", lambda env: ["fit", env.write("w.bvh", bvh_text()), "--labels", env.d / "nope.csv",
                                                "-o", env.out / "m.npz"])


# --------------------------------------------------------------------------- model files (bytes)

def info_model(make) -> Callable[[Env], list]:
    def build(env):
        return ["info", env.write("bad.npz", make())]
    return build


def _model_file_cases():
    good = lambda: models.model_path("bvh").read_bytes()  # noqa: E731
    case("model", "empty", info_model(lambda: b""))
    case("model", "text", info_model(lambda: b"not a model\n"))
    for k in (100, 5000, 50000):
        case("model", f"truncated-at-{k}", info_model(lambda k=k: good()[:k]))
    for seed in range(4):
        case("model", f"random-edit-{seed}", info_model(lambda seed=seed: flip(good(), seed, 32)))
    case("model", "foreign-npz", info_model(lambda: _npz_bytes(a=np.arange(3))))
    case("model", "pickled-metadata", info_model(lambda: _npz_bytes(meta_json=np.array([{"library": "mimic"}],
                                                                                         dtype=object))))
    for name, v in {"version-0": 0, "version-older": FORMAT_VERSION - 1, "version-newer": FORMAT_VERSION + 1,
                    "version-text": str(FORMAT_VERSION), "version-true": True}.items():
        case("model", name, info_model(lambda v=v: _with_meta(lambda m: m.__setitem__("format_version", v))))
    case("model", "library-missing", info_model(lambda: _with_meta(lambda m: m.pop("library"))))
    case("model", "metadata-not-json", info_model(lambda: _with_arrays(lambda a: a.__setitem__(
        "meta_json", np.frombuffer(b"{not json", np.uint8)))))
    case("model", "metadata-deep-json", info_model(lambda: _with_arrays(lambda a: a.__setitem__(
        "meta_json", np.frombuffer(b"[" * 100000 + b"]" * 100000, np.uint8)))))
    case("model", "metadata-float32", info_model(lambda: _with_arrays(lambda a: a.__setitem__(
        "meta_json", a["meta_json"].astype(np.float32)))))
    case("model", "array-header-lies", lambda env: ["info", _lying_model(env)])
    case("model", "serve-fps-negative", lambda env: ["serve", env.write("bad.npz", _with_meta(
        lambda m: m.__setitem__("fps", -30.0))), "--port", "0", "--no-browser"])
    case("model", "synth-from-nan-transitions", lambda env: ["synth", env.write("bad.npz", _with_arrays(
        lambda a: a.__setitem__("transition", np.full_like(a["transition"], np.nan)))), "-o", env.out / "o.bvh",
        "--seconds", "2"])
    case("model", "synth-blend-1e9", lambda env: ["synth", env.write("bad.npz", _with_meta(
        lambda m: m.__setitem__("blend_frames", 10 ** 9))), "-o", env.out / "o.bvh", "--seconds", "2"])
    case("model", "synth-medoids-as-strings", lambda env: ["synth", env.write("bad.npz", _with_arrays(
        lambda a: a.__setitem__("medoids", a["medoids"].astype(str)))), "-o", env.out / "o.bvh", "--seconds", "2"])
    case("model", "synth-labels-out-of-range", lambda env: ["synth", env.write("bad.npz", _with_arrays(
        lambda a: a.__setitem__("labels", a["labels"] + 7))), "-o", env.out / "o.bvh", "--seconds", "2"])
    case("model", "synth-all-nan-z", lambda env: ["synth", env.write("bad.npz", _with_arrays(
        lambda a: a.__setitem__("Z", np.full_like(a["Z"], np.nan)))), "-o", env.out / "o.bvh", "--seconds", "2"])
    case("model", "params-unknown-key", info_model(lambda: _with_meta(lambda m: m["params"].__setitem__("speed", 2))))


def _with_meta(fn, fmt="bvh") -> bytes:
    def edit(a):
        meta = json.loads(a["meta_json"].tobytes().decode())
        fn(meta)
        a["meta_json"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    return _with_arrays(edit, fmt)


def _with_arrays(fn, fmt="bvh") -> bytes:
    a = models.model_data(fmt)
    fn(a)
    return _npz_bytes(**a)


def _lying_model(env: Env) -> Path:
    """A model whose Z member's header declares 10^12 frames."""
    import zipfile

    p = env.d / "bad.npz"
    src = models.model_path("bvh")
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(p, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "Z.npy":
                data = _lying_npy()
            zout.writestr(info.filename, data)
    return p


# --------------------------------------------------------------------------- options

def synth_bvh(*extra) -> Callable[[Env], list]:
    def build(env):
        return ["synth", env.model("bvh"), "-o", env.out / "o.bvh", *extra]
    return build


def _option_cases():
    for name, v in {"nan": "nan", "inf": "inf", "negative": "-1", "zero": "0", "1e12": "1e12", "1e6": "1e6",
                    "over-max": "3601", "1e400": "1e400", "word": "three"}.items():
        case("options", f"seconds-{name}", synth_bvh("--seconds", v))
    for name, v in {"zero": "0", "nan": "nan", "negative": "-1"}.items():
        case("options", f"max-seconds-{name}", synth_bvh("--seconds", "2", "--max-seconds", v))
    case("options", "seconds-over-raised-max", synth_bvh("--seconds", "200", "--max-seconds", "100"))
    case("options", "command-after-the-end", synth_bvh("--seconds", "5", "--command", "slow@50"))
    case("options", "command-no-label", synth_bvh("--seconds", "5", "--command", "@1"))
    case("options", "command-nan-time", synth_bvh("--seconds", "5", "--command", "slow@nan"))
    case("options", "command-negative-time", synth_bvh("--seconds", "5", "--command", "slow@-1"))
    case("options", "command-unknown-label", synth_bvh("--seconds", "5", "--command", "skip@1"))
    case("options", "command-no-at", synth_bvh("--seconds", "5", "--command", "slow"))
    case("options", "command-same-frame", synth_bvh("--seconds", "5", "--command", "slow@1", "--command", "fast@1"))
    for v in ("0", "99", "2.5"):
        case("options", f"lookahead-{v}", synth_bvh("--seconds", "2", "--lookahead", v))
    for v in ("-1", str(2 ** 40)):
        case("options", f"seed-{v}", synth_bvh("--seconds", "2", "--seed", v))
    case("options", "no-seconds", synth_bvh())
    for opt, vals in {"--fps": ("1e9", "0", "nan"), "--alpha": ("nan", "inf", "-1", "0"),
                      "--velocity-weight": ("nan", "inf", "-1"), "--blend": ("nan", "-1", "inf"),
                      "--energy": ("0", "1.5", "nan"), "--pdf-tolerance": ("-0.1", "2", "nan"),
                      "--medoids": ("1", "lots", "nan"), "--theta": ("0", "nan", "-1"),
                      "--lookahead": ("0",), "--seed": ("-1",)}.items():
        for v in vals:
            case("options", f"fit{opt}-{v}", fit_bvh(bvh_text(), extra=(opt, v)))
    for name, toml in {"unknown-key": "alpha = 0.3\nalfa = 1\n", "not-toml": "alpha = = 1\n",
                       "string-number": 'energy = "0.9"\n', "out-of-range": "lookahead = 99\n",
                       "nan": "alpha = nan\n", "bool": "seed = true\n"}.items():
        case("options", f"fit-config-{name}", lambda env, toml=toml: [
            "fit", env.write("w.bvh", bvh_text()), "-o", env.out / "m.npz", "--config", env.write("fit.toml", toml)])
    case("options", "fit-config-missing", lambda env: ["fit", env.write("w.bvh", bvh_text()), "-o", env.out / "m.npz",
                                                        "--config", env.d / "none.toml"])
    case("options", "fit-output-is-input", lambda env: ["fit", env.write("w.bvh", bvh_text()), env.model("none"), "-o",
                                                        env.model("none")])
    case("options", "fit-output-missing-folder", lambda env: ["fit", env.write("w.bvh", bvh_text()), "-o",
                                                              env.d / "no" / "such" / "m.npz"])
    case("options", "fit-output-root-folder", lambda env: ["fit", env.write("w.bvh", bvh_text()), "-o",
                                                           "/no/such/dir/x.npz"])
    case("options", "fit-output-is-a-folder", lambda env: ["fit", env.write("w.bvh", bvh_text()), "-o",
                                                           (env.out / "m.npz").mkdir() or env.out / "m.npz"])
    case("options", "fit-output-suffix", lambda env: ["fit", env.write("w.bvh", bvh_text()), "-o", env.out / "m.txt"])
    case("options", "fit-missing-input", lambda env: ["fit", env.d / "nope.bvh", "-o", env.out / "m.npz"])
    case("options", "fit-unsupported-suffix", lambda env: ["fit", env.write("x.xyz", "1 2 3"), "-o", env.out / "m.npz"])
    case("options", "fit-mixed-formats", lambda env: ["fit", env.write("w.bvh", bvh_text()), models.SHORT_VIDEO,
                                                      "-o", env.out / "m.npz"])
    case("options", "fit-size-on-bvh", fit_bvh(bvh_text(), extra=("--size", "64x64")))
    for flag in ("--mirror", "--no-mirror"):
        case("options", f"fit-{flag[2:]}-on-video", lambda env, flag=flag: ["fit", models.SHORT_VIDEO, flag, "-o",
                                                                            env.out / "m.npz"])
    case("options", "synth-wrong-output-format", lambda env: ["synth", env.model("bvh"), "-o", env.out / "o.c3d",
                                                              "--seconds", "2"])
    case("options", "synth-output-in-proc", lambda env: ["synth", env.model("bvh"), "-o", "/proc/x.bvh", "--seconds", "2"])
    case("options", "synth-timeline-in-proc", lambda env: ["synth", env.model("bvh"), "-o", env.out / "o.bvh",
                                                           "--seconds", "2", "--timeline", "/proc/x.csv"])
    case("options", "synth-timeline-is-output", lambda env: ["synth", env.model("bvh"), "-o", env.out / "o.bvh",
                                                             "--seconds", "2", "--timeline", env.out / "o.bvh"])
    case("options", "synth-output-is-model", lambda env: ["synth", env.model("landmarks"), "-o",
                                                          env.model("landmarks"), "--seconds", "2"])
    case("options", "synth-frames-folder-not-empty", lambda env: ["synth", env.model("video"), "-o", env.out / "o.mp4",
                                                                  "--seconds", "1", "--frames", env.write(
                                                                      "pngs/a.txt", "x").parent])
    case("options", "synth-model-is-a-bvh", lambda env: ["synth", env.write("w.bvh", bvh_text()), "-o",
                                                         env.out / "o.bvh", "--seconds", "2"])
    case("options", "info-missing-model", lambda env: ["info", env.d / "none.npz"])
    case("options", "info-folder", lambda env: ["info", env.out])
    for v in ("70000", "-1"):
        case("options", f"serve-port-{v}", lambda env, v=v: ["serve", env.model("bvh"), "--port", v, "--no-browser"])
    case("options", "serve-max-sessions-0", lambda env: ["serve", env.model("bvh"), "--max-sessions", "0", "--no-browser"])
    case("options", "serve-remote-host", lambda env: ["serve", env.model("bvh"), "--host", "8.8.8.8", "--no-browser"])
    case("options", "serve-format-without-view", lambda env: ["serve", env.model("c3d"), "--port", "0", "--no-browser"])
    case("options", "demo-out-missing-parent", lambda env: ["demo", "--out", env.d / "no" / "such"])
    case("options", "demo-seconds-nan", lambda env: ["demo", "--out", env.out, "--seconds", "nan"])
    case("options", "plot-out-missing-parent", lambda env: ["plot", env.model("bvh"), "--out", env.d / "no" / "such"])
    case("options", "evaluate-missing-output", lambda env: ["evaluate", env.model("bvh"), env.d / "nope.bvh"])
    case("options", "evaluate-glb-of-mocap", lambda env: ["evaluate", env.model("bvh"), env.write("o.glb", b"glTF")])
    case("options", "unknown-command", lambda env: ["fitt", "x"])
    case("options", "unknown-option", synth_bvh("--seconds", "2", "--speed", "2"))
    case("options", "extra-argument", lambda env: ["info", env.model("bvh"), env.model("bvh")])
    case("options", "missing-output", lambda env: ["fit", env.write("w.bvh", bvh_text())])


# --------------------------------------------------------------------------- valid variants

def _euler_bvh(order: str) -> str:
    """The walk with every non-root joint's rotation channels in ``order`` (values permuted to match)."""
    t = bvh_text(450)
    lines, i = motion_lines(t)
    perm = ["ZXY".index(a) for a in order]
    for k in range(i, len(lines)):
        if not lines[k].strip():
            continue
        v = lines[k].split()
        out = v[:6]
        for j in range(4):
            trip = v[6 + 3 * j:9 + 3 * j]
            out += [trip[p] for p in perm]
        lines[k] = " ".join(out)
    head = "\n".join(lines[:i]).replace("CHANNELS 3 Zrotation Xrotation Yrotation",
                                        "CHANNELS 3 " + " ".join(f"{a}rotation" for a in order))
    return head + "\n" + "\n".join(lines[i:])


def fit_and_synth(make_inputs, fit_extra=(), synth_suffix=".bvh", synth_extra=()) -> Callable[[Env], list]:
    """A fit followed (by the test) with a synth: returns both command lines."""
    def build(env):
        ins = make_inputs(env)
        return [["fit", *ins, "-o", env.out / "m.npz", "-q", *fit_extra],
                ["synth", env.out / "m.npz", "-o", env.out / f"o{synth_suffix}", "--seconds", "3", "-q", *synth_extra]]
    return build


def _two_walks(edit=lambda s: s) -> Callable[[Env], list]:
    def make(env):
        a = fixture_models.walk_bvh(450, 1.0, 25.0, 8.0, seed=0)
        b = fixture_models.walk_bvh(450, 1.25, 30.0, -12.0, seed=1)
        return [env.write("slow.bvh", edit(a)), env.write("fast.bvh", edit(b))]
    return make


def deep_bvh(depth: int = 10000, n: int = 90) -> str:
    """A valid rig of ``depth`` nested joints (one Z rotation each) under a 6-channel root."""
    rng = np.random.default_rng(0)
    lines = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0",
             "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    for j in range(1, depth):
        lines += [f"JOINT j{j}", "{", "OFFSET 0 0.01 0", "CHANNELS 1 Zrotation"]
    lines += ["End Site", "{", "OFFSET 0 0.01 0", "}"] + ["}"] * depth
    t = np.arange(n) / 30.0
    rows = []
    for i in range(n):
        ph = 2 * np.pi * 0.7 * t[i]
        root = [np.sin(ph) * 5, 10, t[i] * 20, 3 * np.sin(ph), 2 * np.cos(ph), 10 * np.sin(0.5 * ph)]
        bend = 0.002 * np.sin(ph + np.arange(depth - 1) * 0.001) + rng.normal(scale=1e-4, size=depth - 1)
        rows.append(" ".join(f"{v:.4f}" for v in np.concatenate([root, bend])))
    return "\n".join(lines) + f"\nMOTION\nFrames: {n}\nFrame Time: 0.0333333\n" + "\n".join(rows) + "\n"


def _face_with_wav(transform, subtype=None) -> Callable[[Env], list]:
    """Both GRID tracks with their speech rewritten by ``transform(x, rate) -> (x, rate)``."""
    def make(env):
        import soundfile as sf

        args = list(models.inputs()["landmarks"])
        for k, w in enumerate(models.inputs()["wav"]):
            x, sr = sf.read(str(w), dtype="float64")
            y, r = transform(x, sr)
            p = env.d / f"a{k}.wav"
            sf.write(str(p), y, r, subtype=subtype)
            args += ["--audio", p]
        return args
    return make


def _resample(x, sr, rate):
    from scipy.signal import resample_poly

    return resample_poly(x, rate, sr), rate


def _valid_cases():
    case("valid", "bvh-crlf", fit_and_synth(_two_walks(lambda s: s.replace("\n", "\r\n"))), valid=True,
         expect=("m.npz", "o.bvh"))
    case("valid", "bvh-bom", fit_and_synth(_two_walks(lambda s: "\ufeff" + s)), valid=True, expect=("m.npz", "o.bvh"))
    case("valid", "bvh-tabs-and-lowercase", fit_and_synth(_two_walks(
        lambda s: s.replace(" ", "\t").replace("Frames:", "frames:").replace("Frame\tTime:", "frame time:"))),
        valid=True, expect=("m.npz", "o.bvh"))
    for order in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"):
        case("valid", f"bvh-euler-{order}", fit_and_synth(lambda env, o=order: [env.write("a.bvh", _euler_bvh(o))]),
             valid=True, slow=True, expect=("m.npz", "o.bvh"))
    case("valid", "bvh-10000-level-hierarchy", fit_and_synth(lambda env: [env.write("deep.bvh", deep_bvh())]),
         valid=True, slow=True, expect=("m.npz", "o.bvh"))
    for w, h in ((15, 11), (17, 9)):
        case("valid", f"video-odd-size-{w}x{h}", fit_and_synth(lambda env: [models.SHORT_VIDEO],
                                                                fit_extra=("--size", f"{w}x{h}"), synth_suffix=".mp4"),
             valid=True, slow=True, expect=("m.npz", "o.mp4"), warnings=1)   # a clip this short: few cut points
    # (warnings: these toy face models miss the automatic search's criteria, and most of the 8 sound
    # classes have no cut point: the fit says so, -q or not)
    for name, (fn, subtype), n_warn in (("wav-8khz", (lambda x, sr: _resample(x, sr, 8000), None), 8),
                                        ("wav-96khz", (lambda x, sr: _resample(x, sr, 96000), None), 8),
                                        ("wav-stereo", (lambda x, sr: (np.stack([x, 0.5 * x], 1), sr), None), 9),
                                        ("wav-24-bit", (lambda x, sr: (x, sr), "PCM_24"), 9),
                                        ("wav-float", (lambda x, sr: (x, sr), "FLOAT"), 9)):
        case("valid", name, fit_and_synth(_face_with_wav(fn, subtype), fit_extra=("--audio-classes", "8"),
                                          synth_suffix=".npz"),
             valid=True, slow=True, expect=("m.npz", "o.npz"), warnings=n_warn)
    case("valid", "labels-range-outside-its-clip", lambda env: [[
        "fit", *_two_walks()(env), "--labels", env.write("l.csv", "file,start_s,end_s,label\nslow.bvh,0,5,a\n"
                                                           "slow.bvh,100,200,b\nfast.bvh,0,15,c\n"),
        "-o", env.out / "m.npz", "-q"]], valid=True, warnings=1, expect=("m.npz",))
    case("valid", "synth-longer-with-max-seconds", lambda env: [[
        "synth", env.model("bvh"), "-o", env.out / "o.bvh", "--seconds", "4000", "--max-seconds", "5000", "-q"]],
        valid=True, slow=True, expect=("o.bvh",))
    case("valid", "demo-creates-its-folder", lambda env: [["demo", "--out", env.out / "new", "--seconds", "5"]],
         valid=True, slow=True, expect=("new/demo.bvh", "new/demo_timeline.csv"))
    case("valid", "plot-creates-its-folder", lambda env: [["plot", env.model("bvh"), "--out", env.out / "plots"]],
         valid=True, slow=True, expect=("plots/pose_space.png", "plots/transition_matrix.png"))
    case("valid", "synth-all-outputs-together", lambda env: [[
        "synth", env.model("video"), "-o", env.out / "o.mp4", "--seconds", "1", "--timeline", env.out / "t.csv",
        "--frames", env.out / "png", "-q"]], valid=True, expect=("o.mp4", "t.csv", "png"))


# --------------------------------------------------------------------------- model files from the schema

def _schema_cases():
    for mc in modelcases.model_cases():
        if mc.valid:
            continue
        case("model-schema", mc.id, lambda env, mc=mc: ["info", modelcases.write(mc, env.d)])


# --------------------------------------------------------------------------- viewer messages

def _bigint_json(field_name: str, msg: dict) -> str:
    return json.dumps({**msg, field_name: 0}).replace(f'"{field_name}": 0', f'"{field_name}": {"9" * 400}')


def _binary(head: dict, payload: bytes = b"", claimed: int | None = None) -> bytes:
    h = json.dumps(head).encode()
    return struct.pack("<I", len(h) if claimed is None else claimed) + h + payload


#: (name, data): every one must be refused with an error message that is not ``internal``.
MESSAGES: list[tuple[str, object]] = [
    ("ping-400-digit-float", _bigint_json("t", {"type": "ping"})),
    ("pointer-400-digit-x", _bigint_json("x", {"type": "pointer", "y": 1, "width": 10, "height": 10})),
    ("pointer-1e400", '{"type": "pointer", "x": 1e400, "y": 1, "width": 10, "height": 10}'),
    ("ping-nan", '{"type": "ping", "t": NaN}'),
    ("ping-infinity", '{"type": "ping", "t": Infinity}'),
    ("ping-string", '{"type": "ping", "t": "now"}'),
    ("ping-bool", '{"type": "ping", "t": true}'),
    ("ping-missing-field", '{"type": "ping"}'),
    ("ping-extra-field", '{"type": "ping", "t": 1, "x": 2}'),
    ("unknown-type", '{"type": "teleport"}'),
    ("no-type", '{"t": 1}'),
    ("type-number", '{"type": 5}'),
    ("json-array", "[1, 2, 3]"),
    ("json-string", '"ping"'),
    ("empty-text", ""),
    ("whitespace", "   "),
    ("not-json", "{ping"),
    ("deep-nesting", "[" * 100000 + "]" * 100000),
    ("text-over-4096", '{"type": "ping", "t": 1, "pad": "' + "x" * 5000 + '"}'),
    ("command-unknown-label", '{"type": "command", "label": "nope", "source": "key"}'),
    ("command-label-too-long", '{"type": "command", "label": "' + "x" * 200 + '", "source": "key"}'),
    ("command-bad-source", '{"type": "command", "label": null, "source": "telepathy"}'),
    ("record-bad-action", '{"type": "record", "action": "pause"}'),
    ("pointer-no-sectors", '{"type": "pointer", "x": 1, "y": 1, "width": 10, "height": 10}'),
    ("pointer-width-zero", '{"type": "pointer", "x": 1, "y": 1, "width": 0, "height": 10}'),
    ("binary-too-short", b"\x01\x00"),
    ("binary-header-length-lies", _binary({"type": "camera"}, claimed=5000)),
    ("binary-header-not-utf8", struct.pack("<I", 4) + b"\xff\xfe\xfd\xfc"),
    ("binary-header-array", _binary([1, 2])),  # type: ignore[arg-type]
    ("binary-over-64k", b"\x00" * 70000),
    ("binary-form-of-text-message", _binary({"type": "ping", "t": 1}, b"x")),
    ("camera-wrong-payload", _binary({"type": "camera", "width": 8, "height": 8, "t": 0}, bytes(10))),
    ("camera-fraction-width", _binary({"type": "camera", "width": 8.5, "height": 8, "t": 0}, bytes(68))),
    ("camera-too-wide", _binary({"type": "camera", "width": 1000, "height": 8, "t": 0}, bytes(8000))),
    ("audio-odd-bytes", _binary({"type": "audio", "rate": 16000, "source": "file"}, bytes(3))),
    ("audio-bad-rate", _binary({"type": "audio", "rate": 44100, "source": "file"}, bytes(4))),
    ("audio-on-a-mocap-model", _binary({"type": "audio", "rate": 16000, "source": "file"}, bytes(320))),
]


def all_cases() -> list[Case]:
    if not CASES:
        for make in (_bvh_cases, _c3d_cases, _video_cases, _landmark_cases, _wav_cases, _labels_cases,
                     _model_file_cases, _option_cases, _valid_cases, _schema_cases):
            make()
    return CASES
