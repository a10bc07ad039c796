"""The frame set: what every format adapter produces and the core consumes.

A :class:`FrameSet` is format-agnostic.  It holds analysis features, one row
per frame, plus enough bookkeeping (clips, labels) for the motion model.  The
*source* payload (BVH channels, video frames, landmarks...) is opaque to the
core: it is a dict of arrays plus a JSON-able dict, owned by the adapter that
made it, and used only to render a synthesized timeline back to that format.

Glossary
--------
n_frames : total number of frames over all clips (frames are concatenated).
clip     : one input file.  Frames of different clips are never treated as
           consecutive: a subsequence never crosses a clip boundary.
label    : per-frame symbol id into ``label_names`` (-1 = unlabelled).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import MimicError
from .ops.parallel import RowBlocks


@dataclass
class FrameSet:
    """Frames of one or more clips, ready for the motion model.

    Attributes
    ----------
    features : ndarray of shape (n_frames, n_features), float32, or RowBlocks
        Analysis features.  Comparable across clips (e.g. mocap joint
        positions in the root's heading frame).  Features read by the
        workers of a cluster stay there, as :class:`~mimic.ops.parallel.RowBlocks`.
    fps : float
        Frame rate shared by all clips.
    clip_starts : ndarray of shape (n_clips,), int64
        Index of each clip's first frame; clip ``c`` is
        ``features[clip_starts[c]:clip_stops[c]]``.
    clip_stops : ndarray of shape (n_clips,), int64
    clip_names : list of str
        One name per clip (default: the input file's stem).
    labels : ndarray of shape (n_frames,), int32
        Label id of each frame, -1 where unlabelled.
    label_names : list of str
    format : str
        Name of the adapter that made this set (``"bvh"``, ``"c3d"`` ...).
    source : dict of str -> ndarray
        Adapter-owned arrays needed to render (saved in the model file).
    source_meta : dict
        Adapter-owned JSON-able metadata (skeleton, channel layout ...).  A
        list under ``"clips"`` holds one record per input; joining sets
        joins these lists (the rest is the first set's).
    speed : ndarray of shape (n_frames,) or None
        Optional scalar speed per frame (e.g. mocap root speed, units/s),
        used for velocity interpolation at transitions (paper §IX-A).
    contacts : ndarray of shape (n_frames, n_contacts), bool, or None
        Optional contact states per frame (mocap: a foot planted on the
        floor), one column per name in ``contact_names``.  The model keeps
        them and the timeline carries them (the renderer locks planted feet).
    contact_names : list of str
    """

    features: np.ndarray
    fps: float
    clip_starts: np.ndarray
    clip_stops: np.ndarray
    clip_names: list[str]
    labels: np.ndarray
    label_names: list[str]
    format: str
    source: dict[str, np.ndarray] = field(default_factory=dict)
    source_meta: dict = field(default_factory=dict)
    speed: np.ndarray | None = None
    contacts: np.ndarray | None = None
    contact_names: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.clip_starts = np.asarray(self.clip_starts, dtype=np.int64)
        self.clip_stops = np.asarray(self.clip_stops, dtype=np.int64)
        self.labels = np.asarray(self.labels, dtype=np.int32)
        if isinstance(self.features, RowBlocks):       # checked by the workers that made them
            n = self.features.n_rows
        else:
            self.features = np.ascontiguousarray(self.features, dtype=np.float32)
            n = self.features.shape[0]
            if self.features.ndim != 2:
                raise MimicError(f"features must be 2-D (n_frames, n_features), got shape {self.features.shape}")
            if not np.all(np.isfinite(self.features)):
                raise MimicError("the input features contain NaN or infinite values")
        if n == 0:
            raise MimicError("the input has no frames")
        if len(self.clip_starts) != len(self.clip_stops) or len(self.clip_names) != len(self.clip_starts):
            raise MimicError("clip_starts, clip_stops and clip_names must have one entry per clip")
        if self.clip_starts.size and (self.clip_starts[0] != 0 or self.clip_stops[-1] != n
                                      or np.any(self.clip_starts[1:] != self.clip_stops[:-1])
                                      or np.any(self.clip_stops <= self.clip_starts)):
            raise MimicError("clips must tile the frames in order, each with at least one frame")
        if self.labels.shape != (n,):
            raise MimicError("labels must have one entry per frame")
        if self.labels.size and (self.labels.max() >= len(self.label_names) or self.labels.min() < -1):
            raise MimicError("label ids out of range")
        if self.speed is not None:
            self.speed = np.asarray(self.speed, dtype=np.float32)
            if self.speed.shape != (n,):
                raise MimicError("speed must have one entry per frame")
        if self.contacts is not None:
            self.contacts = np.asarray(self.contacts, dtype=bool)
            if self.contacts.shape != (n, len(self.contact_names)):
                raise MimicError("contacts must have one row per frame and one column per contact name")
        if not (self.fps > 0):
            raise MimicError(f"fps must be positive, got {self.fps}")

    @classmethod
    def single_clip(cls, features: np.ndarray, fps: float, name: str, format: str,
                    source: dict[str, np.ndarray], source_meta: dict, speed: np.ndarray | None = None,
                    labels: np.ndarray | None = None, label_names: list[str] | None = None,
                    contacts: np.ndarray | None = None, contact_names: list[str] | None = None) -> "FrameSet":
        """One clip of ``len(features)`` frames named ``name``: what an adapter's ``read`` returns.

        The name is the file's stem; every frame is labelled with it unless
        ``labels`` and ``label_names`` are given.
        """
        n = features.n_rows if isinstance(features, RowBlocks) else len(features)
        if labels is None:
            labels, label_names = np.zeros(n, dtype=np.int32), [name]
        return cls(features=features, fps=fps, clip_starts=[0], clip_stops=[n], clip_names=[name],
                   labels=labels, label_names=label_names, format=format, source=source,
                   source_meta=source_meta, speed=speed, contacts=contacts, contact_names=list(contact_names or []))

    @property
    def n_frames(self) -> int:
        """Number of frames, all clips together."""
        return self.features.n_rows if isinstance(self.features, RowBlocks) else int(self.features.shape[0])

    @property
    def n_features(self) -> int:
        return self.features.n_features if isinstance(self.features, RowBlocks) else int(self.features.shape[1])

    def without_features(self) -> "FrameSet":
        """The same frame set with its features left behind (a placeholder of the same shape)."""
        from dataclasses import replace

        return replace(self, features=RowBlocks([None], [self.n_frames], self.n_features))

    @property
    def n_clips(self) -> int:
        """Number of clips."""
        return int(len(self.clip_starts))

    def clip_of(self) -> np.ndarray:
        """Clip index of every frame, shape (n_frames,)."""
        return np.repeat(np.arange(self.n_clips), self.clip_stops - self.clip_starts)


def concat_clips(parts: list[FrameSet]) -> FrameSet:
    """Concatenate frame sets of the same format into one multi-clip set.

    Labels are merged by name.  Source arrays are concatenated along their
    first axis when their leading dimension is n_frames; the adapter is
    responsible for checking that per-clip metadata (skeletons...) agree.
    """
    if not parts:
        raise MimicError("no input files")
    if len(parts) == 1:
        return parts[0]          # no copy of a (possibly video-sized) single clip
    fmt = parts[0].format
    fps = parts[0].fps
    for p in parts[1:]:
        if p.format != fmt:
            raise MimicError(f"cannot mix formats in one model: {fmt} and {p.format}")
        if abs(p.fps - fps) > 1e-6 * fps:
            raise MimicError(f"all inputs must share one frame rate: {fps:g} vs {p.fps:g} (use --fps)")
        if p.n_features != parts[0].n_features:
            raise MimicError("inputs have different feature sizes (different skeletons or frame sizes?)")
    names: list[str] = []
    for p in parts:
        for nm in p.label_names:
            if nm not in names:
                names.append(nm)
    labels = []
    for p in parts:
        lut = np.array([names.index(nm) for nm in p.label_names] + [-1], dtype=np.int32)
        labels.append(lut[p.labels])  # -1 indexes the trailing -1
    lengths = [p.n_frames for p in parts]
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    clip_starts, clip_stops, clip_names = [], [], []
    for off, p in zip(starts, parts):
        clip_starts.extend((p.clip_starts + off).tolist())
        clip_stops.extend((p.clip_stops + off).tolist())
        clip_names.extend(p.clip_names)
    source: dict[str, np.ndarray] = {}
    for key in parts[0].source:
        arrs = [p.source[key] for p in parts]
        if all(a.shape[:1] == (p.n_frames,) for a, p in zip(arrs, parts)):
            # a lazy payload (frames left in their files) joins without being read: its type's concat
            joined = getattr(type(arrs[0]), "concat", None)
            source[key] = joined(arrs) if joined is not None and all(type(a) is type(arrs[0]) for a in arrs) \
                else np.concatenate(arrs, axis=0)
        else:
            source[key] = arrs[0]
    speed = None
    if all(p.speed is not None for p in parts):
        speed = np.concatenate([p.speed for p in parts])
    contacts, cnames = None, []
    if all(p.contacts is not None and p.contact_names == parts[0].contact_names for p in parts):
        contacts, cnames = np.concatenate([p.contacts for p in parts]), list(parts[0].contact_names)
    if all(isinstance(p.features, RowBlocks) for p in parts):
        features = RowBlocks([b for p in parts for b in p.features.blocks], [r for p in parts for r in p.features.rows],
                             parts[0].n_features)
    else:
        features = np.concatenate([p.features for p in parts], axis=0)
    return FrameSet(
        features=features,
        fps=fps,
        clip_starts=np.array(clip_starts), clip_stops=np.array(clip_stops), clip_names=clip_names,
        labels=np.concatenate(labels), label_names=names,
        format=fmt, source=source, source_meta=_merged_meta(parts), speed=speed,
        contacts=contacts, contact_names=cnames,
    )


def _merged_meta(parts: list[FrameSet]) -> dict:
    """The first part's ``source_meta``, with the per-input records of every part (the list under
    ``"clips"``, where an adapter keeps one) joined in order."""
    meta = dict(parts[0].source_meta)
    if all(isinstance(p.source_meta.get("clips"), list) for p in parts):
        meta["clips"] = [c for p in parts for c in p.source_meta["clips"]]
    return meta
