"""Planted feet: foot locks through transitions, two-bone IK on the legs, and the floor.

The renderer calls :func:`lock_feet` on the channels it has rendered.  Per
leg (:class:`~mimic.formats.bvh.rig.Leg`), each output frame's contacts
(from the timeline) give a *pivot*: the ankle if the ankle is planted, else
the toe if the toe is, else none.

* A contact that is on in a frame that is not a source frame shown as it is
  (inside a transition or a time warp), or while a previous lock is still
  being released, is **locked** from that frame until it ends: the pivot's
  world position is held (the ankle at its lock; with the toe as pivot the
  foot is moved so the toe stays at its lock; with the foot flat, ankle,
  toe and the foot's orientation).  When the pivot changes (heel off, heel
  down), the new pivot is locked where it stands.
* When the contact ends the lock is **released** smoothly: the offset from
  the animated ankle decays to zero over :data:`RELEASE_S` (the quintic
  :func:`~mimic.ops.inertialize.h0`).
* No contact joint goes below the **floor**, its lowest height in contact in
  the source (``source_meta["contacts"]["floor"]``): in those frames the
  ankle target is raised where the ankle or toe would be lower.
* Two-bone IK (:func:`mimic.ops.ik.two_bone_ik`) on hip, knee and ankle
  moves the ankle to its target, the knee turning about its own hinge
  (:func:`knee_hinge`, from the source: a straight leg's bend plane is
  noise, and a knee that flips plane jerks), and on the side of straight
  its input had where the hold began (:func:`_knee_sides`); the foot keeps its world
  orientation (held while the foot is flat).  Where a held foot is a little
  beyond the leg's reach (:data:`REACH`), the whole body sinks just enough
  (at most :data:`DROP_MAX` of the leg), the other feet kept where they are;
  a lock needing more cannot be held: it is released there (the foot follows
  the animation again, smoothly) and is not taken again before that contact
  ends.
* The body also sinks, at the pace of the transition, so that a held leg
  stretches no further than :data:`COMFORT` of its length: near full stretch
  the knee's angle turns fast for a small change of the hip-to-foot distance,
  so the source's own jitter at the hip, which a held foot no longer follows,
  would shake the knee.  This sinking is a critically damped follower
  (:func:`sink_follower`, half-life :data:`SINK_HALFLIFE` of the blend) of
  what the comfortable stretch needs, never less than what the reach needs: a
  follower, not the need itself, because the need jumps where a lock is taken
  on a leg already straighter than that, and bends where a lock starts or
  ends, and the whole body would jerk with it.

Source frames shown as they are, outside locks and releases, are not touched,
so plain playback reproduces the source exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ...ops import rotations as rot
from ...ops.ik import hinge_flexion, two_bone_ik
from ...ops.skeleton import Skeleton
from .rig import Rig

__all__ = ["lock_feet", "LegState", "RELEASE_S", "knee_hinge"]

#: Seconds over which a released foot lock returns to the animation.
RELEASE_S = 0.2
#: The leg never stretches beyond this share of its length (the knee keeps a hair of bend).
REACH = 0.999
#: To keep a locked foot in reach the whole body may sink by up to this share of the leg's length; a lock
#: needing more (or out of reach horizontally) is released.
DROP_MAX = 0.04
#: A held leg is kept from stretching beyond this share of its length by sinking the body (eased in, at most
#: :data:`DROP_MAX` of the leg).
COMFORT = 0.95
#: Half-life of the body's sinking (:func:`sink_follower`), as a share of the transitions' blend.
SINK_HALFLIFE = 0.3
#: A sinking with nothing more wanted ends below this share of the leg's length (the spring's tail would go on).
SINK_END = 1e-4


def needed_drop(v: np.ndarray, reach: float) -> np.ndarray:
    """How far the hip must sink (along -Y) for targets ``hip + v`` (..., 3) to lie within ``reach`` of it
    (0: in reach now; inf: out of reach whatever the sinking)."""
    v = np.asarray(v, dtype=np.float64)
    h2 = v[..., 0] ** 2 + v[..., 2] ** 2
    room = np.sqrt(np.maximum(reach * reach - h2, 0.0))
    d = np.maximum(-v[..., 1] - room, 0.0)
    return np.where((h2 >= reach * reach) | (v[..., 1] > room), np.inf, d)
NONE, ANKLE, TOE, FLAT = 0, 1, 2, 3


@dataclass
class LegState:
    """One leg's lock after a frame (analysis frame).

    ``pivot``: 0 none, 1 heel (ankle), 2 toe, 3 flat (both); ``lock_ankle``, ``lock_toe`` and
    ``lock_rot`` (the flat foot's world rotation) are the held values; ``pos_release`` and ``rot_release``
    are offsets from the animation being released (ankle position; foot rotation as a rotation vector) with
    ``release_k`` and ``rot_release_k`` frames of their release done.
    """

    pivot: int = 0
    lock_ankle: np.ndarray | None = None
    lock_toe: np.ndarray | None = None
    lock_rot: np.ndarray | None = None
    pos_release: np.ndarray | None = None
    release_k: int = 0
    rot_release: np.ndarray | None = None
    rot_release_k: int = 0
    given_up: bool = False
    rolled: bool = False
    last_target: np.ndarray | None = None     # the frame's ankle output, its offset from the (lifted)
    last_offset: np.ndarray | None = None     # animation, the foot's rotation offset and the output
    last_rot: np.ndarray | None = None        # ankle -> toe vector
    last_toe_vec: np.ndarray | None = None
    last_foot: np.ndarray | None = None       # the foot's output world rotation (3, 3)
    knee_side: int = 0                        # the side of straight the IK keeps the knee on (+1 forwards,
                                              # -1 hyperextended) while the leg is held; 0: not held

    def copy(self) -> "LegState":
        """An independent copy (its arrays copied)."""
        c = lambda x: None if x is None else np.array(x, dtype=np.float64, copy=True)   # noqa: E731
        return LegState(self.pivot, c(self.lock_ankle), c(self.lock_toe), c(self.lock_rot), c(self.pos_release),
                        self.release_k, c(self.rot_release), self.rot_release_k, self.given_up, self.rolled,
                        c(self.last_target), c(self.last_offset), c(self.last_rot), c(self.last_toe_vec),
                        c(self.last_foot), self.knee_side)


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
    """Pivot per frame and leg (T, n_legs): heel, toe or flat (both planted)."""
    col = {n: k for k, n in enumerate(names)}
    T = contacts.shape[0]
    out = np.zeros((T, len(rig.legs)), dtype=np.int8)
    for i, lg in enumerate(rig.legs):
        ca = contacts[:, col[skel.names[lg.ankle]]] if skel.names[lg.ankle] in col else np.zeros(T, bool)
        ce = contacts[:, col[skel.names[lg.toe]]] if lg.toe >= 0 and skel.names[lg.toe] in col else np.zeros(T, bool)
        out[:, i] = np.where(ca & ce, FLAT, np.where(ca, ANKLE, np.where(ce, TOE, NONE)))
    return out


def _rotvec_R(v: np.ndarray) -> np.ndarray:
    return rot.Q2R(rot.qexp(v))


# ---- small-vector arithmetic on Python floats: the per-frame loop below runs ~10x faster than on numpy

def _h0(t: float) -> float:
    t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
    t3 = t * t * t
    return 1.0 - 10.0 * t3 + 15.0 * t3 * t - 6.0 * t3 * t * t


def _rv2R(r):
    """Rotation vector -> rotation matrix (9-tuple, row-major)."""
    x, y, z = r
    th = math.sqrt(x * x + y * y + z * z)
    if th < 1e-12:
        return (1.0, -z, y, z, 1.0, -x, -y, x, 1.0)
    k = 1.0 / th
    ux, uy, uz = x * k, y * k, z * k
    c, sn = math.cos(th), math.sin(th)
    C = 1.0 - c
    return (c + ux * ux * C, ux * uy * C - uz * sn, ux * uz * C + uy * sn,
            uy * ux * C + uz * sn, c + uy * uy * C, uy * uz * C - ux * sn,
            uz * ux * C - uy * sn, uz * uy * C + ux * sn, c + uz * uz * C)


def _R2rv(R):
    """Rotation matrix (9-tuple) -> rotation vector (the shorter way round)."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = R
    tr = m00 + m11 + m22
    if tr >= max(m00, m11, m22):
        s = math.sqrt(max(1.0 + tr, 0.0)) * 2
        w, x, y, z = s / 4, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s
    elif m00 >= m11 and m00 >= m22:
        s = math.sqrt(max(1.0 + m00 - m11 - m22, 0.0)) * 2
        w, x, y, z = (m21 - m12) / s, s / 4, (m01 + m10) / s, (m02 + m20) / s
    elif m11 >= m22:
        s = math.sqrt(max(1.0 - m00 + m11 - m22, 0.0)) * 2
        w, x, y, z = (m02 - m20) / s, (m01 + m10) / s, s / 4, (m12 + m21) / s
    else:
        s = math.sqrt(max(1.0 - m00 - m11 + m22, 0.0)) * 2
        w, x, y, z = (m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, s / 4
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-12:
        return [2.0 * x, 2.0 * y, 2.0 * z]
    k = 2.0 * math.atan2(n, w) / n
    return [x * k, y * k, z * k]


def _Rv(R, v):
    return [R[0] * v[0] + R[1] * v[1] + R[2] * v[2], R[3] * v[0] + R[4] * v[1] + R[5] * v[2],
            R[6] * v[0] + R[7] * v[1] + R[8] * v[2]]


def _RR(A, B):
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = A
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = B
    return (a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8,
            a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8,
            a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8)


def _RRt(A, B):
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = A
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = B
    return (a0 * b0 + a1 * b1 + a2 * b2, a0 * b3 + a1 * b4 + a2 * b5, a0 * b6 + a1 * b7 + a2 * b8,
            a3 * b0 + a4 * b1 + a5 * b2, a3 * b3 + a4 * b4 + a5 * b5, a3 * b6 + a4 * b7 + a5 * b8,
            a6 * b0 + a7 * b1 + a8 * b2, a6 * b3 + a7 * b4 + a8 * b5, a6 * b6 + a7 * b7 + a8 * b8)


def _add(a, b):
    return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]


def _sub(a, b):
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def _scale(a, k):
    return [a[0] * k, a[1] * k, a[2] * k]


def _drop(v, reach: float) -> float:
    """:func:`needed_drop` of one vector."""
    h2 = v[0] * v[0] + v[2] * v[2]
    if h2 >= reach * reach:
        return math.inf
    room = math.sqrt(reach * reach - h2)
    if v[1] > room:
        return math.inf
    return max(-v[1] - room, 0.0)


_ZERO = [0.0, 0.0, 0.0]


def _plan_leg(piv: np.ndarray, aff: np.ndarray, A: np.ndarray, E: np.ndarray | None, G: np.ndarray,
              floor_a, floor_e, R: int, st: LegState, hip: np.ndarray, reach: float, keep_states: bool = True,
              drop_max: float = 0.0):
    """Per frame: the ankle target (T, 3), the foot's world-rotation offset (T, 3, rotation vectors), where
    they apply (T,), where a lock holds the foot or is being released (T,), and the leg state after the frame.

    ``A``/``E`` are the animated ankle and toe, ``G`` the animated foot rotation (T, 3, 3).  A lock whose
    target the leg cannot reach from the animated ``hip`` (further than ``reach``) is released there and
    not taken again before its contact ends.  Without ``keep_states`` only the last frame's state is kept.
    """
    T = len(piv)
    lift = np.zeros(T)
    if floor_a is not None:
        lift = np.maximum(lift, floor_a - A[:, 1])
    if E is not None and floor_e is not None:
        lift = np.maximum(lift, floor_e - E[:, 1])
    lift = np.where(aff, np.maximum(lift, 0.0), 0.0)
    Al_np = A.copy()
    Al_np[:, 1] += lift
    Ed_np = np.zeros((T, 3)) if E is None else E - A                # ankle -> toe, as animated
    has_toe = E is not None
    # the pivot each frame asks for, on this leg (no toe: a toe or flat contact is the heel's or none)
    pm = piv if has_toe else np.where(piv == TOE, NONE, np.where(piv == FLAT, ANKLE, piv))
    # quiet frames: played as they are, nothing lifted, and a contact that the floor would not move; while
    # no lock is held or released the output there is the animation, so runs of them are skipped whole
    bind = np.zeros(T, dtype=bool)
    if floor_a is not None:
        bind |= A[:, 1] < floor_a
    if has_toe and floor_e is not None:
        bind |= A[:, 1] + Ed_np[:, 1] < floor_e
    quiet = ~aff & (lift <= 0) & ~(bind & (pm != NONE))
    idx = np.where(quiet, T, np.arange(T))
    next_busy = np.minimum.accumulate(idx[::-1])[::-1].tolist()
    free = pm == NONE                                   # ends a given-up lock
    unrolled = (pm != ANKLE) & (pm != FLAT)             # ends a roll onto the toe
    c_free = np.concatenate([[0], np.cumsum(free)]).tolist()
    c_unrolled = np.concatenate([[0], np.cumsum(unrolled)]).tolist()
    Al, Al0, Ed = Al_np.tolist(), A.tolist(), Ed_np.tolist()
    Gl = G.reshape(T, 9).tolist()
    H = hip.tolist()
    pivl, affl = piv.tolist(), aff.tolist()
    tgt = A.astype(np.float64, copy=True)               # quiet frames keep these: the animation, no rotation
    rvl = np.zeros((T, 3))
    active = np.zeros(T, dtype=bool)
    held = np.zeros(T, dtype=bool)
    states = [None] * T
    st = _as_lists(st)
    fa = floor_a
    fe = floor_e if has_toe else None

    def cur_rot():                  # the foot's rotation offset if nothing holds it
        if st.rot_release is not None:
            return _scale(st.rot_release, _h0(min(st.rot_release_k, R) / R))
        return _ZERO

    t = 0
    while t < T:
        p = pivl[t]
        if not has_toe and p in (TOE, FLAT):
            p = ANKLE if p == FLAT else NONE
        if p == NONE:
            st.given_up = False
        if p not in (ANKLE, FLAT):
            st.rolled = False
        elif st.rolled:
            p = TOE                                        # rolled onto the toe: the toe stays the pivot
        engaged = st.pivot != NONE
        releasing = st.pos_release is not None or st.rot_release is not None
        if not engaged and not releasing and next_busy[t] > t:
            # quiet frames with nothing to hold or release: the output is the animation (prefilled); only the
            # state moves on (a free frame ends a given-up lock, a frame off heel and flat ends a roll)
            nxt = next_busy[t]
            if keep_states:
                for i in range(t, nxt):
                    if free[i]:
                        st.given_up = False
                    if unrolled[i]:
                        st.rolled = False
                    st.last_target, st.last_offset, st.last_rot = Al0[i], _ZERO, _ZERO
                    st.last_toe_vec, st.last_foot = Ed[i], Gl[i]
                    states[i] = _frozen(st)
            else:
                if c_free[nxt] > c_free[t]:
                    st.given_up = False
                if c_unrolled[nxt] > c_unrolled[t]:
                    st.rolled = False
                st.last_target, st.last_offset, st.last_rot = Al0[nxt - 1], _ZERO, _ZERO
                st.last_toe_vec, st.last_foot = Ed[nxt - 1], Gl[nxt - 1]
                if nxt == T:
                    states[T - 1] = _frozen(st)
            t = nxt
            continue
        prev_ankle = st.last_target                     # the previous frame's output (None before any)
        if p != NONE and not engaged and not st.given_up and (affl[t] or releasing):
            # a contact to hold: lock the pivot where the output has it now
            off = _scale(st.pos_release, _h0(min(st.release_k, R) / R)) if st.pos_release is not None else _ZERO
            ankle = _add(Al[t], off)
            Rc = _rv2R(cur_rot())
            toe = _add(ankle, _Rv(Rc, Ed[t]))
            if fa is not None:
                ankle[1] = max(ankle[1], fa)
            if fe is not None:
                toe[1] = max(toe[1], fe)
            st.lock_ankle = ankle if p in (ANKLE, FLAT) else None
            st.lock_toe = toe if p in (TOE, FLAT) else None
            st.lock_rot = _RR(Rc, Gl[t]) if p == FLAT else None
            if p == FLAT:
                st.rot_release = None
            st.pivot, engaged = p, True
            st.pos_release = None
        elif engaged and p == NONE:                        # the contact ends: release from the last output
            st.pos_release = st.last_offset if st.last_offset is not None else _ZERO
            st.release_k = 0
            if st.last_rot is not None and any(x != 0.0 for x in st.last_rot):
                st.rot_release, st.rot_release_k = st.last_rot, 0
            st.pivot, st.lock_ankle, st.lock_toe, st.lock_rot, engaged = NONE, None, None, None, False
        elif engaged and p != st.pivot:                   # heel down, heel off, foot flat: lock where it is now
            r_prev = st.last_rot if st.last_rot is not None else cur_rot()
            ankle = prev_ankle if prev_ankle is not None else (st.lock_ankle if st.lock_ankle is not None else Al[t])
            toe = _add(ankle, st.last_toe_vec if st.last_toe_vec is not None else _Rv(_rv2R(r_prev), Ed[t]))
            if p in (ANKLE, FLAT):
                st.lock_ankle = list(ankle)
            if p in (TOE, FLAT):
                st.lock_toe = toe
            if p == FLAT:
                st.lock_rot = st.last_foot if st.last_foot is not None else _RR(_rv2R(r_prev), Gl[t])
                st.rot_release = None
            else:
                if st.pivot == FLAT and any(x != 0.0 for x in r_prev):
                    st.rot_release, st.rot_release_k = r_prev, 0
                st.lock_rot = None
            st.pivot = p
        # ---- this frame's output
        if st.pivot == FLAT:
            r = _R2rv(_RRt(st.lock_rot, Gl[t]))
        else:
            if st.rot_release is not None:
                st.rot_release_k += 1
            r = cur_rot()
            if st.rot_release is not None and st.rot_release_k >= R:
                st.rot_release = None
        Rr = _rv2R(r)
        toe_vec = _Rv(Rr, Ed[t])
        if engaged:
            if st.pivot in (ANKLE, FLAT):
                a_t = st.lock_ankle
                if st.pivot == ANKLE and fe is not None and a_t[1] + toe_vec[1] < fe:
                    # a held heel would push the toe into the floor: the foot rolls onto its toe
                    st.lock_toe = _add(a_t, toe_vec)
                    st.lock_toe[1] = fe
                    st.pivot, st.rolled = TOE, True
                    a_t = _sub(st.lock_toe, toe_vec)
            else:
                a_t = _sub(st.lock_toe, toe_vec)
            if (st.pivot in (ANKLE, FLAT) and has_toe and pivl[t] in (TOE, FLAT)
                    and _drop(_sub(a_t, H[t]), reach) > drop_max):
                # the heel cannot stay where it is but the toe is planted: heel off, the foot turns about its toe
                r_prev = st.last_rot if st.last_rot is not None else r
                st.lock_toe = _add(prev_ankle if prev_ankle is not None else a_t,
                                   st.last_toe_vec if st.last_toe_vec is not None else _Rv(_rv2R(r_prev), Ed[t]))
                if st.pivot == FLAT and any(x != 0.0 for x in r_prev):
                    st.rot_release, st.rot_release_k = r_prev, 0
                    r = cur_rot()
                    Rr = _rv2R(r)
                    toe_vec = _Rv(Rr, Ed[t])
                st.pivot, st.lock_ankle, st.lock_rot, st.rolled = TOE, None, None, True
                a_t = _sub(st.lock_toe, toe_vec)
            if _drop(_sub(a_t, H[t]), reach) > drop_max:      # out of the leg's reach: let go, smoothly
                a_t = prev_ankle if prev_ankle is not None else a_t
                st.pos_release, st.release_k = _sub(a_t, Al[t]), 0
                if any(x != 0.0 for x in r):
                    st.rot_release, st.rot_release_k = r, 0
                st.pivot, st.lock_ankle, st.lock_toe, st.lock_rot, st.given_up = NONE, None, None, None, True
                engaged = False
        if engaged:
            out_t = list(a_t)
        else:
            if st.pos_release is not None:
                st.release_k += 1
                out_t = _add(Al[t], _scale(st.pos_release, _h0(min(st.release_k, R) / R)))
                if st.release_k >= R:
                    st.pos_release = None
            else:
                out_t = list(Al[t])
            if fa is not None:
                out_t[1] = max(out_t[1], fa)
            if fe is not None:
                out_t[1] = max(out_t[1], fe - toe_vec[1])
        tgt[t], rvl[t] = out_t, r
        active[t] = engaged or out_t != Al0[t] or any(x != 0.0 for x in r)
        held[t] = engaged or st.pos_release is not None or st.rot_release is not None
        st.last_target, st.last_offset, st.last_rot = out_t, _sub(out_t, Al[t]), r
        st.last_toe_vec, st.last_foot = toe_vec, _RR(Rr, Gl[t])
        if keep_states or t == T - 1:
            states[t] = _frozen(st)
        t += 1
    return tgt, rvl, active, held, states


def _as_lists(st: LegState) -> LegState:
    """A copy of a leg state with plain lists (and 9-tuples for rotations) for the per-frame loop."""
    c = lambda x: None if x is None else np.asarray(x, dtype=np.float64).ravel().tolist()   # noqa: E731
    r = lambda x: None if x is None else tuple(np.asarray(x, dtype=np.float64).ravel().tolist())   # noqa: E731
    return LegState(st.pivot, c(st.lock_ankle), c(st.lock_toe), r(st.lock_rot), c(st.pos_release), st.release_k,
                    c(st.rot_release), st.rot_release_k, st.given_up, st.rolled, c(st.last_target),
                    c(st.last_offset), c(st.last_rot), c(st.last_toe_vec), r(st.last_foot), st.knee_side)


def _frozen(st: LegState) -> LegState:
    """A snapshot of the loop's state (its lists are never changed in place, so sharing them is safe)."""
    return replace(st)


def lock_feet(rig: Rig, out: np.ndarray, raw_lo: np.ndarray, contacts: np.ndarray | None, names: list[str],
              floor: list, aff: np.ndarray, fps: float, states: list[LegState] | None, write_euler,
              keep_states: bool = True, pelvis: tuple | None = None, hinges=None, blend_frames: int = 1,
              leg_length=None):
    """Hold planted feet in ``out`` (channels, modified in place).

    ``raw_lo`` are the source channels of the frames shown (Euler references); ``write_euler(rows, joint,
    R_local)`` writes a joint's local rotations on some rows; ``pelvis`` is the sinking state
    ``(value, velocity)`` the previous frame ended with; ``hinges`` the knees' flexion axes in their
    parents' frames (:func:`knee_hinge`), one per leg or None; ``blend_frames`` the transitions' blend length
    (the sinking's pace); ``leg_length`` each leg's length (:func:`leg_lengths`; default: measured on ``out``,
    which makes the result depend on where a stream is cut into calls).  Returns per-leg lists of
    :class:`LegState`, the sinking of the body per frame (T,) and the sinking state after every frame (None
    where not kept).
    """
    skel = rig.skeleton
    T = out.shape[0]
    none = ([], np.zeros(T), [None] * T)
    if not rig.legs or contacts is None or contacts.shape[1] == 0:
        return none
    states = states or [LegState() for _ in rig.legs]
    carried_sides = [st.knee_side for st in states]      # a hold going on from the previous call keeps its side
    pelvis = pelvis or (0.0, 0.0)
    piv = _pivots(contacts, names, skel, rig)
    fl = {skel.names[j]: f for j, f in zip(rig.contact_joints, floor or [])} if floor else {}
    R = max(1, int(round(RELEASE_S * fps)))
    need = (aff.any() or pelvis[0] > 0
            or any(s.pivot != NONE or s.pos_release is not None or s.rot_release is not None for s in states))
    if not need:
        return none
    joints = [j for lg in rig.legs for j in (lg.hip, lg.knee, lg.ankle, lg.toe) if j >= 0]
    P, G = chain_kinematics(rig, out, joints)
    if leg_length is None:
        leg_length = leg_lengths(rig, out)
    per_leg, plans, lengths = [], [], []
    for i, lg in enumerate(rig.legs):
        A = P[lg.ankle]
        E = P[lg.toe] if lg.toe >= 0 else None
        length = float(leg_length[i])
        reach = REACH * length
        tgt, rv, active, held, leg_states = _plan_leg(piv[:, i], aff, A, E, G[lg.ankle], fl.get(skel.names[lg.ankle]),
                                                fl.get(skel.names[lg.toe]) if lg.toe >= 0 else None, R,
                                                states[i], P[lg.hip], reach, keep_states, DROP_MAX * length)
        per_leg.append(leg_states)
        plans.append((tgt, rv, active, held))
        lengths.append(length)
    # sink the body where a held foot needs it (the largest need over the legs): at least what the reach
    # needs, and, eased in, what the comfortable stretch needs (up to DROP_MAX)
    need, comfort = np.zeros(T), np.zeros(T)
    for (tgt, _, active, held), lg, length in zip(plans, rig.legs, lengths):
        v = tgt - P[lg.hip]
        d = np.where(active, needed_drop(v, REACH * length), 0.0)
        need = np.maximum(need, np.where(np.isfinite(d), d, 0.0))
        c = np.where(held, needed_drop(v, COMFORT * length), 0.0)      # held or released, not floor-clamped only
        comfort = np.maximum(comfort, np.where(np.isfinite(c), np.minimum(c, DROP_MAX * length), 0.0))
    drop, drop_states = sink_follower(comfort, need, pelvis, SINK_HALFLIFE * max(int(blend_frames), 1),
                                      SINK_END * min(lengths), keep_states)
    sunk = drop > 0
    for i, ((tgt, rv, active, _), lg) in enumerate(zip(plans, rig.legs)):
        rows = np.flatnonzero(active | sunk)     # a sunk body moves every foot: IK keeps the others in place
        sides = np.zeros(T, dtype=np.int64)      # each frame's knee side (0: not held), kept in the leg states
        if rows.size == 0:
            _keep_sides(per_leg[i], sides)
            continue
        down = np.zeros((rows.size, 3))
        down[:, 1] = drop[rows]
        a, b, c = P[lg.hip][rows] - down, P[lg.knee][rows] - down, P[lg.ankle][rows] - down
        axis = side = None
        if hinges is not None and hinges[i] is not None:
            axis = G[lg.hip][rows] @ hinges[i]      # the knee bends about its own hinge, never flips
            side = _knee_sides(rows, hinge_flexion(a, b, c, axis), carried_sides[i])
        H, K, _ = two_bone_ik(a, b, c, tgt[rows], pole=b - 0.5 * (a + c), axis=axis, side=side)
        if side is not None:
            sides[rows] = side
        _keep_sides(per_leg[i], sides)
        Gh = H @ G[lg.hip][rows]
        Gk = H @ K @ G[lg.knee][rows]
        Gp = G[skel.parents[lg.hip]][rows]
        Ga = _rotvec_R(rv[rows]) @ G[lg.ankle][rows]          # the foot: its animated world pose, or held
        write_euler(rows, lg.hip, np.swapaxes(Gp, -1, -2) @ Gh)
        write_euler(rows, lg.knee, np.swapaxes(Gh, -1, -2) @ Gk)
        write_euler(rows, lg.ankle, np.swapaxes(Gk, -1, -2) @ Ga)
    return per_leg, drop, drop_states


def leg_lengths(rig: Rig, ch: np.ndarray, max_frames: int = 2048) -> list[float]:
    """Each leg's length (hip to knee plus knee to ankle), the median over up to ``max_frames`` evenly spaced
    frames of the channels ``ch``: one value per source, so every render call holds feet alike."""
    if len(ch) == 0 or not rig.legs:
        return [0.0] * len(rig.legs)
    rows = np.unique(np.linspace(0, len(ch) - 1, min(len(ch), max_frames)).astype(np.int64))
    joints = [j for lg in rig.legs for j in (lg.hip, lg.knee, lg.ankle)]
    P, _ = chain_kinematics(rig, np.asarray(ch)[rows], joints)
    return [float(np.median(np.linalg.norm(P[lg.knee] - P[lg.hip], axis=-1)
                            + np.linalg.norm(P[lg.ankle] - P[lg.knee], axis=-1))) for lg in rig.legs]


def _keep_sides(leg_states: list, sides: np.ndarray) -> None:
    """Record each frame's knee side in its (kept) leg state, for a next render call to go on from."""
    for t, leg_state in enumerate(leg_states):
        if leg_state is not None:
            leg_state.knee_side = int(sides[t])


def _knee_sides(rows: np.ndarray, flexion: np.ndarray, carried: int) -> np.ndarray:
    """The side (+1 / -1) the IK keeps each of ``rows`` (frames, increasing) on: per run of consecutive
    frames, the side of the input's ``flexion`` where the run begins (so the hold begins where the input
    is), or ``carried`` for a run that begins at frame 0 and goes on from a previous call."""
    side = np.where(flexion >= 0, 1, -1)
    if rows.size == 0:
        return side
    begins = np.r_[True, np.diff(rows) != 1]
    if carried and rows[0] == 0:
        side[0] = carried
    first = np.maximum.accumulate(np.where(begins, np.arange(rows.size), 0))
    return side[first]


def knee_hinge(Q_knee: np.ndarray) -> np.ndarray | None:
    """A knee's flexion axis in its parent's frame, from its local rotations (n, 4) in the source: the
    direction of their mean rotation vector (knees bend one way, so the mean points along the hinge and a
    positive turn about it bends the knee).  None where the knee hardly turns."""
    v = rot.qlog(np.asarray(Q_knee, dtype=np.float64)).mean(axis=0)
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-3 else None


def sink_follower(want: np.ndarray, floor: np.ndarray, start: tuple | None, halflife: float, eps: float,
                  keep_states: bool = True):
    """The body's sinking per frame: a critically damped follower of ``want`` (T,) with a half-life of
    ``halflife`` frames, never below ``floor`` (T,) nor 0, from the state ``(value, velocity)`` a previous call
    ended with; a sinking below ``eps`` with nothing wanted ends (exactly 0 again).  Returns the sinking (T,)
    and the state after every frame (None where not kept; the last is always kept).

    Per frame the follower moves exactly as a critically damped spring towards that frame's ``want``: with
    ``y = x - want`` and ``w = 2 ln 2 / halflife``, ``y <- (y + (v + w y)) e^-w`` and
    ``v <- (v - w (v + w y)) e^-w``: it does not overshoot a step, and its velocity never jumps.  (The
    half-life is that of the spring's damping, as in Holden's springs: of a step from rest, 60 % remains
    after one half-life and 8 % after three.)
    """
    T = len(want)
    out = np.zeros(T)
    states = [None] * T
    x, v = (float(start[0]), float(start[1])) if start else (0.0, 0.0)
    w = 2.0 * math.log(2.0) / max(float(halflife), 1e-9)
    e = math.exp(-w)
    busy = np.flatnonzero((want > 0) | (floor > 0))
    wl, fl = want.tolist(), floor.tolist()
    t = 0
    while t < T:
        if x == 0.0 and v == 0.0:
            k = int(np.searchsorted(busy, t))
            if k == busy.size:
                break                                   # nothing sunk and nothing more wanted
            if busy[k] > t:
                t = int(busy[k])
                continue
        y = x - wl[t]
        j = v + w * y
        x, v = wl[t] + (y + j) * e, (v - w * j) * e
        if x < fl[t]:
            x, v = fl[t], max(v, 0.0)
        if x <= 0.0 or (x < eps and wl[t] <= 0.0 and fl[t] <= 0.0):
            x, v = 0.0, 0.0
        out[t] = x
        if keep_states:
            states[t] = (x, v)
        t += 1
    if keep_states:
        for i in range(T):
            if states[i] is None:
                states[i] = (0.0, 0.0)
    elif T:
        states[T - 1] = (x, v) if t >= T else (0.0, 0.0)
    return out, states


def leg_states_at(per_leg: list, t: int) -> list[LegState] | None:
    """The :class:`LegState` of every leg after output frame ``t`` (None without locks or when not kept)."""
    if not per_leg or any(states[t] is None for states in per_leg):
        return None
    return [states[t] for states in per_leg]
