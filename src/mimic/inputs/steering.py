"""Direction and speed symbols for motion capture: turn rate and root speed → controller symbols.

Motion-matching users steer a character by direction (arrow keys, a gamepad stick): turn left,
turn right, go straight, slower or faster.  MIMiC's controller can do that with symbols derived
from the data itself, as video has ``--auto-labels lean|sector``: ``mimic fit walks/*.bvh
--auto-labels heading:3`` labels every frame by how fast the character turns, ``speed:2`` by how
fast it travels, ``heading:3,speed:2`` by both.

Conventions
-----------
heading
    The BVH adapter's per-frame root heading ψ (radians, unwrapped within each clip, Y-up):
    the yaw of the root's forward axis, ``atan2(f.x, f.z)``.  ψ grows when the character turns
    **left** (counter-clockwise seen from above), whichever axis of the root points forward.
turn rate
    ω(t) = (ψ(t + h) − ψ(t − h)) / (2h) over a centred window of :data:`WINDOW_S` (1 s, about one
    gait cycle, so the hips' sway within a step cancels), shortened at clip ends; rad/s,
    positive = left.
speed
    The root's horizontal speed (``FrameSet.speed``, file units per second), averaged over the
    same window.
classes
    ``heading:N`` (N ≥ 2).  For odd N the middle class is "straight"; the magnitude thresholds are
    quantiles of \\|ω\\| over all frames of all clips, so every magnitude band holds the same share
    of frames: N = 3 cuts at the median \\|ω\\| (half the frames are "straight", the rest "left" or
    "right" by sign — the rule ``lean``'s automatic dead zone follows), N = 5 at the 1/3 and 2/3
    quantiles ("hard-left", "left", "straight", "right", "hard-right").  Even N has no straight
    class: sign, then N/2 magnitude bands.  Classes are ordered from the leftmost turn to the
    rightmost.  ``speed:N`` cuts the speed at its j/N quantiles: "slow", "fast" (N = 2); "slow",
    "medium", "fast" (N = 3); "speed0" … (slowest first) otherwise.  Combined labels are
    ``heading+speed`` names, e.g. "left+fast".
smoothing
    Each frame then takes the most common class of its window (ties: the lower class), so a class
    never flickers for a frame or two where the turn rate hovers at a threshold: a label means a
    turn that lasts (the planner steers towards subsequences *showing* a label, and a flicker would
    count as shown).
"""
from __future__ import annotations

import re

import numpy as np

from ..errors import MimicError

__all__ = ["WINDOW_S", "parse_steering_spec", "is_steering_spec", "turn_rate", "window_mean", "turn_classes",
           "speed_classes", "window_mode", "turn_names", "speed_names", "steering_labels", "turn_level", "turn_sign", "speed_rank"]

#: Seconds of the centred window over which turn rate and speed are measured (about one gait cycle).
WINDOW_S = 1.0
_KINDS = ("heading", "speed")


def parse_steering_spec(spec: str) -> list[tuple[str, int]]:
    """``heading:N``, ``speed:N`` or both joined by a comma → ``[(kind, N), ...]`` (heading first)."""
    parts = [p.strip().lower() for p in str(spec).split(",")]
    out: dict[str, int] = {}
    for p in parts:
        kind, sep, arg = p.partition(":")
        if kind not in _KINDS or not sep:
            raise MimicError(f"--auto-labels for motion capture must be heading:N, speed:N or both "
                             f"(heading:3,speed:2), got {spec!r}")
        if kind in out:
            raise MimicError(f"--auto-labels {spec!r}: {kind} is given twice")
        try:
            n = int(arg)
        except ValueError:
            n = -1
        if n < 2 or n > 9:
            raise MimicError(f"--auto-labels {spec!r}: {kind}:N needs a whole number N from 2 to 9")
        out[kind] = n
    return [(k, out[k]) for k in _KINDS if k in out]


def is_steering_spec(spec: str) -> bool:
    """Whether ``spec`` names direction / speed classes (as opposed to the video quantisers)."""
    return str(spec).strip().lower().startswith(_KINDS)


