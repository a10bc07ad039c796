"""The labels CSV: per-time-range labels overriding the file-stem labels of the inputs.

Header ``file,start_s,end_s,label``; ``file`` is an input's file name
without its folder, times are seconds from the file's first frame.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path, PurePath

import numpy as np

from ..errors import MimicError, warn
from ..frames import FrameSet

__all__ = ["read_label_ranges", "apply_label_ranges"]

#: Largest labels CSV read (bytes).
MAX_BYTES = 16 * 2 ** 20


def read_label_ranges(path: str | Path) -> list[tuple[str, float, float, str]]:
    """Read a labels CSV with header ``file,start_s,end_s,label``.

    ``file`` is an input's file name without its folder.  Returns a list of
    ``(file, start_s, end_s, label)``.
    """
    path = Path(path)
    try:
        if path.stat().st_size > MAX_BYTES:
            raise MimicError(f"{path}: a labels CSV of {path.stat().st_size} bytes is too large "
                             f"(at most {MAX_BYTES // 2 ** 20} MiB)")
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise MimicError(f"cannot read labels file {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise MimicError(f"{path}: a labels CSV must be UTF-8 text (undecodable byte at offset {exc.start})") from None
    try:
        rows = list(csv.reader(text.splitlines()))
    except csv.Error as exc:
        raise MimicError(f"{path}: not a readable CSV ({exc})") from None
    if not rows or [c.strip() for c in rows[0]] != ["file", "start_s", "end_s", "label"]:
        raise MimicError(f"{path}: labels CSV must start with the header file,start_s,end_s,label")
    out = []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != 4:
            raise MimicError(f"{path}:{lineno}: expected 4 columns, got {len(row)}")
        fname, s, e, lab = (c.strip() for c in row)
        try:
            s_f, e_f = float(s), float(e)
        except ValueError:
            raise MimicError(f"{path}:{lineno}: start_s and end_s must be numbers") from None
        if not (math.isfinite(s_f) and math.isfinite(e_f) and e_f > s_f >= 0):
            raise MimicError(f"{path}:{lineno}: need 0 <= start_s < end_s (finite seconds)")
        if not lab:
            raise MimicError(f"{path}:{lineno}: empty label")
        if len(lab) > 128 or not lab.isprintable():
            raise MimicError(f"{path}:{lineno}: a label is printable text of at most 128 characters")
        out.append((fname, s_f, e_f, lab))
    return out


def apply_label_ranges(fs: FrameSet, ranges: list[tuple[str, float, float, str]],
                       file_names: list[str]) -> FrameSet:
    """Override labels over time ranges; frames outside every range keep their label.

    ``file_names`` gives the input file name (no folder) of each clip; a range's file may be given with
    or without its suffix.
    Ranges naming files that are not inputs are ignored (one labels file
    can serve several fits), but a labels file that names none of the
    inputs is an error.
    """
    def names_file(fname: str, fn: str) -> bool:         # the file name, or the same without its suffix
        return fname == fn or fname == PurePath(fn).stem

    if not any(names_file(fname, fn) for fname, *_ in ranges for fn in file_names):
        raise MimicError("the labels file names none of the inputs (" + ", ".join(sorted(set(file_names))) + ")")
    names = list(fs.label_names)
    labels = fs.labels.copy()
    for fname, s, e, lab in ranges:
        if not any(names_file(fname, fn) for fn in file_names):
            continue
        if lab not in names:
            names.append(lab)
        for c, fn in enumerate(file_names):
            if not names_file(fname, fn):
                continue
            a, b = int(fs.clip_starts[c]), int(fs.clip_stops[c])
            t = np.arange(b - a) / fs.fps
            sel = (t >= s) & (t < e)
            if not sel.any():
                warn(f"the labels range {fname},{s:g},{e:g},{lab} lies outside its clip ({(b - a) / fs.fps:g} s "
                     "long) and labels nothing")
            labels[a:b][sel] = names.index(lab)
    # drop label names no frame carries any more (e.g. file stems fully overridden)
    used = np.unique(labels[labels >= 0])
    lut = np.full(len(names) + 1, -1, dtype=np.int32)
    lut[used] = np.arange(len(used))
    fs.labels = lut[labels]
    fs.label_names = [names[i] for i in used]
    return fs
