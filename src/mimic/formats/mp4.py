"""The one MP4 writer: H.264 (yuv420p) video through PyAV, optionally with an AAC audio track.

PyAV is imported only when a video is written (and by :mod:`.video` when one is read), so
mocap users never load it.

Used by the video adapter (textures) and the landmark adapter (the drawn
face with its driving speech).  Output bytes are repeatable: x264's
macroblock-tree rate control is switched off (it made identical runs
differ now and then) and the encoder runs a fixed number of frame threads.
"""
from __future__ import annotations

import os
from fractions import Fraction

import numpy as np

from ..errors import MimicError

__all__ = ["write_mp4", "encoder_name", "frame_rate", "reason", "AUDIO_RATE"]

#: Sample rate of the AAC track (1024-sample AAC frames are 21 ms, under one video frame at <= 30 fps).
AUDIO_RATE = 48000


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
    try:
        oc = av.open(str(out), mode="w", format="mp4", options={"movflags": "+faststart"})
    except av.FFmpegError as exc:
        raise MimicError(f"{out}: cannot write video ({reason(exc)})") from None
    try:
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
            a = np.ascontiguousarray(img[:height, :width])
            vf = av.VideoFrame.from_ndarray(a, format="rgb24").reformat(format="yuv420p")
            vf.pts = n
            vf.time_base = tb
            for pkt in st.encode(vf):
                oc.mux(pkt)
            n += 1
        for pkt in st.encode():
            oc.mux(pkt)
        if ast is not None:
            snd = np.asarray(audio, dtype=np.float32)
            step = ast.codec_context.frame_size or 1024
            for s in range(0, len(snd), step):
                af = av.AudioFrame.from_ndarray(snd[None, s:s + step], format="fltp", layout="mono")
                af.sample_rate = AUDIO_RATE
                af.pts = s
                af.time_base = Fraction(1, AUDIO_RATE)
                for pkt in ast.encode(af):
                    oc.mux(pkt)
            for pkt in ast.encode():
                oc.mux(pkt)
    except av.FFmpegError as exc:
        raise MimicError(f"{out}: encoding failed ({reason(exc)})") from None
    finally:
        oc.close()
    return n
