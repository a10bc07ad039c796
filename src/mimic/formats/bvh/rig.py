"""What a BVH rig's channels mean, found from the data: travel joint, position channels, up, forward, feet.

BVH files differ in ways the hierarchy does not declare.  :meth:`Rig.detect`
reads them from the motion:

travel joint
    The topmost joint whose position channels actually move (their range
    exceeds :data:`MOVES` × the rest skeleton's size).  Its ancestors are
    static wrappers (a reference joint at the origin, a rotation-only top
    joint): they are copied through unchanged.  Features are taken in the
    travel joint's heading frame and its travel is re-integrated on output.
    With no moving position channels, the topmost joint whose rotation
    channels move; with none, the root.
position channels of other joints
    Channels that vary are pose.  Some exporters (Blender) write the *whole*
    local translation into a joint's position channels (the OFFSET repeated
    plus any motion); others add the channels to the OFFSET.  A joint whose
    channel values lie nearer its OFFSET than zero is read as the first kind
    (``absolute``: the translation is the channels), otherwise as the second.
    Constant channels on joints other than the travel joint and its
    ancestors are ignored (the translation is the OFFSET).  Both choices
    are mapped to *effective* channels (:meth:`Rig.effective`) that the
    plain additive forward kinematics of :mod:`mimic.ops.skeleton` reads
    correctly, and back (:meth:`Rig.file_values`).
up axis
    The world axis along which the body extends most, relative to the
    travel joint (median over frames); of its two directions, the one
    whose lowest points move slowest (feet planted on a floor, against a
    head that travels with the body).  :attr:`Rig.C` turns file
    coordinates so that up is +Y (the analysis frame).
forward axis
    A local axis of the travel joint (snapped to ±X/±Y/±Z): of those
    perpendicular to its local up (the local axis that is most often
    vertical), the one nearest the mean direction from ankle to toe (or to
    the foot's End Site) in the travel joint's frame; without feet, the
    mean direction of travel; without either, the next axis after up.
    The *heading* is the yaw of this axis in the analysis frame.
feet
    Per leg, an ankle (the contact joint IK keeps in place) with its knee
    and hip, and the toe joint below it if there is one.  Joints whose name
    contains ``foot``/``ankle`` (ankle) and ``toe``/``ball`` (toe) in the
    lower half of the body; failing names, the leaf joints in the lowest
    quarter of the body (a leaf whose own bone is mostly horizontal is a
    toe and its parent the ankle).  ``feet=["LeftFoot", "RightFoot"]``
    names the ankles instead.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ...errors import MimicError
from ...ops import rotations as rot
from ...ops.skeleton import Skeleton, forward_kinematics, up_key, up_matrix

__all__ = ["Rig", "Leg", "MOVES", "CONSTANT"]

#: Position channels "move" when their range exceeds this share of the rest skeleton's size.
MOVES = 1e-3
#: Channels are "constant" when their range stays below this share of the rest skeleton's size.
CONSTANT = 1e-5

_ANKLE = re.compile(r"foot|ankle", re.IGNORECASE)
_TOE = re.compile(r"toe|ball", re.IGNORECASE)


@dataclass
class Leg:
    """One leg: hip → knee → ankle (two bones for IK), and the toe joint below the ankle (-1: none)."""

    hip: int
    knee: int
    ankle: int
    toe: int = -1


@dataclass
class Rig:
    """The data-derived reading of one skeleton (see the module docstring); JSON-able via :meth:`to_meta`."""

    skeleton: Skeleton
    travel: int
    up: str                                  # the file's up axis: "y", "z", "-x" …
    forward: list                            # the travel joint's local forward axis (unit, 3)
    local_up: list                           # the travel joint's local up axis (unit, 3)
    absolute: list = field(default_factory=list)   # joints whose position channels hold the whole translation
    ignored: list = field(default_factory=list)    # joints whose constant position channels are ignored
    legs: list = field(default_factory=list)       # Leg per foot
    body_height: float = 1.0                 # median standing extent along up (file units)

    # -- derived layout
    @property
    def C(self) -> np.ndarray:
        """File → analysis (Y-up) rotation."""
        return up_matrix(self.up)

    @property
    def basis(self) -> np.ndarray:
        """Columns: the travel joint's local lateral, up and forward axes (a rotation: canonical → local)."""
        u = np.asarray(self.local_up, dtype=np.float64)
        f = np.asarray(self.forward, dtype=np.float64)
        return np.stack([np.cross(u, f), u, f], axis=1)

    @property
    def ancestors(self) -> list[int]:
        """Joints above the travel joint, root first (copied through unchanged)."""
        out, p = [], self.skeleton.parents[self.travel]
        while p >= 0:
            out.append(p)
            p = self.skeleton.parents[p]
        return out[::-1]

    @property
    def subtree(self) -> np.ndarray:
        """The travel joint and every joint below it, in file order (the joints the features describe)."""
        return subtree(self.skeleton, self.travel)

    def body_points(self) -> np.ndarray:
        """Indices into positions with End Sites (joints, then End Sites) of the travel joint's subtree."""
        sk = self.skeleton
        sub = self.subtree
        inside = set(sub.tolist())
        ends = [sk.n_joints + e for e, p in enumerate(sk.end_parents) if p in inside]
        return np.concatenate([sub, np.array(ends, dtype=np.int64)]).astype(np.int64)

    @property
    def contact_joints(self) -> list[int]:
        """Ankles, then toes, in leg order: the joints with foot contacts."""
        return [lg.ankle for lg in self.legs] + [lg.toe for lg in self.legs if lg.toe >= 0]

    # -- channels
    def _position_columns(self, joints):
        """(column, OFFSET component) of every present position channel of ``joints``."""
        sk = self.skeleton
        return [(int(sk.pos_columns[j, ax]), float(sk.offsets[j, ax])) for j in joints for ax in range(3)
                if sk.pos_columns[j, ax] < sk.n_channels]

    def effective(self, channels: np.ndarray) -> np.ndarray:
        """Channels that the additive forward kinematics reads as this rig means them.

        Absolute position channels lose their OFFSET; ignored ones become 0.
        """
        ch = np.array(channels, dtype=np.float64, copy=True)
        for c, off in self._position_columns(self.absolute):
            ch[:, c] -= off
        for c, _ in self._position_columns(self.ignored):
            ch[:, c] = 0.0
        return ch

    def file_values(self, effective: np.ndarray, raw: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`effective`: file channel values, ignored channels taken from ``raw``."""
        ch = np.array(effective, dtype=np.float64, copy=True)
        for c, off in self._position_columns(self.absolute):
            ch[:, c] += off
        for c, _ in self._position_columns(self.ignored):
            ch[:, c] = raw[:, c]
        return ch

    def pose_position_joints(self) -> list[int]:
        """Joints below the travel joint whose position channels are pose (they vary)."""
        sk = self.skeleton
        sub = set(self.subtree.tolist()) - {self.travel}
        return [j for j in sorted(sub) if j not in self.ignored and np.any(sk.pos_columns[j] < sk.n_channels)]

    def positions(self, channels: np.ndarray, include_end_sites: bool = False, return_rotations: bool = False):
        """World joint positions in the analysis frame (Y up), from file channel values."""
        C = self.C
        res = forward_kinematics(self.skeleton, self.effective(channels), include_end_sites=include_end_sites,
                                 return_rotations=return_rotations)
        if return_rotations:
            P, G = res
            return P @ C.T, C @ G
        return res @ C.T

    # -- JSON
    def to_meta(self) -> dict:
        """The rig as JSON-able metadata (``source_meta["rig"]`` of a model; :meth:`from_meta` reads it)."""
        return {"travel_joint": self.skeleton.names[self.travel], "travel": int(self.travel), "up": self.up,
                "forward": [float(v) for v in self.forward], "local_up": [float(v) for v in self.local_up],
                "absolute_positions": [int(j) for j in self.absolute],
                "ignored_positions": [int(j) for j in self.ignored],
                "legs": [{"hip": lg.hip, "knee": lg.knee, "ankle": lg.ankle, "toe": lg.toe} for lg in self.legs],
                "feet": [self.skeleton.names[j] for j in self.contact_joints],
                "body_height": float(self.body_height)}

    @classmethod
    def of_source(cls, source_meta: dict) -> "Rig":
        """The rig of a BVH source's metadata (a source from before rig detection: the root travels, +Z
        forward, no feet)."""
        skel = Skeleton.from_meta(source_meta["skeleton"])
        if "rig" in source_meta:
            return cls.from_meta(skel, source_meta["rig"])
        return cls(skeleton=skel, travel=0, up=up_key(source_meta.get("up", "y")), forward=[0.0, 0.0, 1.0],
                   local_up=[0.0, 1.0, 0.0])

    @classmethod
    def from_meta(cls, skeleton: Skeleton, d: dict) -> "Rig":
        """The rig stored by :meth:`to_meta`, on ``skeleton``."""
        try:
            return cls(skeleton=skeleton, travel=int(d["travel"]), up=str(d["up"]),
                       forward=[float(v) for v in d["forward"]], local_up=[float(v) for v in d["local_up"]],
                       absolute=[int(j) for j in d["absolute_positions"]],
                       ignored=[int(j) for j in d["ignored_positions"]],
                       legs=[Leg(int(g["hip"]), int(g["knee"]), int(g["ankle"]), int(g["toe"])) for g in d["legs"]],
                       body_height=float(d["body_height"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise MimicError(f"the model's BVH rig description is damaged ({exc})") from None

    # -- detection
    @classmethod
    def detect(cls, skel: Skeleton, channels: np.ndarray, up: str = "auto", feet=None,
               travel: int | None = None) -> "Rig":
        """Read a rig from one file's skeleton and channels (see the module docstring).

        ``up`` forces the up axis (``"y"``, ``"-z"`` …); ``feet`` names the ankle joints; ``travel``
        forces the travel joint (files merged into one model share the first file's reading).
        """
        ch = np.asarray(channels, dtype=np.float64)
        size = rest_size(skel)
        tj = find_travel_joint(skel, ch, size) if travel is None else int(travel)
        absolute, ignored = classify_positions(skel, ch, tj, size)
        rig = cls(skeleton=skel, travel=tj, up="y", forward=[0.0, 0.0, 1.0], local_up=[0.0, 1.0, 0.0],
                  absolute=absolute, ignored=ignored)
        Pf, Gf = forward_kinematics(skel, rig.effective(ch), include_end_sites=True, return_rotations=True)
        body = rig.body_points()                                 # the travel joint's subtree and its End Sites
        rig.up = detect_up(Pf[:, body], int(np.searchsorted(body, tj))) if str(up).lower() == "auto" else up_key(up)
        C = up_matrix(rig.up)
        P = Pf @ C.T
        G = C @ Gf[:, tj]                                        # travel joint local -> analysis frame
        heights = P[:, body, 1]
        rig.body_height = float(np.median(heights.max(axis=1) - heights.min(axis=1))) or size
        rig.legs = find_legs(skel, P[:, :skel.n_joints], tj, feet)
        rig.local_up = local_axis(G, np.array([0.0, 1.0, 0.0]))
        rig.forward = forward_axis(skel, P, G, rig.legs, np.asarray(rig.local_up), tj)
        return rig


# --------------------------------------------------------------------------- helpers

def subtree(skel: Skeleton, j: int) -> np.ndarray:
    """Joint ``j`` and its descendants (file order: parents come before children)."""
    inside = np.zeros(skel.n_joints, dtype=bool)
    inside[j] = True
    for k in range(j + 1, skel.n_joints):
        p = skel.parents[k]
        if p >= 0 and inside[p]:
            inside[k] = True
    return np.flatnonzero(inside)


def rest_size(skel: Skeleton) -> float:
    """Diagonal of the bounding box of the rest pose (all channels 0, End Sites included)."""
    P = forward_kinematics(skel, np.zeros((1, skel.n_channels)), include_end_sites=True)[0]
    d = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
    return d if d > 0 else 1.0


def _ranges(skel: Skeleton, ch: np.ndarray, j: int, kind: str) -> np.ndarray:
    cols = skel.pos_columns[j] if kind == "pos" else skel.rot_columns[j]
    cols = cols[cols < skel.n_channels]
    if cols.size == 0:
        return np.zeros(0)
    return np.ptp(ch[:, cols], axis=0)


def _depths(skel: Skeleton) -> list[int]:
    d = []
    for p in skel.parents:
        d.append(0 if p < 0 else d[p] + 1)
    return d


def find_travel_joint(skel: Skeleton, ch: np.ndarray, size: float) -> int:
    """The topmost joint whose position channels move (then: whose rotations move; then the root)."""
    depth = _depths(skel)
    for kind, tol in (("pos", MOVES * size), ("rot", 1e-3)):
        moving = [j for j in range(skel.n_joints) if np.any(_ranges(skel, ch, j, kind) > tol)]
        if moving:
            top = min(depth[j] for j in moving)
            cands = [j for j in moving if depth[j] == top]
            return max(cands, key=lambda j: (len(subtree(skel, j)), -j))
    return 0


def classify_positions(skel: Skeleton, ch: np.ndarray, travel: int, size: float) -> tuple[list[int], list[int]]:
    """Joints whose position channels are absolute (whole translation) and joints whose are ignored."""
    above = set()
    p = skel.parents[travel]
    while p >= 0:
        above.add(p)
        p = skel.parents[p]
    absolute, ignored = [], []
    for j in range(skel.n_joints):
        cols = skel.pos_columns[j]
        present = cols < skel.n_channels
        if not present.any() or j in above:
            continue
        vals = ch[:, cols[present]]
        off = skel.offsets[j, present]
        if j != travel and np.all(np.ptp(vals, axis=0) <= CONSTANT * size):
            ignored.append(j)
            continue
        m = vals.mean(axis=0)
        if np.linalg.norm(m - off) < np.linalg.norm(m) - 1e-12:
            absolute.append(j)
    return absolute, ignored


def detect_up(P: np.ndarray, travel: int) -> str:
    """The file's up axis from world positions ``(n, K, 3)`` (joints and End Sites)."""
    Q = P - P[:, travel:travel + 1]
    ext = np.median(Q.max(axis=1) - Q.min(axis=1), axis=0)
    a = int(np.argmax(ext))
    axis = "xyz"[a]
    if P.shape[0] < 3:
        return axis
    speeds = []
    for s in (1.0, -1.0):
        h = s * P[..., a]
        low = np.argmin(h, axis=1)                       # the lowest point of each frame
        t = np.arange(P.shape[0] - 1)
        v = np.linalg.norm(P[t + 1, low[:-1]] - P[t, low[:-1]], axis=-1)
        speeds.append(float(np.median(v)))
    if speeds[1] < 0.5 * speeds[0]:
        return "-" + axis
    return axis


def local_axis(G: np.ndarray, world: np.ndarray) -> list[float]:
    """The signed local axis (±X/±Y/±Z) of rotations ``G (n, 3, 3)`` most aligned with ``world`` on average."""
    m = np.einsum("nji,j->ni", G, world).mean(axis=0)        # G^T world, averaged
    k = int(np.argmax(np.abs(m)))
    v = np.zeros(3)
    v[k] = 1.0 if m[k] >= 0 else -1.0
    return v.tolist()


def _snap_perpendicular(d: np.ndarray, u: np.ndarray) -> list[float] | None:
    d = d - np.dot(d, u) * u
    if np.linalg.norm(d) < 1e-9:
        return None
    d = d.copy()
    d[np.argmax(np.abs(u))] = 0.0
    k = int(np.argmax(np.abs(d)))
    v = np.zeros(3)
    v[k] = 1.0 if d[k] >= 0 else -1.0
    return v.tolist()


def forward_axis(skel: Skeleton, P: np.ndarray, G: np.ndarray, legs: list[Leg], u: np.ndarray,
                 travel: int | None = None) -> list[float]:
    """The travel joint's local forward axis (see the module docstring)."""
    Ginv = np.swapaxes(G, -1, -2)
    if legs:
        J = skel.n_joints
        d = np.zeros(3)
        for lg in legs:
            if lg.toe >= 0:
                tip = P[:, lg.toe]
            else:
                ends = [J + e for e, p in enumerate(skel.end_parents) if p == lg.ankle]
                if not ends:
                    continue
                tip = P[:, ends[0]]
            d += (Ginv @ (tip - P[:, lg.ankle])[..., None])[..., 0].mean(axis=0)
        f = _snap_perpendicular(d, u)
        if f is not None:
            return f
    if P.shape[0] > 1 and travel is not None:
        step = np.diff(P[:, travel], axis=0)
        d = (Ginv[:-1] @ step[..., None])[..., 0].sum(axis=0)
        if np.linalg.norm(d - np.dot(d, u) * u) > 0.05 * np.linalg.norm(step, axis=1).sum():
            f = _snap_perpendicular(d, u)
            if f is not None:
                return f
    k = int(np.argmax(np.abs(u)))
    v = np.zeros(3)
    v[(k + 1) % 3] = 1.0
    return v.tolist()


def _lower_share(P: np.ndarray, j: int, body) -> float:
    """Where joint ``j`` sits in the height range of the ``body`` joints on average: 0 lowest, 1 highest."""
    h = P[:, body, 1]
    lo, hi = h.min(axis=1), h.max(axis=1)
    return float(np.median((P[:, j, 1] - lo) / np.maximum(hi - lo, 1e-12)))


def find_legs(skel: Skeleton, P: np.ndarray, travel: int, feet=None) -> list[Leg]:
    """Legs by name, by leaves or by the given ankle names (see the module docstring)."""
    body = subtree(skel, travel)
    sub = set(body.tolist())
    children: list[list[int]] = [[] for _ in skel.names]
    for j, p in enumerate(skel.parents):
        if p >= 0:
            children[p].append(j)

    def leg_of(ankle: int) -> Leg | None:
        knee = skel.parents[ankle]
        hip = skel.parents[knee] if knee >= 0 else -1
        if knee < 0 or hip < 0 or knee not in sub or hip not in sub or travel in (hip, knee):
            return None
        toes = [c for c in children[ankle] if _TOE.search(skel.names[c])]
        if not toes and len(children[ankle]) == 1:
            c = children[ankle][0]
            bone = P[:, c] - P[:, ankle]
            if np.median(np.abs(bone[:, 1]) / np.maximum(np.linalg.norm(bone, axis=1), 1e-12)) < 0.5:
                toes = [c]
        return Leg(hip, knee, ankle, toes[0] if toes else -1)

    if feet:
        legs = []
        for name in feet:
            if name not in skel.names:
                raise MimicError(f"--feet: no joint named {name!r} (joints: {', '.join(skel.names)})")
            lg = leg_of(skel.names.index(name))
            if lg is None:
                raise MimicError(f"--feet: {name!r} needs a knee and a hip above it, below the travel joint")
            legs.append(lg)
        return legs
    named = [j for j in sorted(sub) if _ANKLE.search(skel.names[j]) and not _TOE.search(skel.names[j])
             and not any(_ANKLE.search(skel.names[a]) for a in _chain(skel, j)[:-1] if a in sub)
             and _lower_share(P, j, body) < 0.5]
    legs = [lg for lg in (leg_of(j) for j in named) if lg is not None]
    if legs:
        return legs
    leaves = [j for j in sorted(sub) if not children[j] and j != travel and _lower_share(P, j, body) < 0.25]
    out = []
    for leaf in leaves:
        p = skel.parents[leaf]
        bone = P[:, leaf] - P[:, p]
        horizontal = np.median(np.abs(bone[:, 1]) / np.maximum(np.linalg.norm(bone, axis=1), 1e-12)) < 0.5
        lg = leg_of(p) if horizontal else leg_of(leaf)
        if lg is not None and all(lg.ankle != o.ankle for o in out):
            out.append(lg)
    return out


def _chain(skel: Skeleton, j: int) -> list[int]:
    out = []
    while j >= 0:
        out.append(j)
        j = skel.parents[j]
    return out[::-1]
