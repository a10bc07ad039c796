"""The same motion on other rigs: synthetic BVH variants for generality tests and ``benchmarks/bench_rigs.py``.

Each function takes a skeleton and its channels and returns a new pair that
describes the *same* motion in another way a real file might:

* :func:`static_wrapper` — a static joint above the root (at the origin,
  position and rotation channels all zero, or rotation channels only);
* :func:`turned` — the whole rig turned by a rotation (offsets, End Sites,
  position channels and every local rotation conjugated), so world
  positions turn with it; :func:`z_up` turns Y-up motion 90° about X;
* :func:`scaled` — lengths times a factor (:func:`metres`: 0.01);
* :func:`reordered` — every joint's rotation channels in another Euler
  order, angles re-expressed so every joint's rotation is unchanged;
* :func:`six_channels` — position channels on every joint holding its
  whole translation (the OFFSET again), as Blender writes them.

:data:`VARIANTS` names them for the benchmark.  World joint positions of a
variant equal the original's (turned or scaled where the variant says so),
which ``tests/formats/test_bvh_rig.py`` checks.
"""
from __future__ import annotations

import numpy as np

from ...errors import MimicError
from ...ops import rotations as rot
from ...ops.skeleton import Skeleton

__all__ = ["static_wrapper", "turned", "z_up", "scaled", "metres", "reordered", "six_channels", "VARIANTS",
           "ORDERS"]

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
_POS = ("Xposition", "Yposition", "Zposition")


def _meta(skel: Skeleton) -> dict:
    return skel.to_meta()


def static_wrapper(skel: Skeleton, ch: np.ndarray, name: str = "Reference", rotation_only: bool = False):
    """A new root ``name`` at the origin above the old root; its channels are all zero."""
    if name in skel.names:
        raise MimicError(f"the skeleton already has a joint named {name!r}")
    m = _meta(skel)
    chans = ["Xrotation", "Yrotation", "Zrotation"] if rotation_only else list(_POS) + ["Zrotation", "Yrotation", "Xrotation"]
    m["names"] = [name] + m["names"]
    m["parents"] = [-1] + [p + 1 for p in m["parents"]]
    m["offsets"] = [[0.0, 0.0, 0.0]] + m["offsets"]
    m["channels"] = [chans] + m["channels"]
    m["end_sites"] = [{"parent": e["parent"] + 1, "offset": e["offset"]} for e in m["end_sites"]]
    out = np.concatenate([np.zeros((ch.shape[0], len(chans))), ch], axis=1)
    return Skeleton.from_meta(m), out


def _rotations(skel: Skeleton, ch: np.ndarray) -> np.ndarray:
    """Local rotation matrices (n, J, 3, 3); every joint must have three rotation channels."""
    E, _ = skel.padded(ch)
    R = np.empty((ch.shape[0], skel.n_joints, 3, 3))
    for j in range(skel.n_joints):
        if skel.n_rot[j] != 3:
            raise MimicError(f"joint {skel.names[j]!r} has {skel.n_rot[j]} rotation channels; the variant needs 3")
        R[:, j] = rot.E2R(E[:, j], skel.full_orders[j])
    return R


def _write_rotations(skel: Skeleton, out: np.ndarray, R: np.ndarray) -> None:
    for j in range(skel.n_joints):
        E = rot.R2E(R[:, j], skel.full_orders[j])
        for k in range(3):
            out[:, skel.rot_columns[j, k]] = E[:, k]


