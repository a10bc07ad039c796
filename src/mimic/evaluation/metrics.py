"""Metrics of synthesized motion: quality, novelty, responsiveness, as pure functions over arrays.

:mod:`mimic.evaluation.evaluate` reads the files and calls these;
definitions are in ``docs/evaluate.md``; in short:

Motion quality (mocap)
    * **acceleration / jerk**: finite differences of world joint positions
      (second central difference × fps², third difference × fps³), one
      magnitude per joint and frame.  Summarised by p50/p99/p99.9 over all
      output frames, over *transition* frames (stencils touching a blend
      span, see :func:`transition_mask`) and over the source clips (never
      differencing across a clip boundary).
    * **foot skating**: horizontal foot speed while the foot is in contact;
      contact = foot height below a height threshold AND horizontal speed
      below a speed threshold, both derived from the source data
      (:func:`contact_thresholds`).  Source and output use the same
      thresholds.
    * **root continuity**: per-frame root displacement; a step larger than
      ``jump_factor`` × the source's p99.9 step is a detected jump.

Novelty and responsiveness (any format, from the timeline)
    * longest run copied from one source clip, distinct source frames used,
      share of frames inside transitions, transitions per minute;
    * time from each command change to the first frame showing the
      requested label (median, p95, max, success within 5 s), and the
      share of commanded frames that show the requested label;
    * stalls: runs of output frames that show the same source position;
      loops: output frames re-showing a source frame shown within the
      previous 5 s (a walk trapped in a cycle).

Lengths are in the source file's own units ("file units"): the bundled CMU
BVH files carry no unit declaration, so none is assumed.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import MimicError
from ..timeline import Timeline

PERCENTILES = (50.0, 99.0, 99.9)
SUCCESS_S = 5.0

__all__ = [
    "PERCENTILES", "SUCCESS_S", "accel_magnitudes", "jerk_magnitudes", "clipwise", "percentiles",
    "transition_spans", "transition_mask", "foot_joints", "horizontal_speed", "contact_thresholds",
    "foot_contact", "skating", "root_steps", "root_jumps", "copied_runs", "novelty", "command_latencies",
    "latency_summary", "command_compliance", "stalls", "repetition", "frame_change", "evaluate_mocap",
    "evaluate_timeline", "distribution",
]


# --------------------------------------------------------------------------- kinematics

def accel_magnitudes(P: np.ndarray, fps: float) -> np.ndarray:
    """Joint acceleration magnitudes by the second central difference.

    Parameters
    ----------
    P : ndarray of shape (n, J, 3)
        Joint positions of consecutive frames.
    fps : float

    Returns
    -------
    ndarray of shape (max(n - 2, 0), J)
        Row ``k`` is ``|P[k+2] - 2 P[k+1] + P[k]| · fps²``, the acceleration
        at frame ``k + 1`` (stencil frames ``k .. k+2``).
    """
    P = np.asarray(P, dtype=np.float64)
    if P.shape[0] < 3:
        return np.zeros((0,) + P.shape[1:-1])
    a = (P[2:] - 2.0 * P[1:-1] + P[:-2]) * (fps * fps)
    return np.linalg.norm(a, axis=-1)


def jerk_magnitudes(P: np.ndarray, fps: float) -> np.ndarray:
    """Joint jerk magnitudes by the third difference.

    Parameters
    ----------
    P : ndarray of shape (n, J, 3)
    fps : float

    Returns
    -------
    ndarray of shape (max(n - 3, 0), J)
        Row ``k`` is ``|P[k+3] - 3 P[k+2] + 3 P[k+1] - P[k]| · fps³``
        (stencil frames ``k .. k+3``); exact for cubic motion.
    """
    P = np.asarray(P, dtype=np.float64)
    if P.shape[0] < 4:
        return np.zeros((0,) + P.shape[1:-1])
    j = (P[3:] - 3.0 * P[2:-1] + 3.0 * P[1:-2] - P[:-3]) * (fps ** 3)
    return np.linalg.norm(j, axis=-1)


def clipwise(fn, P: np.ndarray, clip_starts, clip_stops, *args) -> np.ndarray:
    """Apply a per-sequence metric to every clip and concatenate (never across clips).

    Parameters
    ----------
    fn : callable(P_clip, *args) -> ndarray of shape (m, ...)
    P : ndarray of shape (n, ...)
    clip_starts, clip_stops : sequences of int, shape (n_clips,)
    """
    parts = [fn(P[int(a):int(b)], *args) for a, b in zip(clip_starts, clip_stops)]
    parts = [p for p in parts if len(p)]
    if not parts:
        return fn(P[:0], *args)
    return np.concatenate(parts, axis=0)


def percentiles(x: np.ndarray, qs=PERCENTILES) -> dict:
    """``{"p50": …, "p99": …, "p99.9": …}`` of all values of ``x`` (None if empty)."""
    x = np.asarray(x, dtype=np.float64).ravel()
    out = {}
    for q in qs:
        key = f"p{q:g}"
        out[key] = float(np.percentile(x, q)) if x.size else None
    return out


# --------------------------------------------------------------------------- transitions

def transition_spans(blend: np.ndarray, pos: np.ndarray | None = None) -> list[tuple[int, int]]:
    """Output frame spans ``[start, stop)`` of blended transitions (and hard cuts).

    Parameters
    ----------
    blend : ndarray of shape (T,)
        Weight of the blended-out stream (``Timeline.blend``).
    pos : ndarray of shape (T,) or None
        Source positions; outside a blend, a step backwards or forwards by
        more than 3 frames is a hard cut and gives a span of length 1.

    Returns
    -------
    list of (int, int)
    """
    b = np.asarray(blend, dtype=np.float64) > 0
    spans = _runs(b)
    if pos is not None and len(pos) > 1:
        d = np.diff(np.asarray(pos, dtype=np.float64))
        cut = np.zeros(len(b), dtype=bool)
        cut[1:] = ((d < 0) | (d > 3)) & ~b[1:]   # a repeat (d == 0) is a stall, not a cut
        spans += [(int(i), int(i) + 1) for i in np.flatnonzero(cut)]
    return sorted(spans)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def transition_mask(spans: list[tuple[int, int]], n_frames: int, stencil: int) -> np.ndarray:
    """Which finite-difference values touch a transition.

    A transition span ``[s, e)`` is widened to the frames ``s-1 .. e`` (the
    last frame before the blend and the first after it: the jumps into and
    out of the blend).  Value ``k`` of a difference with ``stencil`` frames
    (3 for acceleration, 4 for jerk) uses frames ``k .. k+stencil-1``; it is
    a transition value if any of them lies in a widened span.

    Returns
    -------
    ndarray of bool, shape (max(n_frames - stencil + 1, 0),)
    """
    m = max(n_frames - stencil + 1, 0)
    hit = np.zeros(n_frames + 1, dtype=np.int64)
    for s, e in spans:
        a, b = max(s - 1, 0), min(e + 1, n_frames)
        if b > a:
            hit[a] += 1
            hit[b] -= 1
    inside = np.cumsum(hit)[:n_frames] > 0
    if m == 0:
        return np.zeros(0, dtype=bool)
    c = np.concatenate([[0], np.cumsum(inside)])
    return (c[stencil:stencil + m] - c[:m]) > 0


# --------------------------------------------------------------------------- feet

def foot_joints(names: list[str]) -> list[int]:
    """Indices of the ankle and toe joints of a skeleton, by name.

    Joints whose lower-cased name contains ``foot``, ``ankle`` or ``toe``
    (``LeftFoot``, ``RightToeBase`` …); End Sites are not joints here.
    """
    keys = ("foot", "ankle", "toe")
    return [j for j, n in enumerate(names) if any(k in n.lower() for k in keys)]


def _height_and_horizontal(P: np.ndarray, up: str) -> tuple[np.ndarray, np.ndarray]:
    """Height ``(…,)`` and horizontal coordinates ``(…, 2)`` of positions ``(…, 3)``."""
    if up == "z":
        return P[..., 2], P[..., :2]
    return P[..., 1], P[..., [0, 2]]


def horizontal_speed(F: np.ndarray, fps: float, up: str = "y") -> np.ndarray:
    """Horizontal speed of points, central differences (one-sided at the ends).

    Parameters
    ----------
    F : ndarray of shape (n, K, 3)
    Returns
    -------
    ndarray of shape (n, K)
    """
    _, H = _height_and_horizontal(np.asarray(F, dtype=np.float64), up)
    if H.shape[0] < 2:
        return np.zeros(H.shape[:-1])
    return np.linalg.norm(np.gradient(H, axis=0), axis=-1) * fps


def contact_thresholds(heights: np.ndarray, speeds: np.ndarray, height_q: float = 30.0,
                       speed_q: float = 50.0) -> tuple[np.ndarray, np.ndarray]:
    """Per-foot contact thresholds derived from the source.

    Parameters
    ----------
    heights, speeds : ndarray of shape (n, K)
        Source foot heights and horizontal speeds (K foot joints).
    height_q : float
        Height threshold = this percentile of each foot's source height.
    speed_q : float
        Speed threshold = this percentile of each foot's source horizontal
        speed.  In walking a foot is still (stance) for roughly half of the
        time and fast (swing) otherwise, so the median falls between the two.

    Returns
    -------
    h_thr, v_thr : ndarray of shape (K,)
    """
    heights = np.asarray(heights, dtype=np.float64)
    speeds = np.asarray(speeds, dtype=np.float64)
    return np.percentile(heights, height_q, axis=0), np.percentile(speeds, speed_q, axis=0)


def foot_contact(heights: np.ndarray, speeds: np.ndarray, h_thr: np.ndarray, v_thr: np.ndarray) -> np.ndarray:
    """Contact mask ``(n, K)``: height ≤ h_thr and horizontal speed ≤ v_thr."""
    return (np.asarray(heights) <= np.asarray(h_thr)) & (np.asarray(speeds) <= np.asarray(v_thr))


def skating(F: np.ndarray, fps: float, h_thr: np.ndarray, v_thr: np.ndarray, up: str = "y") -> dict:
    """Foot skating: horizontal foot speed while in contact.

    Parameters
    ----------
    F : ndarray of shape (n, K, 3)
        Positions of K foot joints.
    fps : float
    h_thr, v_thr : ndarray of shape (K,)
        Contact thresholds (:func:`contact_thresholds`).

    Returns
    -------
    dict with ``mean_speed`` (mean horizontal speed over contact frames,
    units/s), ``p95_speed``, ``contact_share`` (share of foot-frames in
    contact), ``slide_per_s`` (horizontal distance slid in contact per
    second of motion, summed over the feet) and ``low_mean_speed`` (mean
    horizontal speed over all frames below the height threshold, whatever
    their speed: the height-only definition, which a fast slide cannot
    escape).
    """
    F = np.asarray(F, dtype=np.float64)
    h, _ = _height_and_horizontal(F, up)
    return _skating_from(h, horizontal_speed(F, fps, up), fps, h_thr, v_thr)


def _skating_from(h: np.ndarray, v: np.ndarray, fps: float, h_thr, v_thr) -> dict:
    c = foot_contact(h, v, h_thr, v_thr)
    low = h <= np.asarray(h_thr)
    sv = v[c]
    dur = h.shape[0] / fps if h.shape[0] else 1.0
    return {"mean_speed": float(sv.mean()) if sv.size else 0.0,
            "p95_speed": float(np.percentile(sv, 95)) if sv.size else 0.0,
            "contact_share": float(c.mean()) if c.size else 0.0,
            "slide_per_s": float(sv.sum() / fps / dur) if sv.size else 0.0,
            "low_mean_speed": float(v[low].mean()) if low.any() else 0.0}


# --------------------------------------------------------------------------- root

def root_steps(R: np.ndarray) -> np.ndarray:
    """Per-frame root displacement ``|R[t+1] - R[t]|``, shape (n-1,), from positions (n, 3)."""
    R = np.asarray(R, dtype=np.float64)
    if len(R) < 2:
        return np.zeros(0)
    return np.linalg.norm(np.diff(R, axis=0), axis=-1)


def root_jumps(steps: np.ndarray, source_steps: np.ndarray, jump_factor: float = 2.0) -> dict:
    """Detected root discontinuities.

    A step (output frame ``t`` → ``t+1``) is a jump if it exceeds
    ``jump_factor`` × the p99.9 of the source's own per-frame root steps.

    Returns
    -------
    dict with ``max_step``, ``source_p99.9_step``, ``source_max_step``,
    ``threshold``, ``max_ratio`` (max_step / source p99.9), ``jumps`` (count)
    and ``jump_frames`` (the frames ``t+1`` arriving by a jump, at most 20).
    """
    steps = np.asarray(steps, dtype=np.float64)
    src = np.asarray(source_steps, dtype=np.float64)
    p = float(np.percentile(src, 99.9)) if src.size else 0.0
    thr = jump_factor * p
    big = np.flatnonzero(steps > thr) + 1
    mx = float(steps.max()) if steps.size else 0.0
    return {"max_step": mx, "source_p99.9_step": p, "source_max_step": float(src.max()) if src.size else 0.0,
            "threshold": thr, "jump_factor": float(jump_factor),
            "max_ratio": mx / p if p > 0 else (math.inf if mx > 0 else 0.0),
            "jumps": int(big.size), "jump_frames": big[:20].tolist()}


# --------------------------------------------------------------------------- novelty

def copied_runs(pos: np.ndarray, blend: np.ndarray, clip_starts: np.ndarray) -> np.ndarray:
    """Lengths (frames) of runs copied verbatim from one source clip.

    A run is a maximal stretch of unblended output frames whose source
    position advances by exactly one frame per output frame inside one
    clip; blended frames belong to no run.

    Parameters
    ----------
    pos : ndarray of shape (T,)
        Global source position of each output frame.
    blend : ndarray of shape (T,)
    clip_starts : ndarray of shape (n_clips,)

    Returns
    -------
    ndarray of int, the run lengths in output order.
    """
    pos = np.asarray(pos, dtype=np.float64)
    plain = np.asarray(blend) <= 0
    if pos.size == 0:
        return np.zeros(0, dtype=np.int64)
    clip = np.searchsorted(np.asarray(clip_starts), np.rint(pos), side="right") - 1
    cont = np.zeros(len(pos), dtype=bool)
    cont[1:] = (np.abs(np.diff(pos) - 1.0) < 1e-9) & (clip[1:] == clip[:-1]) & plain[1:] & plain[:-1]
    start = plain & ~cont                       # plain frames that do not continue the previous one
    run_id = np.cumsum(start) - 1
    return np.bincount(run_id[plain], minlength=int(start.sum())).astype(np.int64)


def novelty(tl: Timeline, n_source_frames: int) -> dict:
    """Novelty of a synthesized timeline against its source.

    Returns
    -------
    dict with ``longest_copy_frames``, ``longest_copy_s``, ``mean_copy_s``,
    ``distinct_source_frames``, ``source_share`` (distinct / source frames),
    ``transition_share`` (share of output frames inside a blend),
    ``transitions`` and ``transitions_per_min``.
    """
    runs = copied_runs(tl.pos, tl.blend, tl.clip_starts)
    distinct = int(np.unique(tl.frame_index()).size)
    T = len(tl)
    n_tr = len(transition_spans(tl.blend, tl.pos))
    minutes = T / tl.fps / 60.0
    return {"longest_copy_frames": int(runs.max()) if runs.size else 0,
            "longest_copy_s": float(runs.max() / tl.fps) if runs.size else 0.0,
            "mean_copy_s": float(runs.mean() / tl.fps) if runs.size else 0.0,
            "distinct_source_frames": distinct, "source_frames": int(n_source_frames),
            "source_share": distinct / n_source_frames if n_source_frames else 0.0,
            "transition_share": float(np.mean(np.asarray(tl.blend) > 0)) if T else 0.0,
            "transitions": n_tr, "transitions_per_min": n_tr / minutes if minutes > 0 else 0.0}


# --------------------------------------------------------------------------- responsiveness

def command_latencies(command: np.ndarray, label: np.ndarray, fps: float) -> list[dict]:
    """Time from each command change to the first frame showing the requested label.

    A command change is an output frame whose command differs from the
    previous frame's (or frame 0 with a command), to a label id ≥ 0.  The
    search ends at the next change; if the label is not shown before then
    (or before the end) the command was not reached (``latency_s`` None).
    A change to "no command" (-1) is not measured.

    Parameters
    ----------
    command, label : ndarray of shape (T,)
        Requested and shown label id per output frame (-1: none).
    fps : float

    Returns
    -------
    list of dict with ``frame``, ``time_s``, ``label`` (id), ``latency_frames``,
    ``latency_s`` (None if not reached) and ``window_s`` (time available
    until the next change or the end).
    """
    command = np.asarray(command)
    label = np.asarray(label)
    T = len(command)
    if T == 0:
        return []
    ch = np.flatnonzero(np.concatenate([[command[0] >= 0], command[1:] != command[:-1]]))
    out = []
    for i, f in enumerate(ch):
        r = int(command[f])
        if r < 0:
            continue
        stop = int(ch[i + 1]) if i + 1 < len(ch) else T
        hit = np.flatnonzero(label[f:stop] == r)
        k = int(hit[0]) if hit.size else None
        out.append({"frame": int(f), "time_s": float(f / fps), "label": r, "latency_frames": k,
                    "latency_s": None if k is None else k / fps, "window_s": float((stop - f) / fps)})
    return out


def latency_summary(lat: list[dict], success_s: float = SUCCESS_S) -> dict:
    """Median, p95 and max latency over the reached commands; success within ``success_s``.

    ``success`` is the share of *all* measured commands reached within
    ``success_s`` seconds; ``censored`` counts commands whose window (time
    to the next command or the end) was shorter than ``success_s`` and that
    were not reached — they can be neither a success nor a proven failure,
    and are left out of the success share.
    """
    reached = np.array([d["latency_s"] for d in lat if d["latency_s"] is not None], dtype=np.float64)
    censored = sum(1 for d in lat if d["latency_s"] is None and d["window_s"] < success_s)
    judged = len(lat) - censored
    ok = int(np.sum(reached <= success_s + 1e-12))
    return {"commands": len(lat), "reached": int(reached.size), "censored": censored,
            "median_s": float(np.median(reached)) if reached.size else None,
            "p95_s": float(np.percentile(reached, 95)) if reached.size else None,
            "max_s": float(reached.max()) if reached.size else None,
            "success_within_s": success_s, "success": ok / judged if judged else None}


def command_compliance(command: np.ndarray, label: np.ndarray) -> float | None:
    """Share of the output frames with a command (≥ 0) that show the requested label (None: no command)."""
    command = np.asarray(command)
    on = command >= 0
    return float(np.mean(np.asarray(label)[on] == command[on])) if on.any() else None


def stalls(pos: np.ndarray, fps: float) -> dict:
    """Dead ends: runs of consecutive output frames showing the same source position.

    Returns
    -------
    dict with ``runs`` (number of runs of ≥ 2 identical frames),
    ``frames`` (output frames that repeat their predecessor) and
    ``longest_s`` (longest such hold, seconds, including its first frame).
    """
    pos = np.asarray(pos, dtype=np.float64)
    if pos.size < 2:
        return {"runs": 0, "frames": 0, "longest_s": 0.0}
    same = np.diff(pos) == 0
    runs = _runs(same)
    longest = max((e - s for s, e in runs), default=0)
    return {"runs": len(runs), "frames": int(same.sum()), "longest_s": (longest + 1) / fps if runs else 0.0}


def repetition(pos: np.ndarray, fps: float, window_s: float = 5.0) -> dict:
    """Loops: output frames re-showing a source frame shown shortly before.

    Output frame ``t`` *repeats* if its source frame (rounded position) was
    also shown at some output frame in ``[t - window, t)``.  A walk trapped
    in a cycle (a cluster whose only continuation leads back to itself)
    repeats on every frame after its first lap; ordinary synthesis repeats
    only in short bursts.

    Returns
    -------
    dict with ``window_s``, ``share`` (share of repeating output frames) and
    ``longest_s`` (longest run of consecutive repeating frames, seconds)
    and ``longest_start_s`` (its start time).
    """
    idx = np.rint(np.asarray(pos, dtype=np.float64)).astype(np.int64)
    T = len(idx)
    if T < 2:
        return {"window_s": window_s, "share": 0.0, "longest_s": 0.0, "longest_start_s": None}
    order = np.lexsort((np.arange(T), idx))          # by source frame, then output time
    same = idx[order][1:] == idx[order][:-1]
    gap = np.diff(order)
    rep = np.zeros(T, dtype=bool)
    rep[order[1:][same & (gap <= window_s * fps)]] = True
    runs = _runs(rep)
    s, e = max(runs, key=lambda r: r[1] - r[0], default=(0, 0))
    return {"window_s": window_s, "share": float(rep.mean()), "longest_s": (e - s) / fps,
            "longest_start_s": s / fps if e > s else None}


# --------------------------------------------------------------------------- video

def frame_change(frames) -> np.ndarray:
    """Mean absolute change between consecutive frames, shape (n-1,).

    Parameters
    ----------
    frames : ndarray of shape (n, ...) or iterable of equally shaped arrays
    """
    out, prev = [], None
    for f in frames:
        f = np.asarray(f, dtype=np.float32)
        if prev is not None:
            out.append(float(np.mean(np.abs(f - prev))))
        prev = f
    return np.asarray(out, dtype=np.float64)


# --------------------------------------------------------------------------- summaries

def evaluate_timeline(tl: Timeline, n_source_frames: int) -> dict:
    """Format-independent metrics of a timeline: novelty, responsiveness, stalls."""
    lat = command_latencies(tl.command, tl.label, tl.fps)
    names = tl.label_names
    return {"novelty": novelty(tl, n_source_frames),
            "responsiveness": {**latency_summary(lat), "on_label_share": command_compliance(tl.command, tl.label),
                               "per_command": [{**d, "label": names[d["label"]]} for d in lat]},
            "stalls": stalls(tl.pos, tl.fps), "repetition": repetition(tl.pos, tl.fps)}


def distribution(values: np.ndarray, source: np.ndarray) -> dict:
    """Percentiles of output values beside the source's, and their ratios."""
    s = percentiles(values)
    src = percentiles(source)
    ratio = {k: (s[k] / src[k] if (s[k] is not None and src[k]) else None) for k in s}
    return {"output": s, "source": src, "ratio": ratio, "n": int(np.asarray(values).size)}


