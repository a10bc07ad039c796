"""The format-adapter interface and the helpers adapters share.

An adapter turns files of one format into a :class:`~mimic.frames.FrameSet`
and renders a :class:`~mimic.timeline.Timeline` back into that format from
the original frames.  The motion model never imports an adapter; the
registry (:mod:`mimic.formats.registry`) picks one by file suffix.
"""
from __future__ import annotations

import contextlib
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import MimicError
from ..frames import FrameSet
from ..timeline import Timeline


#: Seconds: the time constant that turns velocity features into lengths (the displacement over this
#: time), so they compare with position features.  Shared by the mocap adapters.
VELOCITY_TAU_S = 0.1


@dataclass
class Source:
    """What an adapter needs to render: the source payload plus clip layout."""

    format: str
    fps: float
    arrays: dict[str, np.ndarray]
    meta: dict
    clip_starts: np.ndarray
    clip_stops: np.ndarray
    clip_names: list[str]

    @classmethod
    def of(cls, fs: FrameSet) -> "Source":
        """The source of a frame set (what the model keeps for rendering)."""
        return cls(fs.format, fs.fps, fs.source, fs.source_meta, fs.clip_starts, fs.clip_stops, fs.clip_names)


class FormatAdapter:
    """Base class of the format adapters.

    Subclasses set ``name``, ``suffixes`` (input suffixes, lower case, with
    dot) and ``output_suffixes`` and implement :meth:`read` and
    :meth:`render`.
    """

    name: str = ""
    suffixes: tuple[str, ...] = ()
    output_suffixes: tuple[str, ...] = ()

    def read(self, path: Path, fps: float | None = None, **options) -> FrameSet:
        """Read one file into a single-clip FrameSet (labels: the file stem)."""
        raise NotImplementedError

    def check_compatible(self, parts: list[FrameSet]) -> None:
        """Raise MimicError naming the first input that cannot share one model with the first."""
        for p in parts[1:]:
            why = self.incompatibility(parts[0].source_meta, p.source_meta)
            if why:
                raise MimicError(why)

    def incompatibility(self, first: dict, other: dict) -> str | None:
        """Why a clip with ``source_meta`` ``other`` cannot join one with ``first`` (None: it can)."""
        return None

    def render(self, source: Source, timeline: Timeline, out: Path, **options) -> None:
        """Write the timeline to ``out`` (atomically: no partial file on error)."""
        raise NotImplementedError


@contextlib.contextmanager
def atomic_output(out: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``out``; rename it onto ``out`` on success.

    On any exception the temporary file is removed, so a failed render never
    leaves a half-written output behind.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=out.suffix or ".tmp", dir=out.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)      # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def stream_rates(timeline: Timeline, which: str = "pos") -> np.ndarray:
    """Source frames advanced per output frame by one stream (1 at jumps).

    Used by adapters that integrate per-frame velocities (root motion): a
    stream that plays normally advances 1 source frame per output frame; a
    time-warped one advances the rate the planner chose.
    """
    p = getattr(timeline, which)
    r = np.ones(len(p))
    if len(p) > 1:
        d = np.diff(p)
        ok = np.isfinite(d) & (d >= 0) & (d <= 3)
        r[1:] = np.where(ok, d, 1.0)
    return r


def timeline_streams(timeline: Timeline, n_src: int):
    """Both streams of a timeline, checked against a source of ``n_src`` frames.

    Returns ``(lo, hi, frac, plo, phi, pfrac, w, has_prev)``: the shown
    stream's neighbours and fraction (:meth:`Timeline.interp`), the same for
    the blended-out stream, its weight ``w`` (0 outside transitions) and the
    mask of frames that have one.
    """
    pos = np.asarray(timeline.pos, dtype=np.float64)
    if len(pos) == 0:
        raise MimicError("the timeline has no frames")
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

