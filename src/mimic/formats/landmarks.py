"""2D/3D face landmark tracks: the ``landmarks`` adapter (paper §IX-C).

Inputs
------
``.npz``
    An array under ``landmarks_px`` (or ``landmarks``) of shape
    (n_frames, n_points, 2 or 3) in pixel units, and optionally ``fps``
    (scalar) and ``frame_size`` (width, height).  MediaPipe FaceMesh tracks
    (468 points, x, y, z) are the intended source.
``.npy``
    The array alone; ``--fps`` is required.
``.csv``
    ``--fps`` is required.  Two layouts, told apart by the header:

    * long: header ``frame,point,x,y`` or ``frame,point,x,y,z``; one row per
      point per frame (``frame`` and ``point`` are 0-based integers; a
      missing row or an empty/``nan`` cell is a missing value);
    * wide: header ``x0,y0,x1,y1,...`` (or ``x0,y0,z0,x1,...``), optionally
      preceded by a ``frame`` column; one row per frame.

NaN (no face found) is handled per frame: a frame is missing when any
coordinate of a selected point is NaN.  Interior gaps of at most
``max_gap`` seconds (default 0.25 s) are filled by linear interpolation;
missing frames at the start and end are dropped; if a longer gap remains,
only the longest contiguous stretch is kept (a clip never jumps over a
gap).  Each of these is reported on stderr; a file with no usable frame is
an error.

Points
------
``points=`` selects what is modelled: ``"contour44"`` (the default for
468-point MediaPipe tracks and 478-point refined ones, whose first 468 are
the same mesh: face oval, brows, eyes, nose, lips and two
pupil proxies, 44 points close to the paper's tracker), ``"all"`` (the
default otherwise) or a comma list of point indices (``"1,33,263"``).  A
point of ``contour44`` may be the mean of several mesh vertices: the
FaceMesh topology has no vertex inside the eye opening, so each pupil is
the centroid of its 16-vertex eye ring.  See docs/face.md for the indices.

Analysis features
-----------------
The 2D (x, y) coordinates of the selected points, minus the clip's median
centroid and divided by a fixed per-clip scale (the median inter-ocular
distance for ``contour44``, else the median rms distance of the points
from their centroid).  Both are constants per clip: head rotation and
translation within a clip are *kept*, because the nod is the signal.
Layout: ``[x_0, y_0, x_1, y_1, ...]``, shape (n_frames, 2 P).

Outputs
-------
``.npz`` (``landmarks_px`` (T, P, C) in the source's pixel units, linear
blends across transitions, plus ``fps``, ``frame_size``, ``source_clip``,
``source_frame``, ``blend``); ``.csv`` (the long layout above); ``.mp4``
(the face drawn as lines and dots on a dark canvas of the source frame size,
H.264 via PyAV, muxed with the driving audio as AAC when ``audio=`` names a
sound file).
"""
from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from ..errors import MimicError
from ..frames import FrameSet
from ..timeline import Timeline
from ..errors import warn
from ..schema import UNIQUE_STRINGS, ArraySpec, Cross, MetaSpec, Schema, number, one_of
from .base import FormatAdapter, Source, atomic_output, no_progress
from .mp4 import AUDIO_RATE, write_mp4

__all__ = ["LandmarkAdapter", "CONTOUR44", "CONTOUR44_GROUPS", "resolve_points", "read_landmark_file",
           "clean_nan_frames", "landmarks_from_timeline"]

MEDIAPIPE_POINTS = 468
#: MediaPipe's refined mesh (FaceLandmarker's default): the 468 FaceMesh vertices, then 10 iris points.
MEDIAPIPE_REFINED_POINTS = 478
#: Largest canvas side of a landmark track and largest coordinate magnitude, pixels.
MAX_CANVAS = 8192
#: A long-layout CSV may miss this many frames entirely (or as many as it has), no more.
MAX_ABSENT_FRAMES = 250

