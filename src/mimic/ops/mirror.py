"""Left-right mirroring of skeletal motion: the same skeleton moving as its mirror image.

Motion-capture databases for steering are usually mirrored (a walk that circles clockwise gives
the same walk circling anticlockwise), so that every turn exists both ways.

Method
------
* **Pairs**: joints are paired by name, ``Left…``/``Right…``, ``L…``/``R…`` (``LHipJoint``),
  ``…Left``/``…Right``, ``left_``/``right_``, ``l_``/``r_``, ``…_l``/``…_r``, ``….L``/``….R``
  (case kept); a joint without a partner is its own.
* **Mirror plane**: the reflection ``W = I − 2 n nᵀ`` across the skeleton's lateral axis ``n``, the
  coordinate axis closest to the mean rest-pose direction from each right joint to its left
  partner.  It must be horizontal (perpendicular to the up axis).
* **Motion**: with ``π`` the pairing, the mirrored local rotation of joint ``j`` is
  ``W R_π(j) W`` and its translation ``W (offset_π(j) + position channels_π(j))``; the root's
  rotation and translation mirror the same way, so world positions become
  ``P′_j = W P_π(j)`` exactly when the skeleton is symmetric (``W offset_π(j) = offset_j``) and
  approximately otherwise.  Rotations are written back as Euler angles in each joint's own
  channel order; an axis without a channel stays 0 (exact for coordinate-axis reflections of
  single-axis joints).
"""
from __future__ import annotations

import numpy as np

from ..errors import MimicError
from . import rotations as rot
from .skeleton import Skeleton, forward_kinematics, up_matrix

__all__ = ["mirror_pairs", "lateral_axis", "mirror_channels"]

#: (where, left token, right token): a side token at the start or the end of a joint name.
_SIDES = [
    ("start", "Left", "Right"), ("start", "left", "right"), ("start", "LEFT", "RIGHT"),
    ("start", "L", "R"), ("start", "l_", "r_"), ("start", "L_", "R_"),
    ("end", "Left", "Right"), ("end", "left", "right"), ("end", "_l", "_r"), ("end", "_L", "_R"),
    ("end", ".L", ".R"), ("end", ".l", ".r"),
]


def _partner(name: str) -> str | None:
    """The name of the other side's joint (a namespace ``ns:`` is kept), or None."""
    ns, colon, base = name.rpartition(":")
    head = ns + colon
    for where, a, b in _SIDES:
        for x, y in ((a, b), (b, a)):
            if where == "start" and base.startswith(x) and len(base) > len(x):
                if len(x) == 1 and not base[1].isupper():        # LHipJoint, not Lowerback
                    continue
                return head + y + base[len(x):]
            if where == "end" and base.endswith(x) and len(base) > len(x):
                return head + base[:-len(x)] + y
    return None


def mirror_pairs(names: list[str]) -> np.ndarray:
    """Index of each joint's left-right partner (itself when it has none)."""
    idx = {n: i for i, n in enumerate(names)}
    out = np.arange(len(names))
    for i, n in enumerate(names):
        p = _partner(n)
        if p is not None and p in idx and _partner(p) == n:
            out[i] = idx[p]
    return out


def lateral_axis(skeleton: Skeleton, pairs: np.ndarray, up: str = "y") -> int:
    """The file axis (0, 1, 2) the rest pose is mirrored along; MimicError if none can be found."""
    P = forward_kinematics(skeleton, np.zeros((1, skeleton.n_channels)))[0]
    d = np.zeros(3)
    for j, k in enumerate(pairs):
        if k != j:
            d += np.abs(P[j] - P[k])
    if not np.any(d > 0):
        raise MimicError("cannot mirror: no left/right joint pairs found by name "
                         "(Left…/Right…, L…/R…, …_l/…_r, ….L/….R)")
    axis = int(np.argmax(d))
    upv = up_matrix(up).T @ np.array([0.0, 1.0, 0.0])       # the up axis in file coordinates
    if abs(upv[axis]) > 0.5:
        raise MimicError("cannot mirror: the left/right joints are separated along the up axis")
    return axis


def mirror_channels(skeleton: Skeleton, channels: np.ndarray, up: str = "y") -> np.ndarray:
    """BVH channel values of the left-right mirror image of ``channels`` on the same skeleton.

    Parameters
    ----------
    skeleton : Skeleton
    channels : ndarray of shape (n, C)
    up : {"y", "z"}

    Returns
    -------
    ndarray of shape (n, C), float64
    """
    ch = np.asarray(channels, dtype=np.float64)
    pairs = mirror_pairs(skeleton.names)
    W = np.eye(3)
    W[lateral_axis(skeleton, pairs, up)] *= -1.0
    J = skeleton.n_joints
    E, Pch = skeleton.padded(ch)
    out = ch.copy()
    for j in range(J):
        k = int(pairs[j])
        if skeleton.n_rot[j]:
            R = W @ rot.E2R(E[:, k], skeleton.full_orders[k]) @ W
            Ej = rot.R2E(R, skeleton.full_orders[j])
            for m in range(skeleton.n_rot[j]):
                out[:, skeleton.rot_columns[j, m]] = Ej[:, m]
        cols = skeleton.pos_columns[j]
        if np.any(cols < skeleton.n_channels):
            t = (skeleton.offsets[k] + Pch[:, k]) @ W.T - skeleton.offsets[j]
            for ax in range(3):
                if cols[ax] < skeleton.n_channels:
                    out[:, cols[ax]] = t[:, ax]
    return out
