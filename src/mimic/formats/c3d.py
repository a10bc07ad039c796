"""C3D marker data: the ``c3d`` adapter (via ezc3d).

Markers are read as 3-D point trajectories.  Analysis happens in a Y-up
world: with ``up="z"`` (the default, common for C3D) file coordinates are
mapped ``(x, y, z) -> (x, z, -y)``; with ``up="y"`` they are used as they are.

Missing samples (NaN coordinates or a negative residual) are filled by
linear interpolation over time per marker, holding the first/last valid
value at the ends.  A marker missing in every frame is dropped from the
analysis (it is written back as missing); if no marker remains the file is
rejected.

Analysis features (float32), with ``M`` kept markers:

``[0 : 3M]``
    marker positions relative to the markers' centroid (x, y up, z), in
    file units;
``[3M : 3M+2]``
    horizontal centroid velocity (x, z; units/s) times ``TAU`` (0.1 s): the
    centroid's displacement over ``TAU`` seconds, a length like the
    position entries.

Render writes the same marker labels at the output rate.  Marker positions
are the blended centroid-relative positions plus a re-integrated centroid
trajectory: each output frame advances by the source's horizontal centroid
step into the frame shown (scaled by the stream's rate, blended with the
same weights), the centroid height comes from the blended source frames,
and the first output frame starts at its source frame's centroid.
"""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ..errors import MimicError
from ..frames import FrameSet
from ..timeline import Timeline
from ..ops.skeleton import up_matrix
from ..schema import INCREASING, ArraySpec, Cross, MetaSpec, Schema, number, one_of
from .base import VELOCITY_TAU_S as TAU
from .base import (FormatAdapter, Source, atomic_output, no_progress, resample_indices, stream_rates,
                   timeline_streams)

__all__ = ["C3DAdapter", "read_c3d_points"]


def _header_frames(path: Path, head: bytes) -> int | None:
    """Frame count announced by the C3D header (words 4-5), None if it cannot tell.

    ezc3d silently reads what there is of a truncated file, so the header's
    own count is checked against it.
    """
    try:
        with open(path, "rb") as fh:
            fh.seek((head[0] - 1) * 512 + 3)
            proc = fh.read(1)
    except OSError:  # pragma: no cover
        return None
    endian = ">" if proc == b"\x56" else "<"  # processor type 86 = MIPS (big-endian)
    first, last = struct.unpack(endian + "HH", head[6:10])
    if first < 1 or last < first or last == 0xFFFF:
        return None
    return last - first + 1


def _int8(b: int) -> int:
    return b - 256 if b > 127 else b


