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
    * **foot skating**: the horizontal speed of a contact joint while its
      contact is on — the model's contact labels for the source (found
      once, from each file's own thresholds), the timeline's for the output
      (:func:`skating`); split into frames inside and outside transitions.
    * **floor**: each second's lowest contact-joint height, against the
      source's range (:func:`lowest_per_second`, :func:`floor_range`).
    * **root continuity**: per-frame displacement of the travel joint; a
      step larger than ``jump_factor`` × the source's p99.9 step is a
      detected jump.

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
    "transition_spans", "transition_mask", "horizontal_speed", "skating", "lowest_per_second",
    "floor_range", "root_steps", "root_jumps", "copied_runs", "novelty", "command_latencies",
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


def _per_source_frame(fn, S: np.ndarray, clip_starts, clip_stops, fps: float, lead: int) -> np.ndarray:
    """A difference metric of the source (``fn``: accel or jerk magnitudes) indexed by source frame: value
    ``k`` of a clip belongs to frame ``k + lead``; NaN where a clip has none."""
    out = np.full(S.shape[:2], np.nan)
    for a, b in zip(clip_starts, clip_stops):
        v = fn(S[int(a):int(b)], fps)
        out[int(a) + lead:int(a) + lead + len(v)] = v
    return out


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

def horizontal_speed(F: np.ndarray, fps: float) -> np.ndarray:
    """Horizontal speed of points in a Y-up frame, central differences (one-sided at the ends).

    Parameters
    ----------
    F : ndarray of shape (n, K, 3)
    Returns
    -------
    ndarray of shape (n, K)
    """
    H = np.asarray(F, dtype=np.float64)[..., [0, 2]]
    if H.shape[0] < 2:
        return np.zeros(H.shape[:-1])
    return np.linalg.norm(np.gradient(H, axis=0), axis=-1) * fps


def skating(F: np.ndarray, fps: float, contacts: np.ndarray, blend: np.ndarray | None = None,
            speeds: np.ndarray | None = None) -> dict:
    """Foot skating: the horizontal speed of a contact joint in the frames where its contact is on.

    Parameters
    ----------
    F : ndarray of shape (n, K, 3)
        Positions of K contact joints, Y up.
    fps : float
    contacts : ndarray of bool, shape (n, K)
        The contact labels: the model's for source frames, the timeline's for output frames.
    blend : ndarray of shape (n,) or None
        With the timeline's blend weights, the figures are also split into frames inside transitions
        (``blend > 0``) and the others.
    speeds : ndarray of shape (n, K) or None
        Precomputed horizontal speeds (e.g. clip by clip); default: from ``F``.

    Returns
    -------
    dict with ``mean_speed`` (mean horizontal speed over contact frames, units/s), ``p95_speed``,
    ``contact_share`` (share of joint-frames in contact) and ``slide_per_s`` (horizontal distance slid
    in contact per second, summed over the joints); with ``blend`` also ``blend_mean_speed``,
    ``plain_mean_speed`` and ``blend_ratio`` (their ratio).
    """
    v = horizontal_speed(F, fps) if speeds is None else np.asarray(speeds, dtype=np.float64)
    c = np.asarray(contacts, dtype=bool)
    sv = v[c]
    n = v.shape[0]
    dur = n / fps if n else 1.0
    out = {"mean_speed": float(sv.mean()) if sv.size else 0.0,
           "p95_speed": float(np.percentile(sv, 95)) if sv.size else 0.0,
           "contact_share": float(c.mean()) if c.size else 0.0,
           "slide_per_s": float(sv.sum() / fps / dur) if sv.size else 0.0}
    if blend is not None:
        inb = (np.asarray(blend) > 0)[:, None] & c
        pl = ~(np.asarray(blend) > 0)[:, None] & c
        bm = float(v[inb].mean()) if inb.any() else None
        pm = float(v[pl].mean()) if pl.any() else None
        out.update({"blend_mean_speed": bm, "plain_mean_speed": pm,
                    "blend_ratio": (bm / pm) if (bm is not None and pm) else None})
    return out


