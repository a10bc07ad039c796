"""A joint hierarchy and its forward kinematics, shared by the BVH adapter, the viewer and evaluation.

Glossary (as in :mod:`mimic.ops.rotations`)
-------------------------------------------
channels
    One row per frame: the values of every joint's channels in file order
    (``Xposition`` … ``Zrotation``), rotations in degrees.
local transform
    ``T(offset + position channels) @ R`` with ``R`` the product of the
    joint's rotation channels *in channel order* (``Zrotation Yrotation
    Xrotation`` → ``R = Rz @ Ry @ Rx``).  Position channels add to the
    OFFSET on every joint, the root's included, so a non-zero root OFFSET is
    honoured.  A joint may have 0 to 3 rotation channels (distinct axes) in
    any order; missing axes are taken last with angle 0.
up axis
    Analysis happens in a Y-up world; :func:`up_matrix` maps file
    coordinates there (``"z"``: ``(x, y, z) → (x, z, -y)``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MimicError
from . import rotations as rot

__all__ = ["Skeleton", "CHANNEL_KINDS", "forward_kinematics", "up_matrix", "up_key", "UP_AXES"]

#: Channel name (lower case) → ("pos" | "rot", axis index).
CHANNEL_KINDS = {
    "xposition": ("pos", 0), "yposition": ("pos", 1), "zposition": ("pos", 2),
    "xrotation": ("rot", 0), "yrotation": ("rot", 1), "zrotation": ("rot", 2),
}
_AXIS_LETTERS = "XYZ"


@dataclass
class Skeleton:
    """A BVH hierarchy.

    Joints are in file (depth-first) order, which is also the order of their
    channels in the motion data; ``parents[j] < j`` and ``parents[0] == -1``.

    Attributes
    ----------
    names : joint names.
    parents : parent index of each joint (-1 for the root).
    offsets : (J, 3) float64 OFFSET of each joint (the root's included).
    channels : channel names of each joint, as written in the file.
    end_parents : joint owning each End Site.
    end_offsets : (E, 3) float64 OFFSET of each End Site.
    """

    names: list[str]
    parents: list[int]
    offsets: np.ndarray
    channels: list[list[str]]
    end_parents: list[int]
    end_offsets: np.ndarray

    def __post_init__(self) -> None:
        self.offsets = np.asarray(self.offsets, dtype=np.float64).reshape(-1, 3)
        self.end_offsets = np.asarray(self.end_offsets, dtype=np.float64).reshape(-1, 3)
        self.parents = [int(p) for p in self.parents]
        self.end_parents = [int(p) for p in self.end_parents]
        J = len(self.names)
        if not (len(self.parents) == len(self.channels) == self.offsets.shape[0] == J) or J == 0:
            raise MimicError("inconsistent skeleton description")
        if len(self.end_parents) != self.end_offsets.shape[0]:
            raise MimicError("inconsistent skeleton description (end sites)")
        why = self._problem()
        if why:
            raise MimicError(f"inconsistent skeleton description: {why}")
        starts, c = [], 0
        epad = np.empty((J, 3), dtype=np.int64)
        ppad = np.empty((J, 3), dtype=np.int64)
        orders = []
        for j, chans in enumerate(self.channels):
            starts.append(c)
            rot_axes, pos_cols = [], [-1, -1, -1]
            rot_cols = []
            for k, ch in enumerate(chans):
                kind, ax = CHANNEL_KINDS[ch.lower()]
                if kind == "pos":
                    pos_cols[ax] = c + k
                else:
                    rot_axes.append(ax)
                    rot_cols.append(c + k)
            c += len(chans)
            full = rot_axes + [a for a in range(3) if a not in rot_axes]
            orders.append("".join(_AXIS_LETTERS[a] for a in full))
            epad[j] = rot_cols + [-1] * (3 - len(rot_cols))
            ppad[j] = pos_cols
        self.n_channels = c
        self.channel_starts = np.array(starts, dtype=np.int64)
        # (J, 3) column of each joint's rotation angles / position axes in ``channels`` extended by one
        # zero column: index C (= n_channels) stands for a missing channel
        self.rot_columns = np.where(epad < 0, c, epad)
        self.pos_columns = np.where(ppad < 0, c, ppad)
        self.n_rot = [int(np.sum(epad[j] >= 0)) for j in range(J)]
        self.full_orders = orders

    def _problem(self) -> str | None:
        """What makes the hierarchy unusable (None: nothing): parents, names, channels, offsets."""
        par = np.asarray(self.parents, dtype=np.int64)
        if par[0] != -1:
            return "the first joint must be the root (parent -1)"
        bad = np.flatnonzero((par[1:] < 0) | (par[1:] >= np.arange(1, len(par)))) + 1
        if bad.size:
            return f"joint {int(bad[0])} has parent {int(par[bad[0]])}, which is not an earlier joint"
        if len(set(self.names)) != len(self.names):
            seen = set()
            dup = next(n for n in self.names if n in seen or seen.add(n))
            return f"the joint name {str(dup)[:40]!r} is used twice"
        if not all(isinstance(n, str) and n for n in self.names):
            return "joint names must be non-empty strings"
        for j, ch in enumerate(self.channels):
            low = [str(c).lower() for c in ch]
            if len(low) > 6 or len(set(low)) != len(low) or any(c not in CHANNEL_KINDS for c in low):
                return f"joint {j} has invalid channels {' '.join(map(str, ch))[:60]!r}"
        ep = np.asarray(self.end_parents, dtype=np.int64)
        if ep.size and (ep.min() < 0 or ep.max() >= len(par)):
            return "an End Site belongs to no joint"
        if not (np.all(np.isfinite(self.offsets)) and np.all(np.isfinite(self.end_offsets))):
            return "offsets must be finite numbers"
        return None

    # -- layout helpers
    @property
    def n_joints(self) -> int:
        """Number of joints (End Sites not counted)."""
        return len(self.names)

    def rotation_order(self, j: int) -> str:
        """Axes of joint ``j``'s rotation channels in channel order (e.g. ``"ZYX"``)."""
        return self.full_orders[j][: self.n_rot[j]]

    def padded(self, channels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-joint Euler angles (n, J, 3) in ``full_orders`` and position channels (n, J, 3)."""
        chz = np.concatenate([channels, np.zeros((channels.shape[0], 1))], axis=1)
        return chz[:, self.rot_columns], chz[:, self.pos_columns]

    def order_groups(self, joints=None) -> dict[str, np.ndarray]:
        """Joints (indices into ``joints``, default all) grouped by full Euler order."""
        joints = list(range(self.n_joints)) if joints is None else list(joints)
        groups: dict[str, list[int]] = {}
        for k, j in enumerate(joints):
            groups.setdefault(self.full_orders[j], []).append(k)
        return {o: np.array(g, dtype=np.int64) for o, g in groups.items()}

    def local_quaternions(self, channels: np.ndarray) -> np.ndarray:
        """Local joint rotations (n, J, 4) from channel values."""
        E, _ = self.padded(channels)
        Q = np.empty(E.shape[:2] + (4,))
        for order, g in self.order_groups().items():
            Q[:, g] = rot.E2Q(E[:, g], order)
        return Q

    def rest_radius(self) -> float:
        """RMS distance of the joints from the root in the rest pose (all channels 0)."""
        P = forward_kinematics(self, np.zeros((1, self.n_channels)))[0]
        r = float(np.sqrt(np.mean(np.sum((P - P[0]) ** 2, axis=1))))
        return r if r > 0 else 1.0

    # -- JSON-able form
    def to_meta(self) -> dict:
        """The skeleton as a JSON-able dict (stored in model files)."""
        return {
            "names": list(self.names),
            "parents": list(self.parents),
            "offsets": self.offsets.tolist(),
            "channels": [list(c) for c in self.channels],
            "end_sites": [{"parent": p, "offset": o} for p, o in zip(self.end_parents, self.end_offsets.tolist())],
        }

    @classmethod
    def from_meta(cls, d: dict) -> "Skeleton":
        """A skeleton from :meth:`to_meta`'s dict (MimicError if it is damaged)."""
        try:
            ends = d.get("end_sites", [])
            return cls(names=list(d["names"]), parents=list(d["parents"]), offsets=np.array(d["offsets"], dtype=np.float64),
                       channels=[list(c) for c in d["channels"]], end_parents=[e["parent"] for e in ends],
                       end_offsets=np.array([e["offset"] for e in ends], dtype=np.float64).reshape(-1, 3))
        except (KeyError, TypeError, ValueError) as exc:
            raise MimicError(f"the model's BVH skeleton description is damaged ({exc})") from None

    def layout_key(self) -> tuple:
        """What must agree between files that share one model."""
        return (tuple(self.names), tuple(self.parents), tuple(tuple(c.lower() for c in ch) for ch in self.channels))



def _as_channels(skeleton: Skeleton, channels) -> np.ndarray:
    ch = np.asarray(channels, dtype=np.float64)
    if ch.ndim == 1:
        ch = ch[None]
    if ch.ndim != 2 or ch.shape[1] != skeleton.n_channels:
        raise MimicError(f"channel array of shape {ch.shape} does not fit a skeleton with {skeleton.n_channels} channels")
    return ch


def forward_kinematics(skeleton: Skeleton, channels, *, include_end_sites: bool = False,
                       return_rotations: bool = False):
    """World joint positions ``(n, J, 3)`` in file units and file axes.

    With ``include_end_sites`` the End Sites follow the joints: ``(n, J+E, 3)``.
    With ``return_rotations`` also returns the world rotations ``(n, J, 3, 3)``.
    """
    ch = _as_channels(skeleton, channels)
    n, J = ch.shape[0], skeleton.n_joints
    E, Tp = skeleton.padded(ch)
    Rl = np.empty((n, J, 3, 3))
    for order, g in skeleton.order_groups().items():
        Rl[:, g] = rot.E2R(E[:, g], order)
    trans = skeleton.offsets[None] + Tp
    G = np.empty_like(Rl)
    P = np.empty((n, J, 3))
    for j, p in enumerate(skeleton.parents):
        if p < 0:
            G[:, j] = Rl[:, j]
            P[:, j] = trans[:, j]
        else:
            G[:, j] = G[:, p] @ Rl[:, j]
            P[:, j] = P[:, p] + (G[:, p] @ trans[:, j, :, None])[..., 0]
    if include_end_sites and skeleton.end_parents:
        ep = np.array(skeleton.end_parents)
        Pe = P[:, ep] + (G[:, ep] @ skeleton.end_offsets[None, :, :, None])[..., 0]
        P = np.concatenate([P, Pe], axis=1)
    return (P, G) if return_rotations else P



#: The up axes a file may have, and the proper rotation taking each to +Y (the analysis frame).
UP_AXES = {
    "y": np.eye(3),
    "-y": np.diag([1.0, -1.0, -1.0]),                                  # 180 degrees about X
    "z": np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]),           # -90 degrees about X: (x, y, z) -> (x, z, -y)
    "-z": np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]),          # +90 degrees about X
    "x": np.array([[0, -1.0, 0], [1.0, 0, 0], [0, 0, 1.0]]),           # +90 degrees about Z
    "-x": np.array([[0, 1.0, 0], [-1.0, 0, 0], [0, 0, 1.0]]),          # -90 degrees about Z
}


def up_key(up: str) -> str:
    """The canonical name of an up axis: ``"Y"``, ``"+y"`` → ``"y"``; ``"-Z"`` → ``"-z"`` (MimicError if unknown)."""
    k = str(up).strip().lower().lstrip("+")
    if k not in UP_AXES:
        raise MimicError(f"up axis must be one of x, y, z, -x, -y, -z (or 'auto' when reading), got {up!r}")
    return k


def up_matrix(up: str) -> np.ndarray:
    """Rotation taking file coordinates to the Y-up analysis frame (``"z"``: ``(x, y, z) → (x, z, -y)``)."""
    return UP_AXES[up_key(up)].copy()
