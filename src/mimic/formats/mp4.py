"""The one writer of encoded video, through PyAV: H.264 MP4 (optionally with AAC audio), VP9 WebM and GIF.

PyAV is imported only when a video is written (and by :mod:`.video` when one is read), so
mocap users never load it.

Used by the video adapter (textures: MP4, WebM, GIF) and the landmark adapter (the drawn
face with its driving speech: MP4).  Output bytes are repeatable: x264's macroblock-tree
rate control is switched off (it made identical runs differ now and then) and the encoder
runs a fixed number of frame threads; the WebM muxer and VP9 encoder run bit-exact (no random
segment id, no row threading); the GIF palette comes from the frames themselves.

* :func:`write_mp4` H.264, yuv420p (even sizes), ``+faststart``: plays in every browser.
* :func:`write_webm` VP9 in WebM, yuv420p (even sizes), constant quality ``crf`` (``b:v 0``).
* :func:`write_gif` one 256-colour palette for the whole clip (FFmpeg ``palettegen`` over every
  frame, then ``paletteuse`` with Sierra dithering), frame delays in 1/100 s (GIF's unit; 30 fps
  alternates 3 and 4), looping forever.  The palette needs every frame first, so the frames are
  held in memory until the end (limited to :data:`GIF_MAX_BYTES` of RGB).
* :func:`write_encoded` picks one of them by the file's suffix (:data:`ENCODED_SUFFIXES`).
"""
from __future__ import annotations

import contextlib
import os
from fractions import Fraction

import numpy as np

from ..errors import MimicError

__all__ = ["write_mp4", "write_webm", "write_gif", "write_encoded", "ENCODED_SUFFIXES", "encoder_name", "frame_rate",
           "reason", "AUDIO_RATE", "GIF_MAX_BYTES"]

#: Sample rate of the AAC track (1024-sample AAC frames are 21 ms, under one video frame at <= 30 fps).
AUDIO_RATE = 48000
#: Largest GIF (bytes of RGB frames held until the palette is known): 600 MB, e.g. 60 s at 30 fps of 320x240 is 415 MB.
GIF_MAX_BYTES = 600 * 1024 * 1024


def reason(exc: BaseException) -> str:
    """A short reason for an FFmpeg / OS error, for a one-line message."""
    msg = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
    return str(msg).strip().rstrip(".")


def encoder_name() -> str:
    """The first H.264 encoder this PyAV build has."""
    import av

    for name in ("libx264", "h264", "libopenh264"):
        try:
            av.codec.Codec(name, "w")
            return name
        except Exception:  # noqa: BLE001 - not in this build
            continue
    raise MimicError("this PyAV build has no H.264 encoder")


def frame_rate(fps: float) -> Fraction:
    """``fps`` as the exact fraction a container stores (30000/1001 for 29.97)."""
    r = Fraction(fps).limit_denominator(1001)
    if abs(float(r) - fps) > 1e-6 * fps:
        r = Fraction(fps).limit_denominator(1_000_000)
    return r


@contextlib.contextmanager
def _output(out, format: str, options: dict | None = None):
    """An output container; FFmpeg errors become one-line MimicErrors, and it is closed in every case."""
    import av

    try:
        oc = av.open(str(out), mode="w", format=format, options=options or {})
    except av.FFmpegError as exc:
        raise MimicError(f"{out}: cannot write video ({reason(exc)})") from None
    try:
        yield oc
    except av.FFmpegError as exc:
        raise MimicError(f"{out}: encoding failed ({reason(exc)})") from None
    finally:
        oc.close()


def _encode(stream, oc, frame) -> None:
    """Encode one frame (None: flush the encoder) and mux its packets."""
    for pkt in stream.encode(frame):
        oc.mux(pkt)


