"""Which adapter reads or writes a file: the registry of format adapters, chosen by suffix.

The built-in adapters (:mod:`.bvh`, :mod:`.c3d`, :mod:`.landmarks`,
:mod:`.video`) are imported on first use, not at package import, so that
``import mimic`` and the core stages stay light; :func:`register` adds
another one.  Adapters never import this module.
"""
from __future__ import annotations

from pathlib import Path

from ..errors import MimicError, numeric_input
from .base import FormatAdapter

__all__ = ["register", "adapter_for_name", "adapter_for_path", "read_inputs", "known_formats"]

_REGISTRY: dict[str, type[FormatAdapter]] = {}


def register(cls: type[FormatAdapter]) -> type[FormatAdapter]:
    """Add an adapter class (usable as a decorator); its ``name`` must be new."""
    _builtin()
    if cls.name in _REGISTRY and _REGISTRY[cls.name] is not cls:
        raise MimicError(f"a format named {cls.name!r} is already registered")
    _REGISTRY[cls.name] = cls
    return cls


def _builtin() -> dict[str, type[FormatAdapter]]:
    if not _REGISTRY:
        from .bvh import BVHAdapter
        from .c3d import C3DAdapter
        from .landmarks import LandmarkAdapter
        from .video import VideoAdapter

        for cls in (BVHAdapter, C3DAdapter, LandmarkAdapter, VideoAdapter):
            _REGISTRY[cls.name] = cls
    return _REGISTRY


def known_formats() -> dict[str, type[FormatAdapter]]:
    """Every registered adapter class by name."""
    return dict(_builtin())


def adapter_for_name(name: str) -> FormatAdapter:
    """The adapter registered under ``name`` (``bvh``, ``c3d``, ``landmarks``, ``video`` …); MimicError if unknown."""
    reg = _builtin()
    if name not in reg:
        raise MimicError(f"unknown format {name!r} (known: {', '.join(sorted(reg))})")
    return reg[name]()


def adapter_for_path(path: str | Path, output: bool = False) -> FormatAdapter:
    """The adapter that reads ``path`` (or, with ``output=True``, writes it), chosen by suffix; an image folder is video."""
    reg = _builtin()
    if not output and Path(path).is_dir():  # image folders (video adapter)
        for cls in reg.values():
            if getattr(cls, "reads_folders", False):
                return cls()
    suffix = Path(path).suffix.lower()
    # for an output suffix several adapters may write (.mp4: video, face landmarks), the one that also
    # reads it owns it; the name breaks ties, so the answer never depends on registration order
    owners = [c for c in reg.values() if suffix in (c.output_suffixes if output else c.suffixes)]
    owners.sort(key=lambda c: (suffix not in c.suffixes, c.name))
    if owners:
        return owners[0]()
    known = sorted({s for c in reg.values() for s in (c.output_suffixes if output else c.suffixes)})
    raise MimicError(f"{path}: unsupported file type {suffix or '(none)'!r} (supported: {', '.join(known)})")


def read_inputs(paths, fps: float | None = None, labels_csv=None, progress=None, **options):
    """Read input files of one format into one multi-clip FrameSet.

    Labels default to each file's stem; ``labels_csv`` (header
    ``file,start_s,end_s,label``) overrides them per time range.
    ``progress(stage, done=None, total=None)``, if given, is told "reading inputs" and the files read.
    """
    from ..frames import concat_clips
    from .labels import apply_label_ranges, read_label_ranges

    paths = [Path(p) for p in paths]
    if not paths:
        raise MimicError("no input files given")
    for p in paths:
        if not (p.is_file() or p.is_dir()):
            raise MimicError(f"{p}: no such file")
    adapters = [adapter_for_path(p) for p in paths]
    if len({a.name for a in adapters}) > 1:
        raise MimicError("all inputs must be of one format: " + ", ".join(sorted({a.name for a in adapters})))
    ad = adapters[0]
    # adapters with ``label_frames`` compute auto labels over all clips together (mocap: turn-rate
    # and speed classes with one set of thresholds); the video adapter labels each file as it reads it
    auto = options.pop("auto_labels", None) if hasattr(ad, "label_frames") else None
    reverse = bool(options.pop("reverse", False))       # video: add every clip played backwards (after labels)
    if reverse and not hasattr(ad, "with_reversed_clips"):
        raise MimicError(f"--reverse applies to video inputs only, not {ad.name}")
    if auto is not None and labels_csv is not None:
        raise MimicError("--labels and --auto-labels both set the labels; give one of them")
    if auto is not None and hasattr(ad, "read_defaults"):
        for k, v in ad.read_defaults(auto).items():      # BVH: heading classes mirror unless told not to
            if options.get(k) is None:
                options[k] = v
    parts = []
    if progress is not None:
        progress("reading inputs", 0, len(paths))
    for p in paths:
        with numeric_input(p.name):
            parts.append(ad.read(p, fps=fps, **options))
        if progress is not None:
            progress("reading inputs", len(parts), len(paths))
    parts = ad.combine(parts)      # one layout (refused otherwise); BVH: one rest skeleton
    fs = concat_clips(parts)
    if auto is not None:
        fs = ad.label_frames(fs, auto)
    names = [p.name for p in paths]
    if len(set(names)) != len(names):
        raise MimicError("two inputs share a file name; rename one so labels and clips stay unambiguous")
    if labels_csv is not None:
        clip_files = [n for n, part in zip(names, parts) for _ in range(part.n_clips)]   # a file may give 2 clips
        fs = apply_label_ranges(fs, read_label_ranges(labels_csv), clip_files)
    if reverse:
        fs = ad.with_reversed_clips(fs)
    return fs
