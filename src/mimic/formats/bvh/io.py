"""BVH text: the parser (with line-numbered errors) and the writer (vectorised number formatting).

``parse_bvh`` returns ``(skeleton, channels (n, C) float64, frame_time)``;
``write_bvh`` writes the same three back, values with six decimals.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from ...errors import MimicError
from ...ops.skeleton import CHANNEL_KINDS, Skeleton
from ..base import atomic_output

__all__ = ["parse_bvh", "read_bvh", "write_bvh", "bvh_text", "hierarchy_text", "format_fixed6", "frame_time_for"]


#: Largest magnitude of any number in a BVH file (offsets, channel values): beyond it the file is not motion.
MAX_VALUE = 1e9
#: Frame Time bounds in seconds (1 to 1000 frames per second).
FRAME_TIME_RANGE = (1e-3, 1.0)


def _num(tok: str, where: str, what: str) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise MimicError(f"{where}: bad number {tok[:40]!r} in {what}") from None
    if not math.isfinite(v):
        raise MimicError(f"{where}: non-finite number {tok[:40]!r} in {what}")
    if abs(v) > MAX_VALUE:
        raise MimicError(f"{where}: {tok[:40]} in {what} is out of range (at most {MAX_VALUE:g} in magnitude)")
    return v


def _parse_hierarchy(tokens: list[tuple[str, int]], name: str) -> Skeleton:
    if not tokens:
        raise MimicError(f"{name}: not a BVH file (no HIERARCHY)")
    tok0, ln0 = tokens[0]
    if tok0.upper() != "HIERARCHY":
        raise MimicError(f"{name}:{ln0}: not a BVH file: expected HIERARCHY, found {ascii(tok0[:40])}")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float] | None] = []
    channels: list[list[str] | None] = []
    end_parents: list[int] = []
    end_offsets: list[list[float] | None] = []
    stack: list[tuple[str, int, int]] = []  # (kind, index, line of '{')
    pending: tuple[str, int, int] | None = None  # declared joint / end site waiting for '{'
    root_closed = False
    seen_names: dict[str, int] = {}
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
            jname = " ".join(parts)
            if jname in seen_names:
                raise MimicError(f"{where}: the joint name {jname[:40]!r} is used twice (line {seen_names[jname]})")
            seen_names[jname] = ln
            names.append(jname)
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
                if t.lower() not in CHANNEL_KINDS:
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
    lo, hi = FRAME_TIME_RANGE
    if not lo <= frame_time <= hi:
        raise MimicError(f"{name}:{ln}: Frame Time must be between {lo:g} and {hi:g} s "
                         f"(1 to 1000 frames per second), got {s[:40]}")
    C = skel.n_channels
    if C == 0:
        raise MimicError(f"{name}: the HIERARCHY has no channels")
    data = text[pos:] if pos < L else ""
    first = lineno + 1
    rows = [r for r in (line.split() for line in data.split("\n")) if r]
    if len(rows) != n_frames or any(len(r) != C for r in rows):
        _locate_count_error(data, first, n_frames, C, len(rows), name)
    try:
        vals = np.array(rows, dtype=np.float64)
    except ValueError:
        _locate_bad_number(data, first, name)
        raise  # pragma: no cover - _locate_bad_number always raises
    if not np.all(np.isfinite(vals)) or np.abs(vals).max() > MAX_VALUE:
        _locate_bad_number(data, first, name, finite=True)
    return skel, vals, frame_time


def _locate_count_error(data: str, first: int, n_frames: int, C: int, n_rows: int, name: str) -> None:
    """Every frame line holds exactly the channel count: name the first line that does not."""
    n_data = 0
    for k, line in enumerate(data.split("\n")):
        nt = len(line.split())
        if nt == 0:
            continue
        n_data += 1
        if nt != C:
            hint = " (truncated?)" if nt < C else ""
            raise MimicError(f"{name}:{first + k}: expected {C} values per frame, found {nt}{hint}")
    raise MimicError(f"{name}: 'Frames: {n_frames}' but the motion data has {n_data} frames"
                     f"{' - truncated?' if n_data < n_frames else ''}")


def _locate_bad_number(data: str, first: int, name: str, finite: bool = False) -> None:
    for k, line in enumerate(data.split("\n")):
        for t in line.split():
            try:
                v = float(t)
            except ValueError:
                raise MimicError(f"{name}:{first + k}: bad number {t[:40]!r} in the motion data") from None
            if finite and not math.isfinite(v):
                raise MimicError(f"{name}:{first + k}: non-finite value {t[:40]!r} in the motion data")
            if finite and abs(v) > MAX_VALUE:
                raise MimicError(f"{name}:{first + k}: value {t[:40]} is out of range "
                                 f"(at most {MAX_VALUE:g} in magnitude)")
    raise MimicError(f"{name}: bad number in the motion data")  # pragma: no cover


def read_bvh(path: str | Path) -> tuple[Skeleton, np.ndarray, float]:
    """Read a BVH file: ``(skeleton, channels (n, C) float64, frame_time)``."""
    from ...resources import require_memory

    path = Path(path)
    try:
        size = path.stat().st_size
        require_memory(16 * size, f"reading {path.name} ({size} bytes)")   # the text, its tokens, the values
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
    """The Frame Time written for a rate: ``1/fps`` exactly (the writer prints the shortest text that
    reads back as the same double), so ``1 / Frame Time`` gives ``fps`` back to rounding (1e-15), not the
    120.005 fps of ``0.008333``.  Rates whose period has 6 exact decimals (25 fps: ``0.04``) print as such."""
    return 1.0 / float(fps)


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
    # iterative (a 10,000-level rig is valid input); indentation stops growing at MAX_INDENT tabs so a
    # deep chain does not make the text quadratic in its depth
    stack = [("joint", 0, 0)]
    while stack:
        kind, j, depth = stack.pop()
        ind = "\t" * min(depth, MAX_INDENT)
        if kind == "close":
            for e in ends[j]:
                out.append(f"{ind}\tEnd Site")
                out.append(f"{ind}\t{{")
                out.append(f"{ind}\t\tOFFSET {' '.join(_fmt(v) for v in skel.end_offsets[e])}")
                out.append(f"{ind}\t}}")
            out.append(ind + "}")
            continue
        out.append(f"{ind}{'ROOT' if skel.parents[j] < 0 else 'JOINT'} {skel.names[j]}")
        out.append(ind + "{")
        out.append(f"{ind}\tOFFSET {' '.join(_fmt(v) for v in skel.offsets[j])}")
        ch = skel.channels[j]
        out.append(f"{ind}\tCHANNELS {len(ch)}" + "".join(" " + c for c in ch))
        stack.append(("close", j, depth))
        stack.extend(("joint", c, depth + 1) for c in reversed(children[j]))
    return "\n".join(out) + "\n"


#: Deepest indentation written (tabs).
MAX_INDENT = 32


def format_fixed6(a: np.ndarray, on_rows=None) -> str:
    """Rows of ``a`` as text, values like ``'%.6f'`` separated by spaces, one row a line.

    Vectorised: digits are produced with integer arithmetic on whole arrays
    (several times faster than ``'%.6f'`` formatting value by value).
    ``on_rows(done, total)``, if given, is told the rows formatted after each chunk.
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
    parts = []
    for s in range(0, n, rows):
        parts.append(_fixed6_chunk(a[s:s + rows]))
        if on_rows is not None:
            on_rows(min(s + rows, n), n)
    return "".join(parts)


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


