"""Several BVH files in one model: one skeleton layout, one rest skeleton, one reading of the rig.

* Files whose joint names, order, parents or channel layout differ are
  refused; the message names the first difference.
* Files with the same joints but other rest OFFSETs (other calibrations) are
  *retargeted* to the first file's rest skeleton, with a one-line warning:
  every joint keeps its rotation channels; every translation becomes the
  first file's OFFSET plus the file's own motion about its OFFSET (for
  position channels that hold the whole translation, as Blender writes
  them, the channel minus the file's OFFSET; for channels added to the
  OFFSET, the channel); the travel joint keeps the source's path exactly
  and is raised or lowered by the change of its rest height above the
  feet, so the feet keep their floor.  Every output frame thus stands where
  its source puts it (its path, its heading, its feet on its floor) with
  one body; the warning states the largest change of a joint position.
* Files recorded over another floor (their contact joints' 2nd-percentile
  height differs from the first file's by more than 1 % of body height)
  are moved up or down, travel joint and all, to the first file's floor,
  with a one-line warning when the move is over 2 % (smaller ones are
  routine between takes of one session): a floor that moves with every
  switch of file is what an animator sees first.
* Every file is read with the first file's reading of the rig (travel
  joint, up and forward axes, feet) and with position-channel roles found
  over all files together, so features of all files compare.
"""
from __future__ import annotations

import numpy as np

from ...errors import MimicError, warn
from ...frames import FrameSet
from ...ops.skeleton import Skeleton, forward_kinematics
from .features import analyse, floor_of
from .rig import Rig, classify_positions, rest_size

__all__ = ["combine", "layout_difference"]

#: Files whose floor differs from the first file's by more than this share of body height are moved to it.
FLOOR_MOVE_SHARE = 0.01
#: ... and above this share the move is reported (one warning line); smaller moves are routine.
FLOOR_WARN_SHARE = 0.02


def layout_difference(a: Skeleton, b: Skeleton) -> str | None:
    """The first difference between two skeletons' layouts (None: the same joints and channels)."""
    na, pa, ca = a.layout_key()
    nb, pb, cb = b.layout_key()
    if (na, pa, ca) == (nb, pb, cb):
        return None
    for j in range(min(len(na), len(nb))):
        if na[j] != nb[j]:
            return f"joint {j} is {na[j]!r} vs {nb[j]!r}"
        if pa[j] != pb[j]:
            return f"joint {na[j]!r} has different parents"
        if ca[j] != cb[j]:
            return f"joint {na[j]!r} has channels {' '.join(ca[j])} vs {' '.join(cb[j])}"
    return f"{len(na)} joints vs {len(nb)}"


def _standing_height(skel: Skeleton, rig: Rig) -> float:
    """Rest-pose height of the travel joint above the lowest point of its feet, along its local up axis."""
    P = forward_kinematics(skel, np.zeros((1, skel.n_channels)), include_end_sites=True)[0]   # joints at their OFFSETs
    sub = set(rig.subtree.tolist())
    pts = [j for j in sub] + [skel.n_joints + e for e, p in enumerate(skel.end_parents) if p in sub]
    u = np.asarray(rig.local_up)
    h = (P[pts] - P[rig.travel]) @ u
    return float(-h.min())


def _absolute_style(skel: Skeleton, rig: Rig, j: int, row: np.ndarray) -> bool:
    """Whether joint ``j``'s position channels hold its whole translation in a file read as ``rig``
    (``row``: one frame of its channels); for ignored channels, whether their values are the OFFSET's."""
    if j in rig.absolute:
        return True
    if j in rig.ignored:
        v = row[skel.pos_columns[j]]
        return bool(np.linalg.norm(v - skel.offsets[j]) < np.linalg.norm(v))
    return False