def write_mp4(out, frames, fps: float, width: int, height: int, *, crf: int = 18, preset: str = "ultrafast",
              threads: int | None = None, on_frame=None, audio: np.ndarray | None = None) -> int:
    """Encode RGB frames as H.264 (yuv420p) MP4 at ``fps`` into ``out`` (not atomic).

    Parameters
    ----------
    out : path
    frames : iterable of ndarray of shape (H', W', 3), uint8
        ``H' >= height``, ``W' >= width``; the top-left ``height × width``
        part is encoded (used to drop an odd last row / column).
    width, height : int
        Even output size.
    crf : int in 0..51
        x264 constant-rate factor (18: visually lossless; 0: lossless YUV).
    preset : str
        x264 speed preset ("ultrafast" … "veryslow").  "ultrafast" is what
        keeps decode + render above 600 frames/s at 185×140 on 2 cores
        (docs/benchmarks.md, section 3); "veryfast" makes files about 40 %
        smaller at about half the speed.
    threads : int or None
        Encoder frame threads (default: up to 2).  The bytes written are
        identical from run to run for a given thread count.
    on_frame : callable(index, frame) or None
        Called with every frame before it is encoded (e.g. to write PNGs).
    audio : ndarray of shape (n_samples,), float32 in [-1, 1], or None
        Mono samples at :data:`AUDIO_RATE`, muxed as AAC.

    Returns
    -------
    int
        Number of video frames written.
    """
    import av

    if width % 2 or height % 2:
        raise MimicError(f"H.264 needs an even frame size, got {width}x{height}")
    if not (0 <= int(crf) <= 51):
        raise MimicError(f"crf must be between 0 and 51, got {crf}")
    name = encoder_name()
    rate = frame_rate(float(fps))
    n = 0
    with _output(out, "mp4", {"movflags": "+faststart"}) as oc:
        st = oc.add_stream(name, rate=rate)
        st.width, st.height, st.pix_fmt = int(width), int(height), "yuv420p"
        if st.codec_context.codec.name == "libx264":
            st.options = {"crf": str(int(crf)), "preset": str(preset), "x264-params": "no-mbtree=1"}
        # frame threads: slice threads slowed small frames down (docs/benchmarks.md, section 3)
        st.codec_context.thread_type = "FRAME"
        st.codec_context.thread_count = int(threads or min(2, os.cpu_count() or 1))
        ast = None
        if audio is not None:
            ast = oc.add_stream("aac", rate=AUDIO_RATE, layout="mono")
            ast.time_base = Fraction(1, AUDIO_RATE)
        tb = Fraction(1, 1) / rate
        for img in frames:
            if on_frame is not None:
                on_frame(n, img)
            vf = _rgb_frame(img, width, height).reformat(format="yuv420p")
            vf.pts = n
            vf.time_base = tb
            _encode(st, oc, vf)
            n += 1
        _encode(st, oc, None)
        if ast is not None:
            snd = np.asarray(audio, dtype=np.float32)
            step = ast.codec_context.frame_size or 1024
            for s in range(0, len(snd), step):
                af = av.AudioFrame.from_ndarray(snd[None, s:s + step], format="fltp", layout="mono")
                af.sample_rate = AUDIO_RATE
                af.pts = s
                af.time_base = Fraction(1, AUDIO_RATE)
                _encode(ast, oc, af)
            _encode(ast, oc, None)
    return n


def _rgb_frame(img, width: int, height: int):
    import av

    return av.VideoFrame.from_ndarray(np.ascontiguousarray(img[:height, :width]), format="rgb24")


def write_webm(out, frames, fps: float, width: int, height: int, *, crf: int = 32, speed: int = 4,
               threads: int | None = None, on_frame=None) -> int:
    """Encode RGB frames as VP9 (yuv420p) in WebM at ``fps`` into ``out`` (not atomic).

    Parameters
    ----------
    out : path
    frames : iterable of ndarray of shape (H', W', 3), uint8
        The top-left ``height × width`` part is encoded.
    width, height : int
        Even output size.
    crf : int in 0..63
        Constant quality (libvpx ``crf`` with ``b:v 0``; lower is better, 15–35 is the useful range).
    speed : int in 0..8
        libvpx ``cpu-used`` with the ``good`` deadline (higher is faster).
    threads : int or None
        Encoder threads (default: up to 2); the bytes do not depend on it.
    on_frame : callable(index, frame) or None

    Returns
    -------
    int
        Number of frames written.
    """

    if width % 2 or height % 2:
        raise MimicError(f"VP9 (yuv420p) needs an even frame size, got {width}x{height}")
    if not (0 <= int(crf) <= 63):
        raise MimicError(f"crf must be between 0 and 63 for WebM, got {crf}")
    rate = frame_rate(float(fps))
    n = 0
    with _output(out, "webm", {"fflags": "+bitexact"}) as oc:
        st = oc.add_stream("libvpx-vp9", rate=rate)
        st.width, st.height, st.pix_fmt = int(width), int(height), "yuv420p"
        st.options = {"crf": str(int(crf)), "b:v": "0", "deadline": "good", "cpu-used": str(int(speed)),
                      "row-mt": "0"}
        st.codec_context.thread_count = int(threads or min(2, os.cpu_count() or 1))
        tb = Fraction(1, 1) / rate
        for img in frames:
            if on_frame is not None:
                on_frame(n, img)
            vf = _rgb_frame(img, width, height).reformat(format="yuv420p")
            vf.pts, vf.time_base = n, tb
            _encode(st, oc, vf)
            n += 1
        _encode(st, oc, None)
    return n


