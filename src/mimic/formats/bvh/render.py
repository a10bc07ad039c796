"""BVH rendering: a timeline back to channel values, from the original frames.

Every output frame shows the source position ``timeline.pos`` (fractional
positions interpolate: slerp for rotations, linear for the rest).  Inside a
transition (``blend > 0``) the old stream ``prev_pos`` is mixed in, in one of
two ways (``transition``):

``"inertialize"`` (default)
    At the jump the offset between the old and the new stream — every
    joint's rotation (as a rotation vector) and its velocity, the travel
    joint's height and orientation, the position channels that are pose,
    and the travel joint's local step (velocity and heading rate) — is
    computed once and decays to zero over the blend
    (:mod:`mimic.ops.inertialize`): the first blended frame *is* the old
    stream's pose, and the frame after the blend is the new stream's.  The
    blend's length ``L`` is read from its first weight (the planner writes
    ``L/(L+1)``).
``"crossfade"``
    The two streams play on together and are mixed with weight ``blend``
    (slerp), as in the paper.

Rotations go back to Euler angles in each joint's own channel order,
choosing the representation nearest to the shown source frame's own values,
so an un-blended integral frame reproduces its source channels.  A joint
with fewer than three rotation channels is treated as having the missing
axes last with angle 0; after blending, any rotation about a missing axis is
dropped (exact when the sources only rotate about the present axes).

The travel joint (:mod:`.rig`) is re-integrated: each output frame advances
by the (mixed) local step of the source, scaled by the stream's rate
(:func:`~mimic.formats.base.stream_rates`), turned by the integrated output
heading midway between the two output frames (midpoint rule: exact for
straight playback, second-order accurate under time warps).  Its height and
heading-relative orientation come from the (mixed) source frames.  Joints
above it are copied from the source frame shown; its channels are solved
under them, for any up axis and forward axis.  Without a ``state`` the first
output frame starts at its own source frame's position and heading; with the
:class:`RenderState` of a previous call rendering continues exactly where
that call stopped (the viewer renders its stream chunk by chunk this way).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import MimicError
from ...ops import rotations as rot
from ...ops.inertialize import h0, h1
from ...params import PARAMS, blend_frames
from ...timeline import Timeline
from ..base import Source, no_progress, stream_rates_of, timeline_streams
from .feet import knee_hinge, leg_lengths, leg_states_at, lock_feet
from .rig import Rig

__all__ = ["render_channels", "BVHRenderer", "RenderState", "TRANSITIONS"]

#: The ways a transition can be rendered (``MotionModel(transition=…)``; the first is the default).
TRANSITIONS = PARAMS["transition"].choices


def _wrap180(x: np.ndarray) -> np.ndarray:
    """Wrap degrees into [-180, 180] (either end at exactly +-180)."""
    return x - 360.0 * np.rint(x * (1.0 / 360.0))


def _closest_euler(E: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Of the two Euler triples of each rotation (any multiple of 360 added), the nearest to ``ref``."""
    d1 = _wrap180(E - ref)
    d2 = _wrap180(rot.euler_alternative(E) - ref)
    pick2 = np.sum(np.abs(d2), axis=-1) < np.sum(np.abs(d1), axis=-1)
    return ref + np.where(pick2[..., None], d2, d1)


def _lerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    t = t.reshape(t.shape + (1,) * (a.ndim - t.ndim))
    return a + (b - a) * t


@dataclass
class RenderState:
    """Where rendering stands after an output frame: enough to continue exactly.

    ``root`` (3,) and ``heading`` are the travel joint's position and heading
    (analysis frame); ``inert`` is an inertialization still decaying
    (``(offsets, D, k)``: the offsets of its jump, its length and the
    frames already shown) or None; ``pos`` and ``prev_pos`` are the frame's
    source positions (the next frame's playback rate is measured from them);
    ``feet`` the foot locks (:mod:`.feet`).
    """

    root: np.ndarray
    heading: float
    inert: tuple | None = None
    pos: float = float("nan")         # the frame's source position and blended-out position (playback rates)
    prev_pos: float = float("nan")
    feet: list | None = None          # per leg, a :class:`~mimic.formats.bvh.feet.LegState`
    pelvis: tuple | None = None       # the body's sinking for locked feet: (value, velocity per frame)