def evaluate_mocap(P: np.ndarray, fps: float, joint_names: list[str], source_P: np.ndarray,
                   clip_starts, clip_stops, tl: Timeline | None = None, up: str = "y",
                   jump_factor: float = 2.0) -> dict:
    """Motion-quality metrics of mocap output against its source.

    Parameters
    ----------
    P : ndarray of shape (T, J, 3)
        World joint positions of the output.
    fps : float
    joint_names : list of str, length J
    source_P : ndarray of shape (n_source, J, 3)
        World joint positions of every source frame (clips concatenated).
    clip_starts, clip_stops : ndarray of shape (n_clips,)
    tl : Timeline or None
        Gives the transition frames; without it only all-frame figures.
    up : {"y", "z"}

    Returns
    -------
    dict with ``acceleration``, ``jerk`` (each ``all`` and ``transition``:
    output/source percentiles and ratios), ``foot_skating`` and ``root``.
    """
    P = np.asarray(P, dtype=np.float64)
    S = np.asarray(source_P, dtype=np.float64)
    if P.ndim != 3 or S.ndim != 3 or P.shape[1:] != S.shape[1:]:
        raise MimicError(f"output joints {P.shape[1:]} do not match the source's {S.shape[1:]}")
    T = P.shape[0]
    acc, src_acc = accel_magnitudes(P, fps), clipwise(accel_magnitudes, S, clip_starts, clip_stops, fps)
    jrk, src_jrk = jerk_magnitudes(P, fps), clipwise(jerk_magnitudes, S, clip_starts, clip_stops, fps)
    out = {"acceleration": {"all": distribution(acc, src_acc)}, "jerk": {"all": distribution(jrk, src_jrk)}}
    if tl is not None:
        spans = transition_spans(tl.blend, tl.pos)
        ma, mj = transition_mask(spans, T, 3), transition_mask(spans, T, 4)
        out["acceleration"]["transition"] = distribution(acc[ma], src_acc)
        out["jerk"]["transition"] = distribution(jrk[mj], src_jrk)
    # feet
    feet = foot_joints(joint_names)
    if feet:
        Sh, _ = _height_and_horizontal(S[:, feet], up)
        Sv = clipwise(horizontal_speed, S[:, feet], clip_starts, clip_stops, fps, up)
        h_thr, v_thr = contact_thresholds(Sh, Sv)
        src_sk = _skating_clipwise(S[:, feet], fps, h_thr, v_thr, up, clip_starts, clip_stops)
        out["foot_skating"] = {
            "joints": [joint_names[j] for j in feet],
            "height_threshold": dict(zip([joint_names[j] for j in feet], h_thr.round(4).tolist())),
            "speed_threshold": dict(zip([joint_names[j] for j in feet], v_thr.round(4).tolist())),
            "rule": "contact: height <= p30 of the foot's source height and horizontal speed <= p50 of its "
                    "source horizontal speed",
            "output": skating(P[:, feet], fps, h_thr, v_thr, up), "source": src_sk}
    else:
        out["foot_skating"] = None
    rs = root_steps(P[:, 0])
    src_rs = clipwise(root_steps, S[:, 0], clip_starts, clip_stops)
    out["root"] = root_jumps(rs, src_rs, jump_factor)
    return out


def _skating_clipwise(F, fps, h_thr, v_thr, up, clip_starts, clip_stops) -> dict:
    """:func:`skating` over clips: speeds are never differenced across a clip boundary."""
    h, _ = _height_and_horizontal(F, up)
    return _skating_from(h, clipwise(horizontal_speed, F, clip_starts, clip_stops, fps, up), fps, h_thr, v_thr)