def turned(skel: Skeleton, ch: np.ndarray, M: np.ndarray):
    """The rig and motion turned by the rotation ``M`` (world positions become ``M @ p``)."""
    M = np.asarray(M, dtype=np.float64)
    R = _rotations(skel, ch)
    m = _meta(skel)
    m["offsets"] = (skel.offsets @ M.T).tolist()
    m["end_sites"] = [{"parent": p, "offset": (M @ o).tolist()} for p, o in zip(skel.end_parents, skel.end_offsets)]
    sk = Skeleton.from_meta(m)
    out = np.array(ch, dtype=np.float64, copy=True)
    for j in range(skel.n_joints):
        cols = skel.pos_columns[j]
        if np.any(cols < skel.n_channels):
            if not np.all(cols < skel.n_channels):
                raise MimicError(f"joint {skel.names[j]!r} has only some position channels; cannot turn it")
            out[:, cols] = ch[:, cols] @ M.T
    _write_rotations(sk, out, M @ R @ M.T)
    return sk, out


def z_up(skel: Skeleton, ch: np.ndarray):
    """Y-up motion turned 90 degrees about X: up becomes +Z, world positions ``(x, y, z) -> (x, -z, y)``."""
    return turned(skel, ch, rot.axis_R(0, np.pi / 2))


def scaled(skel: Skeleton, ch: np.ndarray, factor: float):
    """Every length (OFFSETs, End Sites, position channels) times ``factor``."""
    m = _meta(skel)
    m["offsets"] = (skel.offsets * factor).tolist()
    m["end_sites"] = [{"parent": p, "offset": (o * factor).tolist()} for p, o in zip(skel.end_parents, skel.end_offsets)]
    out = np.array(ch, dtype=np.float64, copy=True)
    cols = skel.pos_columns[skel.pos_columns < skel.n_channels]
    out[:, cols] *= factor
    return Skeleton.from_meta(m), out


def metres(skel: Skeleton, ch: np.ndarray):
    """Centimetres to metres (lengths × 0.01)."""
    return scaled(skel, ch, 0.01)


def reordered(skel: Skeleton, ch: np.ndarray, order: str):
    """Every joint's rotation channels in Euler ``order`` (e.g. ``"XYZ"``), after its position channels."""
    order = order.upper()
    if order not in ORDERS:
        raise MimicError(f"Euler order must be one of {', '.join(ORDERS)}, got {order!r}")
    R = _rotations(skel, ch)
    m = _meta(skel)
    m["channels"] = [[c for c in chans if c.lower().endswith("position")] + [f"{a}rotation" for a in order]
                     for chans in m["channels"]]
    sk = Skeleton.from_meta(m)
    out = np.zeros((ch.shape[0], sk.n_channels))
    for j in range(skel.n_joints):
        for ax in range(3):
            if skel.pos_columns[j, ax] < skel.n_channels:
                out[:, sk.pos_columns[j, ax]] = ch[:, skel.pos_columns[j, ax]]
    _write_rotations(sk, out, R)
    return sk, out


def six_channels(skel: Skeleton, ch: np.ndarray):
    """Position channels on every joint; a joint that had none gets its OFFSET (its whole translation)."""
    m = _meta(skel)
    m["channels"] = [list(_POS) + [c for c in chans if c.lower().endswith("rotation")]
                     if not any(c.lower().endswith("position") for c in chans) else list(chans)
                     for chans in m["channels"]]
    sk = Skeleton.from_meta(m)
    out = np.zeros((ch.shape[0], sk.n_channels))
    for j in range(skel.n_joints):
        had = skel.pos_columns[j] < skel.n_channels
        for ax in range(3):
            out[:, sk.pos_columns[j, ax]] = ch[:, skel.pos_columns[j, ax]] if had[ax] else skel.offsets[j, ax]
        for k in range(skel.n_rot[j]):
            out[:, sk.rot_columns[j, k]] = ch[:, skel.rot_columns[j, k]]
    return sk, out


#: The benchmark's variants: name → function(skeleton, channels) → (skeleton, channels).
VARIANTS = {
    "plain": lambda s, c: (s, np.array(c, dtype=np.float64, copy=True)),
    "static-wrapper": static_wrapper,
    "z-up": z_up,
    "metres": metres,
    **{f"order-{o}": (lambda s, c, o=o: reordered(s, c, o)) for o in ORDERS},
    "6-channel": six_channels,
}
