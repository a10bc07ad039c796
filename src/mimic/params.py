"""The numeric parameters and options: one table of every one's default, rule and meaning.

:class:`~mimic.model.MotionModel`'s keyword parameters, ``mimic fit``'s
options (their defaults, help and checks) and the ``params`` record of a
model file all come from :data:`PARAMS`; :func:`validate` is the one place
that checks them, with the same wording for the CLI (which names the
option) and the Python API (which names the keyword).

:data:`OPTIONS` does the same for every other number a command or a library
call takes (``seconds``, ``fps``, ``size``, ``max_seconds``, ``port`` …):
:func:`check_option` is their one check.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import MimicError
from .planner import MAX_LOOKAHEAD

__all__ = ["Param", "PARAMS", "OPTIONS", "defaults", "validate", "check_option", "output_frames"]


@dataclass(frozen=True)
class Param:
    """One fit parameter.

    ``kind`` is ``float`` or ``int`` (whole numbers only); values must be
    finite and lie in ``[low, high]`` (``low_open`` / ``high_open`` exclude
    the bound).  ``auto`` also accepts the string ``"auto"``, ``optional``
    also accepts None.  ``kind`` ``str`` takes one of ``choices``.  ``flag``
    is the ``mimic fit`` option.
    """

    name: str
    default: object
    kind: type
    help: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    auto: bool = False
    optional: bool = False
    flag: str = ""
    choices: tuple = ()

    @property
    def option(self) -> str:
        """The command-line option, e.g. ``--velocity-weight``."""
        return self.flag or "--" + self.name.replace("_", "-")

    def rule(self) -> str:
        """The rule in words: ``a number in (0, 1]``, ``a whole number >= 1 or 'auto'`` …"""
        if self.kind is str:
            return "one of " + ", ".join(self.choices)
        what = "a whole number" if self.kind is int else "a number"
        lo, hi = (None if b is None else f"{b:g}" if b != int(b) or abs(b) < 1e6 else str(int(b))
                  for b in (self.low, self.high))
        if lo is not None and hi is not None:
            what += f" in {'(' if self.low_open else '['}{lo}, {hi}{')' if self.high_open else ']'}"
        elif lo is not None:
            what += f" {'>' if self.low_open else '>='} {lo}"
        elif hi is not None:
            what += f" {'<' if self.high_open else '<='} {hi}"
        if self.auto:
            what += " or 'auto'"
        return what

    def check(self, value, label: str | None = None):
        """The value, normalised (``"AUTO"`` → ``"auto"``, ``"3"`` → 3), or a MimicError naming ``label``."""
        label = label or self.name
        if value is None and self.optional:
            return None
        if self.kind is str:
            v = value.strip().lower() if isinstance(value, str) else None
            if v not in self.choices:
                raise MimicError(f"{label} must be {self.rule()}, got {value!r}")
            return v
        if isinstance(value, str):
            s = value.strip()
            if self.auto and s.lower() == "auto":
                return "auto"
            try:
                value = self.kind(s)
            except ValueError:
                try:
                    value = float(s) if self.kind is int else value
                except ValueError:
                    pass
        bad = f"{label} must be {self.rule()}, got {value!r}"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise MimicError(bad)
        v = float(value)
        if not math.isfinite(v):
            raise MimicError(bad)
        if self.kind is int:
            if v != int(v):
                raise MimicError(bad)
            value = int(v)
        else:
            value = v
        lo, hi = self.low, self.high
        if lo is not None and (v < lo or (self.low_open and v == lo)):
            raise MimicError(bad)
        if hi is not None and (v > hi or (self.high_open and v == hi)):
            raise MimicError(bad)
        return value


PARAMS: dict[str, Param] = {p.name: p for p in (
    Param("energy", 0.95, float, "Share of the pose variance the PCA pose space keeps (§V).",
          low=0, high=1, low_open=True),
    Param("alpha", 0.25, float, "Kernel width factor α of the pose PDF: σ_i = α√λ_i (§VI).", low=0, low_open=True),
    Param("pdf_tolerance", 0.0, float, "Largest change of log P′ (nats) the pose PDF may make by leaving far "
          "kernels out; 0: exact (eq. 2).", low=0, high=1),
    Param("medoids", "auto", int, "Number of k-medoids Nc, or 'auto'.", low=2, auto=True),
    Param("theta", "auto", float, "Cut-point threshold relative to the pose space's rms radius, or 'auto'.",
          low=0, low_open=True, auto=True),
    Param("velocity_weight", 0.5, float, "Weight of pose velocity in the pose space (0: the paper's pose-only space).",
          low=0),
    Param("nominal", 0.01, float, "Added to every transition count before normalising (§VII-B).", low=0, low_open=True),
    Param("lookahead", 3, int, "Trellis lookahead m (§VII-D).", low=1, high=MAX_LOOKAHEAD),
    Param("blend_s", 0.2, float, "Length of a blended transition in seconds.", low=0, flag="--blend"),
    Param("transition", "inertialize", str, "How a transition is rendered: the offset between the old and the new "
          "stream decays to zero over the blend (inertialize), or the two streams are mixed (crossfade, the "
          "paper's).", choices=("inertialize", "crossfade")),
    Param("pdf_exclude_s", 0.25, float, "P′ at a cut point leaves out its own pass within ± this many seconds.",
          low=0),
    Param("target_segment_s", 0.5, float, "Automatic Nc aims at this mean subsequence duration (s).",
          low=0, low_open=True),
    Param("max_reach_s", 3.0, float, "Automatic θ: every label reachable within this playing time (s).",
          low=0, low_open=True),
    Param("min_hold", 0.5, float, "Automatic θ: of the subsequences showing a label, at least this share lie on "
          "a loop of subsequences that all show it, so a held command keeps being met (0: off).", low=0, high=1),
    Param("goal_tau_s", 0.25, float, "Under a command, routes to the goal are preferred by exp(-time / this) (s).",
          low=0, low_open=True),
    Param("share_weight", 3.0, float, "Under a command, of the subsequences that show the label (at their middle "
          "frame) the ones whose frames show it throughout are preferred: by their share of such frames to this "
          "power (0: off).", low=0),
    Param("min_cluster_size", 2, int, "Clusters with fewer cut points are pruned.", low=1),
    Param("pdf_weight", None, float, "Exponent β on P′ in φ; default 1/d (per-dimension density), 1 = the paper's "
          "eq. 5.", low=0, optional=True),
    Param("seed", 0, int, "Random seed of every stochastic step of the fit.", low=0, high=2 ** 32 - 1),
)}


def defaults() -> dict:
    """Every parameter at its default, in table order."""
    return {name: p.default for name, p in PARAMS.items()}


def validate(values: dict, cli: bool = False) -> dict:
    """Check and normalise parameter values (unknown names are errors).

    With ``cli=True`` messages name the ``mimic fit`` option instead of the keyword.
    """
    unknown = [k for k in values if k not in PARAMS]
    if unknown:
        raise MimicError(f"unknown parameter {unknown[0]!r} (known: {', '.join(PARAMS)})")
    return {k: PARAMS[k].check(v, PARAMS[k].option if cli else k) for k, v in values.items()}


#: The numbers commands and library calls take besides the fit parameters (the CLI option is ``flag``
#: or ``--name-with-dashes``).  Checked by :func:`check_option`, in the library and in the CLI alike.
OPTIONS: dict[str, Param] = {p.name: p for p in (
    Param("seconds", None, float, "Length of the output in seconds.", low=0, low_open=True),
    Param("max_seconds", 3600.0, float, "Longest output a command writes, in seconds (raise it for longer runs).",
          low=0, low_open=True),
    Param("fps", None, float, "Frame rate in frames per second.", low=0, high=1000, low_open=True, optional=True),
    Param("size", None, int, "Side of a video frame in pixels (--size WIDTHxHEIGHT).", low=2, high=8192),
    Param("command_time", None, float, "Time of a --command LABEL@SECONDS, seconds from the start.", low=0,
          flag="--command"),
    Param("audio_classes", 25, int, "Audio classes Ns (k-means over the MFCC frames) with --audio.", low=2,
          high=1000),
    Param("lookahead", None, int, PARAMS["lookahead"].help, low=1, high=MAX_LOOKAHEAD, optional=True),
    Param("seed", 0, int, "Random seed.", low=0, high=2 ** 32 - 1),
    Param("port", 8765, int, "Port to listen on (0: any free port).", low=0, high=65535),
    Param("max_sessions", 16, int, "Most viewer sessions served at once.", low=1, high=1024),
)}


def check_option(name: str, value, cli: bool = False):
    """Check one option of :data:`OPTIONS` (messages name ``--the-option`` with ``cli=True``)."""
    p = OPTIONS[name]
    return p.check(value, p.option if cli else name)


def blend_frames(blend_s: float, fps: float) -> int:
    """Frames of a blended transition: ``blend_s`` seconds at ``fps`` (the model's ``blend_frames_``)."""
    return int(round(blend_s * fps))


def output_frames(seconds: float, fps: float, max_seconds: float | None = None, cli: bool = False) -> int:
    """Output frames of ``seconds`` at ``fps``, refusing more than ``max_seconds`` (default 3600)."""
    seconds = check_option("seconds", seconds, cli)
    limit = check_option("max_seconds", OPTIONS["max_seconds"].default if max_seconds is None else max_seconds, cli)
    if seconds > limit:
        opt = "--max-seconds" if cli else "max_seconds"
        raise MimicError(f"{'--seconds' if cli else 'seconds'} {seconds:g} is longer than the longest output "
                         f"allowed ({limit:g} s); raise it with {opt}")
    return max(1, int(round(seconds * fps)))