def write_gif(out, frames, fps: float, width: int, height: int, *, dither: str = "sierra2_4a",
              on_frame=None, on_encoded=None, max_bytes: int = GIF_MAX_BYTES) -> int:
    """Encode RGB frames as an animated GIF with one palette made from all of them (not atomic).

    Parameters
    ----------
    out : path
    frames : iterable of ndarray of shape (H', W', 3), uint8
        The top-left ``height × width`` part is encoded (any size: GIF has no parity rule).
    fps : float
        Frame delays are ``round(k * 100 / fps)`` differences in 1/100 s.
    dither : str
        FFmpeg ``paletteuse`` dithering ("sierra2_4a", "bayer", "none", …).
    on_frame : callable(index, frame) or None
    on_encoded : callable(count) or None
        Called with the number of frames encoded so far (encoding starts once every frame is in).
    max_bytes : int
        Refuse clips whose RGB frames would exceed this many bytes (they are held until the palette is known).

    Returns
    -------
    int
        Number of frames written.
    """
    import av

    tb = Fraction(1, 100)
    n = 0
    with _output(out, "gif") as oc:
        st = oc.add_stream("gif", rate=frame_rate(float(fps)))
        st.width, st.height, st.pix_fmt = int(width), int(height), "pal8"
        g = av.filter.Graph()
        src = g.add_buffer(width=int(width), height=int(height), format="rgb24", time_base=tb)
        split, gen = g.add("split"), g.add("palettegen", "stats_mode=full")
        use, sink = g.add("paletteuse", f"dither={dither}"), g.add("buffersink")
        src.link_to(split)
        split.link_to(gen, 0, 0)
        split.link_to(use, 1, 0)
        gen.link_to(use, 0, 1)
        use.link_to(sink)
        g.configure()
        per_frame = int(width) * int(height) * 3
        for img in frames:
            if (n + 1) * per_frame > max_bytes:
                raise MimicError(f"{out}: a GIF of more than {n} frames at {width}x{height} is too large "
                                 "(write .webm or .mp4, or fewer seconds)")
            if on_frame is not None:
                on_frame(n, img)
            vf = _rgb_frame(img, width, height)
            vf.pts, vf.time_base = int(round(n * 100 / fps)), tb
            g.push(vf)
            n += 1
        g.push(None)
        done = 0
        while True:
            try:
                pf = g.pull()
            except (av.BlockingIOError, av.EOFError):
                break
            _encode(st, oc, pf)
            done += 1
            if on_encoded is not None:
                on_encoded(done)
        _encode(st, oc, None)
    return n


#: Suffix → writer of :func:`write_encoded`.
ENCODED_SUFFIXES = {".mp4": "mp4", ".webm": "webm", ".gif": "gif"}


def write_encoded(out, frames, fps: float, width: int, height: int, **options) -> int:
    """Write RGB frames with the writer of ``out``'s suffix (``.mp4``, ``.webm``, ``.gif``); options go to it."""
    from pathlib import Path

    kind = ENCODED_SUFFIXES.get(Path(out).suffix.lower())
    if kind is None:
        raise MimicError(f"{out}: encoded video ends in {', '.join(ENCODED_SUFFIXES)}")
    writer = {"mp4": write_mp4, "webm": write_webm, "gif": write_gif}[kind]
    return writer(out, frames, fps, width, height, **options)