def bvh_text(skeleton: Skeleton, channels: np.ndarray, frame_time: float, progress=None) -> str:
    """The BVH file text of a skeleton and its channel values (what :func:`write_bvh` writes).

    ``progress(stage, done=None, total=None)``, if given, is told "writing BVH" and the frames formatted.
    """
    channels = np.asarray(channels, dtype=np.float64)
    if channels.ndim != 2 or channels.shape[1] != skeleton.n_channels:
        raise MimicError(f"channel array of shape {channels.shape} does not fit a skeleton with "
                         f"{skeleton.n_channels} channels")
    if channels.shape[0] == 0:
        raise MimicError("cannot write a BVH file without frames")
    if not (frame_time > 0 and math.isfinite(frame_time)):
        raise MimicError(f"Frame Time must be positive, got {frame_time}")
    return (hierarchy_text(skeleton) + "MOTION\n" + f"Frames: {channels.shape[0]}\n"
            + f"Frame Time: {_fmt(frame_time)}\n"
            + format_fixed6(channels, None if progress is None else lambda d, t: progress("writing BVH", d, t)))


def write_bvh(path: str | Path, skeleton: Skeleton, channels: np.ndarray, frame_time: float,
              progress=None) -> None:
    """Write a BVH file atomically (values with 6 decimals; ``progress`` as :func:`bvh_text`'s)."""
    text = bvh_text(skeleton, channels, frame_time, progress)
    with atomic_output(Path(path)) as tmp:
        tmp.write_bytes(text.encode("utf-8"))

