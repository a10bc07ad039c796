"""Small models, timelines and chunked feeds shared by the tests (no bundled data needed)."""
import math
from pathlib import Path

import numpy as np

from mimic import FrameSet, MotionModel, Timeline


def styles_frameset() -> FrameSet:
    """Three cyclic 'styles' in 20-D (b shares a pose region with a and c); format-free."""
    rng = np.random.default_rng(0)
    A = rng.normal(size=(3, 20))
    parts = []
    for r, w in [(1.0, 0.21), (1.2, 0.25), (0.9, 0.18)]:
        t = np.arange(500) * w
        base = np.stack([r * np.cos(t), r * np.sin(t), 0.3 * np.sin(2 * t)], 1)
        parts.append(base @ A + rng.normal(scale=0.02, size=(500, 20)))
    return FrameSet(features=np.concatenate(parts), fps=30, clip_starts=[0, 500, 1000], clip_stops=[500, 1000, 1500],
                    clip_names=["a", "b", "c"], labels=np.repeat([0, 1, 2], 500), label_names=["a", "b", "c"],
                    format="none", source={"x": np.arange(1500.0)}, source_meta={})


def styles_model() -> MotionModel:
    return MotionModel(seed=1).fit(styles_frameset())


HIERARCHY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Head
    {
      OFFSET 0 5 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 2 0
      }
    }
  }
  JOINT LeftLeg
  {
    OFFSET 2 -1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -8 0
    }
  }
  JOINT RightLeg
  {
    OFFSET -2 -1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -8 0
    }
  }
}
"""


def walk_bvh(n: int, freq: float, speed: float, turn: float, seed: int = 0) -> str:
    """A small BVH: a root walking forward while turning (deg/s), legs swinging at about ``freq`` Hz.

    Stride frequency, amplitude and turning drift slowly and a little noise is added, so the
    walk does not repeat exactly (a perfectly periodic clip collapses to one cut point).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 30.0
    f = freq * (1 + 0.25 * np.sin(2 * np.pi * t / 5.0 + seed))
    ph = 2 * np.pi * np.cumsum(f) / 30.0
    amp = 1 + 0.3 * np.sin(2 * np.pi * t / 3.7 + 1.3 * seed)
    yaw = np.cumsum(turn * (1 + 0.8 * np.sin(2 * np.pi * t / 4.3))) / 30.0 + 6 * np.sin(0.5 * ph)
    v = speed * (0.7 + 0.3 * amp) / 30.0
    x = np.concatenate([[0.0], np.cumsum(np.sin(np.radians(yaw[1:])) * v[1:])])
    z = np.concatenate([[0.0], np.cumsum(np.cos(np.radians(yaw[1:])) * v[1:])])
    noise = rng.normal(scale=0.4, size=(n, 12))
    rows = []
    for i in range(n):
        s = math.sin(ph[i]) * amp[i]
        vals = [x[i], 9 + 0.3 * abs(s), z[i], 2 * s, 3 * math.cos(ph[i]), yaw[i],
                0, 5 * s, 0, 0, -3 * s, 0, 0, 30 * s, 0, 0, -30 * s, 0]
        vals[6:] = [a + b for a, b in zip(vals[6:], noise[i])]
        rows.append(" ".join(f"{v:.6f}" for v in vals))
    return HIERARCHY + f"MOTION\nFrames: {n}\nFrame Time: {1 / 30:.8f}\n" + "\n".join(rows) + "\n"


def bvh_walk_model(directory: Path) -> MotionModel:
    """A BVH model of two synthetic walks, labels ``slow`` and ``fast``."""
    from mimic.formats import read_inputs

    paths = []
    for k, (name, (freq, speed, turn)) in enumerate({"slow": (1.0, 25.0, 8.0), "fast": (1.25, 30.0, -12.0)}.items()):
        p = Path(directory) / f"{name}.bvh"
        p.write_text(walk_bvh(450, freq, speed, turn, seed=k))
        paths.append(p)
    return MotionModel(seed=0).fit(read_inputs(paths))


def make_timeline(pos, blend=None, label=None, command=None, prev=None, clips=((0, 1000),), labels=("a", "b")):
    T = len(pos)
    pos = np.asarray(pos, dtype=np.float64)
    blend = np.zeros(T, np.float32) if blend is None else np.asarray(blend, np.float32)
    prev = np.where(blend > 0, 0.0, np.nan) if prev is None else np.asarray(prev, np.float64)
    return Timeline(fps=30.0, pos=pos, prev_pos=prev, blend=blend, cluster=np.zeros(T, np.int32),
                    label=np.zeros(T, np.int32) if label is None else np.asarray(label, np.int32),
                    command=np.full(T, -1, np.int32) if command is None else np.asarray(command, np.int32),
                    label_names=list(labels), clip_names=[f"c{i}" for i in range(len(clips))],
                    clip_starts=np.array([c[0] for c in clips]), clip_stops=np.array([c[1] for c in clips]))


def in_chunks(x, rng, lo: int, hi: int):
    """``x`` cut into consecutive chunks of random length in [lo, hi] (the last may be shorter)."""
    i = 0
    while i < len(x):
        n = int(rng.integers(lo, hi + 1))
        yield x[i:i + n]
        i += n


def frameset_timeline(fs, pos, prev=None, blend=None) -> Timeline:
    """A timeline over a frame set's clips showing ``pos`` (blended with ``prev`` by ``blend``)."""
    pos = np.asarray(pos, dtype=np.float64)
    T = len(pos)
    return Timeline(fps=fs.fps, pos=pos,
                    prev_pos=np.full(T, np.nan) if prev is None else np.asarray(prev, dtype=np.float64),
                    blend=np.zeros(T, np.float32) if blend is None else np.asarray(blend, dtype=np.float32),
                    cluster=np.zeros(T, np.int32), label=np.zeros(T, np.int32), command=np.full(T, -1, np.int32),
                    label_names=list(fs.label_names), clip_names=list(fs.clip_names),
                    clip_starts=fs.clip_starts, clip_stops=fs.clip_stops)


def facing(poses, names) -> np.ndarray:
    """Unwrapped facing angle (rad, + = turned left) of drawn poses (joint positions, Y up), from the hips:
    the character's left is LeftUpLeg - RightUpLeg, its forward that crossed with up."""
    P = np.asarray(poses, dtype=np.float64).reshape(len(poses), -1, 3)
    left = P[:, names.index("LeftUpLeg")] - P[:, names.index("RightUpLeg")]
    return np.unwrap(np.arctan2(-left[:, 2], left[:, 0]))
