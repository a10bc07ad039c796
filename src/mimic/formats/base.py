"""The format-adapter interface and the helpers adapters share.

An adapter turns files of one format into a :class:`~mimic.frames.FrameSet`
and renders a :class:`~mimic.timeline.Timeline` back into that format from
the original frames.  The motion model never imports an adapter; the
registry (:mod:`mimic.formats.registry`) picks one by file suffix.
"""
from __future__ import annotations

import contextlib
import contextvars
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import MimicError
from ..frames import FrameSet
from ..params import PARAMS
from ..schema import Schema
from ..timeline import Timeline


#: Seconds: the time constant that turns velocity features into lengths (the displacement over this
#: time), so they compare with position features.  Shared by the mocap adapters.
VELOCITY_TAU_S = 0.1


def no_progress(stage: str, done: int | None = None, total: int | None = None) -> None:
    """The progress callable that reports nowhere (what an adapter uses when it is given none)."""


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
    #: How transitions are rendered by adapters that can mix streams (the ``transition`` fit parameter).
    transition: str = PARAMS["transition"].default
    #: Contacts per source frame (n_frames, n_contacts) bool (:attr:`FrameSet.contacts`), or None.
    contacts: np.ndarray | None = None
    #: Frames of a blended transition (the model's ``blend_s`` at its fps); None: the default ``blend_s``.
    blend_frames: int | None = None

    @classmethod
    def of(cls, fs: FrameSet, transition: str = PARAMS["transition"].default) -> "Source":
        """The source of a frame set (what the model keeps for rendering)."""
        return cls(fs.format, fs.fps, fs.source, fs.source_meta, fs.clip_starts, fs.clip_stops, fs.clip_names,
                   transition, fs.contacts)


class FormatAdapter:
    """Base class of the format adapters.

    Subclasses set ``name``, ``suffixes`` (input suffixes, lower case, with
    dot), ``output_suffixes`` and ``source_schema`` and implement :meth:`read`
    and :meth:`render`.
    """

    name: str = ""
    suffixes: tuple[str, ...] = ()
    output_suffixes: tuple[str, ...] = ()
    #: The :class:`~mimic.schema.Schema` of the ``source/…`` arrays and ``source_meta`` this adapter
    #: writes into a model file; :func:`mimic.modelfile.load` checks it before anything uses the data.
    source_schema: Schema | None = None

    def read(self, path: Path, fps: float | None = None, **options) -> FrameSet:
        """Read one file into a single-clip FrameSet (labels: the file stem)."""
        raise NotImplementedError

    def check_compatible(self, parts: list[FrameSet]) -> None:
        """Raise MimicError naming the first input that cannot share one model with the first."""
        for p in parts[1:]:
            why = self.incompatibility(parts[0].source_meta, p.source_meta)
            if why:
                raise MimicError(why)

    def combine(self, parts: list[FrameSet]) -> list[FrameSet]:
        """The clips of several input files made fit for one model (default: :meth:`check_compatible`).

        Adapters that can reconcile inputs (one rest skeleton for BVH files) return converted frame sets.
        """
        self.check_compatible(parts)
        return parts

    def incompatibility(self, first: dict, other: dict) -> str | None:
        """Why a clip with ``source_meta`` ``other`` cannot join one with ``first`` (None: it can)."""
        return None

    def render(self, source: Source, timeline: Timeline, out: Path, progress=None, **options) -> None:
        """Write the timeline to ``out`` (atomically: no partial file on error).

        ``progress(stage, done=None, total=None)``, if given, is told each stage (rendering,
        encoding, writing) and how far it is; it never changes the bytes written.
        """
        raise NotImplementedError

    def describe(self, source_meta: dict) -> dict:
        """What ``mimic info`` says about the source (JSON-able; default: nothing)."""
        return {}
    def pack_source(self, arrays: dict, meta: dict, reference: bool = False) -> tuple[dict, dict]:
        """The source payload as a model file stores it: ``(stored arrays, stored meta)``, what
        :attr:`source_schema` describes.

        Default: as it is.  An adapter may store something smaller from which
        :meth:`unpack_source` rebuilds exactly the same arrays (the video
        adapter stores the source's encoded stream instead of its frames).
        ``reference``: store references to the input files instead of their
        content (``mimic fit --reference-sources``), where the adapter can.
        """
        if reference:
            raise MimicError(f"--reference-sources: {self.name} models always embed their source (it is small); "
                             "only video models can reference their files")
        return arrays, meta

    def unpack_source(self, stored: dict, meta: dict, model_path: Path) -> dict:
        """The source arrays rebuilt from what :meth:`pack_source` stored (already checked against
        :attr:`source_schema`; ``model_path``: the model file, for messages and files beside it)."""
        return stored

    def render_bytes_per_frame(self, source: Source) -> float:
        """Memory rendering needs per output frame (an upper bound, for the memory guard).

        Default: eight copies of one source frame's payload (every array whose first axis is the
        frames), which covers the working arrays and the written text of the mocap adapters.
        """
        n = int(source.clip_stops[-1]) if len(source.clip_stops) else 0
        per = sum(a.nbytes / max(n, 1) for a in source.arrays.values() if a.ndim and a.shape[0] == n)
        return 8.0 * per + 256.0


