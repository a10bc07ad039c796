"""BVH analysis: pose features and the source payload the renderer integrates root motion from.

Analysis features (float32, one row per frame), with ``J`` joints:

``[0 : 3J]``
    joint positions from forward kinematics in the root's *heading frame*:
    the root's horizontal position is subtracted and the result rotated by
    minus the root heading (yaw of the root's local +Z axis), so the root
    height is kept and poses compare wherever the actor is and whichever
    way they face.  Joint ``j`` is ``[3j : 3j+3]`` = (x lateral, y up, z forward).
``[3J : 3J+3]``
    root velocity in the heading frame (forward, lateral, vertical; units/s)
    times ``TAU``: the root's displacement over ``TAU`` seconds, a length
    like the position entries.
``[3J + 3]``
    yaw rate (rad/s) times ``TAU * L``, where ``L`` is the rms distance of the
    joints from the root in the rest pose: how far a typical joint moves
    sideways when the body turns for ``TAU`` seconds.

``TAU`` is :data:`mimic.formats.base.VELOCITY_TAU_S` (0.1 s).  The layout is
also stored in ``source_meta["features"]``.

Source payload (``FrameSet.source``, one row per frame, float64):
``channels`` (n, C) the raw channel values as read; ``quats`` (n, J, 4) local
joint rotations (wxyz), except that joint 0 holds the root's orientation
*relative to its heading* (Y-up frame); ``heading`` (n,) unwrapped root
heading (rad); ``root_pos`` (n, 3) root position (Y-up frame); ``root_step``
(n, 3) the local step into each frame from the previous one: lateral and
forward displacement in the heading frame midway between the two, and the
yaw change (the first frame of a clip repeats the second's).
"""
from __future__ import annotations

import numpy as np

from ...ops import rotations as rot
from ...ops.skeleton import Skeleton, forward_kinematics, up_matrix
from ..base import VELOCITY_TAU_S as TAU

__all__ = ["analyse"]


def analyse(skel: Skeleton, ch: np.ndarray, fps: float, up: str) -> tuple[np.ndarray, dict, np.ndarray, dict]:
    """Features, source arrays, speed and feature-layout metadata of one clip."""
    C = up_matrix(up)
    n, J = ch.shape[0], skel.n_joints
    Q = skel.local_quaternions(ch)
    P = forward_kinematics(skel, ch) @ C.T  # (n, J, 3) Y-up
    Rr = C @ rot.Q2R(Q[:, 0]) @ C.T
    psi = np.unwrap(rot.heading_angle(Rr))
    Yinv = rot.yaw_R(-psi)
    Qs = Q.copy()
    Qs[:, 0] = rot.R2Q(Yinv @ Rr)  # root orientation relative to its heading
    root = P[:, 0]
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
    rel = P - root[:, None, :] * np.array([1.0, 0.0, 1.0])
    Pl = np.einsum("nij,nkj->nki", Yinv, rel)
    vl = (Yinv @ v[..., None])[..., 0]
    L = skel.rest_radius()
    wv = TAU
    wy = TAU * L
    feats = np.concatenate([Pl.reshape(n, 3 * J), vl[:, [2, 0, 1]] * wv, om[:, None] * wy], axis=1)
    speed = np.hypot(v[:, 0], v[:, 2])
    arrays = {"channels": ch, "quats": Qs, "heading": psi, "root_pos": root, "root_step": step}
    layout = {
        "positions": [0, 3 * J], "root_velocity": [3 * J, 3 * J + 3], "yaw_rate": [3 * J + 3, 3 * J + 4],
        "tau_s": TAU, "velocity_scale": wv, "yaw_rate_scale": wy, "rest_radius": L,
    }
    return feats, arrays, speed, layout

