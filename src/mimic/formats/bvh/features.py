"""BVH analysis: pose features and the source payload the renderer integrates travel from.

Everything is measured in the *analysis frame*: file coordinates turned so
that the rig's up axis is +Y (:class:`~mimic.formats.bvh.rig.Rig`), and
relative to the **travel joint** ``r`` (the topmost joint whose position
channels move; static joints above it are left out).

Analysis features (float32, one row per frame), with ``K`` joints in the
travel joint's subtree (``source_meta["features"]["joints"]``):

``[0 : 3K]``
    their positions in the travel joint's *heading frame*: its horizontal
    position is subtracted and the result turned by minus its heading (the
    yaw of its local forward axis), so the height is kept and poses compare
    wherever the actor is and whichever way they face.  Joint ``k`` is
    ``[3k : 3k+3]`` = (x lateral, y up, z forward).
``[3K : 3K+3]``
    the travel joint's velocity in the heading frame (forward, lateral,
    vertical; units/s) times ``TAU``: its displacement over ``TAU`` seconds.
``[3K + 3]``
    yaw rate (rad/s) times ``TAU * L``, where ``L`` is the rms distance of the
    subtree's joints from the travel joint in the rest pose.

``TAU`` is :data:`mimic.formats.base.VELOCITY_TAU_S` (0.1 s).  The layout is
also stored in ``source_meta["features"]``.

Source payload (``FrameSet.source``, one row per frame, float64):
``channels`` (n, C) the raw channel values as read; ``quats`` (n, J, 4) local
joint rotations (wxyz) from the channels, except that the travel joint's
entry holds its orientation *relative to its heading*: the rotation from the
rig's canonical body frame (lateral, up, forward axes of the travel joint)
to the heading frame; ``heading`` (n,) the travel joint's unwrapped heading
(rad, analysis frame); ``root_pos`` (n, 3) the travel joint's position
(analysis frame); ``root_step`` (n, 3) the local step into each frame from
the previous one: lateral and forward displacement in the heading frame
midway between the two, and the yaw change (the first frame of a clip
repeats the second's).
"""
from __future__ import annotations

import numpy as np

from ...ops import rotations as rot
from ...ops.contacts import foot_contacts
from ...ops.skeleton import Skeleton, forward_kinematics
from ..base import VELOCITY_TAU_S as TAU
from .rig import Rig

__all__ = ["analyse", "heading_of", "contacts_of", "floor_of"]


def heading_of(rig: Rig, G_travel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unwrapped heading (n,) and body orientation ``W`` (n, 3, 3): canonical body frame → analysis frame.

    ``G_travel`` is the travel joint's world rotation in the analysis frame (local → analysis).
    """
    W = G_travel @ rig.basis
    return np.unwrap(rot.heading_angle(W)), W


def contacts_of(rig: Rig, P: np.ndarray, fps: float) -> tuple[np.ndarray, dict]:
    """Contacts (n, K) of the rig's contact joints in one clip (analysis-frame positions ``P``) and the
    thresholds (:func:`mimic.ops.contacts.foot_contacts`), as lists for the metadata."""
    cj = rig.contact_joints
    n = P.shape[0]
    if not cj:
        return np.zeros((n, 0), dtype=bool), {}
    F = P[:, cj]
    v = np.linalg.norm(np.gradient(F, axis=0), axis=-1) * fps if n > 1 else np.zeros((n, len(cj)))
    c, th = foot_contacts(F[..., 1], v, rig.body_height)
    low = np.where(c, F[..., 1], np.inf).min(axis=0)
    th = {k: [float(x) for x in v_] for k, v_ in th.items()}
    th["lowest_in_contact"] = [float(x) if np.isfinite(x) else None for x in low]
    return c, th


def floor_of(meta: dict) -> None:
    """Set ``meta["contacts"]["floor"]``: under each contact joint, its lowest height in contact over every
    file (analysis frame; None for a joint never in contact).  No rendered foot goes below it."""
    per = [f["lowest_in_contact"] for f in meta["contacts"]["per_file"] if f.get("lowest_in_contact")]
    if not per:
        meta["contacts"]["floor"] = []
        return
    meta["contacts"]["floor"] = [min((v[k] for v in per if v[k] is not None), default=None) for k in range(len(per[0]))]


def analyse(skel: Skeleton, ch: np.ndarray, fps: float, rig: Rig):
    """Features, source arrays, speed, feature-layout metadata, contacts and contact thresholds of one clip."""
    n = ch.shape[0]
    tj = rig.travel
    sub = rig.subtree
    P, G = rig.positions(ch, return_rotations=True)
    psi, W = heading_of(rig, G[:, tj])
    Yinv = rot.yaw_R(-psi)
    Qs = skel.local_quaternions(ch)
    Qs[:, tj] = rot.R2Q(Yinv @ W)   # body orientation relative to its heading
    root = P[:, tj]
    step = np.zeros((n, 3))
    if n > 1:
        # step into frame t: displacement in the heading frame midway between t-1 and t
        Ymid = rot.yaw_R(-0.5 * (psi[:-1] + psi[1:]))
        loc = (Ymid @ (root[1:] - root[:-1])[..., None])[..., 0]
        step[1:, 0] = loc[:, 0]
        step[1:, 1] = loc[:, 2]
        step[1:, 2] = np.diff(psi)
        step[0] = step[1]
        v = np.gradient(root, axis=0) * fps
        om = np.gradient(psi) * fps
    else:
        v = np.zeros((n, 3))
        om = np.zeros(n)
    rel = P[:, sub] - root[:, None, :] * np.array([1.0, 0.0, 1.0])
    Pl = np.einsum("nij,nkj->nki", Yinv, rel)
    vl = (Yinv @ v[..., None])[..., 0]
    rest = forward_kinematics(skel, np.zeros((1, skel.n_channels)))[0][sub]
    L = float(np.sqrt(np.mean(np.sum((rest - rest[0]) ** 2, axis=1)))) or 1.0
    wv = TAU
    wy = TAU * L
    K = len(sub)
    feats = np.concatenate([Pl.reshape(n, 3 * K), vl[:, [2, 0, 1]] * wv, om[:, None] * wy], axis=1)
    speed = np.hypot(v[:, 0], v[:, 2])
    arrays = {"channels": ch, "quats": Qs, "heading": psi, "root_pos": root, "root_step": step}
    layout = {
        "positions": [0, 3 * K], "root_velocity": [3 * K, 3 * K + 3], "yaw_rate": [3 * K + 3, 3 * K + 4],
        "joints": [int(j) for j in sub], "tau_s": TAU, "velocity_scale": wv, "yaw_rate_scale": wy,
        "rest_radius": L,
    }
    contacts, thresholds = contacts_of(rig, P, fps)
    return feats, arrays, speed, layout, contacts, thresholds
