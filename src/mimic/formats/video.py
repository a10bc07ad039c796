"""Video textures: the ``video`` format adapter (paper §IX-B: candle flame, plasma ball).

Reading
-------
* A video file (``.mp4 .avi .mpg .mpeg .mov .mkv .webm .gif``), decoded with
  PyAV (FFmpeg); its first video stream is used.
* An image folder: the ``.png``, ``.jpg`` and ``.jpeg`` files directly in
  it, read with Pillow in *natural* name order (``frame2`` before
  ``frame10``; otherwise plain string order).  A folder has no frame rate of
  its own: ``fps`` (default :data:`FOLDER_FPS`) states it.

Options of :meth:`VideoAdapter.read`:

``size=(W, H)`` or ``"WxH"``
    Resize every frame (the paper used 185×140).  Video frames are scaled by
    FFmpeg's swscale with area averaging, folder images by Pillow's bilinear
    filter (antialiased when shrinking).  Without ``size`` a video keeps its
    coded size; all images of a folder must share one size.
``fps``
    Change the frame rate of a video by picking frames: output frame ``k``
    (time ``k / fps`` after the first frame, up to the last frame's time)
    shows the decoded frame whose timestamp is nearest.  No interpolation.
``auto_labels``
    ``"lean"``, ``"sector:N"`` or ``"brightness:N"``: label the frames with
    the quantisers of :mod:`mimic.inputs.quantise` instead of the file stem.

Frames are decoded straight into one preallocated ``uint8`` array of shape
``(n, H, W, 3)`` (the frame count is taken from the container, with room to
grow if the container under-reports it), so the raw video is never held
twice.  The analysis features are then made from it block by block.

Features
--------
``features[i] = frames[i].reshape(-1) / 255`` as float32: RGB in [0, 1],
flattened row-major over ``(y, x, channel)``, so ``n_features = H * W * 3``
(77,700 at 185×140).

Source payload and model files
------------------------------
``source["frames"]`` holds the ``uint8`` frames, shape ``(n, H, W, 3)``;
rendering needs nothing else.  ``source_meta["clips"]`` records each input
(:func:`clip_record`): its path, size and SHA-256, the read options, its
frame count and the SHA-256 of its decoded frames.

A model file does not store the decoded frames of a video: it stores the
video file itself (its encoded stream, a few per cent of the frames' size),
and loading decodes it again with the recorded options, checking the frame
count (an error if it differs) and the frames' hash (a warning if this
FFmpeg build decodes other pixels).  Image folders, and videos that changed
on disk after the fit, are stored as their ``uint8`` frames (deflated).
With ``reference=True`` (``mimic fit --reference-sources``) a video is not
stored at all: loading reads it from its recorded path (or, if it is not
there, from the model file's folder) and refuses it, in one line, when it
is missing or its size or SHA-256 changed.

Rendering
---------
A :class:`~mimic.timeline.Timeline` is written as H.264 in MP4 (yuv420p,
``+faststart``: plays in browsers), as VP9 in WebM (``.webm``) or as an
animated GIF (``.gif``, one palette for the clip) at ``timeline.fps``
(:mod:`mimic.formats.mp4`).  Outside
transitions each output frame is an exact copy of a source frame; a
fractional position ``pos`` interpolates linearly between its floor and
ceiling frames, and inside a transition the two streams cross-dissolve
linearly: ``(1 - blend) * frame[pos] + blend * frame[prev_pos]``.  (H.264
itself is lossy: ``crf`` sets its quality, 0 is lossless in YUV.)  H.264 in
yuv420p needs even frame sizes: an odd width or height is **cropped by one
pixel** (the last column / row) for the MP4 and WebM only (a GIF keeps it); analysis, the model and the
optional PNG frames (``frames_dir``) keep the full size.

PyAV is imported only when a video is read or written, so mocap users never
load it.
"""
from __future__ import annotations

import contextlib
import hashlib
import math
import re
import tempfile
from pathlib import Path

import numpy as np

from ..errors import MimicError, warn
from ..frames import FrameSet
from ..params import OPTIONS, check_option
from ..timeline import Timeline
from ..resources import require_memory
from ..schema import ArraySpec, Cross, MetaSpec, Rule, Schema, number, one_of
from .base import FormatAdapter, Source, atomic_output, no_progress, output_folder
from .mp4 import reason, write_gif, write_mp4, write_webm

__all__ = [
    "VideoAdapter", "VIDEO_SUFFIXES", "IMAGE_SUFFIXES", "FOLDER_FPS", "parse_size", "read_video_frames",
    "read_image_folder", "frames_to_features", "compose_frames", "probe_video", "clip_record",
]

VIDEO_SUFFIXES = (".mp4", ".avi", ".mpg", ".mpeg", ".mov", ".mkv", ".webm", ".gif")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
#: Frame rate of an image folder when no ``fps`` is given.
FOLDER_FPS = 25.0
#: Largest accepted frame side, pixels (the rule of ``--size`` in :data:`mimic.params.OPTIONS`).
MAX_SIDE = int(OPTIONS["size"].high)
#: Bytes held per frame pixel channel while reading: the uint8 frames plus their float32 features.
READ_BYTES_PER_VALUE = 5
_FEATURE_BLOCK = 256


