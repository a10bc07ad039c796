"""The synthesized timeline: what the planner emits and every adapter renders.

For every output frame the timeline says which source frame is shown
(``pos``, a position in the concatenated frame set; integral except where
velocity interpolation warps time inside a transition), which frame it is
blended with during a transition (``prev_pos``, NaN outside transitions) and
with what weight (``blend`` = weight of the *previous* stream, falling from 1
towards 0 across the transition), the cut-point cluster of the subsequence
being played, the label of the frame shown and the command active then,
and which contact joints (feet) are planted (``contacts``: the contacts of
the stream that dominates the frame — the new one where ``blend < 0.5``).

Adapters never look at the motion model: a timeline plus the source payload
is all they need to render losslessly from the original frames.
"""
from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import MimicError

__all__ = ["Timeline", "COLUMNS"]

#: The timeline CSV's columns, in order (written by :meth:`Timeline.to_csv`, read by :meth:`Timeline.from_csv`).
COLUMNS = ("frame", "time_s", "source_clip", "source_frame", "blend", "cluster", "label", "command",
           "blend_clip", "blend_frame", "source_pos", "contacts")


def csv_frame(source_pos):
    """The ``source_frame`` a CSV row's ``source_pos`` (3 decimals) stands for: the nearest frame, halves
    rounded up — one rule for the writer and the reader (``round`` would send 732.5 to 732)."""
    return np.floor(np.asarray(source_pos, dtype=np.float64) + 0.5).astype(np.int64)