def check_structure(path: Path, head: bytes, size: int) -> None:
    """Check what a C3D file declares against the file, before ezc3d allocates for it.

    Walks the parameter section (every group and parameter must lie inside it, with a known data type
    and at most 7 dimensions) and bounds the point and analog data the header and the POINT / ANALOG
    parameters announce by the bytes the file holds.  Raises MimicError naming the first problem.
    """
    name = path.name
    start = (head[0] - 1) * 512
    with open(path, "rb") as fh:
        fh.seek(start)
        ph = fh.read(4)
        if len(ph) < 4:
            raise MimicError(f"{name}: not a C3D file (the parameter section is missing)")
        nblocks, proc = ph[2], ph[3]
        if proc not in (84, 85, 86):
            raise MimicError(f"{name}: not a C3D file (unknown processor type {proc})")
        if nblocks == 0 or start + nblocks * 512 > size:
            raise MimicError(f"{name}: truncated C3D file: the parameter section ({nblocks} blocks) runs past the "
                             "end of the file")
        sec = fh.read(nblocks * 512 - 4)
    e = ">" if proc == 86 else "<"
    params: dict[tuple[int, str], tuple[int, tuple, bytes]] = {}
    groups: dict[int, str] = {}
    i = 0
    while i + 2 <= len(sec):
        nchar, gid = _int8(sec[i]), _int8(sec[i + 1])
        if nchar == 0:
            break
        j = i + 2 + abs(nchar)
        if j + 2 > len(sec) or gid == 0:
            raise MimicError(f"{name}: corrupt C3D parameter section (entry at byte {i})")
        key = "".join(c if 32 <= ord(c) < 127 else "?" for c in sec[i + 2:j].decode("latin-1")).strip().upper()
        (off,) = struct.unpack(e + "h", sec[j:j + 2])
        k = j + 2
        if gid < 0:
            groups[-gid] = key
        else:
            if k + 2 > len(sec):
                raise MimicError(f"{name}: corrupt C3D parameter {key[:20]!r}")
            typ, nd = _int8(sec[k]), sec[k + 1]
            if typ not in (-1, 1, 2, 4) or nd > 7:
                raise MimicError(f"{name}: corrupt C3D parameter {key[:20]!r} (type {typ}, {nd} dimensions)")
            if k + 2 + nd > len(sec):
                raise MimicError(f"{name}: corrupt C3D parameter {key[:20]!r}")
            dims = tuple(sec[k + 2:k + 2 + nd])
            count = int(np.prod(dims, dtype=np.int64)) * abs(typ)
            d0 = k + 2 + nd
            if d0 + count > len(sec):
                raise MimicError(f"{name}: corrupt C3D parameter {key[:20]!r}: it declares {count} bytes of data, "
                                 "more than the parameter section holds")
            params[(gid, key)] = (typ, dims, sec[d0:d0 + count])
        if off == 0:
            break
        nxt = j + off
        if nxt <= i or nxt > len(sec):
            raise MimicError(f"{name}: corrupt C3D parameter section (a link at byte {j} points outside it)")
        i = nxt

    def value(group: str, key: str) -> int | None:
        gid = next((g for g, n in groups.items() if n == group), None)
        p = params.get((gid, key)) if gid is not None else None
        if p is None or p[0] != 2 or len(p[2]) < 2:
            return None
        return struct.unpack(e + "H", p[2][:2])[0]

    points, analog, first, last = struct.unpack(e + "HHHH", head[2:10])
    scale = struct.unpack(e + "f", head[12:16])[0] if proc != 85 else -1.0
    data_block = struct.unpack(e + "H", head[16:18])[0]
    points = max(points, value("POINT", "USED") or 0)
    frames = max(last - first + 1 if last >= first else 0, value("POINT", "FRAMES") or 0)
    word = 4 if not scale > 0 else 2
    need = float(frames) * (4 * points + analog) * word
    have = size - max(data_block - 1, 0) * 512
    if data_block < 1 or need > max(have, 0) + 512:
        raise MimicError(f"{name}: truncated C3D file: the header announces {frames} frames of {points} markers "
                         f"and {analog} analog samples ({int(need)} bytes), the file holds {max(have, 0)} bytes of data")


def read_c3d_points(path: str | Path) -> tuple[np.ndarray, np.ndarray, float, list[str], str]:
    """Read markers: ``(points (N, M, 3) float64, missing (N, M) bool, rate, labels, units)``."""
    path = Path(path)
    name = path.name
    try:
        with open(path, "rb") as fh:
            head = fh.read(512)
    except OSError as exc:
        raise MimicError(f"cannot read {path}: {exc.strerror or exc}") from None
    # C3D header: byte 1 is 0x50 (the header's "key"), byte 0 the parameter block.
    if len(head) < 512 or head[1] != 0x50 or head[0] < 2:
        raise MimicError(f"{name}: not a C3D file (bad header)")
    check_structure(path, head, path.stat().st_size)
    claimed = _header_frames(path, head)
    import ezc3d

    try:
        c = ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises OSError/RuntimeError/ValueError on bad files
        msg = str(exc).split(":")[0].strip() or type(exc).__name__
        raise MimicError(f"{name}: cannot read C3D file ({msg})") from None
    try:
        pts = np.asarray(c["data"]["points"], dtype=np.float64)
        point = c["parameters"]["POINT"]
        rate = float(np.asarray(point["RATE"]["value"]).ravel()[0])
        labels = [str(s).strip() for s in point["LABELS"]["value"]] if "LABELS" in point else []
        units = point["UNITS"]["value"] if "UNITS" in point else []
        units = str(units[0]).strip() if len(units) else ""
        res = c["data"]["meta_points"]["residuals"] if "meta_points" in c["data"] else None
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise MimicError(f"{name}: C3D file lacks point data or parameters ({exc})") from None
    if pts.ndim != 3 or pts.shape[0] < 3:
        raise MimicError(f"{name}: C3D point data has an unexpected shape {pts.shape}")
    M, N = pts.shape[1], pts.shape[2]
    if M == 0:
        raise MimicError(f"{name}: the C3D file has no markers")
    if N == 0:
        raise MimicError(f"{name}: the C3D file has no frames")
    if not (rate > 0 and np.isfinite(rate)):
        raise MimicError(f"{name}: the C3D point rate must be positive, got {rate}")
    if claimed is not None and N < claimed:
        raise MimicError(f"{name}: truncated C3D file: the header announces {claimed} frames, the file holds {N}")
    labels = (labels + [f"M{i + 1:03d}" for i in range(len(labels), M)])[:M]
    X = pts[:3].transpose(2, 1, 0).copy()  # (N, M, 3)
    missing = ~np.all(np.isfinite(X), axis=2)
    if res is not None:
        r = np.asarray(res, dtype=np.float64)
        if r.shape[-2:] == (M, N):
            missing |= (r.reshape(-1, M, N)[0] < 0).T
    return X, missing, rate, labels, units


