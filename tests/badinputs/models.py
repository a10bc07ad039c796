"""One small fitted model of every format (and a format-free one), built once per test session.

Bundled data only: synthetic BVH walks (``fixture_models``), C3D markers made from them, the
bundled GRID face tracks with their speech, and ``tests/data/fire_short.mp4``.
"""
from __future__ import annotations

import functools
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np

import fixture_models
from mimic import MotionModel

ROOT = Path(__file__).resolve().parents[2]
GRID = Path(str(resources.files("mimic") / "data" / "face" / "grid"))
SHORT_VIDEO = ROOT / "tests" / "data" / "fire_short.mp4"
FORMATS = ("none", "bvh", "c3d", "landmarks", "video")


@functools.lru_cache(maxsize=None)
def workdir() -> Path:
    return Path(tempfile.mkdtemp(prefix="mimic-badinputs-"))


def write_c3d(path: Path, X: np.ndarray, labels: list[str], rate: float) -> None:
    """X: (N, M, 3) marker positions."""
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [float(rate)]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    d = np.ones((4, X.shape[1], X.shape[0]))
    d[:3] = X.transpose(2, 1, 0)
    c["data"]["points"] = d
    c.write(str(path))


@functools.lru_cache(maxsize=None)
def inputs() -> dict[str, list[Path]]:
    """Input files of each format (written once into the session's folder)."""
    from mimic.formats.bvh import forward_kinematics, read_bvh

    d = workdir()
    out = {}
    bvh = []
    for k, (name, (freq, speed, turn)) in enumerate({"slow": (1.0, 25.0, 8.0), "fast": (1.25, 30.0, -12.0)}.items()):
        p = d / f"{name}.bvh"
        p.write_text(fixture_models.walk_bvh(450, freq, speed, turn, seed=k))
        bvh.append(p)
    out["bvh"] = bvh
    c3d = []
    for p in bvh:
        skel, ch, ft = read_bvh(p)
        X = forward_kinematics(skel, ch, include_end_sites=True)
        q = d / (p.stem + ".c3d")
        write_c3d(q, X[..., [0, 2, 1]] * np.array([1.0, -1.0, 1.0]), [f"m{i}" for i in range(X.shape[1])], 1 / ft)
        c3d.append(q)
    out["c3d"] = c3d
    out["landmarks"] = [GRID / "bbaf2n_mediapipe468.npz", GRID / "brbk7n_mediapipe468.npz"]
    out["wav"] = [GRID / "bbaf2n.wav", GRID / "brbk7n.wav"]
    out["video"] = [SHORT_VIDEO]
    return out


@functools.lru_cache(maxsize=None)
def image_folder() -> Path:
    """A folder of 24 PNG frames (the short video's first second, at 16x12)."""
    from PIL import Image

    from mimic.formats.video import read_video_frames

    d = workdir() / "frames"
    d.mkdir()
    frames = read_video_frames(SHORT_VIDEO, size=(16, 12))[0]
    for i, f in enumerate(frames[:24]):
        Image.fromarray(f).save(d / f"f{i}.png")
    return d


FIT_OPTIONS = {"video": ["--size", "16x12", "--auto-labels", "sector:4", "--energy", "0.9"],
               "landmarks": ["--audio-classes", "8"]}


@functools.lru_cache(maxsize=None)
def model_path(fmt: str) -> Path:
    """A saved model of format ``fmt`` (``"none"``: the format-free styles model)."""
    from mimic.formats import read_inputs
    from mimic.inputs.audio import read_with_audio

    path = workdir() / f"model_{fmt}.npz"
    if fmt == "none":
        fs = fixture_models.styles_frameset()
        fs.speed = np.abs(np.sin(np.arange(fs.n_frames) / 10.0)).astype(np.float32)   # every optional array
        fs.contacts = (np.arange(fs.n_frames)[:, None] // np.array([[7, 11]]) % 2).astype(bool)
        fs.contact_names = ["left_foot", "right_foot"]
        MotionModel(seed=1).fit(fs).save(path)
        return path
    files = inputs()
    if fmt == "landmarks":
        fs = read_with_audio(files["landmarks"], files["wav"], n_classes=8)
    elif fmt == "video":        # a video (stored as its file) and an image folder (stored as frames)
        fs = read_inputs([*files["video"], image_folder()], fps=30.0, size=(16, 12), auto_labels="sector:4")
    else:
        fs = read_inputs(files[fmt])
    MotionModel(seed=0, **({"energy": 0.9} if fmt == "video" else {})).fit(fs).save(path)
    return path


def model_data(fmt: str) -> dict[str, np.ndarray]:
    """Every array of the saved model (a fresh copy)."""
    with np.load(model_path(fmt), allow_pickle=False) as z:
        return {k: z[k].copy() for k in z.files}