def _translations(sk: Skeleton, rig: Rig, ch: np.ndarray) -> dict[int, np.ndarray]:
    """Each joint's local translation (n, 3) as a file read as ``rig`` means it (joints with position channels
    below the static ones)."""
    out = {}
    for j in range(sk.n_joints):
        cols = sk.pos_columns[j]
        if np.all(cols < sk.n_channels) and j not in rig.ancestors:
            if j in rig.ignored:
                out[j] = np.broadcast_to(sk.offsets[j], (ch.shape[0], 3)).copy()
            elif j in rig.absolute:
                out[j] = ch[:, cols].copy()
            else:
                out[j] = sk.offsets[j] + ch[:, cols]
    return out


def _to_rest_skeleton(s0: Skeleton, rig0: Rig, row0: np.ndarray, sk: Skeleton, ch: np.ndarray,
                      rig: Rig) -> tuple[np.ndarray, str]:
    """Channels of a file with skeleton ``sk`` (read as ``rig``) retargeted to the rest skeleton of the first
    file (``s0`` read as ``rig0``; ``row0`` one frame of its channels); and what was done, in words."""
    raw = np.asarray(ch, dtype=np.float64)
    out = raw.copy()
    tj = rig.travel
    s_own = _standing_height(sk, rig)
    sk0 = Skeleton.from_meta({**sk.to_meta(), "offsets": s0.offsets.tolist(),
                              "end_sites": [{"parent": p, "offset": o} for p, o in
                                            zip(s0.end_parents, s0.end_offsets.tolist())]})
    lift = _standing_height(sk0, rig) - s_own
    up = rig.C.T @ np.array([0.0, 1.0, 0.0])               # world up in file axes ...
    p = s0.parents[tj]
    if p >= 0:                                             # ... and in the travel joint's parent frame
        _, G = forward_kinematics(sk, rig.effective(raw[:1]), return_rotations=True)
        up = G[0, p].T @ up
    for j, t in _translations(sk, rig, raw).items():
        if j == tj:
            t = t + lift * up                              # the source's path; the feet keep their floor
        else:
            t = s0.offsets[j] + (t - sk.offsets[j])        # the motion about its own rest, on the first rest
        out[:, s0.pos_columns[j]] = t if _absolute_style(s0, rig0, j, row0) else t - s0.offsets[j]
    P_own = rig.positions(raw)
    P_new = Rig.from_meta(s0, rig.to_meta()).positions(out)
    moved = float(np.linalg.norm(P_new - P_own, axis=-1).max())
    return out, (f"rotations and the travel joint's path are kept, the travel joint moves {lift:+.4g} "
                 f"vertically so the feet keep their floor, joints move by up to {moved:.4g}")