def _fill_gaps(X: np.ndarray, missing: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Linear interpolation over time of missing samples of the kept markers."""
    X = X.copy()
    t = np.arange(X.shape[0])
    for m in np.flatnonzero(keep & missing.any(axis=0)):
        ok = ~missing[:, m]
        for k in range(3):
            X[:, m, k] = np.interp(t, t[ok], X[ok, m, k])
    return X


def _kept_in_range(ctx) -> str | None:
    kept, labels = ctx.meta["kept"], ctx.meta["labels"]
    if not kept:
        return "source_meta 'kept' lists no marker"
    if kept[-1] >= len(labels):
        return f"source_meta 'kept' names marker {kept[-1]}, but 'labels' has {len(labels)}"
    return None


#: The C3D adapter's source payload and ``source_meta``, checked when a model loads.
SOURCE_SCHEMA = Schema(
    arrays=(
        ArraySpec("rel", "", "f", ("n_frames", "n_kept", 3)),
        ArraySpec("centroid", "", "f", ("n_frames", 3)),
        ArraySpec("step", "", "f", ("n_frames", 2)),
    ),
    meta=(
        MetaSpec("labels", type=list, items=MetaSpec("label", type=str)),
        MetaSpec("kept", type=list, items=MetaSpec("marker", number=number(int, 0)), rule=INCREASING),
        MetaSpec("units", type=str),
        MetaSpec("up", type=str, rule=one_of("y", "z")),
        MetaSpec("file", type=str),
        MetaSpec("file_rate", number=number(float, 0, low_open=True)),
        MetaSpec("features", type=dict, fields=(MetaSpec("positions", type=list),
                                                MetaSpec("centroid_velocity", type=list),
                                                MetaSpec("tau_s", number=number(float, 0)))),
    ),
    sizes={"n_kept": ("meta", "kept", None)},
    cross=(Cross("kept markers are labels", ("kept", "labels"), _kept_in_range,
                 lambda ctx: ctx.meta.__setitem__("kept", list(ctx.meta["kept"][:-1]) + [len(ctx.meta["labels"])])),),
    prefix="source/", meta_name="source_meta",
)


class C3DAdapter(FormatAdapter):
    """C3D motion capture marker files (``.c3d``)."""

    name = "c3d"
    suffixes = (".c3d",)
    output_suffixes = (".c3d",)
    source_schema = SOURCE_SCHEMA

    def read(self, path: Path, fps: float | None = None, up: str = "z", **options) -> FrameSet:
        """Read one C3D file; ``fps`` resamples by picking frames (see :func:`mimic.formats.base.resample_indices`)."""
        path = Path(path)
        Cm = up_matrix(up)
        X, missing, rate, labels, units = read_c3d_points(path)
        keep = ~missing.all(axis=0)
        if not keep.any():
            raise MimicError(f"{path.name}: every marker is missing in every frame")
        X = _fill_gaps(X, missing, keep)[:, keep] @ Cm.T  # Y-up analysis frame
        idx, out_fps = resample_indices(X.shape[0], rate, fps)
        if idx is not None:
            X = X[idx]
        n, M = X.shape[0], X.shape[1]
        cen = X.mean(axis=1)
        rel = X - cen[:, None, :]
        v = np.gradient(cen, axis=0) * out_fps if n > 1 else np.zeros((n, 3))
        step = np.zeros((n, 2))
        if n > 1:
            step[1:] = np.diff(cen[:, [0, 2]], axis=0)
            step[0] = step[1]
        feats = np.concatenate([rel.reshape(n, 3 * M), v[:, [0, 2]] * TAU], axis=1)
        meta = {
            "labels": labels, "kept": np.flatnonzero(keep).tolist(), "units": units, "up": str(up).lower(),
            "file": path.name, "file_rate": rate,
            "features": {"positions": [0, 3 * M], "centroid_velocity": [3 * M, 3 * M + 2], "tau_s": TAU},
        }
        arrays = {"rel": rel, "centroid": cen, "step": step}
        return FrameSet.single_clip(feats, out_fps, path.stem, self.name, arrays, meta, speed=np.hypot(v[:, 0], v[:, 2]))

    def incompatibility(self, first: dict, other: dict) -> str | None:
        k0 = [first["labels"][i] for i in first["kept"]]
        k = [other["labels"][i] for i in other["kept"]]
        if k != k0:
            only = sorted(set(k0) ^ set(k))
            # a marker both files name but one of them never saw is dropped there: say so
            dead = [m for m in only if m in first["labels"] and m in other["labels"]]
            named = [m for m in only if m not in dead]
            why = "; ".join([f"{m} has no data in {(other if m in k0 else first)['file']}" for m in dead[:3]]
                            + ([f"markers differ: {', '.join(named[:5])}"] if named else [])) \
                or "markers are in a different order"
            return f"{first['file']} and {other['file']} have different marker sets ({why})"
        if other["up"] != first["up"]:
            return f"{first['file']} and {other['file']} were read with different up axes"
        return None

    def render(self, source: Source, timeline: Timeline, out: Path, progress=None, **options) -> None:
        progress = progress or no_progress
        progress("rendering frames")
        pts = render_points(source, timeline)  # (T, M_all, 3) file coordinates, NaN = missing
        progress("writing C3D")
        meta = source.meta
        import ezc3d

        c = ezc3d.c3d()
        c["parameters"]["POINT"]["RATE"]["value"] = [float(timeline.fps)]
        c["parameters"]["POINT"]["LABELS"]["value"] = tuple(meta["labels"])
        if meta.get("units"):
            c["parameters"]["POINT"]["UNITS"]["value"] = [meta["units"]]
        data = np.ones((4, pts.shape[1], pts.shape[0]))
        data[:3] = pts.transpose(2, 1, 0)
        c["data"]["points"] = data
        with atomic_output(Path(out)) as tmp:
            try:
                c.write(str(tmp))
            except Exception as exc:
                raise MimicError(f"cannot write {out}: {exc}") from None


def render_points(source: Source, timeline: Timeline) -> np.ndarray:
    """Marker positions ``(T, M_all, 3)`` in file coordinates (NaN for dropped markers)."""
    if source.format != "c3d":
        raise MimicError(f"cannot render a {source.format} model as C3D")
    meta, A = source.meta, source.arrays
    rel, cen, step = A["rel"], A["centroid"], A["step"]
    lo, hi, fr, plo, phi, pfr, w, has_prev = timeline_streams(timeline, rel.shape[0])
    T = len(timeline)

    def lerp(a, i, j, f):
        f = f.reshape(f.shape + (1,) * (a.ndim - 1))
        return a[i] + f * (a[j] - a[i])

    P = lerp(rel, lo, hi, fr)
    s = stream_rates(timeline, "pos")[:, None] * step[np.where(fr > 0, hi, lo)]
    c = lerp(cen, lo, hi, fr)
    if has_prev.any():
        b = has_prev
        P[b] += w[b][:, None, None] * (lerp(rel, plo[b], phi[b], pfr[b]) - P[b])
        sp = stream_rates(timeline, "prev_pos")[:, None] * step[np.where(pfr > 0, phi, plo)]
        s = s + w[:, None] * (sp - s)
        c[b] += w[b][:, None] * (lerp(cen, plo[b], phi[b], pfr[b]) - c[b])
    root = np.empty((T, 3))
    root[:, 1] = c[:, 1]
    for k, ax in ((0, 0), (1, 2)):
        root[:, ax] = c[0, ax] + np.concatenate([[0.0], np.cumsum(s[1:, k])])
    Cm = up_matrix(meta.get("up", "z"))
    X = (P + root[:, None, :]) @ Cm  # back to file coordinates
    out = np.full((T, len(meta["labels"]), 3), np.nan)
    out[:, meta["kept"]] = X
    return out