# -- options -----------------------------------------------------------------------
def parse_size(size) -> tuple[int, int] | None:
    """``"WxH"``, ``(W, H)`` or None → ``(W, H)`` in pixels (each 2 .. 8192)."""
    if size is None:
        return None
    if isinstance(size, str):
        m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", size)
        if not m:
            raise MimicError(f"--size must look like WIDTHxHEIGHT (e.g. 185x140), got {size!r}")
        w, h = int(m.group(1)), int(m.group(2))
    else:
        try:
            w, h = (int(v) for v in size)
        except (TypeError, ValueError):
            raise MimicError(f"size must be (width, height), got {size!r}") from None
    lo = int(OPTIONS["size"].low)
    if not (lo <= w <= MAX_SIDE and lo <= h <= MAX_SIDE):
        raise MimicError(f"frame size must be between {lo} and {MAX_SIDE} pixels a side, got {w}x{h}")
    return w, h


def _check_fps(fps) -> float | None:
    return None if fps is None else check_option("fps", fps)


def _require(n_frames: float, W: int, H: int, path: Path) -> None:
    """Refuse a read whose frames would not fit in memory (before decoding anything)."""
    require_memory(float(n_frames) * W * H * 3 * READ_BYTES_PER_VALUE,
                   f"reading {path.name} as {int(n_frames)} frames of {W}x{H}", "give a smaller --size or a lower --fps")


# -- reading ---------------------------------------------------------------------------
class _Buffer:
    """Frames written in place into one preallocated uint8 array (grown only if needed)."""

    def __init__(self, capacity: int, H: int, W: int, path: Path):
        self.a = np.empty((max(int(capacity), 1), H, W, 3), dtype=np.uint8)
        self.n = 0
        self.path = path

    def slot(self) -> np.ndarray:
        if self.n == len(self.a):  # the container under-reported its length
            n = len(self.a) * 3 // 2 + 16
            _require(n + len(self.a) / READ_BYTES_PER_VALUE, self.a.shape[2], self.a.shape[1], self.path)
            grown = np.empty((n,) + self.a.shape[1:], dtype=np.uint8)
            grown[:self.n] = self.a[:self.n]
            self.a = grown
        self.n += 1
        return self.a[self.n - 1]

    def result(self) -> np.ndarray:
        if self.n < len(self.a) * 7 // 8:   # over-reported by a lot: do not keep the slack
            return self.a[:self.n].copy()
        return self.a[:self.n]


