"""MotionModel: the MIMiC pipeline composed from its stages (paper Fig. 2).

``fit``: frames → PCA pose space (+ velocity) → k-medoids cut points →
pose PDF at the cut points → Markov matrix → P(cluster | symbol).
``synthesize``: planner → :class:`~mimic.timeline.Timeline`.
``render``: the frame set's own adapter writes the timeline from the
original frames.  ``save`` / ``load``: :mod:`mimic.modelfile`.
"""
from __future__ import annotations

import inspect
import math
from pathlib import Path

import numpy as np

from . import modelfile
from .control import symbol_cluster_probs
from .cutgraph import subsequences
from .density import PoseDensity
from .dynamics import augment_with_velocity
from .errors import MimicError, warn
from .formats.base import Source
from .frames import FrameSet
from .params import PARAMS, defaults, validate
from .planner import Planner
from .posespace import PoseSpace
from .segmentation import Segmentation, segment
from .timeline import Timeline
from .transitions import transition_matrix

__all__ = ["MotionModel"]


class MotionModel:
    """The MIMiC motion model plus the multimodal controller's tables.

    Parameters
    ----------
    **params
        Keyword parameters of :data:`mimic.params.PARAMS` (``energy``,
        ``alpha``, ``medoids``, ``theta``, ``seed`` …); the defaults follow the
        paper where it gives one.  They are checked here, at construction.

    Attributes (after :meth:`fit` or :meth:`load`)
    ----------------------------------------------
    pose_space_ : PoseSpace
        The fitted PCA (eq. 1).
    segmentation_ : Segmentation
        Medoids, cut points and clusters (§VII-A).
    density_ : PoseDensity
        The pose PDF over ``Z_`` (rebuilt on first use after ``load``).
    Z_ : ndarray of shape (n_frames, d')
        Pose space: PCA coordinates plus scaled velocity.
    velocity_scale_ : float
    cut_logp_ : ndarray of shape (n_cut,)
        log P′ at each cut point.
    transition_ : ndarray of shape (n_clusters, n_clusters)
    symbol_probs_ : ndarray of shape (n_labels, n_clusters)
    blend_frames_ : int
    fps_, format_, labels_, label_names_, clip_starts_, clip_stops_, clip_names_, speed_, source_,
    source_meta_, n_features_
        The frame set's bookkeeping and the adapter's source payload.
    """

    def __init__(self, **params):
        self.set_params(**{**defaults(), **params})

    def get_params(self) -> dict:
        """The parameters, in :data:`~mimic.params.PARAMS` order."""
        return {name: getattr(self, name) for name in PARAMS}

    def set_params(self, **params) -> "MotionModel":
        """Check and set parameters (see :data:`~mimic.params.PARAMS`)."""
        for name, value in validate(params).items():
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        changed = {k: v for k, v in self.get_params().items() if v != PARAMS[k].default}
        return "MotionModel(" + ", ".join(f"{k}={v!r}" for k, v in changed.items()) + ")"

    # -- fitting -----------------------------------------------------------------
    def fit(self, fs: FrameSet, progress=None) -> "MotionModel":
        """Fit the model to a frame set; ``progress(message)`` is told each stage. Returns self."""
        say = progress or (lambda msg: None)
        say("PCA pose space")
        pca = PoseSpace(energy=self.energy, random_state=self.seed).fit(fs.features)
        Y = pca.transform(fs.features)
        Z, vscale = augment_with_velocity(Y, fs.clip_starts, fs.clip_stops, self.velocity_weight)
        blend_frames = int(round(self.blend_s * fs.fps))
        seg = segment(Z, fs.clip_starts, fs.clip_stops, fs.labels, fps=fs.fps, n_medoids=self.medoids,
                      theta=self.theta, seed=self.seed, min_gap=blend_frames + 2,
                      min_cluster_size=self.min_cluster_size, target_segment_s=self.target_segment_s,
                      max_reach_s=self.max_reach_s, progress=say)
        say("pose-space PDF at cut points")
        dens = PoseDensity(alpha=self.alpha, n_neighbours=self.neighbours).fit(Z)
        cut_logp = dens.log_pdf_excluding(seg.cut_frames, fs.clip_of(), int(round(self.pdf_exclude_s * fs.fps)))
        say("transition matrix")
        P = transition_matrix(seg.cut_cluster, seg.cut_frames, fs.clip_starts, seg.n_clusters, self.nominal)
        W = symbol_cluster_probs(fs.labels[seg.cut_frames], seg.cut_cluster, len(fs.label_names), seg.n_clusters)

        self.pose_space_ = pca
        self.segmentation_ = seg
        self._density = dens
        self.Z_ = Z
        self.velocity_scale_ = float(vscale)
        self.cut_logp_ = cut_logp
        self.transition_ = P
        self.symbol_probs_ = W
        self.blend_frames_ = blend_frames
        self.fps_ = float(fs.fps)
        self.format_ = fs.format
        self.n_features_ = int(fs.features.shape[1])
        self.labels_ = fs.labels
        self.label_names_ = list(fs.label_names)
        self.clip_starts_ = fs.clip_starts
        self.clip_stops_ = fs.clip_stops
        self.clip_names_ = list(fs.clip_names)
        self.speed_ = fs.speed
        self.source_ = dict(fs.source)
        self.source_meta_ = dict(fs.source_meta)
        self._planner = None
        say("planner tables")
        self.planner()
        return self

    def _check(self) -> None:
        if not hasattr(self, "segmentation_"):
            raise MimicError("the motion model is not fitted; call fit() or load() first")

    @property
    def density_(self) -> PoseDensity:
        """The pose-space PDF (kept from ``fit``; rebuilt from ``Z_`` on first use after ``load``)."""
        self._check()
        if getattr(self, "_density", None) is None:
            self._density = PoseDensity(alpha=self.alpha, n_neighbours=self.neighbours).fit(self.Z_)
        return self._density

    # -- generation --------------------------------------------------------------
    def planner(self, lookahead: int | None = None, **overrides) -> Planner:
        """The planner over this model's tables (cached for the default settings).

        ``overrides`` are :class:`~mimic.planner.Planner` keyword arguments
        (ablations: ``use_pdf=False`` …).
        """
        self._check()
        default = not overrides and lookahead is None
        if default and getattr(self, "_planner", None) is not None:
            return self._planner
        seg = self.segmentation_
        pl = Planner(seg.cut_frames, seg.cut_cluster, self.cut_logp_, self.transition_, self.symbol_probs_,
                     self.labels_, self.clip_starts_, self.clip_stops_, self.speed_,
                     lookahead=lookahead or self.lookahead, blend_frames=self.blend_frames_,
                     **{"pdf_weight": self.pdf_exponent(), "goal_tau": self.goal_tau_s * self.fps_,
                        "waypoint_cut": seg.waypoint_cut, "exit_margin": 0.5 * self.fps_, **overrides})
        if default:
            self._planner = pl
        return pl

    def pdf_exponent(self) -> float:
        """Exponent β on P′ in φ = P(Cᶻ|C)·P′(z)^β·ω.

        A KDE's log density scales with the dimension: over the cut points of
        a 24-D pose space log P′ spans tens of nats, so β = 1 (the paper's
        literal eq. 5) makes the density decide every choice on its own and
        the stream becomes repetitive — what eq. 6 exists to avoid.  The
        default β = 1/d uses the per-dimension geometric-mean density.
        """
        return 1.0 / self.Z_.shape[1] if self.pdf_weight is None else float(self.pdf_weight)

    def label_id(self, name: str) -> int:
        """The id of a requestable label (MimicError if unknown or without a cut point)."""
        if name not in self.label_names_:
            raise MimicError(f"unknown label {name!r}; the model knows: {', '.join(self.label_names_)}")
        i = self.label_names_.index(name)
        if not np.any(self.symbol_probs_[i] > 0):
            raise MimicError(f"label {name!r} has no cut point in the model, so it cannot be requested")
        return i

    def synthesize(self, seconds: float, commands: list[tuple[float, str]] | None = None, seed: int = 0,
                   lookahead: int | None = None, planner: Planner | None = None, strict: bool = True,
                   loop: bool = False) -> Timeline:
        """Synthesize ``seconds`` of motion; ``commands`` are ``(time_s, label)`` pairs.

        With ``strict=False`` a command whose label is unknown or has no cut
        point becomes "no command" (-1) instead of an error (audio classes
        that never fell on a cut point during training).

        With ``loop=True`` the result is a seamless loop (:meth:`~mimic.planner.Planner.loop`): its last
        frame leads to its first through a real transition.  Its length is the nearest one the
        cut-point graph allows (a warning says so when it differs); no commands; not for motion
        capture, whose root travels on and would jump at the wrap.
        """
        self._check()
        if not (seconds > 0 and math.isfinite(seconds)):
            raise MimicError(f"seconds must be positive, got {seconds}")
        if lookahead is not None:
            lookahead = PARAMS["lookahead"].check(lookahead)
        n = max(1, int(round(seconds * self.fps_)))
        cmds = []
        for t, name in commands or []:
            if not (t >= 0 and math.isfinite(t)):
                raise MimicError(f"command time must be >= 0, got {t}")
            if strict:
                lid = self.label_id(name)
            else:
                lid = self.label_names_.index(name) if name in self.label_names_ else -1
                lid = lid if lid >= 0 and np.any(self.symbol_probs_[lid] > 0) else -1
            cmds.append((int(round(t * self.fps_)), lid))
        pl = planner or self.planner(lookahead=lookahead)
        if loop:
            if cmds:
                raise MimicError("a loop plays on its own: give no commands with it")
            if self.format_ == "bvh":
                raise MimicError("loops are for video and face models: motion capture walks on, so its "
                                 "root would jump back at the wrap")
            out = pl.loop(n, seed=seed, lookahead=lookahead)
            if len(out["pos"]) != n:
                warn(f"no loop of exactly {n} frames exists in this model; the loop has {len(out['pos'])} "
                     f"frames ({len(out['pos']) / self.fps_:.2f} s)")
        else:
            out = pl.synthesize(n, cmds, seed=seed)
        return Timeline(fps=self.fps_, label_names=self.label_names_, clip_names=self.clip_names_,
                        clip_starts=self.clip_starts_, clip_stops=self.clip_stops_, **out)

    def source(self) -> Source:
        """The adapter's source payload with the clip layout (what rendering needs)."""
        self._check()
        return Source(self.format_, self.fps_, self.source_, self.source_meta_, self.clip_starts_,
                      self.clip_stops_, self.clip_names_)

    def render(self, timeline: Timeline, out: str | Path, **options) -> None:
        """Write ``timeline`` with this model's format adapter (the suffix must be one it writes)."""
        from .formats.registry import adapter_for_name

        # the model's own adapter decides: two formats may share an output suffix (.mp4: video, landmarks)
        ad = adapter_for_name(self.format_)
        if Path(out).suffix.lower() not in ad.output_suffixes:
            raise MimicError(f"{out}: a {self.format_} model renders to {', '.join(ad.output_suffixes)}, not {Path(out).suffix}")
        ad.render(self.source(), timeline, Path(out), **options)

    # -- inspection --------------------------------------------------------------
    def info(self) -> dict:
        """Parameters and statistics of the fitted model (JSON-able; ``mimic info``)."""
        self._check()
        seg = self.segmentation_
        sub = subsequences(seg.cut_frames, self.clip_starts_)
        lengths = seg.cut_frames[sub + 1] - seg.cut_frames[sub]
        pl = self.planner()
        return {
            "format": self.format_, "format_version": modelfile.FORMAT_VERSION,
            "frames": int(len(self.labels_)), "fps": self.fps_, "clips": self.clip_names_,
            "features": self.n_features_, "dims_kept": int(self.pose_space_.n_components_),
            "pose_space_dims": int(self.Z_.shape[1]),
            "energy": self.energy, "alpha": self.alpha, "neighbours": self.neighbours,
            "velocity_weight": self.velocity_weight,
            "medoids": int(seg.n_medoids), "medoids_auto": isinstance(self.medoids, str),
            "clusters": int(seg.n_clusters),
            "theta": float(seg.theta), "theta_auto": isinstance(self.theta, str), "theta_abs": float(seg.theta_abs),
            "cut_points": int(len(seg.cut_frames)), "subsequences": int(sub.size),
            "playable_subsequences": int(len(pl.t_start)),
            "mean_subsequence_s": float(lengths.mean() / self.fps_) if sub.size else 0.0,
            "labels": {n: int((self.labels_ == i).sum()) for i, n in enumerate(self.label_names_)},
            "worst_wait_s": self._worst_wait(pl),
            "lookahead": self.lookahead, "blend_frames": self.blend_frames_,
            "seed": self.seed, "segmentation": seg.report,
        }

    def _worst_wait(self, pl: Planner) -> dict:
        """Per label: the longest playing time from any subsequence start until that label can show.

        An upper bound on command latency along the shortest route, before
        waypoint exits shorten it (None: not reachable from every subsequence).
        """
        out = {}
        for i, name in enumerate(self.label_names_):
            if np.any(self.symbol_probs_[i] > 0):
                g = pl.goal_time(i)
                out[name] = round(float(g.max() / self.fps_), 3) if np.all(np.isfinite(g)) else None
        return out

    # -- persistence ---------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write the model to one ``.npz`` file, atomically (:mod:`mimic.modelfile`)."""
        self._check()
        modelfile.save(self, path)

    @classmethod
    def load(cls, path: str | Path) -> "MotionModel":
        """Read a model written by :meth:`save`, checked against the schema first (never unpickles)."""
        meta, arrays, source = modelfile.load(path)
        m = cls(**meta["params"])
        m.pose_space_ = PoseSpace(energy=m.energy, random_state=m.seed)
        m.segmentation_ = object.__new__(Segmentation)
        m.speed_ = None
        values = {a.attr: arrays[a.key] for a in modelfile.ARRAYS if a.key in arrays}
        values.update({s.attr: meta[s.key] for s in modelfile.META if s.key != "params"})
        for attr, v in values.items():
            *parents, last = attr.split(".")
            obj = m
            for part in parents:
                obj = getattr(obj, part)
            setattr(obj, last, v)
        m.source_ = source
        m._density = None
        m._planner = None
        return m


MotionModel.__init__.__signature__ = inspect.Signature(
    [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    + [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=p.default) for name, p in PARAMS.items()])
