"""glTF 2.0 export of BVH motion: the skeleton as a node hierarchy, one animation, written with pygltflib.

What the file holds
-------------------
* **Nodes**: one per BVH joint, named as in the source and parented as in its hierarchy, with the
  joint's OFFSET as rest translation; then one leaf node per End Site (``<joint>_end``).  All
  lengths are the BVH's own units (no unit is declared in BVH, none is assumed) and its axes: a
  Y-up file is a glTF scene as it is; a Z-up file (``up = "z"``) gets a top node ``mimic_up``
  that turns Z-up into glTF's Y-up.
* **Skin**: the joint nodes are the joints of one skin (no mesh), with inverse bind matrices of
  the rest pose (every rotation zero), so importers (Blender, three.js) build an armature with
  one bone per BVH joint.
* **Animation** ``mimic``: per joint a rotation channel (unit quaternions, ``xyzw``, sign-continuous
  so that linear interpolation takes the short way) and, for every joint with BVH position
  channels (the root at least), a translation channel = OFFSET + position channels; keyframes at
  the frame times ``k / fps``, linear interpolation.
* **Extras** (``animations[0].extras``): ``fps``, ``frames``, and any per-frame tracks the caller
  passes (``labels``, ``commands``: lists of names, one per frame, None where there is none).

The binary (``.glb``) and the single-file JSON (``.gltf``, buffer embedded as a data URI) hold
the same document.  Output bytes are repeatable for the same input.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import MimicError
from ..ops import rotations as rot
from ..ops.skeleton import Skeleton, up_matrix
from .base import atomic_output

__all__ = ["GLTF_SUFFIXES", "gltf_document", "write_gltf"]

#: Output suffixes written by :func:`write_gltf` (binary and JSON glTF).
GLTF_SUFFIXES = (".glb", ".gltf")


def _continuous(Q: np.ndarray) -> np.ndarray:
    """Flip quaternion signs along the first axis so that consecutive ones have dot >= 0."""
    Q = np.array(Q, dtype=np.float64)
    if len(Q) > 1:
        d = np.sum(Q[1:] * Q[:-1], axis=-1)
        flips = np.cumsum(d < 0, axis=0) % 2
        Q[1:] *= np.where(flips, -1.0, 1.0)[..., None]
    return Q


def gltf_document(skeleton: Skeleton, channels: np.ndarray, fps: float, up: str = "y",
                  extras: dict | None = None, progress=None):
    """The glTF document (a ``pygltflib.GLTF2`` with one binary blob) of BVH channel values.

    Parameters
    ----------
    skeleton : Skeleton
    channels : ndarray of shape (T, C)
        BVH channel values, one row per output frame (as :func:`~mimic.formats.bvh.render_channels`).
    fps : float
    up : {"y", "z"}
        The BVH's up axis.
    extras : dict or None
        JSON-able per-animation extras (e.g. per-frame ``labels``).
    progress : callable(stage, done=None, total=None) or None
        Told "writing glTF" and the joints whose animation channels are done.
    """
    import pygltflib as g

    ch = np.asarray(channels, dtype=np.float64)
    if ch.ndim != 2 or ch.shape[1] != skeleton.n_channels or ch.shape[0] == 0:
        raise MimicError(f"glTF export needs (frames, {skeleton.n_channels}) channel values, got {ch.shape}")
    if not (fps > 0):
        raise MimicError(f"fps must be positive, got {fps}")
    T, J = ch.shape[0], skeleton.n_joints
    Q = skeleton.local_quaternions(ch)                         # (T, J, 4) wxyz, file axes
    _, Pch = skeleton.padded(ch)                               # position channels, 0 where missing
    trans = skeleton.offsets[None] + Pch                       # (T, J, 3)
    has_pos = [bool(np.any(skeleton.pos_columns[j] < skeleton.n_channels)) for j in range(J)]

    blob = bytearray()
    views, accessors = [], []

    def add(arr: np.ndarray, kind: str, minmax: bool = False) -> int:
        a = np.ascontiguousarray(arr, dtype="<f4")
        while len(blob) % 4:
            blob.append(0)
        views.append(g.BufferView(buffer=0, byteOffset=len(blob), byteLength=a.nbytes))
        blob.extend(a.tobytes())
        n = a.shape[0]
        acc = g.Accessor(bufferView=len(views) - 1, componentType=g.FLOAT, count=n, type=kind)
        if minmax:
            flat = a.reshape(n, -1)
            acc.min = [float(v) for v in flat.min(axis=0)]
            acc.max = [float(v) for v in flat.max(axis=0)]
        accessors.append(acc)
        return len(accessors) - 1

    # nodes: joints, then end sites
    children: list[list[int]] = [[] for _ in range(J)]
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            children[p].append(j)
    nodes = []
    for j in range(J):
        nodes.append(g.Node(name=skeleton.names[j], translation=[float(v) for v in skeleton.offsets[j]],
                            children=children[j]))
    for e, (p, off) in enumerate(zip(skeleton.end_parents, skeleton.end_offsets)):
        nodes.append(g.Node(name=f"{skeleton.names[p]}_end", translation=[float(v) for v in off]))
        nodes[p].children.append(J + e)
    top = 0
    if str(up).lower() != "y":
        C = up_matrix(up)                                      # file → Y-up
        qw = rot.R2Q(C)                                        # wxyz
        nodes.append(g.Node(name="mimic_up", rotation=[float(qw[1]), float(qw[2]), float(qw[3]), float(qw[0])],
                            children=[0]))
        top = len(nodes) - 1
    # skin: inverse bind matrices of the rest pose (rotations zero: translations by the summed offsets)
    rest = np.zeros((J, 3))
    for j, p in enumerate(skeleton.parents):
        rest[j] = skeleton.offsets[j] + (rest[p] if p >= 0 else 0.0)
    ibm = np.tile(np.eye(4), (J, 1, 1))
    ibm[:, :3, 3] = -rest
    ibm_acc = add(np.transpose(ibm, (0, 2, 1)).reshape(J, 16), g.MAT4)   # column-major

    times = add(np.arange(T, dtype=np.float64) / float(fps), g.SCALAR, minmax=True)
    samplers, chans = [], []
    for j in range(J):
        q = _continuous(Q[:, j])[:, [1, 2, 3, 0]]                  # xyzw
        samplers.append(g.AnimationSampler(input=times, output=add(q, g.VEC4), interpolation=g.ANIM_LINEAR))
        chans.append(g.AnimationChannel(sampler=len(samplers) - 1,
                                        target=g.AnimationChannelTarget(node=j, path="rotation")))
        if has_pos[j]:
            samplers.append(g.AnimationSampler(input=times, output=add(trans[:, j], g.VEC3),
                                               interpolation=g.ANIM_LINEAR))
            chans.append(g.AnimationChannel(sampler=len(samplers) - 1,
                                            target=g.AnimationChannelTarget(node=j, path="translation")))
        nodes[j].rotation = [float(v) for v in Q[0, j, [1, 2, 3, 0]]]
        if has_pos[j]:
            nodes[j].translation = [float(v) for v in trans[0, j]]
        if progress is not None:
            progress("writing glTF", j + 1, J)
    ex = {"fps": float(fps), "frames": int(T), **(extras or {})}
    doc = g.GLTF2(
        asset=g.Asset(version="2.0", generator="mimic (pygltflib)"),
        scene=0, scenes=[g.Scene(name="mimic", nodes=[top])], nodes=nodes,
        skins=[g.Skin(name="skeleton", joints=list(range(J)), skeleton=0, inverseBindMatrices=ibm_acc)],
        animations=[g.Animation(name="mimic", samplers=samplers, channels=chans, extras=ex)],
        accessors=accessors, bufferViews=views, buffers=[g.Buffer(byteLength=len(blob))])
    doc.set_binary_blob(bytes(blob))
    return doc


def write_gltf(out, skeleton: Skeleton, channels: np.ndarray, fps: float, up: str = "y",
               extras: dict | None = None, progress=None) -> None:
    """Write BVH channel values as glTF 2.0, atomically: ``.glb`` binary or ``.gltf`` JSON (embedded buffer).

    ``progress`` as :func:`gltf_document`'s.
    """
    import pygltflib as g

    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in GLTF_SUFFIXES:
        raise MimicError(f"{out}: glTF files end in .glb or .gltf")
    doc = gltf_document(skeleton, channels, fps, up, extras, progress)
    if progress is not None:
        progress("writing glTF file")
    with atomic_output(out) as tmp:
        if suffix == ".glb":
            doc.save_binary(str(tmp))
        else:
            doc.convert_buffers(g.BufferFormat.DATAURI)
            doc.save_json(str(tmp))