class BVHRenderer:
    """Renders timelines of one BVH source (``render_channels`` is one call of it)."""

    def __init__(self, source: Source, transition: str | None = None, feet: bool = True):
        if source.format != "bvh":
            raise MimicError(f"cannot render a {source.format} model as BVH")
        meta = source.meta
        self.rig = rig = Rig.of_source(meta)
        self.skel = skel = rig.skeleton
        mode = transition or getattr(source, "transition", None) or PARAMS["transition"].default
        if mode not in TRANSITIONS:
            raise MimicError(f"transition must be one of {', '.join(TRANSITIONS)}, got {mode!r}")
        self.mode = mode
        self.feet = bool(feet)          # lock planted feet (:mod:`.feet`); off: the transitions alone
        bf = source.blend_frames         # the pace of the body's sinking under held feet
        self.blend_frames = int(bf) if bf is not None else blend_frames(PARAMS["blend_s"].default, source.fps)
        A = source.arrays
        try:
            self.ch, self.Q, self.heading, self.root_pos, self.step = (
                np.asarray(A[k], dtype=np.float64) for k in ("channels", "quats", "heading", "root_pos", "root_step"))
        except KeyError as exc:
            raise MimicError(f"the model's BVH source data lacks {exc.args[0]!r}") from None
        self.n_src = self.ch.shape[0]
        self.clip_starts = np.asarray(source.clip_starts, dtype=np.int64)
        self.clip_stops = np.asarray(source.clip_stops, dtype=np.int64)
        self.C = rig.C
        self.B = rig.basis
        tj = rig.travel
        self.ancestors = rig.ancestors
        anc = set(self.ancestors)
        # joints whose rotation the renderer computes (all but the static ones above the travel joint)
        self.joints = np.array([j for j in range(skel.n_joints) if j not in anc], dtype=np.int64)
        # vector quantities mixed like the rotations: the travel height and the pose position channels
        self.pose_cols = np.array([c for j in rig.pose_position_joints() for c in skel.pos_columns[j]
                                   if c < skel.n_channels], dtype=np.int64)
        eff = rig.effective(self.ch)
        self.V = np.concatenate([self.root_pos[:, 1:2], eff[:, self.pose_cols]], axis=1)
        self.tpos_cols = [(ax, int(skel.pos_columns[tj, ax])) for ax in range(3) if skel.pos_columns[tj, ax] < skel.n_channels]
        self.tj_absolute = tj in rig.absolute
        self.fps = float(source.fps)
        self.contact_table = None if getattr(source, "contacts", None) is None else np.asarray(source.contacts, bool)
        self.contact_names = [skel.names[j] for j in rig.contact_joints]
        self.floor = (meta.get("contacts") or {}).get("floor") or []
        self.hinges = [knee_hinge(self.Q[:, lg.knee]) for lg in rig.legs]
        self.leg_lengths = leg_lengths(rig, self.ch)

    # -- helpers -----------------------------------------------------------------
    def _at(self, p: np.ndarray):
        """Quaternions (m, J, 4) and vectors (m, V) at fractional source positions (clamped in their clip)."""
        p = np.asarray(p, dtype=np.float64)
        lo = np.floor(p + 1e-9).astype(np.int64)
        c = np.clip(np.searchsorted(self.clip_starts, lo, side="right") - 1, 0, len(self.clip_starts) - 1)
        lo = np.clip(lo, self.clip_starts[c], self.clip_stops[c] - 1)
        hi = np.minimum(lo + 1, self.clip_stops[c] - 1)
        fr = np.where(hi > lo, np.clip(p - lo, 0.0, 1.0), 0.0)
        q = rot.slerp(self.Q[lo], self.Q[hi], fr[:, None])
        v = _lerp(self.V[lo], self.V[hi], fr)
        return q, v

    def _step_at(self, p: np.ndarray, rate: np.ndarray) -> np.ndarray:
        lo = np.floor(np.asarray(p) + 1e-9).astype(np.int64)
        c = np.clip(np.searchsorted(self.clip_starts, lo, side="right") - 1, 0, len(self.clip_starts) - 1)
        lo = np.clip(lo, self.clip_starts[c], self.clip_stops[c] - 1)
        hi = np.minimum(lo + 1, self.clip_stops[c] - 1)
        fr = np.asarray(p) - lo
        return rate[:, None] * self.step[np.where(fr > 1e-9, hi, lo)]

    # -- rendering -------------------------------------------------------------------
    def render(self, timeline: Timeline, state: RenderState | None = None, with_states: bool = False,
               progress=None):
        """Channel values (T, C); with ``with_states`` also the :class:`RenderState` after every frame
        (``progress`` as :func:`render_channels`')."""
        skel, rig = self.skel, self.rig
        progress = progress or no_progress
        progress("rendering frames")
        tj = rig.travel
        lo, hi, fr, plo, phi, pfr, w, has_prev = timeline_streams(timeline, self.n_src)
        T = len(timeline)
        r_pos = _rates(timeline.pos, None if state is None else state.pos)
        r_prev = _rates(timeline.prev_pos, None if state is None else state.prev_pos)
        f = fr > 0
        rows = np.flatnonzero(f | has_prev)          # frames that are not a source frame as it is

        # ---- the new stream (and the old one inside transitions): rotations on `rows` only, the travel
        # joint's orientation, height and step on every frame
        kt = int(np.searchsorted(self.joints, tj))
        qt = self.Q[lo, tj]
        q = self.Q[lo[rows]][:, self.joints]
        fr_r = fr[rows]
        fsel = fr_r > 0
        if fsel.any():
            q[fsel] = rot.slerp(q[fsel], self.Q[hi[rows[fsel]]][:, self.joints], fr_r[fsel][:, None])
        V = _lerp(self.V[lo], self.V[hi], fr)
        s = r_pos[:, None] * self.step[np.where(f, hi, lo)]
        runs = _runs(has_prev)
        inert_states = [None] * T if with_states else None
        if runs:
            hp = has_prev
            hr = np.searchsorted(rows, np.flatnonzero(hp))          # blended frames among `rows`
            if self.mode == "crossfade":
                qo = rot.slerp(self.Q[plo[hp]][:, self.joints], self.Q[phi[hp]][:, self.joints], pfr[hp][:, None])
                q[hr] = rot.slerp(q[hr], qo, w[hp][:, None])
                Vo = _lerp(self.V[plo[hp]], self.V[phi[hp]], pfr[hp])
                V[hp] = V[hp] + w[hp][:, None] * (Vo - V[hp])
                so = r_prev[hp][:, None] * self.step[np.where(pfr[hp] > 0, phi[hp], plo[hp])]
                s[hp] = s[hp] + w[hp][:, None] * (so - s[hp])
            else:
                self._inertialize(timeline, runs, rows, q, V, s, r_pos, r_prev, state, inert_states)
        if rows.size:
            qt = qt.copy()
            qt[rows] = q[:, kt]

        # ---- travel: integrated in the analysis frame
        y = V[:, 0]
        if state is None:
            p0 = self.root_pos[lo[0]] + fr[0] * (self.root_pos[hi[0]] - self.root_pos[lo[0]])
            h0 = self.heading[lo[0]] + fr[0] * (self.heading[hi[0]] - self.heading[lo[0]])
            if has_prev[0] and self.mode == "crossfade":
                pp = self.root_pos[plo[0]] + pfr[0] * (self.root_pos[phi[0]] - self.root_pos[plo[0]])
                hp0 = self.heading[plo[0]] + pfr[0] * (self.heading[phi[0]] - self.heading[plo[0]])
                p0 = p0 + w[0] * (pp - p0)
                h0 = h0 + w[0] * float(rot.wrap_angle(hp0 - h0))
            elif has_prev[0]:               # inertialized: the jump shows the old stream
                p0 = self.root_pos[plo[0]] + pfr[0] * (self.root_pos[phi[0]] - self.root_pos[plo[0]])
                h0 = self.heading[plo[0]] + pfr[0] * (self.heading[phi[0]] - self.heading[plo[0]])
            dpsi = s[:, 2].copy()
            dpsi[0] = 0.0
            psi = h0 + np.cumsum(dpsi)
            start_xz, prev_psi = p0[[0, 2]], None
        else:
            psi = float(state.heading) + np.cumsum(s[:, 2])
            start_xz, prev_psi = np.asarray(state.root, dtype=np.float64)[[0, 2]], float(state.heading)
        if prev_psi is None:
            mid = 0.5 * (psi[:-1] + psi[1:])
            st = s[1:]
        else:
            mid = 0.5 * (np.concatenate([[prev_psi], psi[:-1]]) + psi)
            st = s
        cp, sn = np.cos(mid), np.sin(mid)
        dx = cp * st[:, 0] + sn * st[:, 1]
        dz = -sn * st[:, 0] + cp * st[:, 1]
        root = np.empty((T, 3))
        lead = [0.0] if prev_psi is None else []
        root[:, 0] = start_xz[0] + np.cumsum(np.concatenate([lead, dx]))
        root[:, 2] = start_xz[1] + np.cumsum(np.concatenate([lead, dz]))
        root[:, 1] = y

        out = self.ch[lo]  # fancy indexing copies: raw values wherever a frame is shown as is
        self._out = out
        self._write_travel(out, lo, qt, psi, root)
        if self.pose_cols.size and rows.size:
            eff = rig.effective(out[rows])
            eff[:, self.pose_cols] = V[rows, 1:]
            out[rows] = rig.file_values(eff, out[rows])
        others = [k for k, j in enumerate(self.joints) if j != tj]
        # counted in output frames: the frames shown as they are need no rotations, so after the first
        # `done` computed rows every frame up to the last of them is rendered
        progress("rendering frames", 0, T)
        if others and rows.size:
            self._write_rotations(out, lo, rows, q, np.array(others, dtype=np.int64),
                                  on_rows=lambda done: progress("rendering frames",
                                                                T if done >= rows.size else int(rows[done - 1]) + 1, T))
        progress("rendering frames", T, T)
        aff = f | has_prev
        per_leg, pelvis = [], [None] * T
        if self.feet:
            progress("locking feet")
            per_leg, drop, pelvis = lock_feet(rig, out, None, self._contacts(timeline), self.contact_names,
                                              self.floor, aff, self.fps, None if state is None else state.feet,
                                              self._write_local, keep_states=with_states,
                                              pelvis=None if state is None else state.pelvis,
                                              hinges=self.hinges, blend_frames=self.blend_frames,
                                              leg_length=self.leg_lengths)
            sunk = np.flatnonzero(drop > 0)
            if sunk.size:                      # the body sank to keep a held foot in reach
                root[sunk, 1] -= drop[sunk]
                self._write_travel(out, lo, qt, psi, root, rows=sunk)
        if not with_states:
            return out
        states = [RenderState(root[t].copy(), float(psi[t]), inert_states[t], float(timeline.pos[t]),
                              float(timeline.prev_pos[t]), leg_states_at(per_leg, t), pelvis[t]) for t in range(T)]
        return out, states

    def _contacts(self, tl: Timeline) -> np.ndarray | None:
        """The timeline's contacts in this rig's contact-joint order (from the source's table if it has none)."""
        if not self.contact_names:
            return None
        if tl.contacts is not None and list(tl.contact_names) == self.contact_names:
            return np.asarray(tl.contacts, dtype=bool)
        if self.contact_table is None or self.contact_table.shape[1] != len(self.contact_names):
            return None
        return tl.with_contacts(self.contact_table, self.contact_names).contacts

    def _write_local(self, rows: np.ndarray, j: int, Rl: np.ndarray, out: np.ndarray | None = None) -> None:
        """Joint ``j``'s local rotations ``Rl`` as Euler channels on ``rows`` of the output being rendered,
        nearest to the values already there."""
        out = self._out if out is None else out
        skel = self.skel
        cols = skel.rot_columns[j]
        ext = np.concatenate([out[rows], np.zeros((rows.size, 1))], axis=1)
        E = _closest_euler(rot.R2E(Rl, skel.full_orders[j]), ext[:, cols])
        for m in range(skel.n_rot[j]):
            out[rows, cols[m]] = E[:, m]

    def _inertialize(self, tl: Timeline, runs, rows, q, V, s, r_pos, r_prev, state, inert_states) -> None:
        """Add the decaying offsets of every jump (blend run) to the new stream's ``q``, ``V`` and ``s``, in place.

        A run at frame 0 continues the inertialization of ``state`` if it has one.  The blend's length is
        read from its first weight (``L/(L+1)``), so a blend cut short by the end of the timeline still
        decays at its own pace.
        """
        starts = np.array([a for a, _ in runs], dtype=np.int64)
        lens = np.array([b - a for a, b in runs], dtype=np.int64)
        cont = state is not None and state.inert is not None and starts[0] == 0
        new = np.arange(len(runs))[1:] if cont else np.arange(len(runs))
        offs: list = [None] * len(runs)
        if new.size:
            a = starts[new]
            ra = np.searchsorted(rows, a)
            w0 = np.asarray(tl.blend, dtype=np.float64)[a]
            L = np.where(w0 < 1.0, np.rint(w0 / np.maximum(1.0 - w0, 1e-12)), lens[new])
            D = np.maximum(np.maximum(lens[new], L), 1).astype(np.int64)
            po = np.asarray(tl.prev_pos, dtype=np.float64)[a]
            pn = np.asarray(tl.pos, dtype=np.float64)[a]
            m = len(a)
            qo, vo = self._at(np.concatenate([po, po - 1.0]))          # the old stream at the jump and before
            qp, vp = self._at(pn - r_pos[a])                           # the new stream before the jump
            qo, qp = qo[:, self.joints], qp[:, self.joints]
            qn, Vn, sn = q[ra], V[a], s[a]
            x_rot = rot.qlog(rot.qmul(qo[:m], rot.qinv(qn)))
            v_rot = rot.qlog(rot.qmul(qo[:m], rot.qinv(qo[m:]))) - rot.qlog(rot.qmul(qn, rot.qinv(qp)))
            x_vec = vo[:m] - Vn
            v_vec = (vo[:m] - vo[m:]) - (Vn - vp)
            # the travel joint's step is a velocity: its offset decays from the old stream's without carrying
            # a rate of its own (that would make the travel speed overshoot both streams)
            x_step = self._step_at(po, r_prev[a]) - sn
            v_step = np.zeros_like(x_step)
            for i, r in enumerate(new):
                offs[r] = ({"rot": (x_rot[i], v_rot[i]), "vec": (x_vec[i], v_vec[i]), "step": (x_step[i], v_step[i])},
                           int(D[i]), 0)
        if cont:
            offs[0] = state.inert
        # every blended frame at once: its run's offsets, decayed k frames into the run
        run_of = np.repeat(np.arange(len(runs)), lens)
        k = np.concatenate([np.arange(n) for n in lens]) + np.repeat([o[2] for o in offs], lens)
        Dr = np.repeat([o[1] for o in offs], lens).astype(np.float64)
        frames = np.concatenate([np.arange(a, b) for a, b in runs])
        rr = np.searchsorted(rows, frames)
        pick = lambda key, j: np.stack([o[0][key][j] for o in offs])[run_of]   # noqa: E731
        t = np.clip(k / Dr, 0.0, 1.0)
        h0t, h1t = h0(t), h1(t) * Dr
        q[rr] = rot.qmul(rot.qexp(pick("rot", 0) * h0t[:, None, None] + pick("rot", 1) * h1t[:, None, None]), q[rr])
        V[frames] += pick("vec", 0) * h0t[:, None] + pick("vec", 1) * h1t[:, None]
        s[frames] += pick("step", 0) * h0t[:, None] + pick("step", 1) * h1t[:, None]
        if inert_states is not None:
            for f, r, kn in zip(frames.tolist(), run_of.tolist(), (k + 1).tolist()):
                off, D, _ = offs[r]
                inert_states[f] = (off, D, kn) if kn < D else None

    def _write_travel(self, out, lo, q_travel, psi, root, rows=None) -> None:
        """The travel joint's channels from its integrated pose, under the joints above it as shown."""
        skel, rig = self.skel, self.rig
        if rows is not None:
            sub = out[rows]
            self._write_travel(sub, lo[rows], q_travel[rows], psi[rows], root[rows])
            out[rows] = sub
            return
        tj = rig.travel
        G = self.C.T @ (rot.yaw_R(psi) @ rot.Q2R(q_travel) @ self.B.T)        # local -> file axes
        Pf = root @ self.C                                                      # file coordinates
        if self.ancestors:
            Gp, Pp = self._parent_frames(lo)
            Rl = np.swapaxes(Gp, -1, -2) @ G
            t = (np.swapaxes(Gp, -1, -2) @ (Pf - Pp)[..., None])[..., 0]
        else:
            Rl, t = G, Pf
        Eref = np.concatenate([self.ch, np.zeros((self.n_src, 1))], axis=1)[lo[:, None], skel.rot_columns[tj][None, :]]
        Er = _closest_euler(rot.R2E(Rl, skel.full_orders[tj]), Eref)
        for m in range(skel.n_rot[tj]):
            out[:, skel.rot_columns[tj, m]] = Er[:, m]
        for ax, c in self.tpos_cols:
            out[:, c] = t[:, ax] if self.tj_absolute else t[:, ax] - skel.offsets[tj, ax]

    def _parent_frames(self, lo: np.ndarray):
        """World rotation and position (file axes) of the travel joint's parent, per output frame."""
        skel = self.skel
        anc = self.ancestors
        if not hasattr(self, "_anc_cache"):
            sub = self.rig.effective(self.ch)
            E, Tp = skel.padded(sub)
            G = np.broadcast_to(np.eye(3), (self.n_src, 3, 3)).copy()
            P = np.zeros((self.n_src, 3))
            for j in anc:
                R = rot.E2R(E[:, j], skel.full_orders[j])
                t = skel.offsets[j] + Tp[:, j]
                P = P + (G @ t[..., None])[..., 0]
                G = G @ R
            self._anc_cache = (G, P)
        G, P = self._anc_cache
        return G[lo], P[lo]

    def _write_rotations(self, out, lo, rows, q, ks, chunk: int = 1024, on_rows=None) -> None:
        """Euler channels of joints ``self.joints[ks]`` on output ``rows`` from their quaternions ``q`` (one row
        each), in chunks of ``chunk`` rows (``on_rows(done)`` after each)."""
        skel = self.skel
        ext = np.concatenate([self.ch, np.zeros((self.n_src, 1))], axis=1)
        joints = self.joints[ks]
        groups = list(skel.order_groups(joints).items())
        for r0 in range(0, rows.size, chunk):
            r = rows[r0:r0 + chunk]
            for order, g in groups:
                jj = joints[g]
                cols = skel.rot_columns[jj]                     # (Jg, 3), C = padding
                qq = q[r0:r0 + chunk][:, ks[g]]
                e = list(rot.Q2E_parts(qq, order))
                ref = [ext[lo[r][:, None], cols[None, :, k]] for k in range(3)]
                E = _closest_parts(e, ref)
                for k in range(3):
                    have = np.flatnonzero(np.array([skel.n_rot[j] > k for j in jj]))
                    if have.size:
                        out[r[:, None], cols[None, have, k]] = E[k][:, have]
            if on_rows is not None:
                on_rows(min(r0 + chunk, rows.size))