@dataclass
class Timeline:
    """A synthesized sequence of T output frames (all arrays have length T)."""

    fps: float
    pos: np.ndarray        # float64, global source position of the shown frame
    prev_pos: np.ndarray   # float64, global source position of the blended-out frame, NaN if none
    blend: np.ndarray      # float32, weight of prev_pos (0 outside transitions)
    cluster: np.ndarray    # int32, cluster of the subsequence's start cut point
    label: np.ndarray      # int32, label id of the shown frame (-1 none)
    command: np.ndarray    # int32, requested label id (-1 none)
    label_names: list[str]
    clip_names: list[str]
    clip_starts: np.ndarray
    clip_stops: np.ndarray
    contacts: np.ndarray | None = None     # bool (T, n_contacts): planted contact joints, or None
    contact_names: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.pos.shape[0])

    @property
    def n_frames(self) -> int:
        """Number of output frames (``len(timeline)``)."""
        return len(self)

    def frame_index(self) -> np.ndarray:
        """Nearest integer global source frame of the shown stream."""
        return np.rint(self.pos).astype(np.int64)

    def clip(self) -> np.ndarray:
        """Source clip index of the shown frame."""
        return (np.searchsorted(self.clip_starts, self.frame_index(), side="right") - 1).astype(np.int32)

    def transitions(self) -> np.ndarray:
        """Indices of output frames where a blended transition starts."""
        inb = ~np.isnan(self.prev_pos)
        return np.flatnonzero(inb & ~np.concatenate([[False], inb[:-1]]))

    def interp(self, which: str = "pos") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Integer neighbours and fraction of a stream, clamped inside its clip.

        Returns ``(lo, hi, frac)`` with ``frame = (1-frac)*src[lo] + frac*src[hi]``.
        For ``which="prev_pos"`` entries outside transitions are returned as
        ``lo = hi = 0, frac = 0`` and must be masked with ``blend > 0``.
        """
        p = getattr(self, which)
        valid = ~np.isnan(p)
        q = np.where(valid, p, 0.0)
        lo = np.floor(q + 1e-9).astype(np.int64)
        clip = np.searchsorted(self.clip_starts, lo, side="right") - 1
        clip = np.clip(clip, 0, len(self.clip_starts) - 1)
        first = self.clip_starts[clip]
        last = self.clip_stops[clip] - 1
        lo = np.clip(lo, first, last)
        hi = np.minimum(lo + 1, last)
        frac = np.clip(q - lo, 0.0, 1.0)
        frac = np.where(hi == lo, 0.0, frac)
        frac[~valid] = 0.0
        return lo, hi, frac

    def with_contacts(self, table: np.ndarray | None, names: list[str]) -> "Timeline":
        """This timeline with the contacts of the frames it shows, from a per-source-frame ``table``.

        Each output frame takes the contacts of the stream that dominates it: the shown stream, or the
        blended-out one where its weight is at least 0.5.
        """
        if table is None:
            return self
        table = np.asarray(table, dtype=bool)
        use_prev = np.isfinite(self.prev_pos) & (np.asarray(self.blend) >= 0.5)
        src = np.where(use_prev, np.nan_to_num(self.prev_pos), self.pos)
        idx = np.clip(np.floor(src + 0.5).astype(np.int64), 0, len(table) - 1)
        return Timeline(fps=self.fps, pos=self.pos, prev_pos=self.prev_pos, blend=self.blend, cluster=self.cluster,
                        label=self.label, command=self.command, label_names=self.label_names,
                        clip_names=self.clip_names, clip_starts=self.clip_starts, clip_stops=self.clip_stops,
                        contacts=table[idx], contact_names=list(names))

    def to_csv(self) -> str:
        """CSV with a header row; one row per output frame.

        ``contacts`` is a string of ``0``/``1``, one character per contact joint in ``contact_names``
        order (empty without contacts).
        """
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(COLUMNS)
        # the frame and clip columns are derived from source_pos *as written*, by the reader's rule
        written = np.round(np.asarray(self.pos, dtype=np.float64), 3)
        fi = csv_frame(written)
        ci = np.clip(np.searchsorted(self.clip_starts, fi, side="right") - 1, 0, len(self.clip_starts) - 1)
        has_prev = ~np.isnan(self.prev_pos)
        pf = np.rint(np.where(has_prev, self.prev_pos, 0)).astype(np.int64)
        pc = np.searchsorted(self.clip_starts, pf, side="right") - 1
        names = self.label_names
        if self.contacts is not None and self.contacts.shape[1]:
            cstr = ["".join("1" if c else "0" for c in row) for row in np.asarray(self.contacts, dtype=bool)]
        else:
            cstr = [""] * len(self)
        for t in range(len(self)):
            lab = names[self.label[t]] if self.label[t] >= 0 else ""
            cmd = names[self.command[t]] if self.command[t] >= 0 else ""
            if has_prev[t]:
                bc, bf = self.clip_names[pc[t]], str(int(pf[t] - self.clip_starts[pc[t]]))
            else:
                bc, bf = "", ""
            w.writerow([t, f"{t / self.fps:.4f}", self.clip_names[ci[t]], int(fi[t] - self.clip_starts[ci[t]]),
                        f"{float(self.blend[t]):.4f}", int(self.cluster[t]), lab, cmd, bc, bf,
                        f"{written[t]:.3f}", cstr[t]])
        return buf.getvalue()

    @classmethod
    def from_csv(cls, path: str | Path, *, fps: float, label_names: list[str], clip_names: list[str],
                 clip_starts, clip_stops, contact_names=()) -> "Timeline":
        """Read a timeline CSV written by :meth:`to_csv` (``mimic synth --timeline``) back.

        Parameters
        ----------
        path : str or Path
        fps, label_names, clip_names, clip_starts, clip_stops, contact_names
            The model's (labels and clips are named in the CSV; ``contacts`` has one character per
            contact name).

        Returns
        -------
        Timeline
            ``pos`` from ``source_pos``; ``prev_pos`` from ``blend_clip`` and
            ``blend_frame`` (NaN where empty).
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise MimicError(f"{path}: no such timeline file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise MimicError(f"cannot read timeline {path}: {getattr(exc, 'strerror', None) or exc}") from None
        rows = list(csv.reader(text.splitlines()))
        if not rows or tuple(c.strip() for c in rows[0]) != COLUMNS:
            raise MimicError(f"{path}: a timeline CSV starts with the header {','.join(COLUMNS)}")
        rows = [r for r in rows[1:] if r and any(c.strip() for c in r)]
        if not rows:
            raise MimicError(f"{path}: the timeline has no frames")
        clip_starts = np.asarray(clip_starts, dtype=np.int64)
        clip_stops = np.asarray(clip_stops, dtype=np.int64)
        clip_ix = {n: i for i, n in enumerate(clip_names)}
        lab_ix = {n: i for i, n in enumerate(label_names)}
        T = len(rows)
        pos = np.empty(T)
        prev = np.full(T, np.nan)
        blend = np.zeros(T, dtype=np.float32)
        cluster = np.zeros(T, dtype=np.int32)
        label = np.full(T, -1, dtype=np.int32)
        command = np.full(T, -1, dtype=np.int32)
        K = len(contact_names)
        contacts = np.zeros((T, K), dtype=bool)
        for t, r in enumerate(rows):
            where = f"{path}:{t + 2}"
            if len(r) != len(COLUMNS):
                raise MimicError(f"{where}: expected {len(COLUMNS)} columns, got {len(r)}")
            d = dict(zip(COLUMNS, (c.strip() for c in r)))
            try:
                if int(d["frame"]) != t:
                    raise MimicError(f"{where}: frame {d['frame']} out of order (expected {t})")
                pos[t] = float(d["source_pos"])
                blend[t] = float(d["blend"])
                cluster[t] = int(d["cluster"])
                sf = int(d["source_frame"])
            except ValueError:
                raise MimicError(f"{where}: malformed number") from None
            if d["source_clip"] not in clip_ix:
                raise MimicError(f"{where}: clip {d['source_clip']!r} is not in the model")
            c = clip_ix[d["source_clip"]]
            if not (np.isfinite(pos[t]) and clip_starts[0] <= pos[t] <= clip_stops[-1] - 1):
                raise MimicError(f"{where}: source_pos {d['source_pos']} is outside the model's frames")
            if int(csv_frame(pos[t])) != clip_starts[c] + sf:
                raise MimicError(f"{where}: source_pos does not match source_clip/source_frame (wrong model?)")
            for key, arr in (("label", label), ("command", command)):
                if d[key]:
                    if d[key] not in lab_ix:
                        raise MimicError(f"{where}: label {d[key]!r} is not in the model")
                    arr[t] = lab_ix[d[key]]
            cs = d["contacts"]
            if len(cs) != K or set(cs) - {"0", "1"}:
                raise MimicError(f"{where}: contacts must be {K} characters 0 or 1 (the model's contact joints)")
            contacts[t] = [c == "1" for c in cs]
            if d["blend_clip"]:
                if d["blend_clip"] not in clip_ix:
                    raise MimicError(f"{where}: clip {d['blend_clip']!r} is not in the model")
                try:
                    prev[t] = clip_starts[clip_ix[d["blend_clip"]]] + int(d["blend_frame"])
                except ValueError:
                    raise MimicError(f"{where}: malformed blend_frame") from None
        return cls(fps=float(fps), pos=pos, prev_pos=prev, blend=blend, cluster=cluster, label=label,
                   command=command, label_names=list(label_names), clip_names=list(clip_names),
                   clip_starts=clip_starts, clip_stops=clip_stops, contacts=contacts if K else None,
                   contact_names=list(contact_names))

    def slice(self, a: int, b: int) -> "Timeline":
        """Frames ``a:b``."""
        return Timeline(fps=self.fps, pos=self.pos[a:b], prev_pos=self.prev_pos[a:b], blend=self.blend[a:b],
                        cluster=self.cluster[a:b], label=self.label[a:b], command=self.command[a:b],
                        label_names=self.label_names, clip_names=self.clip_names, clip_starts=self.clip_starts,
                        clip_stops=self.clip_stops, contacts=None if self.contacts is None else self.contacts[a:b],
                        contact_names=self.contact_names)

    @staticmethod
    def concat(parts: list["Timeline"]) -> "Timeline":
        """The timelines one after the other (fps, labels and clips are the first one's)."""
        p0 = parts[0]
        cat = lambda k: np.concatenate([getattr(p, k) for p in parts])  # noqa: E731
        has = all(p.contacts is not None for p in parts)
        return Timeline(fps=p0.fps, pos=cat("pos"), prev_pos=cat("prev_pos"), blend=cat("blend"),
                        cluster=cat("cluster"), label=cat("label"), command=cat("command"),
                        label_names=p0.label_names, clip_names=p0.clip_names,
                        clip_starts=p0.clip_starts, clip_stops=p0.clip_stops,
                        contacts=cat("contacts") if has else None, contact_names=p0.contact_names if has else [])