def combine(parts: list[FrameSet]) -> list[FrameSet]:
    """The frame sets of several BVH files made fit for one model (see the module docstring)."""
    if len(parts) < 2:
        return parts
    m0 = parts[0].source_meta
    s0 = Skeleton.from_meta(m0["skeleton"])
    rig0 = Rig.from_meta(s0, m0["rig"])
    chans, changed = [], []
    for k, p in enumerate(parts):
        sk = Skeleton.from_meta(p.source_meta["skeleton"])
        why = layout_difference(s0, sk)
        if why:
            raise MimicError(f"{m0['file']} and {p.source_meta['file']} have different skeletons ({why}); "
                             "all inputs must share one")   # BVHAdapter.incompatibility says the same
        ch = p.source["channels"]
        same = (np.array_equal(sk.offsets, s0.offsets) and sk.end_offsets.shape == s0.end_offsets.shape
                and np.array_equal(sk.end_offsets, s0.end_offsets))
        if not same:
            ch, note = _to_rest_skeleton(s0, rig0, parts[0].source["channels"][0], sk, ch,
                                         Rig.from_meta(sk, p.source_meta["rig"]))
            d = np.abs(sk.offsets - s0.offsets).max() if sk.offsets.shape == s0.offsets.shape else 0.0
            warn(f"{p.source_meta['file']} has other rest offsets than {m0['file']} (up to {d:.4g}); its frames "
                 f"are brought to {m0['file']}'s rest skeleton" + (f": {note}" if note else ""))
        chans.append(ch)
        changed.append(not same)
    _one_floor(parts, chans, changed, s0, rig0)
    allch = np.concatenate(chans)
    absolute, ignored = classify_positions(s0, allch, rig0.travel, rest_size(s0))
    rig = Rig(skeleton=s0, travel=rig0.travel, up=rig0.up, forward=list(rig0.forward), local_up=list(rig0.local_up),
              absolute=absolute, ignored=ignored, legs=list(rig0.legs), body_height=rig0.body_height)
    meta_rig = rig.to_meta()
    out = []
    names = [s0.names[j] for j in rig.contact_joints]
    for p, ch, ch_changed in zip(parts, chans, changed):
        if not ch_changed and p.source_meta["rig"] == meta_rig:
            out.append(p)
            continue
        feats, arrays, speed, layout, contacts, th = analyse(s0, ch, p.fps, rig)
        meta = {**p.source_meta, "skeleton": s0.to_meta(), "rig": meta_rig, "up": rig.up, "features": layout,
                "contacts": {"per_file": [{"file": p.source_meta["file"], **th}]}}
        out.append(FrameSet(features=feats, fps=p.fps, clip_starts=p.clip_starts, clip_stops=p.clip_stops,
                            clip_names=p.clip_names, labels=p.labels, label_names=p.label_names, format=p.format,
                            source=arrays, source_meta=meta, speed=speed, contacts=contacts, contact_names=names))
    # the model's metadata is the first clip's: it lists every file's contact thresholds and one floor
    m = dict(out[0].source_meta)
    m["contacts"] = {"per_file": [f for q in out for f in q.source_meta["contacts"]["per_file"]]}
    floor_of(m)
    out[0] = _with_meta(out[0], m)
    return out


def _floor_level(rig: Rig, ch: np.ndarray) -> float | None:
    """A file's floor: the mean over the contact joints of their 2nd-percentile height (analysis frame)."""
    cj = rig.contact_joints
    if not cj:
        return None
    P = rig.positions(ch)[:, cj, 1]
    return float(np.mean(np.percentile(P, 2, axis=0)))


def _one_floor(parts, chans, changed, s0: Skeleton, rig0: Rig) -> None:
    """Files recorded over other floors (another calibration) are moved up or down, travel joint and all, so
    every file stands on the first file's floor; one warning line per file moved (in place on ``chans``)."""
    tj = rig0.travel
    cols = s0.pos_columns[tj]
    if not np.all(cols < s0.n_channels):
        return
    f0 = _floor_level(rig0, chans[0])
    if f0 is None:
        return
    up = rig0.C.T @ np.array([0.0, 1.0, 0.0])
    p = s0.parents[tj]
    for k in range(1, len(parts)):
        fk = _floor_level(rig0, chans[k])
        d = f0 - fk
        if abs(d) <= FLOOR_MOVE_SHARE * rig0.body_height:
            continue
        u = up
        if p >= 0:
            _, G = forward_kinematics(s0, rig0.effective(chans[k][:1]), return_rotations=True)
            u = G[0, p].T @ up
        chans[k] = np.array(chans[k], dtype=np.float64, copy=True)
        chans[k][:, cols] += d * u
        changed[k] = True
        if abs(d) > FLOOR_WARN_SHARE * rig0.body_height:          # a small shift is routine: moved quietly
            warn(f"{parts[k].source_meta['file']} stands on another floor than {parts[0].source_meta['file']} "
                 f"({d:+.4g} to it, {abs(d) / rig0.body_height:.1%} of body height): it is moved "
                 f"{'up' if d > 0 else 'down'} by that, so every file shares one floor")


def _with_meta(fs: FrameSet, meta: dict) -> FrameSet:
    return FrameSet(features=fs.features, fps=fs.fps, clip_starts=fs.clip_starts, clip_stops=fs.clip_stops,
                    clip_names=fs.clip_names, labels=fs.labels, label_names=fs.label_names, format=fs.format,
                    source=fs.source, source_meta=meta, speed=fs.speed, contacts=fs.contacts,
                    contact_names=fs.contact_names)