def _rates(p: np.ndarray, before: float | None) -> np.ndarray:
    """Source frames advanced per output frame (:func:`~mimic.formats.base.stream_rates`), the first one
    measured from ``before`` (the previous frame's position) when it is known."""
    p = np.asarray(p, dtype=np.float64)
    if before is None or not np.isfinite(before):
        return stream_rates_of(p)
    return stream_rates_of(np.concatenate([[before], p]))[1:]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def _closest_parts(e, ref):
    """``_closest_euler`` on per-angle arrays (``e`` and ``ref`` are 3-lists).

    The alternative triple can only be nearer where the first one is more
    than 180 degrees away in total (its cost is at least 360 minus that), so
    it is evaluated there only.
    """
    d = [_wrap180(e[k] - ref[k]) for k in range(3)]
    far = (np.abs(d[0]) + np.abs(d[1]) + np.abs(d[2])) > 180.0
    if np.any(far):
        ef = [x[far] for x in e]
        rf = [x[far] for x in ref]
        d2 = [_wrap180(ef[0] + 180.0 - rf[0]), _wrap180(180.0 - ef[1] - rf[1]), _wrap180(ef[2] + 180.0 - rf[2])]
        pick = (np.abs(d2[0]) + np.abs(d2[1]) + np.abs(d2[2])) < (np.abs(d[0][far]) + np.abs(d[1][far]) + np.abs(d[2][far]))
        for k in range(3):
            d[k][far] = np.where(pick, d2[k], d[k][far])
    return [ref[k] + d[k] for k in range(3)]


def render_channels(source: Source, timeline: Timeline, *, transition: str | None = None,
                    state: RenderState | None = None, feet: bool = True, progress=None) -> np.ndarray:
    """Channel values (T, C) of a timeline rendered from a BVH source (no I/O); see the module docstring.

    ``transition`` overrides the source's (``"inertialize"`` or ``"crossfade"``); ``state`` continues a
    previous rendering (:class:`BVHRenderer`); ``feet=False`` leaves planted feet unlocked (:mod:`.feet`).
    ``progress(stage, done=None, total=None)``, if given, is told "rendering frames" and how many of the
    interpolated or blended frames have their rotations (it changes nothing that is computed).
    """
    return BVHRenderer(source, transition, feet).render(timeline, state, progress=progress)