def _windows(n: int, fps: float, clip_starts, clip_stops, window_s: float):
    """Per frame: the window's first and last frame (inclusive), clipped to the frame's clip."""
    h = max(1, int(round(window_s * fps / 2)))
    t = np.arange(n)
    a = np.empty(n, dtype=np.int64)
    b = np.empty(n, dtype=np.int64)
    for s, e in zip(np.asarray(clip_starts), np.asarray(clip_stops)):
        a[s:e] = np.maximum(t[s:e] - h, s)
        b[s:e] = np.minimum(t[s:e] + h, e - 1)
    return a, b


def turn_rate(heading, fps: float, clip_starts, clip_stops, window_s: float = WINDOW_S) -> np.ndarray:
    """Turn rate ω (rad/s, positive = left) of every frame over a centred window inside its clip.

    Parameters
    ----------
    heading : ndarray of shape (n_frames,)
        Unwrapped root heading (radians) of consecutive frames; clips are unwrapped separately.
    fps : float
    clip_starts, clip_stops : ndarray of shape (n_clips,)
    window_s : float

    Returns
    -------
    ndarray of shape (n_frames,), float64 (0 for a one-frame clip)
    """
    psi = np.asarray(heading, dtype=np.float64)
    a, b = _windows(len(psi), fps, clip_starts, clip_stops, window_s)
    span = (b - a) / float(fps)
    return np.where(span > 0, (psi[b] - psi[a]) / np.where(span > 0, span, 1.0), 0.0)


def window_mean(x, fps: float, clip_starts, clip_stops, window_s: float = WINDOW_S) -> np.ndarray:
    """Mean of ``x`` over the same centred window inside each clip (prefix sums; O(n))."""
    x = np.asarray(x, dtype=np.float64)
    a, b = _windows(len(x), fps, clip_starts, clip_stops, window_s)
    c = np.concatenate([[0.0], np.cumsum(x)])
    return (c[b + 1] - c[a]) / (b + 1 - a)


def window_mode(codes, n: int, fps: float, clip_starts, clip_stops, window_s: float = WINDOW_S) -> np.ndarray:
    """Most common of ``n`` classes over each frame's centred window inside its clip (ties: the lower class)."""
    codes = np.asarray(codes, dtype=np.int64)
    a, b = _windows(len(codes), fps, clip_starts, clip_stops, window_s)
    counts = np.stack([np.concatenate([[0], np.cumsum(codes == k)]) for k in range(n)])
    return np.argmax(counts[:, b + 1] - counts[:, a], axis=0).astype(np.int64)


def turn_names(n: int) -> list[str]:
    """Class names of ``heading:n``, leftmost turn first."""
    m = n // 2
    if m == 1:
        mags = [""]
    elif m == 2:
        mags = ["", "hard-"]
    else:
        mags = [f"{j}" for j in range(1, m + 1)]
    if m <= 2:
        left = [f"{p}left" for p in mags]
        right = [f"{p}right" for p in mags]
    else:
        left = [f"left{p}" for p in mags]
        right = [f"right{p}" for p in mags]
    return left[::-1] + (["straight"] if n % 2 else []) + right


def speed_names(n: int) -> list[str]:
    """Class names of ``speed:n``, slowest first."""
    return {2: ["slow", "fast"], 3: ["slow", "medium", "fast"]}.get(n, [f"speed{k}" for k in range(n)])


def turn_classes(omega, n: int) -> tuple[np.ndarray, list[float]]:
    """Quantise turn rates into ``n`` classes (0 = leftmost); returns codes and the magnitude thresholds.

    Thresholds (rad/s) are quantiles of |ω| such that every magnitude band holds the same share of
    the frames (see the module docstring).
    """
    w = np.asarray(omega, dtype=np.float64)
    if n < 2:
        raise MimicError(f"heading classes need n >= 2, got {n}")
    m = n // 2
    mag = np.abs(w)
    bands = m + (n % 2)                       # magnitude bands: straight (odd n) + m turning bands
    thr = [float(np.quantile(mag, j / bands)) for j in range(1, bands)] if len(w) else [0.0] * (bands - 1)
    level = np.searchsorted(np.asarray(thr), mag, side="right")    # 0 .. bands-1
    if n % 2:
        turning = level                        # 0: straight, 1..m: bands
        centre = m
        codes = np.where(turning == 0, centre, np.where(w > 0, centre - turning, centre + turning))
    else:
        band = level + 1                       # 1..m
        codes = np.where(w > 0, m - band, m - 1 + band)
    return codes.astype(np.int64), thr