_ACTIVE: contextvars.ContextVar["OutputTransaction | None"] = contextvars.ContextVar("mimic_outputs", default=None)


class OutputTransaction:
    """Every output of one command: written to temporaries beside their targets, renamed together at the end.

    :func:`output_transaction` opens one; :func:`atomic_output` (used by every writer) joins the
    active one.  Targets must lie in existing folders (nothing is created above them), must differ
    from each other and from the command's inputs, and messages name the target, never the temporary.
    """

    def __init__(self, inputs=()):
        self.inputs: list[Path] = []
        self.files: list[tuple[Path, Path]] = []       # (temporary, target)
        self.dirs: list[tuple[Path, Path]] = []        # (temporary folder, target folder)
        self.made: list[Path] = []                     # folders created for the outputs
        self.add_inputs(*inputs)

    def add_inputs(self, *paths) -> None:
        """Paths the command reads: no output may overwrite one of them."""
        self.inputs += [Path(p) for p in paths if p is not None]

    def _check_target(self, out: Path, directory: bool) -> None:
        parent = out.parent
        if not parent.is_dir():
            raise MimicError(f"{out}: the folder {parent} does not exist")
        if out.is_dir() and not directory:
            raise MimicError(f"{out}: is a folder")
        for p in self.inputs:
            if _same_file(p, out):
                raise MimicError(f"{out}: is also an input; choose another output name")
        for _, q in self.files + self.dirs:
            if _same_file(q, out):
                raise MimicError(f"{out}: is given as two outputs of this command")

    def reserve(self, *files, dirs=()) -> None:
        """Check targets before the work starts: files and folders (``dirs``, new or empty) in existing
        folders, none of them an input, no two the same."""
        seen: list[Path] = []
        for out, directory in [(f, False) for f in files] + [(d, True) for d in dirs]:
            if out is None:
                continue
            out = Path(out)
            self._check_target(out, directory=directory)
            if directory and out.exists() and (not out.is_dir() or any(out.iterdir())):
                raise MimicError(f"{out}: the folder must be new or empty")
            if any(_same_file(q, out) for q in seen):
                raise MimicError(f"{out}: is given as two outputs of this command")
            seen.append(out)

    def claim(self, out: str | Path) -> Path:
        """A new temporary file beside ``out`` that :meth:`commit` renames onto it."""
        out = Path(out)
        self._check_target(out, directory=False)
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=out.suffix or ".tmp", dir=out.parent)
        except OSError as exc:
            raise MimicError(f"{out}: cannot write there ({exc.strerror or exc})") from None
        os.close(fd)
        self.files.append((Path(tmp), out))
        return Path(tmp)

    def claim_dir(self, out: str | Path) -> Path:
        """A new temporary folder beside ``out`` (which must be new or empty), renamed onto it by :meth:`commit`."""
        out = Path(out)
        self._check_target(out, directory=True)
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise MimicError(f"{out}: the folder must be new or empty")
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
        except OSError as exc:
            raise MimicError(f"{out}: cannot write there ({exc.strerror or exc})") from None
        self.dirs.append((tmp, out))
        return tmp

    def make_dir(self, out: str | Path) -> Path:
        """Create the folder ``out`` (its parent must exist) for outputs; removed again if the command fails."""
        out = Path(out)
        if out.is_dir():
            return out
        if not out.parent.is_dir():
            raise MimicError(f"{out}: the folder {out.parent} does not exist")
        try:
            out.mkdir()
        except OSError as exc:
            raise MimicError(f"{out}: cannot create the folder ({exc.strerror or exc})") from None
        self.made.append(out)
        return out

    def discard(self, tmp: Path) -> None:
        """Forget one temporary (a writer failed) and remove it."""
        self.files = [(t, o) for t, o in self.files if t != tmp]
        _remove(tmp)

    def name_of(self, tmp: Path) -> Path | None:
        return next((o for t, o in self.files + self.dirs if t == tmp), None)

    def commit(self) -> None:
        """Rename every temporary onto its target (folders last, so a failed file leaves no folder)."""
        umask = os.umask(0)
        os.umask(umask)
        try:
            for tmp, out in self.files:
                os.chmod(tmp, 0o666 & ~umask)      # mkstemp makes 0600; give the file the usual mode
                os.replace(tmp, out)
            for tmp, out in self.dirs:
                if out.is_dir():
                    out.rmdir()
                os.replace(tmp, out)
        except OSError as exc:
            self.abort()
            raise MimicError(f"{getattr(exc, 'filename', '') or 'output'}: cannot write ({exc.strerror or exc})") from None
        self.files, self.dirs, self.made = [], [], []

    def abort(self) -> None:
        """Remove every temporary and every folder made for the outputs (nothing is left behind)."""
        for tmp, _ in self.files:
            _remove(tmp)
        for tmp, _ in self.dirs:
            shutil.rmtree(tmp, ignore_errors=True)
        for d in reversed(self.made):
            with contextlib.suppress(OSError):
                d.rmdir()
        self.files, self.dirs, self.made = [], [], []


