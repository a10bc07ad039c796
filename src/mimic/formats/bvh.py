"""BVH motion capture: parser, writer, forward kinematics and the ``bvh`` adapter.

Conventions
-----------
* A joint's local transform is ``T(offset + position channels) @ R`` where
  ``R`` is the product of its rotation channels *in channel order*
  (``Zrotation Yrotation Xrotation`` -> ``R = Rz @ Ry @ Rx``).  Position
  channels are added to the OFFSET, on the root as on any other joint, so a
  non-zero ROOT OFFSET is honoured.  Missing position axes are zero; a joint
  may have 0 to 3 rotation channels (distinct axes) in any order.
* Rotations are handled as quaternions when blending (:mod:`mimic.ops.rotations`)
  and written back as Euler angles in each joint's own channel order.  A joint
  with fewer than three rotation channels is treated as having the missing
  axes last with angle 0; after blending, any rotation about a missing axis
  is dropped (exact when the sources only rotate about the present axes).
* Analysis happens in a Y-up world.  With ``up="z"`` positions and the root
  rotation are first mapped with ``(x, y, z) -> (x, z, -y)``.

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

``TAU = 0.1`` s.  The layout is also stored in ``source_meta["features"]``.

Source payload (``FrameSet.source``, one row per frame, float64):
``channels`` (n, C) the raw channel values as read; ``quats`` (n, J, 4) local
joint rotations (wxyz), except that joint 0 holds the root's orientation
*relative to its heading* (Y-up frame); ``heading`` (n,) unwrapped root
heading (rad); ``root_pos`` (n, 3) root position (Y-up frame); ``root_step``
(n, 3) the local step into each frame from the previous one: lateral and
forward displacement in the heading frame midway between the two, and the
yaw change (the first frame of a clip repeats the second's).
``source_meta``: ``skeleton`` (:meth:`Skeleton.to_meta`), ``frame_time``
(1/fps), ``file_frame_time``, ``up``, ``file`` and ``features``.

Root motion on render is re-integrated from per-frame local steps (see
:func:`render_channels`), so synthesized motion walks on continuously.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MimicError
from ..frames import FrameSet
from ..ops import rotations as rot
from ..timeline import Timeline
from . import register
from .base import FormatAdapter, Source, atomic_output, stream_rates

__all__ = [
    "Skeleton", "BVHAdapter", "read_bvh", "write_bvh", "parse_bvh", "forward_kinematics",
    "render_channels", "frame_time_for", "resample_indices", "format_fixed6", "hierarchy_text", "bvh_text", "TAU",
]

TAU = 0.1  # seconds: time constant scaling the velocity features

_CHANNELS = {
    "xposition": ("pos", 0), "yposition": ("pos", 1), "zposition": ("pos", 2),
    "xrotation": ("rot", 0), "yrotation": ("rot", 1), "zrotation": ("rot", 2),
}
_AXIS_LETTERS = "XYZ"


# --------------------------------------------------------------------------- skeleton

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
        starts, c = [], 0
        epad = np.empty((J, 3), dtype=np.int64)
        ppad = np.empty((J, 3), dtype=np.int64)
        orders = []
        for j, chans in enumerate(self.channels):
            starts.append(c)
            rot_axes, pos_cols = [], [-1, -1, -1]
            rot_cols = []
            for k, ch in enumerate(chans):
                kind, ax = _CHANNELS[ch.lower()]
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
        # Index arrays into ``channels`` extended by one zero column (index C).
        self._epad = np.where(epad < 0, c, epad)
        self._ppad = np.where(ppad < 0, c, ppad)
        self.n_rot = [int(np.sum(epad[j] >= 0)) for j in range(J)]
        self.full_orders = orders

    # -- layout helpers
    @property
    def n_joints(self) -> int:
        return len(self.names)

    def rotation_order(self, j: int) -> str:
        """Axes of joint ``j``'s rotation channels in channel order (e.g. ``"ZYX"``)."""
        return self.full_orders[j][: self.n_rot[j]]

    def padded(self, channels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-joint Euler angles (n, J, 3) in ``full_orders`` and position channels (n, J, 3)."""
        chz = np.concatenate([channels, np.zeros((channels.shape[0], 1))], axis=1)
        return chz[:, self._epad], chz[:, self._ppad]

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
        return {
            "names": list(self.names),
            "parents": list(self.parents),
            "offsets": self.offsets.tolist(),
            "channels": [list(c) for c in self.channels],
            "end_sites": [{"parent": p, "offset": o} for p, o in zip(self.end_parents, self.end_offsets.tolist())],
        }

    @classmethod
    def from_meta(cls, d: dict) -> "Skeleton":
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


# --------------------------------------------------------------------------- parsing

def _num(tok: str, where: str, what: str) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise MimicError(f"{where}: bad number {tok!r} in {what}") from None
    if not math.isfinite(v):
        raise MimicError(f"{where}: non-finite number {tok!r} in {what}")
    return v


def _parse_hierarchy(tokens: list[tuple[str, int]], name: str) -> Skeleton:
    if not tokens:
        raise MimicError(f"{name}: not a BVH file (no HIERARCHY)")
    tok0, ln0 = tokens[0]
    if tok0.upper() != "HIERARCHY":
        raise MimicError(f"{name}:{ln0}: not a BVH file: expected HIERARCHY, found {tok0[:40]!r}")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float] | None] = []
    channels: list[list[str] | None] = []
    end_parents: list[int] = []
    end_offsets: list[list[float] | None] = []
    stack: list[tuple[str, int, int]] = []  # (kind, index, line of '{')
    pending: tuple[str, int, int] | None = None  # declared joint / end site waiting for '{'
    root_closed = False
    i, n = 1, len(tokens)

    def desc(kind: str, idx: int) -> str:
        return f"joint {names[idx]!r}" if kind == "joint" else f"the End Site of {names[end_parents[idx]]!r}"

    while i < n:
        tok, ln = tokens[i]
        where = f"{name}:{ln}"
        up = tok.upper()
        if pending is not None and tok != "{":
            raise MimicError(f"{where}: expected '{{' after {desc(pending[0], pending[1])}, found {tok[:40]!r}")
        if tok == "{":
            if pending is None:
                raise MimicError(f"{where}: unexpected '{{'")
            stack.append((pending[0], pending[1], ln))
            pending = None
            i += 1
            continue
        if tok == "}":
            if not stack:
                raise MimicError(f"{where}: unbalanced braces: '}}' without a matching '{{'")
            kind, idx, oln = stack.pop()
            if kind == "joint":
                if offsets[idx] is None:
                    raise MimicError(f"{name}:{oln}: {desc(kind, idx)} has no OFFSET")
                if channels[idx] is None:
                    raise MimicError(f"{name}:{oln}: {desc(kind, idx)} has no CHANNELS")
                if not stack:
                    root_closed = True
            elif end_offsets[idx] is None:
                raise MimicError(f"{name}:{oln}: {desc(kind, idx)} has no OFFSET")
            i += 1
            continue
        if up in ("ROOT", "JOINT"):
            if up == "ROOT":
                if stack:
                    raise MimicError(f"{where}: ROOT inside another joint")
                if root_closed or names:
                    raise MimicError(f"{where}: more than one ROOT is not supported")
                parent = -1
            else:
                if not stack:
                    raise MimicError(f"{where}: JOINT outside the ROOT")
                if stack[-1][0] != "joint":
                    raise MimicError(f"{where}: JOINT inside an End Site")
                parent = stack[-1][1]
            j = i + 1
            parts = []
            while j < n and tokens[j][1] == ln and tokens[j][0] != "{":
                parts.append(tokens[j][0])
                j += 1
            if not parts:
                raise MimicError(f"{where}: {up} without a name")
            names.append(" ".join(parts))
            parents.append(parent)
            offsets.append(None)
            channels.append(None)
            pending = ("joint", len(names) - 1, ln)
            i = j
            continue
        if up == "END":
            if not stack or stack[-1][0] != "joint":
                raise MimicError(f"{where}: End Site outside a joint")
            j = i + 1
            while j < n and tokens[j][1] == ln and tokens[j][0] != "{":
                j += 1
            end_parents.append(stack[-1][1])
            end_offsets.append(None)
            pending = ("end", len(end_parents) - 1, ln)
            i = j
            continue
        if up == "OFFSET":
            if not stack:
                raise MimicError(f"{where}: OFFSET outside a joint")
            vals = tokens[i + 1:i + 4]
            if len(vals) < 3 or any(t in ("{", "}") or t.upper() in ("CHANNELS", "JOINT", "END", "OFFSET") for t, _ in vals):
                raise MimicError(f"{where}: OFFSET needs 3 numbers")
            off = [_num(t, f"{name}:{tl}", "OFFSET") for t, tl in vals]
            kind, idx, _ = stack[-1]
            target = offsets if kind == "joint" else end_offsets
            if target[idx] is not None:
                raise MimicError(f"{where}: second OFFSET for {desc(kind, idx)}")
            target[idx] = off
            i += 4
            continue
        if up == "CHANNELS":
            if not stack:
                raise MimicError(f"{where}: CHANNELS outside a joint")
            kind, idx, _ = stack[-1]
            if kind != "joint":
                raise MimicError(f"{where}: an End Site cannot have CHANNELS")
            if channels[idx] is not None:
                raise MimicError(f"{where}: second CHANNELS for {desc(kind, idx)}")
            if i + 1 >= n:
                raise MimicError(f"{where}: CHANNELS needs a count")
            try:
                count = int(tokens[i + 1][0])
            except ValueError:
                raise MimicError(f"{where}: CHANNELS count must be an integer, found {tokens[i + 1][0][:40]!r}") from None
            if count < 0 or count > 6:
                raise MimicError(f"{where}: CHANNELS count must be between 0 and 6, got {count}")
            chans = []
            for t, tl in tokens[i + 2:i + 2 + count]:
                if t.lower() not in _CHANNELS:
                    raise MimicError(f"{name}:{tl}: unknown channel {t[:40]!r} (CHANNELS {count} expects "
                                     f"{count} names out of X/Y/Z position/rotation)")
                chans.append(t)
            if len(chans) < count:
                raise MimicError(f"{where}: CHANNELS {count} lists only {len(chans)} channels")
            low = [c.lower() for c in chans]
            if len(set(low)) != len(low):
                raise MimicError(f"{where}: repeated channel in CHANNELS of {desc(kind, idx)}")
            channels[idx] = chans
            i += 2 + count
            continue
        raise MimicError(f"{where}: unexpected {tok[:40]!r} in HIERARCHY")
    if pending is not None:
        raise MimicError(f"{name}:{pending[2]}: expected '{{' after {desc(pending[0], pending[1])}")
    if stack:
        raise MimicError(f"{name}:{stack[-1][2]}: unbalanced braces: the '{{' of {desc(stack[-1][0], stack[-1][1])} "
                         f"is never closed")
    if not names:
        raise MimicError(f"{name}: HIERARCHY has no ROOT")
    return Skeleton(names=names, parents=parents, offsets=np.array(offsets, dtype=np.float64),
                    channels=channels, end_parents=end_parents,  # type: ignore[arg-type]
                    end_offsets=np.array(end_offsets, dtype=np.float64).reshape(-1, 3))


_FRAMES_RE = re.compile(r"^\s*frames\s*:\s*(\S+)\s*$", re.IGNORECASE)
_FTIME_RE = re.compile(r"^\s*frame\s*time\s*:\s*(\S+)\s*$", re.IGNORECASE)


def parse_bvh(text: str, name: str = "<bvh>") -> tuple[Skeleton, np.ndarray, float]:
    """Parse BVH text into ``(skeleton, channels (n, C) float64, frame_time)``.

    ``name`` is used in error messages (``name:line: problem``).
    """
    L = len(text)
    pos, lineno = 0, 0
    tokens: list[tuple[str, int]] = []
    motion_line = None

    def next_line() -> str | None:
        nonlocal pos, lineno
        if pos >= L:
            return None
        nl = text.find("\n", pos)
        end = L if nl < 0 else nl
        line = text[pos:end]
        pos = end + 1
        lineno += 1
        return line

    while True:
        line = next_line()
        if line is None:
            break
        toks = line.replace("{", " { ").replace("}", " } ").split()
        if toks and toks[0].upper() == "MOTION":
            if len(toks) > 1:
                raise MimicError(f"{name}:{lineno}: unexpected {toks[1][:40]!r} after MOTION")
            motion_line = lineno
            break
        tokens.extend((t, lineno) for t in toks)
    skel = _parse_hierarchy(tokens, name)
    if motion_line is None:
        raise MimicError(f"{name}: no MOTION section")

    def header(regex: re.Pattern, what: str) -> tuple[str, int]:
        while True:
            line = next_line()
            if line is None:
                raise MimicError(f"{name}:{lineno}: expected '{what}' after MOTION, found the end of the file")
            if line.strip():
                break
        m = regex.match(line)
        if not m:
            raise MimicError(f"{name}:{lineno}: expected '{what}', found {line.strip()[:40]!r}")
        return m.group(1), lineno

    s, ln = header(_FRAMES_RE, "Frames: <count>")
    try:
        n_frames = int(s)
    except ValueError:
        raise MimicError(f"{name}:{ln}: the frame count must be an integer, found {s[:40]!r}") from None
    if n_frames <= 0:
        raise MimicError(f"{name}:{ln}: the file has no frames (Frames: {n_frames})")
    s, ln = header(_FTIME_RE, "Frame Time: <seconds>")
    frame_time = _num(s, f"{name}:{ln}", "Frame Time")
    if frame_time <= 0:
        raise MimicError(f"{name}:{ln}: Frame Time must be positive, got {s}")
    C = skel.n_channels
    if C == 0:
        raise MimicError(f"{name}: the HIERARCHY has no channels")
    data = text[pos:] if pos < L else ""
    first = lineno + 1
    toks = data.split()
    if len(toks) != n_frames * C:
        _locate_count_error(data, first, n_frames, C, len(toks), name)
    try:
        vals = np.array(toks, dtype=np.float64)
    except ValueError:
        _locate_bad_number(data, first, name)
        raise  # pragma: no cover - _locate_bad_number always raises
    if not np.all(np.isfinite(vals)):
        _locate_bad_number(data, first, name, finite=True)
    return skel, vals.reshape(n_frames, C), frame_time


def _locate_count_error(data: str, first: int, n_frames: int, C: int, n_vals: int, name: str) -> None:
    lines = data.split("\n")
    n_data = 0
    for k, line in enumerate(lines):
        nt = len(line.split())
        if nt == 0:
            continue
        n_data += 1
        if nt != C:
            hint = " (truncated?)" if nt < C else ""
            raise MimicError(f"{name}:{first + k}: expected {C} values per frame, found {nt}{hint}")
    raise MimicError(f"{name}: 'Frames: {n_frames}' but the motion data has {n_data} frames "
                     f"({n_vals} values for {C} channels){' - truncated?' if n_data < n_frames else ''}")


def _locate_bad_number(data: str, first: int, name: str, finite: bool = False) -> None:
    for k, line in enumerate(data.split("\n")):
        for t in line.split():
            try:
                v = float(t)
            except ValueError:
                raise MimicError(f"{name}:{first + k}: bad number {t[:40]!r} in the motion data") from None
            if finite and not math.isfinite(v):
                raise MimicError(f"{name}:{first + k}: non-finite value {t[:40]!r} in the motion data")
    raise MimicError(f"{name}: bad number in the motion data")  # pragma: no cover


def read_bvh(path: str | Path) -> tuple[Skeleton, np.ndarray, float]:
    """Read a BVH file: ``(skeleton, channels (n, C) float64, frame_time)``."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise MimicError(f"cannot read {path}: {exc.strerror or exc}") from None
    text = raw.decode("utf-8", errors="replace")
    if text.startswith("\ufeff"):
        text = text[1:]
    return parse_bvh(text, path.name)


# --------------------------------------------------------------------------- writing

def _fmt(v: float) -> str:
    """Six decimals when that is exact, else the shortest exact representation."""
    s = f"{v:.6f}"
    return s if float(s) == v else repr(float(v))


def frame_time_for(fps: float) -> float:
    """The Frame Time written for a rate: 1/fps rounded to 6 decimals when that is close (1e-4)."""
    ft = 1.0 / float(fps)
    r = round(ft, 6)
    return r if r > 0 and abs(r - ft) <= 1e-4 * ft else ft


def hierarchy_text(skel: Skeleton) -> str:
    """The HIERARCHY section (tab-indented, one item a line)."""
    children: list[list[int]] = [[] for _ in skel.names]
    for j, p in enumerate(skel.parents):
        if p >= 0:
            children[p].append(j)
    ends: list[list[int]] = [[] for _ in skel.names]
    for e, p in enumerate(skel.end_parents):
        ends[p].append(e)
    out = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        ind = "\t" * depth
        out.append(f"{ind}{'ROOT' if skel.parents[j] < 0 else 'JOINT'} {skel.names[j]}")
        out.append(ind + "{")
        out.append(f"{ind}\tOFFSET {' '.join(_fmt(v) for v in skel.offsets[j])}")
        ch = skel.channels[j]
        out.append(f"{ind}\tCHANNELS {len(ch)}" + "".join(" " + c for c in ch))
        for c in children[j]:
            emit(c, depth + 1)
        for e in ends[j]:
            out.append(f"{ind}\tEnd Site")
            out.append(f"{ind}\t{{")
            out.append(f"{ind}\t\tOFFSET {' '.join(_fmt(v) for v in skel.end_offsets[e])}")
            out.append(f"{ind}\t}}")
        out.append(ind + "}")

    emit(0, 0)
    return "\n".join(out) + "\n"


def format_fixed6(a: np.ndarray) -> str:
    """Rows of ``a`` as text, values like ``'%.6f'`` separated by spaces, one row a line.

    Vectorised: digits are produced with integer arithmetic on whole arrays
    (several times faster than ``'%.6f'`` formatting value by value).
    """
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 2:
        raise ValueError("format_fixed6 expects a 2-D array")
    n, C = a.shape
    if n == 0:
        return ""
    if C == 0:
        return "\n" * n
    if not np.all(np.isfinite(a)):
        raise MimicError("cannot write non-finite channel values")
    if np.abs(a).max() >= 1e12:
        row = " ".join(["%.6f"] * C) + "\n"
        return (row * n) % tuple(a.ravel().tolist())
    rows = max(1, 100_000 // C)  # ~1 MB of text per chunk: cache friendly
    return "".join(_fixed6_chunk(a[s:s + rows]) for s in range(0, n, rows))


_POW10 = 10 ** np.arange(1, 19, dtype=np.int64)


def _fixed6_chunk(a: np.ndarray) -> str:
    n, C = a.shape
    v = np.rint(np.abs(a) * 1e6).astype(np.int64).ravel()
    neg = (a.ravel() < 0) & (v > 0)
    ip = v // 1_000_000
    fr = (v - ip * 1_000_000).astype(np.int32)
    nd = 1 + np.searchsorted(_POW10, ip, side="right")
    maxd = int(nd.max())
    if maxd <= 9:
        ip = ip.astype(np.int32)  # faster division
    W = maxd + 9  # sign, integer digits, '.', 6 decimals, separator
    buf = np.zeros((v.size, W), dtype=np.uint8)
    for k in range(6):
        q = fr // 10
        buf[:, W - 2 - k] = fr - q * 10 + 48
        fr = q
    buf[:, W - 8] = 46  # '.'
    x = ip
    for k in range(maxd):
        q = x // 10
        d = (x - q * 10 + 48).astype(np.uint8)
        if k == 0:
            buf[:, W - 9] = d
        else:
            d[nd <= k] = 0  # no leading zeros
            buf[:, W - 9 - k] = d
        x = q
    r = np.flatnonzero(neg)
    buf[r, W - 9 - nd[r]] = 45  # '-'
    sep = np.full((n, C), 32, dtype=np.uint8)
    sep[:, -1] = 10
    buf[:, W - 1] = sep.ravel()
    flat = buf.ravel()
    return flat[flat != 0].tobytes().decode("ascii")


def bvh_text(skeleton: Skeleton, channels: np.ndarray, frame_time: float) -> str:
    channels = np.asarray(channels, dtype=np.float64)
    if channels.ndim != 2 or channels.shape[1] != skeleton.n_channels:
        raise MimicError(f"channel array of shape {channels.shape} does not fit a skeleton with "
                         f"{skeleton.n_channels} channels")
    if channels.shape[0] == 0:
        raise MimicError("cannot write a BVH file without frames")
    if not (frame_time > 0 and math.isfinite(frame_time)):
        raise MimicError(f"Frame Time must be positive, got {frame_time}")
    return (hierarchy_text(skeleton) + "MOTION\n" + f"Frames: {channels.shape[0]}\n"
            + f"Frame Time: {_fmt(frame_time)}\n" + format_fixed6(channels))


def public_mode(tmp: Path) -> None:
    """Give a temporary output file the usual permissions (0666 less the umask).

    ``atomic_output``'s temporary files are created private (0600).
    """
    mask = os.umask(0)
    os.umask(mask)
    try:
        os.chmod(tmp, 0o666 & ~mask)
    except OSError:  # pragma: no cover - e.g. file systems without modes
        pass


def write_bvh(path: str | Path, skeleton: Skeleton, channels: np.ndarray, frame_time: float) -> None:
    """Write a BVH file atomically (values with 6 decimals)."""
    text = bvh_text(skeleton, channels, frame_time)
    with atomic_output(Path(path)) as tmp:
        tmp.write_bytes(text.encode("utf-8"))
        public_mode(tmp)


# --------------------------------------------------------------------------- kinematics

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


def resample_indices(n: int, file_fps: float, fps: float | None) -> tuple[np.ndarray | None, float]:
    """Frames to keep when reading ``n`` frames at ``file_fps`` as ``fps``.

    Returns ``(indices or None, rate)``.  ``None`` (keep all) when ``fps`` is
    not given or equals the file's rate within 1e-3 relative (the rate is
    then ``fps`` exactly, so that files share one rate).  An integer ratio
    ``file_fps / fps >= 2`` takes every k-th frame; otherwise every frame
    ``k / fps`` of the new timeline (up to the file's duration) takes the
    nearest source frame.  Frames are picked, never interpolated.
    """
    if fps is None:
        return None, float(file_fps)
    if not (fps > 0 and math.isfinite(fps)):
        raise MimicError(f"fps must be positive, got {fps}")
    fps = float(fps)
    if abs(file_fps - fps) <= 1e-3 * fps:
        return None, fps
    ratio = file_fps / fps
    k = round(ratio)
    if k >= 2 and abs(ratio - k) <= 1e-3 * ratio:
        return np.arange(0, n, k), fps
    dur = (n - 1) / file_fps
    t = np.arange(int(math.floor(dur * fps + 1e-9)) + 1) / fps
    return np.minimum(np.rint(t * file_fps).astype(np.int64), n - 1), fps


def _up_matrix(up: str) -> np.ndarray:
    """Rotation taking file coordinates to the Y-up analysis frame."""
    up = str(up).lower()
    if up == "y":
        return np.eye(3)
    if up == "z":
        return np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
    raise MimicError(f"up axis must be 'y' or 'z', got {up!r}")


def _analyse(skel: Skeleton, ch: np.ndarray, fps: float, up: str) -> tuple[np.ndarray, dict, np.ndarray, dict]:
    """Features, source arrays, speed and feature-layout metadata of one clip."""
    C = _up_matrix(up)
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


# --------------------------------------------------------------------------- rendering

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


def _streams(timeline: Timeline, n_src: int):
    """Both streams of a timeline, checked against a source of ``n_src`` frames."""
    pos = np.asarray(timeline.pos, dtype=np.float64)
    if not np.all(np.isfinite(pos)):
        raise MimicError("the timeline has non-finite source positions")
    prev = np.asarray(timeline.prev_pos, dtype=np.float64)
    blend = np.asarray(timeline.blend, dtype=np.float64)
    has_prev = np.isfinite(prev) & (blend > 0)
    used = np.concatenate([pos, prev[has_prev]])
    if used.min() < -1e-6 or used.max() > n_src - 1 + 1e-6:
        bad = used.min() if used.min() < 0 else used.max()
        raise MimicError(f"the timeline refers to source frame {bad:g}, but the source has {n_src} frames")
    if len(timeline.clip_stops) and int(timeline.clip_stops[-1]) != n_src:
        raise MimicError(f"the timeline was made for {int(timeline.clip_stops[-1])} source frames, "
                         f"but the source has {n_src}")
    lo, hi, fr = timeline.interp("pos")
    plo, phi, pfr = timeline.interp("prev_pos")
    w = np.where(has_prev, np.clip(blend, 0.0, 1.0), 0.0)
    return lo, hi, fr, plo, phi, pfr, w, has_prev


def render_channels(source: Source, timeline: Timeline, chunk: int = 512) -> np.ndarray:
    """Channel values (T, C) of a timeline rendered from a BVH source (no I/O).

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
    C = _up_matrix(meta.get("up", "y"))
    A = source.arrays
    try:
        ch, Q, heading, root_pos, step = (A[k] for k in ("channels", "quats", "heading", "root_pos", "root_step"))
    except KeyError as exc:
        raise MimicError(f"the model's BVH source data lacks {exc.args[0]!r}") from None
    n_src = ch.shape[0]
    T = len(timeline)
    if T == 0:
        raise MimicError("the timeline has no frames")
    lo, hi, fr, plo, phi, pfr, w, has_prev = _streams(timeline, n_src)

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
    Eref = np.concatenate([ch, np.zeros((n_src, 1))], axis=1)[lo[:, None], skel._epad[0][None, :]]
    Er = _closest_euler(rot.R2E(Rw, skel.full_orders[0]), Eref)
    for m in range(skel.n_rot[0]):
        out[:, skel._epad[0, m]] = Er[:, m]
    p_file = root @ C - skel.offsets[0]
    for ax in range(3):
        c = skel._ppad[0, ax]
        if c < skel.n_channels:
            out[:, c] = p_file[:, ax]

    # ---- other joints: slerp where a frame is interpolated or blended
    rows = np.flatnonzero(f | has_prev)
    if skel.n_joints > 1 and rows.size:
        _render_joints(skel, ch, Q, out, rows, lo, hi, fr, plo, phi, pfr, w, has_prev, chunk)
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


def _render_joints(skel, ch, Q, out, rows, lo, hi, fr, plo, phi, pfr, w, has_prev, chunk) -> None:
    """Fill the non-root channels of output ``rows`` by quaternion interpolation/blending.

    Works on chunks of rows with the quaternion components kept in separate
    (rows, joints) arrays, so that temporaries stay small (cache-resident).
    """
    n_src = ch.shape[0]
    comps = [np.ascontiguousarray(Q[:, 1:, k]) for k in range(4)]  # 4 x (n_src, J-1)
    ext = np.concatenate([ch, np.zeros((n_src, 1))], axis=1)
    joints = np.arange(1, skel.n_joints)
    plan = []
    for order, g in skel.order_groups(joints).items():
        epad = skel._epad[joints[g]]  # (Jg, 3) channel columns of the angles (C = padding)
        per_angle = []
        for k in range(3):
            sel = np.flatnonzero([skel.n_rot[j] > k for j in joints[g]])
            per_angle.append((epad[sel, k], None if sel.size == g.size else sel))
        plan.append((order, None if g.size == joints.size else g, epad, per_angle))
    pidx = skel._ppad[1:].ravel()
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


# --------------------------------------------------------------------------- adapter

@register
class BVHAdapter(FormatAdapter):
    """Biovision hierarchy files (``.bvh``)."""

    name = "bvh"
    suffixes = (".bvh",)
    output_suffixes = (".bvh",)

    def read(self, path: Path, fps: float | None = None, up: str = "y", **options) -> FrameSet:
        """Read one BVH file into a single-clip FrameSet.

        With ``fps`` different from the file's rate (1/Frame Time, compared
        with a 1e-3 relative tolerance) the motion is resampled by picking
        frames: an integer ratio file_rate/fps >= 2 takes every k-th frame;
        otherwise each frame of the new timeline ``k/fps`` (up to the file's
        duration) takes the nearest source frame.  No interpolation.
        """
        path = Path(path)
        skel, ch, ft = read_bvh(path)
        _up_matrix(up)
        file_fps = 1.0 / ft
        if abs(file_fps - round(file_fps)) < 5e-4 * file_fps:
            file_fps = float(round(file_fps))   # Frame Time 0.033333 is 30 fps, written with 6 decimals
        idx, out_fps = resample_indices(ch.shape[0], file_fps, fps)
        if idx is not None:
            ch = ch[idx]
        feats, arrays, speed, layout = _analyse(skel, ch, out_fps, up)
        n = ch.shape[0]
        meta = {"skeleton": skel.to_meta(), "frame_time": 1.0 / out_fps, "file_frame_time": ft,
                "up": str(up).lower(), "file": path.name, "features": layout}
        return FrameSet(features=feats.astype(np.float32), fps=out_fps, clip_starts=[0], clip_stops=[n],
                        clip_names=[path.stem], labels=np.zeros(n, dtype=np.int32), label_names=[path.stem],
                        format="bvh", source=arrays, source_meta=meta, speed=speed)

    def check_compatible(self, parts: list[FrameSet]) -> None:
        if not parts:
            return
        m0 = parts[0].source_meta
        k0 = Skeleton.from_meta(m0["skeleton"]).layout_key()
        f0 = m0.get("file", parts[0].clip_names[0])
        for p in parts[1:]:
            m = p.source_meta
            f = m.get("file", p.clip_names[0])
            k = Skeleton.from_meta(m["skeleton"]).layout_key()
            if k != k0:
                why = _layout_difference(k0, k)
                raise MimicError(f"{f0} and {f} have different skeletons ({why}); all inputs must share one")
            if m.get("up", "y") != m0.get("up", "y"):
                raise MimicError(f"{f0} and {f} were read with different up axes")

    def render(self, source: Source, timeline: Timeline, out: Path, **options) -> None:
        ch = render_channels(source, timeline)
        skel = Skeleton.from_meta(source.meta["skeleton"])
        write_bvh(out, skel, ch, frame_time_for(timeline.fps))


def _layout_difference(a: tuple, b: tuple) -> str:
    na, pa, ca = a
    nb, pb, cb = b
    if len(na) != len(nb):
        return f"{len(na)} joints vs {len(nb)}"
    for j in range(len(na)):
        if na[j] != nb[j]:
            return f"joint {j} is {na[j]!r} vs {nb[j]!r}"
        if pa[j] != pb[j]:
            return f"joint {na[j]!r} has different parents"
        if ca[j] != cb[j]:
            return f"joint {na[j]!r} has channels {' '.join(ca[j])} vs {' '.join(cb[j])}"
    return "different layout"  # pragma: no cover
