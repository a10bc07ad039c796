"""Planted feet: foot locks through transitions, two-bone IK on the legs, and the floor.

The renderer calls :func:`lock_feet` on the channels it has rendered.  Per
leg (:class:`~mimic.formats.bvh.rig.Leg`), each output frame's contacts
(from the timeline) give a *pivot*: the ankle if the ankle is planted, else
the toe if the toe is, else none.

* A contact that is on in a frame that is not a source frame shown as it is
  (inside a transition or a time warp), or while a previous lock is still
  being released, is **locked** from that frame until it ends: the pivot's
  world position is held (the ankle at its lock; with the toe as pivot the
  foot is moved so the toe stays at its lock).  When the pivot changes from
  ankle to toe (heel off) or back, the new pivot is locked where it stands.
* When the contact ends the lock is **released** smoothly: the offset from
  the animated ankle decays to zero over :data:`RELEASE_S` (the quintic
  :func:`~mimic.ops.inertialize.h0`).
* No contact joint goes below the **floor**, its lowest height in contact in
  the source (``source_meta["contacts"]["floor"]``): in those frames the
  ankle target is raised where the ankle or toe would be lower.
* Two-bone IK (:func:`mimic.ops.ik.two_bone_ik`) on hip, knee and ankle
  moves the ankle to its target; the foot keeps its world orientation.  A
  target further from the hip than :data:`REACH` of the leg's length cannot
  be held: the lock is released there (the foot follows the animation
  again, smoothly) and is not taken again before that contact ends.

Source frames shown as they are, outside locks and releases, are not touched,
so plain playback reproduces the source exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...ops import rotations as rot
from ...ops.ik import two_bone_ik
from ...ops.inertialize import h0
from ...ops.skeleton import Skeleton
from .rig import Rig

__all__ = ["lock_feet", "LegState", "RELEASE_S"]

#: Seconds over which a released foot lock returns to the animation.
RELEASE_S = 0.2
#: A lock is given up when its target lies further from the hip than this share of the leg's length.
REACH = 0.995
NONE, ANKLE, TOE = 0, 1, 2


@dataclass
class LegState:
    """One leg's lock after a frame: the pivot (0 none, 1 ankle, 2 toe), the locked positions of ankle and
    toe (analysis frame; NaN where unset) and a release in progress (offset, frames done)."""

    pivot: int = NONE
    lock_ankle: np.ndarray | None = None
    lock_toe: np.ndarray | None = None
    release: np.ndarray | None = None
    release_k: int = 0


def _chain(skel: Skeleton, joints) -> list[int]:
    need = set()
    for j in joints:
        while j >= 0 and j not in need:
            need.add(j)
            j = skel.parents[j]
    return sorted(need)


def chain_kinematics(rig: Rig, ch: np.ndarray, joints) -> tuple[dict, dict]:
    """World positions and rotations (analysis frame) of ``joints`` and their ancestors only, per frame."""
    skel = rig.skeleton
    eff = rig.effective(ch)
    E, Tp = skel.padded(eff)
    C = rig.C
    P, G = {}, {}
    for j in _chain(skel, joints):
        R = rot.E2R(E[:, j], skel.full_orders[j])
        t = skel.offsets[j] + Tp[:, j]
        p = skel.parents[j]
        if p < 0:
            G[j] = C @ R
            P[j] = t @ C.T
        else:
            G[j] = G[p] @ R
            P[j] = P[p] + (G[p] @ t[..., None])[..., 0]
    return P, G


def _pivots(contacts: np.ndarray, names: list[str], skel: Skeleton, rig: Rig) -> np.ndarray:
    """Pivot per frame and leg (T, n_legs)."""
    col = {n: k for k, n in enumerate(names)}
    T = contacts.shape[0]
    out = np.zeros((T, len(rig.legs)), dtype=np.int8)
    for i, lg in enumerate(rig.legs):
        ca = contacts[:, col[skel.names[lg.ankle]]] if skel.names[lg.ankle] in col else np.zeros(T, bool)
        ce = contacts[:, col[skel.names[lg.toe]]] if lg.toe >= 0 and skel.names[lg.toe] in col else np.zeros(T, bool)
        out[:, i] = np.where(ca, ANKLE, np.where(ce, TOE, NONE))
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def _plan_leg(piv: np.ndarray, aff: np.ndarray, A: np.ndarray, E: np.ndarray | None, floor_a, floor_e,
              R: int, st: LegState, hip: np.ndarray, reach: float):
    """Ankle targets (T, 3), where they apply (T,), and the leg state after every frame.

    A lock whose target the leg cannot reach from the (animated) ``hip`` (further than ``reach``) is
    released there, and not taken again before its contact ends.
    """
    T = len(piv)
    given_up = rolled = False
    tgt = A.copy()
    active = np.zeros(T, dtype=bool)
    # the floor, in frames that are not plain source frames
    lift = np.zeros(T)
    if floor_a is not None:
        lift = np.maximum(lift, floor_a - A[:, 1])
    if E is not None and floor_e is not None:
        lift = np.maximum(lift, floor_e - E[:, 1])
    lift = np.where(aff, np.maximum(lift, 0.0), 0.0)
    Al = A.copy()
    Al[:, 1] += lift
    Ed = None if E is None else E - A                           # ankle -> toe, as animated
    pv = np.zeros(T, dtype=np.int8)
    la = np.full((T, 3), np.nan)
    lt = np.full((T, 3), np.nan)
    rel = np.full((T, 3), np.nan)
    relk = np.zeros(T, dtype=np.int64)
    # state entering frame 0
    pivot, lock_a, lock_t = st.pivot, st.lock_ankle, st.lock_toe
    r_off, r_k = st.release, st.release_k
    t = 0
    while t < T:
        p = int(piv[t])
        if p == NONE:
            given_up = False
        if p != ANKLE:
            rolled = False
        elif rolled:
            p = TOE                                        # rolled onto the toe: the toe stays the pivot
        releasing = r_off is not None and r_k < R
        engaged = pivot != NONE
        if p != NONE and not engaged and not given_up:
            # a contact starts (or goes on) here: lock it if this frame is not shown as it is or a release runs
            if aff[t] or releasing:
                cur = Al[t] + (r_off * h0(r_k / R) if releasing else 0.0)
                if p == ANKLE:
                    lock_a = cur.copy()
                    if floor_a is not None:
                        lock_a[1] = max(lock_a[1], floor_a)
                else:
                    lock_t = cur + Ed[t]
                    if floor_e is not None:
                        lock_t[1] = max(lock_t[1], floor_e)
                pivot, engaged = p, True
                r_off, releasing = None, False
        if engaged and p == NONE:                          # the contact ends: release from the last target
            r_off, r_k, releasing = tgt[t - 1] - Al[t - 1] if t > 0 else np.zeros(3), 0, True
            pivot, engaged, lock_a, lock_t = NONE, False, None, None
        if engaged and p != pivot:                         # heel off / heel down: lock the new pivot where it is
            prev_tgt = tgt[t - 1] if t > 0 else (lock_a if pivot == ANKLE else Al[t] + (lock_t - (Al[t] + Ed[t])))
            if p == TOE:
                lock_t = prev_tgt + (Ed[t - 1] if t > 0 else Ed[t])
                if floor_e is not None:
                    lock_t[1] = max(lock_t[1], floor_e)
            else:
                lock_a = prev_tgt.copy()
                if floor_a is not None:
                    lock_a[1] = max(lock_a[1], floor_a)
            pivot = p
        if engaged and pivot == ANKLE and Ed is not None and floor_e is not None and lock_a[1] + Ed[t, 1] < floor_e:
            # a held heel would push the toe into the floor: the foot rolls onto its toe, which holds from here
            lock_t = lock_a + Ed[t]
            lock_t[1] = floor_e
            pivot, rolled = TOE, True
        if engaged:
            tgt[t] = lock_a if pivot == ANKLE else Al[t] + (lock_t - (Al[t] + Ed[t]))
            if np.linalg.norm(tgt[t] - hip[t]) > reach:      # out of the leg's reach: let go, smoothly
                r_off, r_k, releasing = (tgt[t - 1] if t > 0 else tgt[t]) - Al[t - 1 if t > 0 else t], 0, True
                pivot, engaged, lock_a, lock_t, given_up = NONE, False, None, None, True
        if engaged:
            active[t] = True
        elif releasing:
            r_k += 1
            tgt[t] = Al[t] + r_off * h0(r_k / R)
            low = max(0.0 if floor_a is None else floor_a - tgt[t, 1],
                      0.0 if Ed is None or floor_e is None else floor_e - tgt[t, 1] - Ed[t, 1])
            tgt[t, 1] += max(low, 0.0)
            active[t] = True
            if r_k >= R:
                r_off, releasing = None, False
        else:
            tgt[t] = Al[t]
            active[t] = bool(lift[t] > 0)
            if not aff[t] and not releasing and not given_up:
                # plain frames with nothing to hold: jump ahead to the next frame that may change that
                nxt = t + 1
                while nxt < T and not aff[nxt] and piv[nxt] == NONE:
                    tgt[nxt] = Al[nxt]
                    nxt += 1
                if nxt > t + 1:
                    pv[t:nxt] = NONE
                    t = nxt
                    continue
        pv[t] = pivot
        if lock_a is not None:
            la[t] = lock_a
        if lock_t is not None:
            lt[t] = lock_t
        if r_off is not None:
            rel[t] = r_off
            relk[t] = r_k
        t += 1
    return tgt, active, (pv, la, lt, rel, relk)


def lock_feet(rig: Rig, out: np.ndarray, raw_lo: np.ndarray, contacts: np.ndarray | None, names: list[str],
              floor: list, aff: np.ndarray, fps: float, states: list[LegState] | None, write_euler) -> list:
    """Hold planted feet in ``out`` (channels, modified in place); returns per-frame leg-state arrays.

    ``raw_lo`` are the source channels of the frames shown (Euler references); ``write_euler(rows, joint,
    R_local)`` writes a joint's local rotations on some rows.
    """
    skel = rig.skeleton
    T = out.shape[0]
    if not rig.legs or contacts is None or contacts.shape[1] == 0:
        return []
    states = states or [LegState() for _ in rig.legs]
    piv = _pivots(contacts, names, skel, rig)
    fl = {skel.names[j]: f for j, f in zip(rig.contact_joints, floor or [])} if floor else {}
    R = max(1, int(round(RELEASE_S * fps)))
    need = aff.any() or any(s.pivot != NONE or s.release is not None for s in states)
    if not need:
        return []
    joints = [j for lg in rig.legs for j in (lg.hip, lg.knee, lg.ankle, lg.toe) if j >= 0]
    P, G = chain_kinematics(rig, out, joints)
    per_leg = []
    for i, lg in enumerate(rig.legs):
        A = P[lg.ankle]
        E = P[lg.toe] if lg.toe >= 0 else None
        reach = REACH * float(np.median(np.linalg.norm(P[lg.knee] - P[lg.hip], axis=-1)
                                        + np.linalg.norm(A - P[lg.knee], axis=-1)))
        tgt, active, arrays = _plan_leg(piv[:, i], aff, A, E, fl.get(skel.names[lg.ankle]),
                                        fl.get(skel.names[lg.toe]) if lg.toe >= 0 else None, R, states[i],
                                        P[lg.hip], reach)
        per_leg.append(arrays)
        rows = np.flatnonzero(active & (np.linalg.norm(tgt - A, axis=1) > 0))
        if rows.size == 0:
            continue
        a, b, c = P[lg.hip][rows], P[lg.knee][rows], A[rows]
        H, K, _ = two_bone_ik(a, b, c, tgt[rows], pole=b - 0.5 * (a + c))
        Gh = H @ G[lg.hip][rows]
        Gk = H @ K @ G[lg.knee][rows]
        Gp = G[skel.parents[lg.hip]][rows]
        write_euler(rows, lg.hip, np.swapaxes(Gp, -1, -2) @ Gh)
        write_euler(rows, lg.knee, np.swapaxes(Gh, -1, -2) @ Gk)
        write_euler(rows, lg.ankle, np.swapaxes(Gk, -1, -2) @ G[lg.ankle][rows])     # the foot keeps its world pose
    return per_leg


def leg_states_at(per_leg: list, t: int) -> list[LegState] | None:
    """The :class:`LegState` of every leg after output frame ``t`` (None without locks)."""
    if not per_leg:
        return None
    out = []
    for pv, la, lt, rel, relk in per_leg:
        out.append(LegState(int(pv[t]), None if np.isnan(la[t, 0]) else la[t].copy(),
                            None if np.isnan(lt[t, 0]) else lt[t].copy(),
                            None if np.isnan(rel[t, 0]) else rel[t].copy(), int(relk[t])))
    return out
