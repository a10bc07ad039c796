"""Live input → controller symbols, one symboliser per viewer session and modality.

The viewer's server only moves messages; what a pointer position, a webcam
frame or a chunk of microphone audio *means* for a model is decided here,
with the same quantisers that labelled the training frames (a pointer on a
bright spot gives that spot's sector, speech gives the audio classes the
face model was fitted with).  Each ``update`` returns the new symbol when
it changes and None otherwise; what is requested is up to the caller.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..errors import MimicError

__all__ = ["ModelInputs", "SymbolChange", "PointerSymboliser", "ScrubSymboliser", "GestureSymboliser",
           "AudioSymboliser"]

#: Label names a model may use for "no motion": a gesture's end requests the first of them it has.
REST_LABELS = ("centre", "center", "still", "stationary")


class ModelInputs:
    """What a fitted model can be steered with: requestable labels, pointer sectors, gestures, audio."""

    def __init__(self, model):
        self.names = list(model.label_names_)
        W = model.symbol_probs_
        self.requestable = [n for i, n in enumerate(self.names) if np.any(W[i] > 0)]
        sec = {int(m.group(1)): n for n in self.names if (m := re.fullmatch(r"sector(\d+)", n))}
        self.sectors = (max(sec) + 1) if sec and set(sec) == set(range(max(sec) + 1)) else 0
        self.rest = next((n for n in REST_LABELS if n in self.requestable), None)
        self.codebook = None
        self.fps = float(model.fps_)
        meta = model.source_meta_ if isinstance(model.source_meta_, dict) else {}
        if "audio_centres" in model.source_ and meta.get("audio") is not None:
            from .codebook import AudioCodebook, audio_label_names
            from .mfcc import MfccOptions

            self.codebook = AudioCodebook.from_arrays(model.source_)
            self.mfcc_options = MfccOptions.from_dict(meta["audio"].get("mfcc", {}))
            self.audio_names = meta["audio"].get("label_names") or audio_label_names(self.codebook.n_classes)
        self.frame_size = None                # (width, height) of video frames, for pointer sectors
        if model.format_ == "video" and "width" in meta and "height" in meta:
            self.frame_size = (float(meta["width"]), float(meta["height"]))
        self._describe(model)

    def _describe(self, model) -> None:
        """What the viewer shows: titles, labels that cannot be asked for (and why), usable inputs."""
        from .quantise import sector_title
        from .steering import speed_rank, turn_level

        pl = model.planner()
        #: label → human name (sector labels by their screen direction)
        self.titles: dict[str, str] = {}
        #: label → why it cannot be asked for (the page greys it out)
        self.unavailable: dict[str, str] = {}
        #: label → why it may not come (reachable from some states only)
        self.partial: dict[str, str] = {}
        for i, n in enumerate(self.names):
            m = re.fullmatch(r"sector(\d+)", n)
            self.titles[n] = sector_title(int(m.group(1)), self.sectors) if m and self.sectors else n
            if n not in self.requestable:
                self.unavailable[n] = "no cut point carries this label, so nothing can steer towards it"
                continue
            g = pl.goal_time(i)
            if not np.any(np.isfinite(g)):
                self.unavailable[n] = "no subsequence the model plays shows this label, so it is never reached"
            elif not np.all(np.isfinite(g)):
                self.partial[n] = "reached only from some states: from others the stream cannot get there"
        usable = [n for n in self.requestable if n not in self.unavailable]
        video = model.format_ == "video"
        #: "sectors" (pointer angle), "scrub" (pointer x across ordered states) or None
        self.pointer = "sectors" if self.sectors else ("scrub" if video and len(usable) >= 2 else None)
        self.scrub = usable if self.pointer == "scrub" else []
        #: the webcam's wave gestures request "left" / "right": offered only where they can
        self.gesture = video and any(n in usable for n in ("left", "right"))
        steer = [{"label": n, "turn": turn_level(n), "speed": speed_rank(n)} for n in usable
                 if model.format_ == "bvh" and (turn_level(n) is not None or speed_rank(n) is not None)]
        #: direction / speed classes (mocap --auto-labels heading:N, speed:N) for keys and gamepads
        self.steering = {"labels": steer} if steer else None

    def describe(self) -> dict:
        """The ``hello.inputs`` record (docs/protocol.md)."""
        return {"titles": self.titles, "unavailable": self.unavailable, "partial": self.partial,
                "pointer": self.pointer, "scrub": self.scrub, "gesture": self.gesture, "steering": self.steering}

    def label_id(self, name: str) -> int:
        """The id (index into the model's labels) of label ``name``."""
        return self.names.index(name)

    def requestable_or_none(self, name: str | None) -> str | None:
        """``name`` if the model can be asked for it, else None."""
        return name if name in self.requestable else None


@dataclass(frozen=True)
class SymbolChange:
    """A new symbol: its value (sector, gesture side or audio class) and the label it requests (or None)."""

    value: int
    label: str | None


class PointerSymboliser:
    """Pointer (mouse, touch) positions → sector symbols ``sector0 … sector{N-1}``."""

    def __init__(self, inputs: ModelInputs):
        if inputs.sectors == 0:
            raise MimicError("this model has no sector labels (fit it with --auto-labels sector:N)")
        self.inputs = inputs
        self.sector: int | None = None

    def update(self, x: float, y: float, width: float, height: float) -> SymbolChange | None:
        """A pointer at ``(x, y)`` of a ``width × height`` view (y down)."""
        from .quantise import pointer_sector

        w, h = self.inputs.frame_size or (width, height)
        k = int(pointer_sector(x * w / width, y * h / height, w, h, self.inputs.sectors))
        if k == self.sector:
            return None
        self.sector = k
        return SymbolChange(k, self.inputs.requestable_or_none(f"sector{k}"))


class ScrubSymboliser:
    """Pointer positions across the view → ordered state labels: the left edge asks for the first, the right edge
    for the last (a flower scrubbed from bud to open)."""

    def __init__(self, inputs: ModelInputs):
        if not inputs.scrub:
            raise MimicError("this model has no ordered states to scrub through")
        self.inputs = inputs
        self.index: int | None = None

    def update(self, x: float, y: float, width: float, height: float) -> SymbolChange | None:
        """A pointer at ``(x, y)`` of a ``width × height`` view: the state under it, when it changes."""
        n = len(self.inputs.scrub)
        k = int(np.clip(np.floor(float(x) / float(width) * n), 0, n - 1))
        if k == self.index:
            return None
        self.index = k
        return SymbolChange(k, self.inputs.scrub[k])


class GestureSymboliser:
    """Webcam frames → wave gestures: left (-1), right (+1) or none (0, which requests the rest label)."""

    def __init__(self, inputs: ModelInputs):
        from .quantise import WaveGestureDetector

        self.inputs = inputs
        self.detector = WaveGestureDetector(mirror=True)   # a selfie-view webcam shows the user mirrored
        self.state: str | None = None

    def update(self, frame: np.ndarray) -> SymbolChange | None:
        """Add one webcam frame; the gesture change it makes (None: no change)."""
        state = self.detector.update(frame)
        if state == self.state:
            return None
        self.state = state
        label = self.inputs.requestable_or_none(state) if state is not None else self.inputs.rest
        return SymbolChange({"left": -1, "right": 1}.get(state, 0), label)


class AudioSymboliser:
    """Microphone audio → audio classes, by the face model's codebook and :class:`~.codebook.AudioVoter`."""

    def __init__(self, inputs: ModelInputs, sample_rate: int):
        if inputs.codebook is None:
            raise MimicError("this model is not driven by audio (fit a landmark model with --audio)")
        from .codebook import AudioVoter
        from .mfcc import StreamingMfcc

        self.inputs = inputs
        self.sample_rate = int(sample_rate)
        self.mfcc = StreamingMfcc(self.sample_rate, inputs.mfcc_options)
        self.voter = AudioVoter(inputs.fps, 0, inputs.mfcc_options)
        self.audio_class: int | None = None
        self.frames = 0                       # MFCC frames computed

    def update(self, samples: np.ndarray) -> list[SymbolChange]:
        """Add mono samples in [-1, 1]; return the class changes of the video frames now decided."""
        feats = self.mfcc.accept(samples)
        if not len(feats):
            return []
        self.frames += len(feats)
        out = []
        for cls in self.voter.accept(self.inputs.codebook.predict(feats)).tolist():
            if cls != self.audio_class:
                self.audio_class = cls
                out.append(SymbolChange(cls, self.inputs.requestable_or_none(self.inputs.audio_names[cls])))
        return out