# MediaPipe FaceMesh vertex indices.  "Right"/"left" are the subject's.
_RIGHT_EYE_RING = [33, 7, 163, 144, 145, 153, 154, 155, 133, 173, 157, 158, 159, 160, 161, 246]
_LEFT_EYE_RING = [263, 249, 390, 373, 374, 380, 381, 382, 362, 398, 384, 385, 386, 387, 388, 466]

#: (group name, vertex lists, closed) — every entry of a vertex list is one
#: modelled point (the mean of the listed vertices).
CONTOUR44_GROUPS: list[tuple[str, list[list[int]], bool]] = [
    # every third vertex of FaceMesh's 36-vertex face oval, clockwise from the forehead top
    ("face_oval", [[10], [332], [389], [323], [397], [378], [152], [149], [172], [93], [162], [103]], True),
    ("right_brow", [[70], [63], [105], [66], [107]], False),
    ("left_brow", [[336], [296], [334], [293], [300]], False),
    # outer corner, upper lid, inner corner, lower lid
    ("right_eye", [[33], [159], [133], [145]], True),
    ("left_eye", [[263], [386], [362], [374]], True),
    ("nose", [[168], [1]], False),                      # bridge between the eyes, tip
    # outer lip contour: right corner, upper, left corner, lower
    ("outer_lips", [[61], [40], [0], [270], [291], [321], [17], [91]], True),
    ("inner_lips", [[13], [14]], False),                # mouth opening: upper, lower inner lip
    ("pupils", [_RIGHT_EYE_RING, _LEFT_EYE_RING], False),
]

#: The 44 modelled points of ``points="contour44"`` in order (each a vertex list).
CONTOUR44: list[list[int]] = [v for _, pts, _ in CONTOUR44_GROUPS for v in pts]
assert len(CONTOUR44) == 44


def _contour44_edges() -> list[list[int]]:
    edges, off = [], 0
    for name, pts, closed in CONTOUR44_GROUPS:
        n = len(pts)
        if name != "pupils":
            edges += [[off + i, off + i + 1] for i in range(n - 1)]
            if closed and n > 2:
                edges.append([off + n - 1, off])
        off += n
    return edges


def resolve_points(spec: str | None, n_points: int) -> tuple[str, list[list[int]], list[list[int]]]:
    """Turn a ``points=`` value into point definitions.

    Parameters
    ----------
    spec : str or None
        ``"contour44"``, ``"all"``, a comma list of indices, or None for the
        default (contour44 for 468- and 478-point MediaPipe tracks, all otherwise).
    n_points : int
        Points per frame in the file.

    Returns
    -------
    name : str
    points : list of list of int
        Vertices averaged into each modelled point.
    edges : list of [int, int]
        Pairs of modelled points joined by a line when drawn.
    """
    mesh = n_points in (MEDIAPIPE_POINTS, MEDIAPIPE_REFINED_POINTS)    # the refined mesh begins with the 468
    s = (spec or ("contour44" if mesh else "all")).strip()
    low = s.lower()
    if low == "contour44":
        if not mesh:
            raise MimicError(f"--points contour44 needs MediaPipe FaceMesh tracks of 468 points (or 478, refined), "
                             f"the file has {n_points} points (use --points all or a list of indices)")
        return "contour44", [list(v) for v in CONTOUR44], _contour44_edges()
    if low == "all":
        return "all", [[i] for i in range(n_points)], []
    try:
        idx = [int(t) for t in s.split(",") if t.strip()]
    except ValueError:
        raise MimicError(f"--points must be contour44, all or a comma list of point indices, got {spec!r}") from None
    if not idx:
        raise MimicError("--points lists no point")
    bad = [i for i in idx if not 0 <= i < n_points]
    if bad:
        raise MimicError(f"--points index {bad[0]} is out of range: the file has {n_points} points (0..{n_points - 1})")
    if len(set(idx)) != len(idx):
        raise MimicError("--points lists a point twice")
    return "indices", [[i] for i in idx], []


# --------------------------------------------------------------------------- reading