def read_video_frames(path, size=None, fps: float | None = None) -> tuple[np.ndarray, float, dict]:
    """Decode a video file into RGB frames.

    Parameters
    ----------
    path : str or Path
    size : (W, H), "WxH" or None
        Resize to this size (area averaging); None keeps the coded size.
    fps : float or None
        Resample to this rate by picking the nearest frame (see the module
        docstring); None keeps every frame.

    Returns
    -------
    frames : ndarray of shape (n, H, W, 3), uint8
    fps : float
        Frame rate of ``frames``.
    meta : dict
        ``codec``, ``source_width``, ``source_height``, ``file_fps``,
        ``decoded`` (frames decoded from the file).

    Raises
    ------
    MimicError
        Unreadable, corrupt or truncated file, no video stream, no frames.
    """
    import av

    path = Path(path)
    size = parse_size(size)
    fps = _check_fps(fps)
    try:
        container = av.open(str(path), mode="r")
    except av.FFmpegError as exc:
        raise MimicError(f"{path}: not a readable video ({reason(exc)})") from None
    except (OSError, ValueError, UnicodeError) as exc:
        raise MimicError(f"{path}: cannot open video ({reason(exc)})") from None
    with contextlib.closing(container):
        if not container.streams.video:
            raise MimicError(f"{path}: the file has no video stream")
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        cc = stream.codec_context
        W0, H0 = int(cc.width or 0), int(cc.height or 0)
        W, H = size if size is not None else (W0, H0)
        if not (2 <= W <= MAX_SIDE and 2 <= H <= MAX_SIDE):
            raise MimicError(f"{path}: unsupported frame size {W}x{H}")
        rate = stream.average_rate or stream.guessed_rate or stream.base_rate
        file_fps = float(rate) if rate else None
        if file_fps is not None and not (0 < file_fps < 10000):
            file_fps = None
        n_declared = int(stream.frames or 0)
        duration = None
        if stream.duration is not None and stream.time_base is not None:
            duration = float(stream.duration * stream.time_base)
        elif container.duration:
            duration = container.duration / 1e6
        if file_fps is None and fps is None:
            raise MimicError(f"{path}: the video does not state its frame rate; give one with --fps")
        if fps is not None and file_fps is not None and abs(fps - file_fps) <= 1e-3 * fps:
            fps = None                                  # same rate: keep every frame
        if n_declared <= 0 and duration and file_fps:
            n_declared = int(round(duration * file_fps))
        if fps is None:
            est = n_declared + 2 if n_declared > 0 else 256
        else:
            src_dur = (n_declared / file_fps) if (n_declared and file_fps) else (duration or 0.0)
            est = int(math.floor(min(src_dur, 1e7) * fps)) + 2 if src_dur else 256
        # a container's frame count is a claim: no more frames than 8 bytes of file each (the buffer grows,
        # under the same memory check, if a file really holds more)
        est = max(1, min(est, max(256, path.stat().st_size // 8)))
        _require(est, W, H, path)
        buf = _Buffer(est, H, W, path)

        def convert(frame) -> np.ndarray:
            return frame.reformat(width=W, height=H, format="rgb24", interpolation="AREA").to_ndarray()

        decoded = 0
        prev = prev_t = t0 = None
        k = 0                                            # next output frame (fps resampling)
        try:
            for frame in container.decode(stream):
                if fps is None:
                    buf.slot()[...] = convert(frame)
                    decoded += 1
                    continue
                t = frame.time if frame.time is not None else decoded / (file_fps or fps)
                if t0 is None:
                    t0 = t
                if prev is not None:
                    mid = (prev_t + t) / 2.0 - t0
                    img = None
                    while k / fps < mid - 1e-9:
                        img = convert(prev) if img is None else img
                        buf.slot()[...] = img
                        k += 1
                prev, prev_t = frame, t
                decoded += 1
            if fps is not None and prev is not None:
                img = None
                while k / fps <= prev_t - t0 + 1e-9:
                    img = convert(prev) if img is None else img
                    buf.slot()[...] = img
                    k += 1
        except av.FFmpegError as exc:
            raise MimicError(f"{path}: corrupt or truncated video: decoding failed after "
                             f"{decoded} frames ({reason(exc)})") from None
        if decoded == 0:
            raise MimicError(f"{path}: the video has no frames")
        if stream.frames and decoded < int(stream.frames) - max(2, int(0.01 * int(stream.frames))):
            raise MimicError(f"{path}: corrupt or truncated video: the file declares {int(stream.frames)} "
                             f"frames but only {decoded} could be decoded")
        meta = {"codec": str(cc.name), "source_width": W0, "source_height": H0, "file_fps": file_fps,
                "decoded": decoded}
        return buf.result(), (fps if fps is not None else file_fps), meta


def _natural_key(p: Path):
    return [(0, int(s), "") if s.isdigit() else (1, 0, s) for s in re.split(r"(\d+)", p.name.lower())]


def read_image_folder(path, size=None, fps: float | None = None) -> tuple[np.ndarray, float, dict]:
    """Read a folder of PNG / JPEG frames (natural name order) with Pillow.

    Parameters
    ----------
    path : str or Path
        The folder; files whose names start with a dot are skipped.
    size : (W, H), "WxH" or None
        Resize every image (bilinear); None requires all images to share
        the first one's size.
    fps : float or None
        Frame rate of the sequence (default :data:`FOLDER_FPS`).

    Returns
    -------
    frames : ndarray of shape (n, H, W, 3), uint8
    fps : float
    meta : dict
        ``source_width``, ``source_height``, ``files`` (count).
    """
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    size = parse_size(size)
    fps = _check_fps(fps) or FOLDER_FPS
    try:
        files = sorted((p for p in path.iterdir()
                        if p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith(".") and p.is_file()),
                       key=_natural_key)
    except OSError as exc:
        raise MimicError(f"{path}: cannot list the folder ({reason(exc)})") from None
    if not files:
        raise MimicError(f"{path}: the folder has no frames (no .png, .jpg or .jpeg files; a folder is read as the "
                         "frames of a video: give motion-capture or landmark files one by one, e.g. folder/*.bvh)")
    buf = None
    W0 = H0 = None
    for i, f in enumerate(files):
        try:
            with Image.open(f) as im:
                if max(im.size) > MAX_SIDE:          # before decoding: the header's size is all we trust
                    raise MimicError(f"{f}: unsupported frame size {im.size[0]}x{im.size[1]}")
                im = im.convert("RGB")
                if buf is None:
                    W0, H0 = im.size
                    W, H = size if size is not None else (W0, H0)
                    if not (2 <= W <= MAX_SIDE and 2 <= H <= MAX_SIDE):
                        raise MimicError(f"{f}: unsupported frame size {W}x{H}")
                    _require(len(files), W, H, path)
                    buf = np.empty((len(files), H, W, 3), dtype=np.uint8)
                if im.size != (W, H):
                    if size is None:
                        raise MimicError(f"{f}: image is {im.size[0]}x{im.size[1]} but {files[0].name} is "
                                         f"{W}x{H}; give --size to resize them all")
                    im = im.resize((W, H), Image.Resampling.BILINEAR)
                buf[i] = np.asarray(im, dtype=np.uint8)
        except (UnidentifiedImageError, OSError, SyntaxError, ValueError, Image.DecompressionBombError) as exc:
            raise MimicError(f"{f}: not a readable image ({reason(exc)})") from None
    return buf, fps, {"source_width": W0, "source_height": H0, "files": len(files)}


def frames_to_features(frames: np.ndarray, block: int = _FEATURE_BLOCK) -> np.ndarray:
    """Analysis features from uint8 frames, made block by block.

    Parameters
    ----------
    frames : ndarray of shape (n, H, W, 3), uint8

    Returns
    -------
    ndarray of shape (n, H * W * 3), float32 in [0, 1]
    """
    n = len(frames)
    flat = frames.reshape(n, -1)
    out = np.empty(flat.shape, dtype=np.float32)
    s = np.float32(1.0 / 255.0)
    for a in range(0, n, block):
        np.multiply(flat[a:a + block], s, out=out[a:a + block], dtype=np.float32)
    return out


# -- rendering ---------------------------------------------------------------------------
def compose_frames(frames: np.ndarray, timeline: Timeline, start: int = 0, stop: int | None = None):
    """Yield the output frames of a timeline, one ``(H, W, 3)`` uint8 array each.

    Frames outside transitions at integral positions are the source frames
    themselves (no copy, no rounding).  Otherwise
    ``x = (1 - f) * src[lo] + f * src[hi]`` for each stream (``Timeline.interp``)
    and ``out = (1 - blend) * x_pos + blend * x_prev``, rounded to the
    nearest integer.

    Parameters
    ----------
    frames : ndarray of shape (n_source, H, W, 3), uint8
    timeline : Timeline
        Positions index ``frames`` (the model's concatenated clips).
    start, stop : int
        Output frame range to produce (default: all).
    """
    stop = len(timeline) if stop is None else int(stop)
    lo, hi, fr = timeline.interp("pos")
    plo, phi, pfr = timeline.interp("prev_pos")
    b = np.where(np.isnan(timeline.prev_pos), 0.0, timeline.blend).astype(np.float32)
    for t in range(int(start), stop):
        if fr[t] == 0 and b[t] <= 0:
            yield frames[lo[t]]
            continue
        x = frames[lo[t]].astype(np.float32)
        if fr[t] > 0:
            x *= np.float32(1.0 - fr[t])
            x += np.float32(fr[t]) * frames[hi[t]]
        if b[t] > 0:
            y = frames[plo[t]].astype(np.float32)
            if pfr[t] > 0:
                y *= np.float32(1.0 - pfr[t])
                y += np.float32(pfr[t]) * frames[phi[t]]
            x *= np.float32(1.0 - b[t])
            x += b[t] * y
        np.rint(x, out=x)
        np.clip(x, 0, 255, out=x)
        yield x.astype(np.uint8)


def probe_video(path) -> dict:
    """Decode a whole video and report ``frames``, ``fps``, ``width``, ``height``, ``codec``, ``pix_fmt``."""
    import av

    try:
        with av.open(str(path)) as c:
            st = c.streams.video[0]
            n = sum(1 for _ in c.decode(st))
            return {"frames": n, "fps": float(st.average_rate) if st.average_rate else None,
                    "width": st.codec_context.width, "height": st.codec_context.height,
                    "codec": st.codec_context.name, "pix_fmt": st.codec_context.pix_fmt}
    except (av.FFmpegError, IndexError) as exc:
        raise MimicError(f"{path}: not a readable video ({reason(exc)})") from None


# -- clip records ----------------------------------------------------------------------------
_HASH_BLOCK = 1 << 22


def _file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(_HASH_BLOCK), b""):
            h.update(chunk)
    return h.hexdigest()


def _frames_sha256(frames) -> str:
    h = hashlib.sha256()
    for i in range(0, len(frames), 64):
        h.update(np.ascontiguousarray(frames[i:i + 64]).data)
    return h.hexdigest()


def clip_record(path, kind: str, frames: np.ndarray, size=None, fps: float | None = None) -> dict:
    """What a model file records of one input (``source_meta["clips"]`` items).

    ``kind`` is ``"video"`` or ``"images"``; ``size`` and ``fps`` are the read
    options (None: not given), which decoding the stored stream again repeats.
    """
    path = Path(path)
    size = parse_size(size)
    video = kind == "video"
    return {"kind": kind, "file": path.name, "path": str(path.resolve()),
            "bytes": path.stat().st_size if video else None, "sha256": _file_sha256(path) if video else None,
            "read_width": size[0] if size else None, "read_height": size[1] if size else None,
            "read_fps": _check_fps(fps), "frames": int(len(frames)), "frames_sha256": _frames_sha256(frames),
            "stored": "encoded" if video else "frames"}


# -- adapter ---------------------------------------------------------------------------------
_SIDE = number(int, 2, MAX_SIDE)
_COUNT = number(int, 0)

_HEX64 = Rule("must be 64 hexadecimal digits",
               lambda v, ctx: None if re.fullmatch(r"[0-9a-f]{64}", v) else "must be 64 hexadecimal digits",
               lambda v, ctx: "z" * 64)
_STORED = ("encoded", "frames", "reference", "reversed")
#: One input of a video model (:func:`clip_record`); ``stored`` says where its frames are:
#: ``encoded`` (its file's bytes, in ``source/encoded``), ``frames`` (``source/frames``),
#: ``reference`` (read from ``path`` when the model loads) or ``reversed`` (clip ``reverse_of``'s
#: frames played backwards: ``mimic fit --reverse``).
CLIP = MetaSpec("", type=dict, closed=True, fields=(
    MetaSpec("kind", type=str, rule=one_of("video", "images")),
    MetaSpec("file", type=str), MetaSpec("path", type=str),
    MetaSpec("bytes", number=_COUNT, nullable=True), MetaSpec("sha256", type=str, rule=_HEX64, nullable=True),
    MetaSpec("read_width", number=_SIDE, nullable=True), MetaSpec("read_height", number=_SIDE, nullable=True),
    MetaSpec("read_fps", number=number(float, 0, 1000.0, low_open=True), nullable=True),
    MetaSpec("frames", number=number(int, 1)), MetaSpec("frames_sha256", type=str, rule=_HEX64),
    MetaSpec("stored", type=str, rule=one_of(*_STORED)),
    MetaSpec("reverse_of", number=_COUNT, nullable=True, optional=True),
))


def _stored_frames(clips) -> int:
    return sum(c["frames"] for c in clips if c["stored"] == "frames")


def _encoded_bytes(clips) -> int:
    return sum(c["bytes"] or 0 for c in clips if c["stored"] == "encoded")


def _clips_tile(ctx):
    total = sum(c["frames"] for c in ctx.meta["clips"])
    n = ctx.sizes["n_frames"]
    return None if total == n else f"source_meta clips hold {total} frames but the model has {n}"


def _clips_untile(ctx):
    ctx.meta["clips"][0]["frames"] += 1


def _stored_present(ctx):
    clips = ctx.meta["clips"]
    for key, need in (("frames", _stored_frames(clips)), ("encoded", _encoded_bytes(clips))):
        if (key in ctx.arrays) != (need > 0):
            return (f"source/{key} is stored but no clip is stored there" if key in ctx.arrays else
                    f"the model file lacks the array 'source/{key}' (its clips are stored there)")
    for i, c in enumerate(clips):
        j = c.get("reverse_of")
        if (c["stored"] == "reversed") != (j is not None):
            return f"source_meta clip {i} is stored as {c['stored']} but reverse_of is {j}"
        if j is not None:
            if j >= i or clips[j].get("reverse_of") is not None or clips[j]["frames"] != c["frames"]:
                return (f"source_meta clip {i} reverses clip {j}, which is not an earlier clip of as many frames "
                        "played forwards")
        elif c["stored"] != "frames" and (c["kind"] != "video" or c["bytes"] is None or c["sha256"] is None):
            return f"source_meta clip {c['file'][:60]!r} is stored as {c['stored']} but records no file size and hash"
    return None


def _stored_absent(ctx):
    ctx.arrays.pop("frames", None) if "frames" in ctx.arrays else ctx.arrays.pop("encoded", None)


def _unchanged_bytes(clip: dict) -> bytes | None:
    """The video file of ``clip`` if it is still the one that was read (size and SHA-256), else None."""
    path = Path(clip["path"])
    try:
        if path.stat().st_size != clip["bytes"]:
            return None
        data = path.read_bytes()
    except OSError:
        return None
    return data if hashlib.sha256(data).hexdigest() == clip["sha256"] else None


def _read_size(clip: dict):
    return (clip["read_width"], clip["read_height"]) if clip["read_width"] is not None else None


def _decode_bytes(data: bytes, clip: dict) -> np.ndarray:
    """Decode a stored video file with the options it was read with."""
    with tempfile.TemporaryDirectory(prefix="mimic-") as d:
        tmp = Path(d) / ("clip" + Path(clip["file"]).suffix.lower()[:8])
        tmp.write_bytes(data)
        return read_video_frames(tmp, size=_read_size(clip), fps=clip["read_fps"])[0]


def _decode_reference(clip: dict, model_path: Path) -> np.ndarray:
    """Decode a referenced video: at its recorded path, else beside the model file; refused if it changed."""
    path = Path(clip["path"])
    if not path.is_file():
        beside = model_path.parent / clip["file"]
        if not beside.is_file():
            raise MimicError(f"{model_path.name}: its source video {clip['file'][:60]} is missing (not at "
                             f"{str(path)[:120]} nor beside the model)")
        path = beside
    size = path.stat().st_size
    if size != clip["bytes"] or _file_sha256(path) != clip["sha256"]:
        raise MimicError(f"{model_path.name}: its source video {str(path)[:120]} has changed since the fit "
                         f"({'size' if size != clip['bytes'] else 'SHA-256'} differs); fit it again")
    return read_video_frames(path, size=_read_size(clip), fps=clip["read_fps"])[0]


#: The video adapter's stored source (see the module docstring) and ``source_meta``, checked when a model
#: loads, before anything is decoded.
SOURCE_SCHEMA = Schema(
    arrays=(ArraySpec("frames", "", "u", ("n_stored_frames", "height", "width", 3), high=255, optional=True),
            ArraySpec("encoded", "", "u", ("n_encoded_bytes",), high=255, optional=True)),
    meta=(
        MetaSpec("kind", type=str, rule=one_of("video", "images")),
        MetaSpec("file", type=str),
        MetaSpec("width", number=_SIDE), MetaSpec("height", number=_SIDE),
        MetaSpec("fps", number=number(float, 0, 1000.0, low_open=True)),
        MetaSpec("auto_labels", type=str, nullable=True),
        MetaSpec("features", type=str),
        MetaSpec("source_width", number=number(int, 1)), MetaSpec("source_height", number=number(int, 1)),
        MetaSpec("codec", type=str, optional=True),
        MetaSpec("file_fps", number=number(float, 0, low_open=True), optional=True, nullable=True),
        MetaSpec("decoded", number=_COUNT, optional=True),
        MetaSpec("files", number=_COUNT, optional=True),
        MetaSpec("lazy", type=bool, optional=True),
        MetaSpec("clips", type=list, items=CLIP),
    ),
    sizes={"height": ("meta", "height", "value"), "width": ("meta", "width", "value"),
           "n_stored_frames": ("meta", "clips", _stored_frames), "n_encoded_bytes": ("meta", "clips", _encoded_bytes)},
    cross=(Cross("the clips tile the frames", ("clips", "n_frames"), _clips_tile, _clips_untile),
           Cross("each clip's frames are where it says", ("clips", "frames", "encoded"), _stored_present,
                 _stored_absent)),
    prefix="source/", meta_name="source_meta",
)


class VideoAdapter(FormatAdapter):
    """Video files and image folders in, H.264 MP4 out (see the module docstring)."""

    name = "video"
    suffixes = VIDEO_SUFFIXES
    output_suffixes = (".mp4", ".webm", ".gif")
    source_schema = SOURCE_SCHEMA
    #: Image folders are inputs of this adapter.
    reads_folders = True

    def read(self, path: Path, fps: float | None = None, size=None, auto_labels: str | None = None,
             **options) -> FrameSet:
        """Read one video file or image folder into a single-clip FrameSet.

        Parameters
        ----------
        path : Path
            Video file or image folder.
        fps : float or None
            Video: resample to this rate (nearest frame); folder: its rate.
        size : (W, H), "WxH" or None
        auto_labels : str or None
            ``lean``, ``sector:N`` or ``brightness:N`` (:func:`mimic.inputs.quantise.auto_labels`);
            default: every frame is labelled with the file stem.
        """
        if options:
            raise MimicError(f"unknown video option(s): {', '.join(sorted(options))}")
        path = Path(path)
        if auto_labels is not None:
            from ..inputs.quantise import parse_auto_labels
            parse_auto_labels(auto_labels)                 # fail before decoding
        if path.is_dir():
            frames, out_fps, meta = read_image_folder(path, size=size, fps=fps)
            kind = "images"
        else:
            frames, out_fps, meta = read_video_frames(path, size=size, fps=fps)
            kind = "video"
        H, W = frames.shape[1:3]
        meta.update({"kind": kind, "file": path.name, "width": int(W), "height": int(H), "fps": float(out_fps),
                     "auto_labels": auto_labels, "features": "RGB/255 float32, row-major (y, x, channel)",
                     "clips": [clip_record(path, kind, frames, size, fps)]})
        labels = names = None
        if auto_labels is not None:
            from ..inputs.quantise import auto_labels as quantise_labels
            labels, names = quantise_labels(frames, auto_labels)
        return FrameSet.single_clip(frames_to_features(frames), float(out_fps), path.stem, self.name,
                                    {"frames": frames}, meta, labels=labels, label_names=names)

    def render_bytes_per_frame(self, source: Source) -> float:
        """Frames are composed and encoded one at a time: only the timeline grows with the output."""
        return 256.0

    def with_reversed_clips(self, fs: FrameSet) -> FrameSet:
        """``fs`` followed by every clip played backwards (``<clip>~reversed``, labels reversed with the frames).

        A time-lapse that only ever opens then also closes, so the model can go both ways (``mimic fit
        --reverse``); the frames themselves are the original ones.
        """
        from ..frames import concat_clips

        parts = [fs]
        frames = fs.source["frames"]
        records = fs.source_meta["clips"]
        for i, (a, b, name) in enumerate(zip(fs.clip_starts, fs.clip_stops, fs.clip_names)):
            a, b = int(a), int(b)
            back = np.ascontiguousarray(frames[a:b][::-1])
            record = {**records[i], "reverse_of": i, "frames_sha256": _frames_sha256(back)}
            parts.append(FrameSet(features=fs.features[a:b][::-1], fps=fs.fps, clip_starts=[0], clip_stops=[b - a],
                                  clip_names=[f"{name}~reversed"], labels=fs.labels[a:b][::-1],
                                  label_names=list(fs.label_names), format=fs.format,
                                  source={"frames": back}, source_meta={**fs.source_meta, "clips": [record]}))
        return concat_clips(parts)

    def incompatibility(self, first: dict, other: dict) -> str | None:
        if (other["width"], other["height"]) != (first["width"], first["height"]):
            return (f"{first['file']} is {first['width']}x{first['height']} but {other['file']} is "
                    f"{other['width']}x{other['height']}; give --size to read them at one size")
        return None

    def pack_source(self, arrays: dict, meta: dict, reference: bool = False) -> tuple[dict, dict]:
        """Each video clip as its file's bytes (or, with ``reference``, as nothing but its record); image
        folders, and videos whose file changed since they were read, as their frames (module docstring)."""
        clips = [dict(c) for c in meta["clips"]]
        frames = arrays["frames"]
        starts = np.concatenate([[0], np.cumsum([c["frames"] for c in clips])]).astype(np.int64)
        if starts[-1] != len(frames):
            raise MimicError(f"the video source holds {len(frames)} frames but its clips {int(starts[-1])}")
        encoded, kept = [], []
        for c, a, b in zip(clips, starts[:-1], starts[1:]):
            if c.get("reverse_of") is not None:       # made from an earlier clip: nothing to store
                c["stored"] = "reversed"
                continue
            data = None
            if c["kind"] == "video":
                data = _unchanged_bytes(c)
                if data is None and (reference or isinstance(frames, LazyFrames)):
                    raise MimicError(f"{c['path']}: the video changed or went away after it was read; "
                                     "fit it again")
            if data is not None and not reference and len(data) > (b - a) * int(np.prod(frames.shape[1:])):
                data = None                      # read much smaller than it is coded: its frames are smaller
            if data is None:
                c["stored"] = "frames"
                kept.append(np.asarray(frames[a:b]))
            elif reference:
                c["stored"] = "reference"
            else:
                c["stored"] = "encoded"
                encoded.append(np.frombuffer(data, dtype=np.uint8))
        stored = {}
        if kept:
            stored["frames"] = kept[0] if len(kept) == 1 else np.concatenate(kept)
        if encoded:
            stored["encoded"] = encoded[0] if len(encoded) == 1 else np.concatenate(encoded)
        return stored, {**meta, "clips": clips}

    def unpack_source(self, stored: dict, meta: dict, model_path: Path) -> dict:
        """The uint8 frames of every clip, decoded again from the stored (or referenced) video files."""
        clips = meta["clips"]
        H, W, n = meta["height"], meta["width"], sum(c["frames"] for c in clips)
        _require(n, W, H, model_path)
        out = np.empty((n, H, W, 3), dtype=np.uint8)
        at = kept = pos = 0
        starts = np.concatenate([[0], np.cumsum([c["frames"] for c in clips])]).astype(np.int64)
        for i, c in enumerate(clips):
            k = c["frames"]
            if c["stored"] == "reversed":            # an earlier clip, already in place (the schema checked)
                j = int(starts[c["reverse_of"]])
                out[at:at + k] = out[j:j + k][::-1]
            elif c["stored"] == "frames":
                out[at:at + k] = stored["frames"][kept:kept + k]
                kept += k
            else:
                if c["stored"] == "encoded":
                    data = stored["encoded"][pos:pos + c["bytes"]].tobytes()
                    pos += c["bytes"]
                    if hashlib.sha256(data).hexdigest() != c["sha256"]:
                        raise MimicError(f"{model_path.name}: the stored video of clip {i} ({c['file'][:60]}) is "
                                         "corrupt (SHA-256 differs)")
                    frames = _decode_bytes(data, c)
                else:
                    frames = _decode_reference(c, model_path)
                if len(frames) != k:
                    raise MimicError(f"{model_path.name}: {c['file'][:60]} decodes to {len(frames)} frames, not the "
                                     f"{k} the model was fitted on")
                if frames.shape[1:3] != (H, W):
                    raise MimicError(f"{model_path.name}: {c['file'][:60]} decodes to {frames.shape[2]}x"
                                     f"{frames.shape[1]} frames, not {W}x{H}")
                if _frames_sha256(frames) != c["frames_sha256"]:
                    warn(f"{model_path.name}: {c['file'][:60]} decodes to slightly different pixels here than "
                         "when the model was fitted (another FFmpeg build?); renders may differ in the last bits")
                out[at:at + k] = frames
                del frames
            at += k
        return {"frames": out}

    def render(self, source: Source, timeline: Timeline, out: Path, frames_dir=None, crf: int | None = None,
               preset: str = "ultrafast", threads: int | None = None, progress=None, **options) -> None:
        """Write ``timeline`` as H.264 MP4, VP9 WebM or GIF (by ``out``'s suffix), and optionally PNG frames, atomically.

        Parameters
        ----------
        source : Source
            ``arrays["frames"]`` of shape (n, H, W, 3), uint8.
        timeline : Timeline
        out : Path
            The ``.mp4``, ``.webm`` or ``.gif`` to write (:mod:`mimic.formats.mp4`).
        frames_dir : Path or None
            Also write every output frame, full size, as
            ``frame_000000.png`` … into this new (or empty) folder.
        crf : int or None
            Quality: H.264 crf (default 18) or VP9 crf (default 32); not used for GIF.
        preset, threads
            Encoder settings (see :func:`mimic.formats.mp4.write_mp4`; ``preset`` is H.264's only).
        progress : callable(stage, done=None, total=None) or None
            Told the frames composed and encoded so far.
        """
        if options:
            raise MimicError(f"unknown video render option(s): {', '.join(sorted(options))}")
        frames = source.arrays.get("frames")
        if frames is None or frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
            raise MimicError("the model has no video frames to render from (refit it with this mimic)")
        if len(frames) != int(source.clip_stops[-1]):
            raise MimicError("the model's video frames do not match its clips (corrupt model file?)")
        if len(timeline) == 0:
            raise MimicError("the timeline has no frames")
        n, H, W = frames.shape[:3]
        p = timeline.pos
        if np.any(~np.isfinite(p)) or p.min() < -0.5 or p.max() > n - 0.5:
            raise MimicError("the timeline refers to frames the model does not have")
        out = Path(out)
        suffix = out.suffix.lower()
        if suffix not in self.output_suffixes:
            raise MimicError(f"{out}: video renders to {', '.join(self.output_suffixes)}")
        progress = progress or no_progress
        stage = "rendering GIF frames" if suffix == ".gif" else f"rendering and encoding {suffix[1:].upper()}"
        if suffix == ".gif":                     # any size; one palette for the clip
            write = lambda tmp, fr, on_frame: write_gif(  # noqa: E731
                tmp, fr, timeline.fps, W, H, on_frame=on_frame,
                on_encoded=lambda k: progress("encoding GIF", k, len(timeline)))
        elif suffix == ".webm":                  # yuv420p: even sizes, an odd last row / column is cropped
            write = lambda tmp, fr, on_frame: write_webm(tmp, fr, timeline.fps, W - W % 2, H - H % 2,  # noqa: E731
                                                         crf=32 if crf is None else crf, threads=threads,
                                                         on_frame=on_frame)
        else:
            write = lambda tmp, fr, on_frame: write_mp4(tmp, fr, timeline.fps, W - W % 2, H - H % 2,  # noqa: E731
                                                        crf=18 if crf is None else crf, preset=preset,
                                                        threads=threads, on_frame=on_frame)
        progress(stage)
        with contextlib.ExitStack() as stack:
            png_dir = None
            if frames_dir is not None:          # a new folder, renamed into place with the mp4
                from PIL import Image

                png_dir = stack.enter_context(output_folder(frames_dir))

            def on_frame(i, img):
                if png_dir is not None:
                    Image.fromarray(img).save(png_dir / f"frame_{i:06d}.png", compress_level=1)
                progress(stage, i + 1, len(timeline))

            tmp = stack.enter_context(atomic_output(out))
            write(tmp, compose_frames(frames, timeline), on_frame)


# -- frames that stay on disk ----------------------------------------------------------------
class VideoClip:
    """One video file read with fixed options, decoded only when asked (picklable: a cluster's workers
    decode their own clips).

    ``np.asarray(clip)`` gives the analysis features of every frame (float32,
    RGB/255, as :func:`frames_to_features`); :meth:`frames` the uint8 frames.
    Decoding runs :func:`read_video_frames` with the same options as an eager
    read, so the frames are the same bits.
    """

    def __init__(self, path, size=None, fps: float | None = None, n_frames: int | None = None):
        self.path, self.size, self.fps, self.n_frames = str(path), parse_size(size), _check_fps(fps), n_frames

    def frames(self) -> np.ndarray:
        frames, _, _ = read_video_frames(self.path, size=self.size, fps=self.fps)
        if self.n_frames is not None and len(frames) != self.n_frames:
            raise MimicError(f"{self.path}: decodes to {len(frames)} frames now, {self.n_frames} when it was read")
        return frames

    def __array__(self, dtype=None, copy=None):
        out = frames_to_features(self.frames())
        return out if dtype is None else out.astype(dtype, copy=False)


class LazyFrames:
    """The uint8 frames of several :class:`VideoClip` s as one indexable (n, H, W, 3) sequence.

    A frame's clip is decoded when first needed; the last ``keep`` clips
    stay decoded (rendering a timeline touches a few clips at a time).
    """

    dtype = np.dtype(np.uint8)
    ndim = 4

    def __init__(self, clips: list[VideoClip], height: int, width: int, keep: int = 2):
        self.clips = list(clips)
        self.starts = np.concatenate([[0], np.cumsum([c.n_frames for c in self.clips])]).astype(np.int64)
        self.shape = (int(self.starts[-1]), int(height), int(width), 3)
        self.keep = int(keep)
        self._cache: dict[int, np.ndarray] = {}

    def __len__(self) -> int:
        return self.shape[0]

    @classmethod
    def concat(cls, parts: list["LazyFrames"]) -> "LazyFrames":
        """The frames of several lazy sequences of one frame size, in order (none of them decoded)."""
        H, W = parts[0].shape[1:3]
        if any(p.shape[1:3] != (H, W) for p in parts):
            raise MimicError("inputs have different frame sizes; give --size")
        return cls([c for p in parts for c in p.clips], H, W, keep=parts[0].keep)

    def __getitem__(self, i):
        i = int(i)
        if not 0 <= i < len(self):
            raise IndexError(i)
        c = int(np.searchsorted(self.starts, i, side="right") - 1)
        if c not in self._cache:
            while len(self._cache) >= self.keep:
                self._cache.pop(next(iter(self._cache)))
            self._cache[c] = self.clips[c].frames()
        return self._cache[c][i - self.starts[c]]


def read_video_lazily(path, size=None, fps: float | None = None) -> FrameSet:
    """A video file as a single-clip FrameSet whose frames stay in the file.

    The file is decoded once to count its frames (and check it); the
    features are a one-block :class:`~mimic.ops.parallel.RowBlocks` of a
    :class:`VideoClip` and the source payload a :class:`LazyFrames`, so
    neither holds the frames.  For fits over more video than fits in memory
    (docs/scale.md).
    """
    from ..ops.parallel import RowBlocks

    path = Path(path)
    frames, out_fps, meta = read_video_frames(path, size=size, fps=fps)
    n, H, W = frames.shape[:3]
    record = clip_record(path, "video", frames, size, fps)
    del frames
    clip = VideoClip(path, size=size, fps=fps, n_frames=n)
    meta.update({"kind": "video", "file": path.name, "width": int(W), "height": int(H), "fps": float(out_fps),
                 "auto_labels": None, "features": "RGB/255 float32, row-major (y, x, channel)", "lazy": True,
                 "clips": [record]})
    return FrameSet.single_clip(RowBlocks([clip], [n], H * W * 3), float(out_fps), path.stem, "video",
                                {"frames": LazyFrames([clip], H, W)}, meta)
