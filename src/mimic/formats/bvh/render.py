"""BVH rendering: a timeline back to channel values, from the original frames.

Rotations are handled as quaternions when interpolating and blending
(:mod:`mimic.ops.rotations`) and written back as Euler angles in each
joint's own channel order.  A joint with fewer than three rotation channels
is treated as having the missing axes last with angle 0; after blending,
any rotation about a missing axis is dropped (exact when the sources only
rotate about the present axes).  Root motion is re-integrated from per-frame
local steps, so synthesized motion walks on continuously.
"""
from __future__ import annotations

import numpy as np

from ...errors import MimicError
from ...ops import rotations as rot
from ...ops.skeleton import Skeleton, up_matrix
from ...timeline import Timeline
from ..base import Source, no_progress, stream_rates, timeline_streams

__all__ = ["render_channels"]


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



def render_channels(source: Source, timeline: Timeline, chunk: int = 512, progress=None) -> np.ndarray:
    """Channel values (T, C) of a timeline rendered from a BVH source (no I/O).

    ``progress(stage, done=None, total=None)``, if given, is told "rendering frames" and the
    interpolated or blended frames done so far.

    * Every output frame shows ``timeline.interp("pos")``; fractional
      positions interpolate joint rotations by slerp and positions linearly.
      Where ``blend > 0`` the result is slerped towards the ``prev_pos``
      stream with weight ``blend``.  Rotations go back to Euler angles in
      each joint's channel order, choosing the representation nearest to the
      shown source frame's own values, so an un-blended integral frame
      reproduces its source channels.
    * Root motion is re-integrated: each output frame advances by the
      source's local step into the frame shown (``source["root_step"]``:
      horizontal displacement from the previous source frame, expressed in
      the heading frame midway between the two, and the yaw change), scaled
      by the stream's rate (:func:`~mimic.formats.base.stream_rates`) and
      blended with the same weights, then rotated by the integrated output
      heading midway between the two output frames (midpoint rule: exact
      for straight playback, second-order accurate under time warps).  The root
      height and heading-relative orientation come from the (blended) source
      frame; the first output frame starts at its source frame's position
      and heading.
    """
    if source.format != "bvh":
        raise MimicError(f"cannot render a {source.format} model as BVH")
    meta = source.meta
    skel = Skeleton.from_meta(meta["skeleton"])
    C = up_matrix(meta.get("up", "y"))
    A = source.arrays
    try:
        ch, Q, heading, root_pos, step = (A[k] for k in ("channels", "quats", "heading", "root_pos", "root_step"))
    except KeyError as exc:
        raise MimicError(f"the model's BVH source data lacks {exc.args[0]!r}") from None
    n_src = ch.shape[0]
    progress = progress or no_progress
    progress("rendering frames")
    lo, hi, fr, plo, phi, pfr, w, has_prev = timeline_streams(timeline, n_src)
    T = len(timeline)

    # ---- root motion, integrated in the Y-up analysis frame
    r_pos = stream_rates(timeline, "pos")
    r_prev = stream_rates(timeline, "prev_pos")
    s = r_pos[:, None] * step[np.where(fr > 0, hi, lo)]
    y = _lerp(root_pos[lo, 1], root_pos[hi, 1], fr)
    if has_prev.any():
        sp = r_prev[:, None] * step[np.where(pfr > 0, phi, plo)]
        s = s + w[:, None] * (sp - s)
        y = y + w * (_lerp(root_pos[plo, 1], root_pos[phi, 1], pfr) - y)
    # start: the (blended) source frame's own position and heading
    p0 = _lerp(root_pos[lo[0]], root_pos[hi[0]], fr[0])
    h0 = heading[lo[0]] + fr[0] * (heading[hi[0]] - heading[lo[0]])
    if has_prev[0]:
        pp = _lerp(root_pos[plo[0]], root_pos[phi[0]], pfr[0])
        hp = heading[plo[0]] + pfr[0] * (heading[phi[0]] - heading[plo[0]])
        p0 = p0 + w[0] * (pp - p0)
        h0 = h0 + w[0] * float(rot.wrap_angle(hp - h0))
    dpsi = s[:, 2].copy()
    dpsi[0] = 0.0
    psi = h0 + np.cumsum(dpsi)
    mid = 0.5 * (psi[:-1] + psi[1:])  # steps are expressed in the midway heading frame
    cp, sn = np.cos(mid), np.sin(mid)
    dx = cp * s[1:, 0] + sn * s[1:, 1]
    dz = -sn * s[1:, 0] + cp * s[1:, 1]
    root = np.empty((T, 3))
    root[:, 0] = p0[0] + np.concatenate([[0.0], np.cumsum(dx)])
    root[:, 2] = p0[2] + np.concatenate([[0.0], np.cumsum(dz)])
    root[:, 1] = y

    out = ch[lo]  # fancy indexing copies: raw values wherever a frame is shown as is

    # ---- root orientation: integrated heading @ blended heading-relative rotation
    q = Q[lo, 0]
    f = fr > 0
    if f.any():
        q[f] = rot.slerp(q[f], Q[hi[f], 0], fr[f])
    if has_prev.any():
        qp = rot.slerp(Q[plo[has_prev], 0], Q[phi[has_prev], 0], pfr[has_prev])
        q[has_prev] = rot.slerp(q[has_prev], qp, w[has_prev])
    Rw = C.T @ (rot.yaw_R(psi) @ rot.Q2R(q)) @ C
    Eref = np.concatenate([ch, np.zeros((n_src, 1))], axis=1)[lo[:, None], skel.rot_columns[0][None, :]]
    Er = _closest_euler(rot.R2E(Rw, skel.full_orders[0]), Eref)
    for m in range(skel.n_rot[0]):
        out[:, skel.rot_columns[0, m]] = Er[:, m]
    p_file = root @ C - skel.offsets[0]
    for ax in range(3):
        c = skel.pos_columns[0, ax]
        if c < skel.n_channels:
            out[:, c] = p_file[:, ax]

    # ---- other joints: slerp where a frame is interpolated or blended
    rows = np.flatnonzero(f | has_prev)
    if skel.n_joints > 1 and rows.size:
        _render_joints(skel, ch, Q, out, rows, lo, hi, fr, plo, phi, pfr, w, has_prev, chunk,
                       lambda done: progress("rendering frames", done, rows.size))
    return out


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


