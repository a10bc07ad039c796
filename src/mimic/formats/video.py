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
``source["frames"]`` holds the ``uint8`` frames, shape ``(n, H, W, 3)``.
Rendering needs nothing else, so a fitted model file is self-contained —
and it embeds the whole video uncompressed: ``H * W * 3`` bytes per frame
(3000 frames at 185×140: 233 MB).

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
import math
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..errors import MimicError
from ..frames import FrameSet
from ..timeline import Timeline
from .base import FormatAdapter, Source, atomic_output
from .mp4 import reason, write_gif, write_mp4, write_webm

__all__ = [
    "VideoAdapter", "VIDEO_SUFFIXES", "IMAGE_SUFFIXES", "FOLDER_FPS", "parse_size", "read_video_frames",
    "read_image_folder", "frames_to_features", "compose_frames", "probe_video",
]

VIDEO_SUFFIXES = (".mp4", ".avi", ".mpg", ".mpeg", ".mov", ".mkv", ".webm", ".gif")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
#: Frame rate of an image folder when no ``fps`` is given.
FOLDER_FPS = 25.0
#: Largest accepted frame side, pixels.
MAX_SIDE = 8192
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
    if not (2 <= w <= MAX_SIDE and 2 <= h <= MAX_SIDE):
        raise MimicError(f"frame size must be between 2 and {MAX_SIDE} pixels a side, got {w}x{h}")
    return w, h


def _check_fps(fps) -> float | None:
    if fps is None:
        return None
    fps = float(fps)
    if not (fps > 0 and math.isfinite(fps)):
        raise MimicError(f"fps must be positive, got {fps}")
    return fps


# -- reading ---------------------------------------------------------------------------
class _Buffer:
    """Frames written in place into one preallocated uint8 array (grown only if needed)."""

    def __init__(self, capacity: int, H: int, W: int):
        self.a = np.empty((max(int(capacity), 1), H, W, 3), dtype=np.uint8)
        self.n = 0

    def slot(self) -> np.ndarray:
        if self.n == len(self.a):  # the container under-reported its length
            grown = np.empty((len(self.a) * 3 // 2 + 16,) + self.a.shape[1:], dtype=np.uint8)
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
            est = int(math.floor(src_dur * fps)) + 2 if src_dur else 256
        buf = _Buffer(est, H, W)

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
        raise MimicError(f"{path}: the folder has no frames (no .png, .jpg or .jpeg files)")
    buf = None
    W0 = H0 = None
    for i, f in enumerate(files):
        try:
            with Image.open(f) as im:
                im = im.convert("RGB")
                if buf is None:
                    W0, H0 = im.size
                    W, H = size if size is not None else (W0, H0)
                    if not (2 <= W <= MAX_SIDE and 2 <= H <= MAX_SIDE):
                        raise MimicError(f"{f}: unsupported frame size {W}x{H}")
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


@contextlib.contextmanager
def _frames_folder(target: Path | None):
    """A temporary folder beside ``target``, renamed onto it by ``commit()``; removed on error."""
    if target is None:
        yield None, (lambda: None)
        return
    target = Path(target)
    if target.exists() and (not target.is_dir() or any(target.iterdir())):
        raise MimicError(f"{target}: the frames folder must be new or empty")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))

    def commit():
        if target.exists():
            target.rmdir()
        os.replace(tmp, target)

    try:
        yield tmp, commit
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


# -- adapter ---------------------------------------------------------------------------------
class VideoAdapter(FormatAdapter):
    """Video files and image folders in, H.264 MP4 out (see the module docstring)."""

    name = "video"
    suffixes = VIDEO_SUFFIXES
    output_suffixes = (".mp4", ".webm", ".gif")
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
                     "auto_labels": auto_labels, "features": "RGB/255 float32, row-major (y, x, channel)"})
        labels = names = None
        if auto_labels is not None:
            from ..inputs.quantise import auto_labels as quantise_labels
            labels, names = quantise_labels(frames, auto_labels)
        return FrameSet.single_clip(frames_to_features(frames), float(out_fps), path.stem, self.name,
                                    {"frames": frames}, meta, labels=labels, label_names=names)

    def with_reversed_clips(self, fs: FrameSet) -> FrameSet:
        """``fs`` followed by every clip played backwards (``<clip>~reversed``, labels reversed with the frames).

        A time-lapse that only ever opens then also closes, so the model can go both ways (``mimic fit
        --reverse``); the frames themselves are the original ones.
        """
        from ..frames import concat_clips

        parts = [fs]
        frames = fs.source["frames"]
        for a, b, name in zip(fs.clip_starts, fs.clip_stops, fs.clip_names):
            a, b = int(a), int(b)
            parts.append(FrameSet(features=fs.features[a:b][::-1], fps=fs.fps, clip_starts=[0], clip_stops=[b - a],
                                  clip_names=[f"{name}~reversed"], labels=fs.labels[a:b][::-1],
                                  label_names=list(fs.label_names), format=fs.format,
                                  source={"frames": np.ascontiguousarray(frames[a:b][::-1])},
                                  source_meta=fs.source_meta))
        return concat_clips(parts)

    def incompatibility(self, first: dict, other: dict) -> str | None:
        if (other["width"], other["height"]) != (first["width"], first["height"]):
            return (f"{first['file']} is {first['width']}x{first['height']} but {other['file']} is "
                    f"{other['width']}x{other['height']}; give --size to read them at one size")
        return None

    def render(self, source: Source, timeline: Timeline, out: Path, frames_dir=None, crf: int | None = None,
               preset: str = "ultrafast", threads: int | None = None, **options) -> None:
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
        if suffix == ".gif":                     # any size; one palette for the clip
            write = lambda tmp, fr, on_frame: write_gif(tmp, fr, timeline.fps, W, H, on_frame=on_frame)  # noqa: E731
        elif suffix == ".webm":                  # yuv420p: even sizes, an odd last row / column is cropped
            write = lambda tmp, fr, on_frame: write_webm(tmp, fr, timeline.fps, W - W % 2, H - H % 2,  # noqa: E731
                                                         crf=32 if crf is None else crf, threads=threads,
                                                         on_frame=on_frame)
        else:
            write = lambda tmp, fr, on_frame: write_mp4(tmp, fr, timeline.fps, W - W % 2, H - H % 2,  # noqa: E731
                                                        crf=18 if crf is None else crf, preset=preset,
                                                        threads=threads, on_frame=on_frame)
        with _frames_folder(frames_dir) as (png_dir, commit):
            on_frame = None
            if png_dir is not None:
                from PIL import Image

                def on_frame(i, img):
                    Image.fromarray(img).save(png_dir / f"frame_{i:06d}.png", compress_level=1)

            with atomic_output(out) as tmp:
                write(tmp, compose_frames(frames, timeline), on_frame)
                commit()