def lowest_per_second(F: np.ndarray, fps: float, clip_starts=None, clip_stops=None, sliding: bool = False) -> np.ndarray:
    """The lowest height (Y) of any of the points ``F (n, K, 3)`` in each whole second (within clips).

    With ``sliding`` every window of one second (one per frame where it fits in its clip) instead of
    consecutive seconds: the source's range of per-second lowest heights, ends of clips included.
    """
    F = np.asarray(F, dtype=np.float64)
    n = F.shape[0]
    starts = [0] if clip_starts is None else list(clip_starts)
    stops = [n] if clip_stops is None else list(clip_stops)
    step = max(1, int(round(fps)))
    out = []
    for a, b in zip(starts, stops):
        h = F[int(a):int(b), :, 1].min(axis=1)
        if len(h) < step:
            continue
        if sliding:
            out.append(np.lib.stride_tricks.sliding_window_view(h, step).min(axis=1))
        else:
            m = (len(h) // step) * step
            out.append(h[:m].reshape(-1, step).min(axis=1))
    return np.concatenate(out) if out else np.zeros(0)


def floor_range(out_low: np.ndarray, src_low: np.ndarray, body_height: float, margin: float = 0.01) -> dict:
    """Each second's lowest foot height, output against source.

    Returns p5 and p95 of both, the source's min and max, and ``within``: the share of output seconds
    whose lowest foot height lies in the source's [min, max] widened by ``margin`` × body height.
    """
    o, s = np.asarray(out_low, dtype=np.float64), np.asarray(src_low, dtype=np.float64)
    lo = float(s.min()) - margin * body_height if s.size else None
    hi = float(s.max()) + margin * body_height if s.size else None
    ok = (o >= lo) & (o <= hi) if s.size else np.zeros(0, bool)
    pc = lambda x, q: float(np.percentile(x, q)) if x.size else None   # noqa: E731
    return {"output_p5": pc(o, 5), "output_p95": pc(o, 95), "output_min": float(o.min()) if o.size else None,
            "output_max": float(o.max()) if o.size else None, "source_p5": pc(s, 5), "source_p95": pc(s, 95),
            "source_min": float(s.min()) if s.size else None, "source_max": float(s.max()) if s.size else None,
            "allowed": [lo, hi], "margin_share_of_body_height": margin, "body_height": float(body_height),
            "within": float(ok.mean()) if o.size else None, "seconds": int(o.size)}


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
                   clip_starts, clip_stops, tl: Timeline | None = None, *, travel: int = 0,
                   contact_joints=(), source_contacts: np.ndarray | None = None, body_height: float | None = None,
                   jump_factor: float = 2.0) -> dict:
    """Motion-quality metrics of mocap output against its source.

    Parameters
    ----------
    P : ndarray of shape (T, J, 3)
        World joint positions of the output, Y up (the rig's analysis frame).
    fps : float
    joint_names : list of str, length J
    source_P : ndarray of shape (n_source, J, 3)
        World joint positions of every source frame (clips concatenated), Y up.
    clip_starts, clip_stops : ndarray of shape (n_clips,)
    tl : Timeline or None
        Gives the transition frames and the output's contacts; without it only all-frame figures.
    travel : int
        The travel joint (root continuity is measured on it).
    contact_joints : sequence of int
        The joints with contacts, in the order of the contact columns.
    source_contacts : ndarray of bool (n_source, len(contact_joints)) or None
        The model's contacts of every source frame.
    body_height : float or None
        For the floor's margin (default: the source's median extent in Y).

    Returns
    -------
    dict with ``acceleration``, ``jerk`` (each ``all`` and ``transition``: output/source percentiles and
    ratios), ``foot_skating`` (None without contacts), ``floor`` and ``root``.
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
        # the same frames against the source's own values at the source frames they show: what playing those
        # frames as they are would give (transitions favour some styles, whose motion may be faster)
        shown = np.clip(np.floor(np.asarray(tl.pos, dtype=np.float64) + 0.5).astype(np.int64), 0, len(S) - 1)
        for key, vals, mask, fn, lead in (("acceleration", acc, ma, accel_magnitudes, 1),
                                          ("jerk", jrk, mj, jerk_magnitudes, 1)):
            per = _per_source_frame(fn, S, clip_starts, clip_stops, fps, lead)
            ref = per[shown[1:1 + len(vals)]][mask[: len(vals)]]
            keep = np.isfinite(ref[:, 0]) if ref.size else np.zeros(0, bool)
            out[key]["transition_vs_shown"] = distribution(vals[mask][keep], ref[keep])
    feet = list(contact_joints)
    H = float(body_height) if body_height else float(np.median(np.ptp(S[..., 1], axis=1)))
    out["foot_skating"] = None
    out["floor"] = None
    if feet:
        names = [joint_names[j] for j in feet]
        if source_contacts is not None and tl is not None and tl.contacts is not None:
            sv = clipwise(horizontal_speed, S[:, feet], clip_starts, clip_stops, fps)
            out["foot_skating"] = {
                "joints": names,
                "rule": "horizontal speed of a contact joint while its contact is on (source: the model's "
                        "contacts; output: the timeline's)",
                "output": skating(P[:, feet], fps, tl.contacts, tl.blend),
                "source": skating(S[:, feet], fps, source_contacts, speeds=sv)}
            o, s_ = out["foot_skating"]["output"]["mean_speed"], out["foot_skating"]["source"]["mean_speed"]
            out["foot_skating"]["ratio"] = o / s_ if s_ else None
        out["floor"] = {"joints": names, **floor_range(
            lowest_per_second(P[:, feet], fps),
            lowest_per_second(S[:, feet], fps, clip_starts, clip_stops, sliding=True), H)}
    rs = root_steps(P[:, travel])
    src_rs = clipwise(root_steps, S[:, travel], clip_starts, clip_stops)
    out["root"] = {"joint": joint_names[travel], **root_jumps(rs, src_rs, jump_factor)}
    return out