def _same_file(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
        return a.resolve() == b.resolve()
    except OSError:
        return False


def _remove(p: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(p)


def active_transaction() -> OutputTransaction | None:
    """The transaction of the running command, if any."""
    return _ACTIVE.get()


@contextlib.contextmanager
def output_transaction(inputs=()) -> Iterator[OutputTransaction]:
    """Collect every output written inside (via :func:`atomic_output`) and rename them together on success.

    On any exception (a bad input, Ctrl-C) every temporary is removed, so a command leaves all of
    its outputs or none.
    """
    tx = OutputTransaction(inputs)
    token = _ACTIVE.set(tx)
    try:
        yield tx
    except BaseException:
        tx.abort()
        raise
    else:
        tx.commit()
    finally:
        _ACTIVE.reset(token)


@contextlib.contextmanager
def _in_transaction() -> Iterator[OutputTransaction]:
    """The active transaction, or a private one that commits when the block ends (aborts on error)."""
    tx = _ACTIVE.get()
    if tx is not None:
        yield tx
        return
    tx = OutputTransaction()
    try:
        yield tx
    except BaseException:
        tx.abort()
        raise
    tx.commit()


@contextlib.contextmanager
def atomic_output(out: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``out``; it becomes ``out`` when the command's transaction commits.

    Outside a transaction the temporary is renamed onto ``out`` as soon as the block ends.  On any
    exception the temporary is removed, and errors name ``out``, not the temporary.
    """
    out = Path(out)
    with _in_transaction() as tx:
        tmp = tx.claim(out)
        try:
            yield tmp
        except BaseException as exc:
            tx.discard(tmp)
            if isinstance(exc, MimicError):
                raise MimicError(_rename(str(exc), tmp, out)) from None
            if isinstance(exc, OSError) and not isinstance(exc, (BlockingIOError, InterruptedError)):
                raise MimicError(f"{out}: cannot write ({exc.strerror or _rename(str(exc), tmp, out)})") from None
            raise


def _rename(msg: str, tmp: Path, out: Path) -> str:
    return msg.replace(str(tmp), str(out)).replace(tmp.name, out.name)


def output_dir(out: str | Path) -> Path:
    """Create the output folder ``out`` if needed (never its parents); the command's transaction removes it
    again if the command fails."""
    with _in_transaction() as tx:
        return tx.make_dir(out)


@contextlib.contextmanager
def output_folder(out: str | Path) -> Iterator[Path]:
    """A temporary folder that becomes ``out`` (new or empty) with the command's other outputs."""
    with _in_transaction() as tx:
        yield tx.claim_dir(out)


def stream_rates(timeline: Timeline, which: str = "pos") -> np.ndarray:
    """Source frames advanced per output frame by one stream (1 at jumps).

    Used by adapters that integrate per-frame velocities (root motion): a
    stream that plays normally advances 1 source frame per output frame; a
    time-warped one advances the rate the planner chose.
    """
    return stream_rates_of(getattr(timeline, which))


def stream_rates_of(p: np.ndarray) -> np.ndarray:
    """:func:`stream_rates` of an array of source positions (the first frame advances 1)."""
    p = np.asarray(p, dtype=np.float64)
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