def _read_csv(path: Path) -> np.ndarray:
    from ..resources import require_memory

    try:
        require_memory(40 * path.stat().st_size, f"reading {path.name}")      # text, rows and cells
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise MimicError(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        rows = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
    except csv.Error as exc:
        raise MimicError(f"{path}: not a readable CSV ({exc})") from None
    if len(rows) < 2:
        raise MimicError(f"{path}: a landmark CSV needs a header and at least one data row")
    head = [c.strip().lower() for c in rows[0]]

    def num(cell: str, lineno: int) -> float:
        c = cell.strip()
        if c == "" or c.lower() == "nan":
            return math.nan
        try:
            return float(c)
        except ValueError:
            raise MimicError(f"{path}:{lineno}: {c!r} is not a number") from None

    if head[:4] == ["frame", "point", "x", "y"] and len(head) in (4, 5) and head[4:] in ([], ["z"]):
        C = len(head) - 2
        recs = []
        for lineno, r in enumerate(rows[1:], start=2):
            if len(r) != len(head):
                raise MimicError(f"{path}:{lineno}: expected {len(head)} columns, got {len(r)}")
            f, p = num(r[0], lineno), num(r[1], lineno)
            if not (f >= 0 and p >= 0 and f == int(f) and p == int(p)):
                raise MimicError(f"{path}:{lineno}: frame and point must be whole numbers >= 0")
            recs.append((int(f), int(p), [num(c, lineno) for c in r[2:]]))
        # the index columns declare the array's size: bound it by the rows that are there
        frames = {r[0] for r in recs}
        points = {r[1] for r in recs}
        n = max(frames) + 1
        P = max(points) + 1
        if n - len(frames) > max(len(frames), MAX_ABSENT_FRAMES):
            raise MimicError(f"{path}: frame numbers run up to {n - 1} but only {len(frames)} frame(s) have rows: "
                             f"at most half of the frames may be missing entirely")
        if len(points) != P:
            missing = min(set(range(P)) - points)
            raise MimicError(f"{path}: point numbers run up to {P - 1} but point {missing} never appears")
        if n * P > 50_000_000:
            raise MimicError(f"{path}: frame or point numbers are implausibly large ({n} x {P})")
        arr = np.full((n, P, C), np.nan, dtype=np.float64)
        for f, p, v in recs:
            arr[f, p] = v
        return arr
    cols = head[1:] if head and head[0] == "frame" else head
    first = 1 if head and head[0] == "frame" else 0
    C = 3 if len(cols) >= 3 and cols[2] == "z0" else 2
    expect = [f"{a}{i}" for i in range(len(cols) // C) for a in "xyz"[:C]]
    if not cols or len(cols) % C or cols != expect:
        raise MimicError(f"{path}: unrecognised landmark CSV header; expected frame,point,x,y[,z] (long) "
                         f"or [frame,]x0,y0[,z0],x1,y1,... (wide)")
    data = []
    for lineno, r in enumerate(rows[1:], start=2):
        if len(r) != len(head):
            raise MimicError(f"{path}:{lineno}: expected {len(head)} columns, got {len(r)}")
        data.append([num(c, lineno) for c in r[first:]])
    return np.asarray(data, dtype=np.float64).reshape(len(data), len(cols) // C, C)


def read_landmark_file(path: str | Path) -> tuple[np.ndarray, float | None, tuple | None]:
    """Read a landmark track without cleaning it.

    Returns
    -------
    landmarks : ndarray of shape (n_frames, n_points, C), float64, C in {2, 3}
    fps : float or None
        The file's own frame rate (NPZ ``fps``), else None.
    frame_size : (width, height) or None
    """
    path = Path(path)
    suffix = path.suffix.lower()
    file_fps, size = None, None
    if suffix == ".npz":
        from ..resources import load_npz

        z = load_npz(path, kind=".npz file")
        files = set(z)
        if "meta_json" in files and "cut_frames" in files:
            raise MimicError(f"{path}: this is a mimic model file, not a landmark track")
        key = "landmarks_px" if "landmarks_px" in files else "landmarks" if "landmarks" in files else None
        if key is None:
            raise MimicError(f"{path}: no 'landmarks_px' or 'landmarks' array (has: {', '.join(sorted(files))[:200]})")
        arr = np.asarray(z[key])
        if "fps" in files:
            v = np.asarray(z["fps"])
            if v.size != 1 or not np.issubdtype(v.dtype, np.number) or v.dtype.kind == "c":
                raise MimicError(f"{path}: 'fps' must be a single number")
            file_fps = float(v.reshape(()))
        if "frame_size" in files:
            v = np.asarray(z["frame_size"]).ravel()
            if v.size >= 2 and np.issubdtype(v.dtype, np.number) and v.dtype.kind != "c":
                if not (np.all(np.isfinite(v[:2])) and 1 <= v[0] <= MAX_CANVAS and 1 <= v[1] <= MAX_CANVAS):
                    raise MimicError(f"{path}: 'frame_size' must be two whole numbers in 1..{MAX_CANVAS}")
                size = (int(v[0]), int(v[1]))
    elif suffix == ".npy":
        from ..resources import load_npy

        arr = load_npy(path, kind=".npy file")
    elif suffix == ".csv":
        arr = _read_csv(path)
    else:
        raise MimicError(f"{path}: landmark tracks are .npz, .npy or .csv files")
    if (not np.issubdtype(arr.dtype, np.number) or arr.dtype.kind == "c" or arr.ndim != 3
            or arr.shape[2] not in (2, 3) or arr.shape[1] < 1):
        raise MimicError(f"{path}: landmarks must be numbers of shape (n_frames, n_points, 2 or 3), got "
                         f"{arr.shape} of {arr.dtype}")
    if arr.shape[0] == 0:
        raise MimicError(f"{path}: the landmark track has no frames")
    if file_fps is not None and not (0 < file_fps <= 1000):
        raise MimicError(f"{path}: fps must be a number in (0, 1000], got {file_fps}")
    arr = arr.astype(np.float64)
    finite = arr[~np.isnan(arr)]
    if finite.size and (not np.all(np.isfinite(finite)) or np.abs(finite).max() > MAX_CANVAS):
        raise MimicError(f"{path}: landmark coordinates must be finite pixels within +-{MAX_CANVAS} "
                         "(NaN marks a missing value)")
    return arr, file_fps, size


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def clean_nan_frames(X: np.ndarray, fps: float, max_gap_s: float = 0.25,
                     name: str = "landmarks") -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Fill short NaN gaps, drop edges and long gaps.

    Parameters
    ----------
    X : ndarray of shape (n, P, C)
    fps : float
    max_gap_s : float
        Longest interior gap filled by linear interpolation.

    Returns
    -------
    Y : ndarray of shape (m, P, C), no NaN
    kept : ndarray of shape (m,), int64
        Original frame index of each row of ``Y`` (contiguous).
    notes : list of str
        What was done, for a warning.
    """
    n = X.shape[0]
    bad = ~np.all(np.isfinite(X), axis=(1, 2))
    if bad.all():
        raise MimicError(f"{name}: every frame has missing (NaN) landmarks: no face was tracked")
    notes = []
    good = np.flatnonzero(~bad)
    a, b = int(good[0]), int(good[-1]) + 1
    if a > 0 or b < n:
        notes.append(f"dropped {a} leading and {n - b} trailing frame(s) without a face")
    max_gap = int(math.floor(max_gap_s * fps + 1e-9))
    Y = X.copy()
    filled, long_gaps = 0, []
    for s, e in _runs(bad[a:b]):
        s, e = s + a, e + a
        if e - s <= max_gap:
            w = (np.arange(s, e) - (s - 1)) / (e - (s - 1))
            Y[s:e] = (1 - w)[:, None, None] * X[s - 1] + w[:, None, None] * X[e]
            filled += e - s
        else:
            long_gaps.append((s, e))
    if filled:
        notes.append(f"interpolated {filled} frame(s) in gaps of at most {max_gap_s:g} s")
    if long_gaps:
        bounds = [a] + [x for g in long_gaps for x in g] + [b]
        segs = [(bounds[i], bounds[i + 1]) for i in range(0, len(bounds), 2)]
        a, b = max(segs, key=lambda r: (r[1] - r[0], -r[0]))
        notes.append(f"{len(long_gaps)} gap(s) longer than {max_gap_s:g} s: kept the longest stretch, "
                     f"frames {a}..{b - 1} ({(b - a) / fps:.2f} s of {n / fps:.2f} s)")
    kept = np.arange(a, b, dtype=np.int64)
    return Y[a:b], kept, notes


def _resample_time(X: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """Linear resampling of (n, P, C) from fps_in to fps_out (NaN propagates)."""
    n = X.shape[0]
    m = max(1, int(math.floor((n - 1) * fps_out / fps_in + 1e-9)) + 1)
    t = np.arange(m) * fps_in / fps_out
    lo = np.minimum(np.floor(t).astype(np.int64), n - 1)
    hi = np.minimum(lo + 1, n - 1)
    w = (t - lo)[:, None, None]
    return (1 - w) * X[lo] + w * X[hi]


def _point_positions(X: np.ndarray, points: list[list[int]]) -> np.ndarray:
    """(n, P_file, C) -> (n, P, C): each modelled point is the mean of its vertices."""
    if all(len(v) == 1 for v in points):
        return X[:, [v[0] for v in points]]
    return np.stack([X[:, v].mean(axis=1) for v in points], axis=1)


def _edges_in_range(ctx) -> str | None:
    n = ctx.sizes["n_points"]
    for i, e in enumerate(ctx.meta["edges"]):
        if not (isinstance(e, list) and len(e) == 2 and all(isinstance(k, int) and not isinstance(k, bool)
                                                            and 0 <= k < n for k in e)):
            return f"source_meta 'edges[{i}]' must be a pair of point indices below {n}"
    return None


def _audio_consistent(ctx) -> str | None:
    has = [k in ctx.arrays for k in ("audio_centres", "audio_mean", "audio_scale")]
    audio = ctx.meta.get("audio")
    if any(has) and not all(has):
        return "the model's audio codebook is incomplete (source/audio_centres, audio_mean, audio_scale)"
    if all(has) != (audio is not None):
        return "source_meta 'audio' and the audio codebook arrays must come together"
    if audio is not None:
        k = ctx.sizes["n_classes"]
        if audio["n_classes"] != k or len(audio["label_names"]) != k:
            return (f"source_meta 'audio' describes {audio['n_classes']} classes and {len(audio['label_names'])} "
                    f"names, but source/audio_centres has {k}")
    return None


_CLIP = MetaSpec("clip", type=dict, fields=(
    MetaSpec("file", type=str), MetaSpec("file_frames", number=number(int, 1)),
    MetaSpec("first_frame", number=number(int, 0)), MetaSpec("scale_px", number=number(float, 0, low_open=True)),
    MetaSpec("scale_kind", type=str, rule=one_of("inter_ocular", "rms_radius")),
    MetaSpec("centre_px", type=list, items=MetaSpec("coordinate", number=number(float))),
    MetaSpec("notes", type=list, items=MetaSpec("note", type=str))))

_AUDIO = MetaSpec("audio", type=dict, optional=True, fields=(
    MetaSpec("mfcc", type=dict), MetaSpec("n_classes", number=number(int, 2)), MetaSpec("seed", number=number(int, 0)),
    MetaSpec("label_names", type=list, rule=UNIQUE_STRINGS),
    MetaSpec("training_files", type=list, items=MetaSpec("file", type=str)),
    MetaSpec("training_frames", number=number(int, 1)), MetaSpec("features", type=str)))

#: The landmark adapter's source payload and ``source_meta`` (plus the optional audio codebook of
#: :mod:`mimic.inputs.audio`), checked when a model loads.
SOURCE_SCHEMA = Schema(
    arrays=(
        ArraySpec("landmarks_px", "", "f", ("n_frames", "n_points", "dims"), low=-MAX_CANVAS, high=MAX_CANVAS),
        ArraySpec("frame_time", "", "f", ("n_frames",), low=0.0),
        ArraySpec("frame_size", "", "i", ("n_frames", 2), low=1, high=MAX_CANVAS),
        ArraySpec("audio_centres", "", "f", ("n_classes", 13), optional=True),
        ArraySpec("audio_mean", "", "f", (13,), optional=True),
        ArraySpec("audio_scale", "", "f", (13,), low=1e-12, optional=True),
    ),
    meta=(
        MetaSpec("point_set", type=str, rule=one_of("contour44", "all", "indices")),
        MetaSpec("points", type=list, items=MetaSpec("point", type=list,
                                                      items=MetaSpec("vertex", number=number(int, 0)))),
        MetaSpec("edges", type=list),
        MetaSpec("dims", number=number(int, 2, 3)),
        MetaSpec("feature_layout", type=str),
        MetaSpec("clips", type=list, items=_CLIP),
        _AUDIO,
    ),
    sizes={"n_points": ("meta", "points", None), "dims": ("meta", "dims", "value"),
           "n_classes": ("array", "audio_centres", 0)},
    cross=(Cross("edges join points", ("edges", "points"), _edges_in_range,
                 lambda ctx: ctx.meta.__setitem__("edges", [[0, len(ctx.meta["points"])]])),
           Cross("the audio codebook is whole", ("audio", "audio_centres"), _audio_consistent,
                 lambda ctx: ctx.arrays.pop("audio_mean", None) if "audio_mean" in ctx.arrays
                 else ctx.arrays.__setitem__("audio_mean", np.zeros(13)))),
    prefix="source/", meta_name="source_meta",
)


class LandmarkAdapter(FormatAdapter):
    """Face (or any) landmark tracks in pixel units: read, analyse, render."""

    name = "landmarks"
    suffixes = (".npz", ".npy", ".csv")
    output_suffixes = (".npz", ".csv", ".mp4")
    source_schema = SOURCE_SCHEMA

    def read(self, path: Path, fps: float | None = None, points: str | None = None,
             max_gap: float = 0.25, **options) -> FrameSet:
        """Read one landmark file into a single-clip FrameSet (label: the file stem).

        Parameters
        ----------
        path : Path
        fps : float, optional
            Frame rate for files without one (NPY, CSV); for an NPZ with its
            own ``fps`` a different value resamples the track linearly.
        points : str, optional
            ``contour44``, ``all`` or a comma list of indices (see module doc).
        max_gap : float
            Longest NaN gap (seconds) filled by interpolation.
        """
        path = Path(path)
        raw, file_fps, size = read_landmark_file(path)
        if fps is not None and not (fps > 0 and math.isfinite(fps)):
            raise MimicError(f"--fps must be positive, got {fps}")
        if file_fps is None and fps is None:
            raise MimicError(f"{path}: the file does not say its frame rate; give --fps")
        rate = float(fps if fps is not None else file_fps)
        if file_fps is not None and abs(file_fps - rate) > 1e-6 * rate:
            from ..resources import require_memory

            require_memory(raw.nbytes * rate / file_fps * 3, f"resampling {path.name} to {rate:g} fps",
                           "a lower --fps")
            raw = _resample_time(raw, file_fps, rate)
        n_file = raw.shape[0]
        name, pts, edges = resolve_points(points, raw.shape[1])
        X = _point_positions(raw, pts)
        X, kept, notes = clean_nan_frames(X, rate, max_gap, name=str(path))
        if notes:
            warn(f"{path.name}: " + "; ".join(notes))
        centre = np.median(X[..., :2].mean(axis=1), axis=0)
        if name == "contour44":     # the last two points are the pupil proxies
            scale = float(np.median(np.linalg.norm(X[:, -2, :2] - X[:, -1, :2], axis=1)))
            scale_kind = "inter_ocular"
        else:
            xy = X[..., :2]
            scale = float(np.median(np.sqrt(((xy - xy.mean(axis=1, keepdims=True)) ** 2).sum(-1).mean(-1))))
            scale_kind = "rms_radius"
        if not (scale > 1e-9 and math.isfinite(scale)):
            raise MimicError(f"{path}: the landmarks do not spread out (all points coincide?)")
        feats = ((X[..., :2] - centre) / scale).reshape(len(X), -1)
        n = len(X)
        if size is None:     # the canvas the points fit on (coordinates are within +-MAX_CANVAS)
            size = tuple(min(MAX_CANVAS, max(1, int(math.ceil(np.nanmax(raw[..., k]))) + 1)) for k in (0, 1))
        meta = {"point_set": name, "points": pts, "edges": edges, "dims": int(X.shape[2]),
                "feature_layout": "x0,y0,x1,y1,... minus the clip's median centroid, over a fixed per-clip scale",
                "clips": [{"file": path.name, "file_frames": int(n_file), "first_frame": int(kept[0]),
                           "scale_px": scale, "scale_kind": scale_kind, "centre_px": [float(c) for c in centre],
                           "notes": notes}]}
        source = {"landmarks_px": X.astype(np.float32), "frame_time": (kept / rate).astype(np.float64),
                  "frame_size": np.tile(np.array(size, dtype=np.int32), (n, 1))}
        return FrameSet.single_clip(feats, rate, path.stem, self.name, source, meta)

    def incompatibility(self, first: dict, other: dict) -> str | None:
        if other["points"] != first["points"] or other["dims"] != first["dims"]:
            return (f"{other['clips'][0]['file']} and {first['clips'][0]['file']} have different landmark "
                    f"layouts ({other['point_set']}, {len(other['points'])} points x {other['dims']} vs "
                    f"{first['point_set']}, {len(first['points'])} points x {first['dims']})")
        return None

    def render(self, source: Source, timeline: Timeline, out: Path, audio: str | Path | None = None,
               progress=None, **options) -> None:
        """Write ``timeline`` as .npz, .csv or .mp4 (``audio``: sound file muxed into the mp4)."""
        out = Path(out)
        progress = progress or no_progress
        progress("rendering frames")
        L = landmarks_from_timeline(source, timeline)
        suffix = out.suffix.lower()
        size = np.asarray(source.arrays["frame_size"]).reshape(-1, 2).max(axis=0)
        fi = timeline.frame_index()
        ci = timeline.clip()
        if suffix == ".npz":
            progress("writing landmarks")
            payload = {
                "landmarks_px": L.astype(np.float32), "fps": np.float64(timeline.fps),
                "frame_size": size.astype(np.int64),
                "point_set": np.str_(source.meta.get("point_set", "")),
                "points_json": np.str_(json.dumps(source.meta.get("points", []))),
                "source_clip": ci.astype(np.int32),
                "source_frame": (fi - np.asarray(source.clip_starts)[ci]).astype(np.int64),
                "blend": timeline.blend.astype(np.float32),
            }
            with atomic_output(out) as tmp:
                with open(tmp, "wb") as fh:
                    np.savez(fh, **payload)
        elif suffix == ".csv":
            buf = io.StringIO()
            w = csv.writer(buf, lineterminator="\n")
            C = L.shape[2]
            w.writerow(["frame", "point", "x", "y", "z"][:2 + C])
            for t in range(L.shape[0]):
                for p in range(L.shape[1]):
                    w.writerow([t, p] + [f"{v:.3f}" for v in L[t, p]])
                progress("writing CSV", t + 1, L.shape[0])
            with atomic_output(out) as tmp:
                tmp.write_text(buf.getvalue())
        elif suffix == ".mp4":
            write_face_video(out, L, timeline.fps, (int(size[0]), int(size[1])), source.meta.get("edges", []),
                             audio=audio, progress=progress)
        else:
            raise MimicError(f"{out}: landmark models render to .npz, .csv or .mp4")


def landmarks_from_timeline(source: Source, timeline: Timeline) -> np.ndarray:
    """Landmark positions of every output frame in source pixel units.

    Inside a subsequence the (possibly time-warped) position is linearly
    interpolated between neighbouring source frames; during a transition
    the outgoing stream is blended in with weight ``blend``.

    Returns
    -------
    ndarray of shape (T, P, C), float64
    """
    src = np.asarray(source.arrays["landmarks_px"], dtype=np.float64)
    lo, hi, fr = timeline.interp("pos")
    cur = (1 - fr)[:, None, None] * src[lo] + fr[:, None, None] * src[hi]
    b = np.asarray(timeline.blend, dtype=np.float64)
    if np.any(b > 0):
        plo, phi, pfr = timeline.interp("prev_pos")
        prev = (1 - pfr)[:, None, None] * src[plo] + pfr[:, None, None] * src[phi]
        bb = np.where(b > 0, b, 0.0)[:, None, None]
        cur = bb * prev + (1 - bb) * cur
    return cur


# --------------------------------------------------------------------------- video

def _draw(img: np.ndarray, pts: np.ndarray, edges: list[list[int]], line=(90, 200, 255), dot=(255, 255, 255),
          radius: int = 1) -> None:
    """Draw line segments and dots into an RGB uint8 image in place."""
    h, w = img.shape[:2]
    samples = [pts]
    if edges:
        e = np.asarray(edges, dtype=np.int64)
        a, b = pts[e[:, 0]], pts[e[:, 1]]
        n = np.maximum(2, np.ceil(np.linalg.norm(b - a, axis=1) * 2).astype(np.int64) + 1)
        seg = np.repeat(np.arange(len(e)), n)
        t = np.concatenate([np.linspace(0, 1, k) for k in n])
        line_pts = a[seg] + t[:, None] * (b[seg] - a[seg])
        xs, ys = np.rint(line_pts[:, 0]).astype(np.int64), np.rint(line_pts[:, 1]).astype(np.int64)
        ok = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
        img[ys[ok], xs[ok]] = line
    r = radius + 1
    off = np.array([(dx, dy) for dx in range(-r, r + 1) for dy in range(-r, r + 1) if dx * dx + dy * dy <= r * r])
    c = np.rint(samples[0]).astype(np.int64)
    q = (c[:, None, :] + off[None, :, :]).reshape(-1, 2)
    ok = (q[:, 0] >= 0) & (q[:, 0] < w) & (q[:, 1] >= 0) & (q[:, 1] < h)
    img[q[ok, 1], q[ok, 0]] = dot


def write_face_video(out: Path, L: np.ndarray, fps: float, size: tuple[int, int], edges: list[list[int]],
                     audio: str | Path | None = None, progress=None) -> None:
    """Draw landmarks (T, P, C) as a face on a dark canvas and encode an mp4 (atomically).

    Sources smaller than 480 pixels are drawn at an integer zoom so the face
    is watchable (GRID is 360x288).  With ``audio``, the sound file is
    resampled to :data:`~mimic.formats.mp4.AUDIO_RATE` and muxed as AAC.
    ``progress(stage, done=None, total=None)``, if given, is told the frames drawn and encoded.
    """
    from ..inputs.mfcc import read_wav, resample

    zoom = max(1, int(round(480 / max(1, min(int(size[0]), int(size[1]))))))
    W, H = max(16, int(size[0]) * zoom), max(16, int(size[1]) * zoom)
    W, H = W + W % 2, H + H % 2
    snd = None
    if audio is not None:
        x, sr = read_wav(audio)
        snd = resample(x, sr, AUDIO_RATE).astype(np.float32)
    bg = np.full((H, W, 3), 24, dtype=np.uint8)

    def frames():
        for t in range(L.shape[0]):
            img = bg.copy()
            _draw(img, L[t, :, :2] * zoom, edges, radius=zoom)
            yield img

    on_frame = None
    if progress is not None:
        progress("drawing and encoding video")
        on_frame = lambda i, img: progress("drawing and encoding video", i + 1, L.shape[0])  # noqa: E731
    with atomic_output(out) as tmp:
        write_mp4(tmp, frames(), fps, W, H, crf=20, preset="veryfast", audio=snd, on_frame=on_frame)
