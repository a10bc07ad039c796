"""The format-adapter interface and helpers shared by all adapters.

An adapter turns files of one format into a :class:`~mimic.frames.FrameSet`
and renders a :class:`~mimic.timeline.Timeline` back into that format from
the original frames.  The motion model never imports an adapter; the
registry in :mod:`mimic.formats` picks one by file suffix.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from ..frames import FrameSet
from ..timeline import Timeline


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
        """Raise MimicError if the parts cannot share one model (e.g. skeletons differ)."""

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