def _render_joints(skel, ch, Q, out, rows, lo, hi, fr, plo, phi, pfr, w, has_prev, chunk, on_rows) -> None:
    """Fill the non-root channels of output ``rows`` by quaternion interpolation/blending
    (``on_rows(done)`` after each chunk).

    Works on chunks of rows with the quaternion components kept in separate
    (rows, joints) arrays, so that temporaries stay small (cache-resident).
    """
    n_src = ch.shape[0]
    comps = [np.ascontiguousarray(Q[:, 1:, k]) for k in range(4)]  # 4 x (n_src, J-1)
    ext = np.concatenate([ch, np.zeros((n_src, 1))], axis=1)
    joints = np.arange(1, skel.n_joints)
    plan = []
    for order, g in skel.order_groups(joints).items():
        epad = skel.rot_columns[joints[g]]  # (Jg, 3) channel columns of the angles (C = padding)
        per_angle = []
        for k in range(3):
            sel = np.flatnonzero([skel.n_rot[j] > k for j in joints[g]])
            per_angle.append((epad[sel, k], None if sel.size == g.size else sel))
        plan.append((order, None if g.size == joints.size else g, epad, per_angle))
    pidx = skel.pos_columns[1:].ravel()
    pcols = pidx[pidx < skel.n_channels]

    def gather(idx):
        return [c[idx] for c in comps]

    def work(r: np.ndarray) -> None:
        l = lo[r]
        qa = gather(l)
        fa = fr[r]
        sub = fa > 0
        pa = ext[l[:, None], pcols[None, :]] if pcols.size else None
        if sub.all():
            qa = rot.slerp_components(qa, gather(hi[r]), fa[:, None])
        elif sub.any():
            part = rot.slerp_components([c[sub] for c in qa], gather(hi[r[sub]]), fa[sub][:, None])
            for c, p in zip(qa, part):
                c[sub] = p
        if pa is not None and sub.any():
            pa = pa + fa[:, None] * (ext[hi[r][:, None], pcols[None, :]] - pa)
        bp = has_prev[r]
        if bp.any():
            rb = r[bp]
            qb = rot.slerp_components(gather(plo[rb]), gather(phi[rb]), pfr[rb][:, None])
            wb = w[rb][:, None]
            if bp.all():
                qa = rot.slerp_components(qa, qb, wb)
            else:
                part = rot.slerp_components([c[bp] for c in qa], qb, wb)
                for c, p in zip(qa, part):
                    c[bp] = p
            if pa is not None:
                pb = ext[plo[rb][:, None], pcols[None, :]]
                pb = pb + pfr[rb][:, None] * (ext[phi[rb][:, None], pcols[None, :]] - pb)
                pa[bp] = pa[bp] + wb * (pb - pa[bp])
        for order, g, epad, per_angle in plan:
            qg = qa if g is None else [c[:, g] for c in qa]
            e = rot.euler_from_components(*qg, order)
            ref = [ext[l[:, None], epad[None, :, k]] for k in range(3)]
            E = _closest_parts(e, ref)
            for k, (cols, sel) in enumerate(per_angle):
                if cols.size:
                    out[r[:, None], cols[None, :]] = E[k] if sel is None else E[k][:, sel]
        if pa is not None:
            out[r[:, None], pcols[None, :]] = pa

    for s0 in range(0, rows.size, chunk):
        work(rows[s0:s0 + chunk])
        on_rows(min(s0 + chunk, rows.size))