def speed_classes(speed, n: int) -> tuple[np.ndarray, list[float]]:
    """Quantise speeds into ``n`` equally filled classes (0 = slowest); returns codes and thresholds."""
    v = np.asarray(speed, dtype=np.float64)
    thr = [float(np.quantile(v, j / n)) for j in range(1, n)] if len(v) else [0.0] * (n - 1)
    return np.searchsorted(np.asarray(thr), v, side="right").astype(np.int64), thr


def steering_labels(heading, speed, fps: float, clip_starts, clip_stops, spec: str,
                    window_s: float = WINDOW_S) -> tuple[np.ndarray, list[str], dict]:
    """Label every frame by turn-rate and/or speed class.

    Parameters
    ----------
    heading : ndarray of shape (n_frames,)
        Unwrapped root heading per frame (rad).
    speed : ndarray of shape (n_frames,) or None
        Root horizontal speed per frame (needed for ``speed:N``).
    fps : float
    clip_starts, clip_stops : ndarray of shape (n_clips,)
    spec : str
        ``heading:N``, ``speed:N`` or ``heading:N,speed:M``.

    Returns
    -------
    labels : ndarray of shape (n_frames,), int32
        Index into ``names``.
    names : list of str
        The classes that occur, in class order (combined: heading-major).
    info : dict
        JSON-able: ``spec``, ``window_s`` and per kind its ``n``, ``names`` and ``thresholds``
        (heading: |ω| in deg/s; speed: file units/s).
    """
    kinds = parse_steering_spec(spec)
    n = len(heading)
    codes = np.zeros(n, dtype=np.int64)
    all_names = [""]
    info: dict = {"spec": str(spec), "window_s": float(window_s)}
    for kind, k in kinds:
        if kind == "heading":
            c, thr = turn_classes(turn_rate(heading, fps, clip_starts, clip_stops, window_s), k)
            names = turn_names(k)
            info["heading"] = {"n": k, "names": names, "thresholds_deg_s": [round(float(np.degrees(t)), 4) for t in thr]}
        else:
            if speed is None:
                raise MimicError("speed classes need the root speed of every frame")
            c, thr = speed_classes(window_mean(speed, fps, clip_starts, clip_stops, window_s), k)
            names = speed_names(k)
            info["speed"] = {"n": k, "names": names, "thresholds": [round(t, 6) for t in thr]}
        codes = codes * k + window_mode(c, k, fps, clip_starts, clip_stops, window_s)
        all_names = [f"{a}+{b}" if a else b for a in all_names for b in names]
    used = np.unique(codes)
    lut = np.full(len(all_names), -1, dtype=np.int32)
    lut[used] = np.arange(len(used), dtype=np.int32)
    return lut[codes], [all_names[i] for i in used], info


def turn_level(name: str) -> int | None:
    """Signed turn class of a label: +1 "left", +2 "hard-left" (or "leftK": +K), 0 "straight", negative
    for right; None for a label without a heading class (e.g. a style name)."""
    head = str(name).split("+")[0]
    m = re.fullmatch(r"(hard-)?(left|right)(\d*)", head)
    if m:
        level = int(m.group(3)) if m.group(3) else (2 if m.group(1) else 1)
        return level if m.group(2) == "left" else -level
    return 0 if head == "straight" else None


def turn_sign(name: str) -> int | None:
    """+1 for a left-turn label, -1 for right, 0 for straight, None for a label without a heading class."""
    level = turn_level(name)
    return None if level is None else int(np.sign(level))


def speed_rank(name: str) -> int | None:
    """An ordinal of a label's speed class (slow < medium < fast, speed0 < speed1 …; None without one)."""
    tail = str(name).split("+")[-1]
    if tail in ("slow", "medium", "fast"):
        return {"slow": 0, "medium": 1, "fast": 2}[tail]
    m = re.fullmatch(r"speed(\d)", tail)
    return int(m.group(1)) if m else None
