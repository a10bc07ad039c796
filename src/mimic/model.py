"""MotionModel: the MIMiC pipeline composed from its stages (paper Fig. 2).

``fit``: frames → PCA pose space (+ velocity) → k-medoids cut points →
pose PDF at the cut points → Markov matrix → P(cluster | symbol).
``synthesize``: planner → :class:`~mimic.timeline.Timeline`.
``render``: the frame set's own adapter writes the timeline from the
original frames.  ``save`` / ``load``: :mod:`mimic.modelfile`.
"""
from __future__ import annotations

import inspect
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
from .ops.parallel import LocalMapper
from .params import PARAMS, check_option, defaults, output_frames, validate
from .params import blend_frames as blend_frames_of
from .planner import Planner
from .posespace import PoseSpace
from .resources import require_memory
from .segmentation import Segmentation, segment, smoothness_budget
from .timeline import Timeline
from .transitions import transition_matrix

__all__ = ["MotionModel"]

#: Bytes a timeline and the planner's buffers take per output frame (an upper bound; for the memory guard).
TIMELINE_BYTES_PER_FRAME = 160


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
        The fitted PCA (eq. 1).  After loading a model of wide frames (video)
        its ``components_`` is None: the basis is not stored (a refit
        recomputes it) since synthesis and rendering never use it.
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
    fps_, format_, labels_, label_names_, clip_starts_, clip_stops_, clip_names_, speed_, contacts_,
    contact_names_, source_, source_meta_, n_features_
        The frame set's bookkeeping (``contacts_``: uint8 per frame and contact joint, or None) and the
        adapter's source payload.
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
    def fit(self, fs: FrameSet, progress=None, client=None) -> "MotionModel":
        """Fit the model to a frame set. Returns self.

        ``progress(stage, done=None, total=None)`` is told each stage as it starts
        (``progress(stage)``) and, in stages that run independent tasks, each time one
        completes (``progress(stage, done, total)``); it never changes the result.
        With a Dask ``client`` (:mod:`mimic.distributed`) the independent tasks run on
        its workers and the model is the same as a serial fit's.
        """
        if client is None:
            mapper, X = LocalMapper(), fs.features
        else:
            from .distributed import DaskMapper

            mapper = DaskMapper(client)
            X = mapper.blocks_of(fs.features, fs.clip_starts)
        try:
            return self._fit(fs, progress, mapper, X)
        finally:
            mapper.on_task = None
            mapper.forget()         # a cluster lets go of what was shared for the fit

    def _fit(self, fs: FrameSet, progress, mapper, X) -> "MotionModel":
        def say(stage: str) -> None:      # a stage starts: its tasks report to progress under its name
            if progress is not None:
                # a stage may run several maps (the passes of a randomized PCA): their counts add up, so the
                # count never goes back, and from the second pass on the total is not known (None)
                seen = {"done": 0, "last": 0, "passes": 0}

                def tick(done: int, total: int) -> None:
                    if done == 0:
                        seen["done"] += seen["last"]
                        seen["passes"] += 1
                    seen["last"] = total
                    progress(stage, seen["done"] + done, seen["done"] + total if seen["passes"] == 1 else None)
                mapper.on_task = tick
                progress(stage)
        say("PCA pose space")
        pca = PoseSpace(energy=self.energy, random_state=self.seed).fit(X, mapper, fs.clip_starts)
        Y = pca.transform(X, mapper, fs.clip_starts)
        Z, vscale = augment_with_velocity(Y, fs.clip_starts, fs.clip_stops, self.velocity_weight)
        blend_frames = blend_frames_of(self.blend_s, fs.fps)
        budget = smoothness_budget(Z, fs.clip_starts, fs.clip_stops, blend_frames) if self.theta == "auto" else None
        seg = segment(Z, fs.clip_starts, fs.clip_stops, fs.labels, fps=fs.fps, n_medoids=self.medoids,
                      theta=self.theta, seed=self.seed, min_gap=blend_frames + 2,
                      min_cluster_size=self.min_cluster_size, target_segment_s=self.target_segment_s,
                      max_reach_s=self.max_reach_s, min_hold=self.min_hold, max_jump=budget, progress=say, mapper=mapper)
        say("pose-space PDF at cut points")
        dens = PoseDensity(alpha=self.alpha, tolerance=self.pdf_tolerance).fit(Z)
        cut_logp = dens.log_pdf_excluding(seg.cut_frames, fs.clip_of(), int(round(self.pdf_exclude_s * fs.fps)),
                                          query_groups=seg.cut_cluster, mapper=mapper)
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
        self.n_features_ = fs.n_features
        self.labels_ = fs.labels
        self.label_names_ = list(fs.label_names)
        self.clip_starts_ = fs.clip_starts
        self.clip_stops_ = fs.clip_stops
        self.clip_names_ = list(fs.clip_names)
        self.speed_ = fs.speed
        self.contacts_ = None if fs.contacts is None else fs.contacts.astype(np.uint8)
        self.contact_names_ = list(fs.contact_names) if fs.contacts is not None else []
        self.source_ = dict(fs.source)
        self.source_meta_ = dict(fs.source_meta)
        self._planner = None
        # bytes the client sent to and received from a cluster's workers (not saved with the model)
        self.fit_traffic_ = getattr(mapper, "traffic", None)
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
            self._density = PoseDensity(alpha=self.alpha, tolerance=self.pdf_tolerance).fit(self.Z_)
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
                     self.labels_, self.clip_starts_, self.clip_stops_, self._warp_speed(),
                     lookahead=lookahead or self.lookahead, blend_frames=self.blend_frames_,
                     **{"pdf_weight": self.pdf_exponent(), "goal_tau": self.goal_tau_s * self.fps_,
                        "waypoint_cut": seg.waypoint_cut, "exit_margin": 0.5 * self.fps_,
                        "share_weight": self.share_weight, **overrides})
        if default:
            self._planner = pl
        return pl

    def _warp_speed(self):
        """The per-frame speed the planner's velocity interpolation (§IX-A) warps playback with.

        Only a crossfade needs it (two streams moving at different speeds are mixed); an inertialized
        transition carries the old stream's velocity over and lets it decay, so the new stream plays at
        its own rate.
        """
        return self.speed_ if self.transition == "crossfade" else None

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

    def read_timeline(self, path) -> Timeline:
        """A timeline CSV written for this model (``mimic synth --timeline``), checked against the model's
        labels, clips and contact joints."""
        self._check()
        return Timeline.from_csv(path, fps=self.fps_, label_names=self.label_names_, clip_names=self.clip_names_,
                                 clip_starts=self.clip_starts_, clip_stops=self.clip_stops_,
                                 contact_names=self.contact_names_)

    def synthesize(self, seconds: float, commands: list[tuple[float, str]] | None = None, seed: int = 0,
                   lookahead: int | None = None, planner: Planner | None = None, strict: bool = True,
                   max_seconds: float | None = None, loop: bool = False) -> Timeline:
        """Synthesize ``seconds`` of motion; ``commands`` are ``(time_s, label)`` pairs.

        ``seconds`` may not exceed ``max_seconds`` (default 3600, :data:`mimic.params.OPTIONS`), and
        the output must fit in memory.  A command must fall inside the output, and on an output frame of its
        own.  With ``strict=False``
        a command whose label is unknown or has no cut point becomes "no command" (-1) instead of an
        error (audio classes that never fell on a cut point during training), and commands after the
        end are dropped.

        With ``loop=True`` the result is a seamless loop (:meth:`~mimic.planner.Planner.loop`): its last
        frame leads to its first through a real transition.  Its length is the nearest one the
        cut-point graph allows (a warning says so when it differs); no commands; not for motion
        capture, whose root travels on and would jump at the wrap.
        """
        self._check()
        n = output_frames(seconds, self.fps_, max_seconds)
        require_memory(n * TIMELINE_BYTES_PER_FRAME, f"{n} output frames",
                       "ask for fewer seconds")
        seed = check_option("seed", seed)
        if lookahead is not None:
            lookahead = check_option("lookahead", lookahead)
        cmds = []
        at: dict[int, tuple[float, str]] = {}          # output frame -> the command on it
        for t, name in commands or []:
            t = check_option("command_time", t)
            f = int(round(t * self.fps_))
            if f >= n:
                if not strict:
                    continue
                raise MimicError(f"the command {name}@{t:g} comes after the end of the output ({n / self.fps_:g} s)")
            if strict and f in at:                    # the later one would silently replace the earlier
                raise MimicError(f"the commands {at[f][1]}@{at[f][0]:g} and {name}@{t:g} fall on the same output "
                                 "frame; give each command a time of its own")
            at[f] = (t, name)
            if strict:
                lid = self.label_id(name)
            else:
                lid = self.label_names_.index(name) if name in self.label_names_ else -1
                lid = lid if lid >= 0 and np.any(self.symbol_probs_[lid] > 0) else -1
            cmds.append((f, lid))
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
        tl = Timeline(fps=self.fps_, label_names=self.label_names_, clip_names=self.clip_names_,
                      clip_starts=self.clip_starts_, clip_stops=self.clip_stops_, **out)
        return tl.with_contacts(self.contact_table(), self.contact_names_)

    def source(self) -> Source:
        """The adapter's source payload with the clip layout (what rendering needs)."""
        self._check()
        return Source(self.format_, self.fps_, self.source_, self.source_meta_, self.clip_starts_,
                      self.clip_stops_, self.clip_names_, self.transition, self.contact_table(), self.blend_frames_)

    def contact_table(self) -> np.ndarray | None:
        """Contacts per source frame (n_frames, n_contacts) bool, or None."""
        c = getattr(self, "contacts_", None)
        return None if c is None else np.asarray(c, dtype=bool)

    def render(self, timeline: Timeline, out: str | Path, progress=None, **options) -> None:
        """Write ``timeline`` with this model's format adapter (the suffix must be one it writes).

        ``progress(stage, done=None, total=None)`` is told the rendering and writing stages and
        the frames (or parts) done so far; it never changes the bytes written.
        """
        ad = self.output_adapter(out)
        src = self.source()
        require_memory(len(timeline) * ad.render_bytes_per_frame(src), f"rendering {len(timeline)} frames",
                       "ask for fewer seconds")
        ad.render(src, timeline, Path(out), progress=progress, **options)

    def output_adapter(self, out: str | Path):
        """The adapter that renders this model to ``out`` (MimicError if it cannot write that suffix)."""
        from .formats.registry import adapter_for_name

        # the model's own adapter decides: two formats may share an output suffix (.mp4: video, landmarks)
        self._check()
        ad = adapter_for_name(self.format_)
        if Path(out).suffix.lower() not in ad.output_suffixes:
            raise MimicError(f"{out}: a {self.format_} model renders to {', '.join(ad.output_suffixes)}, "
                             f"not {Path(out).suffix or 'a file without a suffix'}")
        return ad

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
            "energy": self.energy, "alpha": self.alpha, "pdf_tolerance": self.pdf_tolerance,
            "velocity_weight": self.velocity_weight,
            "medoids": int(seg.n_medoids), "medoids_auto": isinstance(self.medoids, str),
            "clusters": int(seg.n_clusters),
            "theta": float(seg.theta), "theta_auto": isinstance(self.theta, str), "theta_abs": float(seg.theta_abs),
            "cut_points": int(len(seg.cut_frames)), "subsequences": int(sub.size),
            "playable_subsequences": int(len(pl.t_start)),
            "mean_subsequence_s": float(lengths.mean() / self.fps_) if sub.size else 0.0,
            "labels": {n: int((self.labels_ == i).sum()) for i, n in enumerate(self.label_names_)},
            "worst_wait_s": self._worst_wait(pl), "unreachable_labels": self._unreachable(pl),
            "lookahead": self.lookahead, "blend_frames": self.blend_frames_,
            "seed": self.seed, "segmentation": seg.report, "source": self._describe_source(),
        }

    def _describe_source(self) -> dict:
        """The adapter's own account of the source (BVH: travel joint, up axis, feet)."""
        from .formats.registry import adapter_for_name

        try:
            return adapter_for_name(self.format_).describe(self.source_meta_)
        except MimicError:
            return {}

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

    def _unreachable(self, pl: Planner) -> dict:
        """Labels that cannot be requested from every state of the walk: per label the best wait (s, the
        shortest route from the best-placed subsequence; None: never) and the share of subsequence starts
        it can be reached from.  Under the smoothness budget of the automatic θ, reachability is secondary."""
        out = {}
        for i, name in enumerate(self.label_names_):
            if not np.any(self.symbol_probs_[i] > 0):
                out[name] = {"best_wait_s": None, "reachable_from": 0.0, "why": "no cut point shows it"}
                continue
            g = pl.goal_time(i)
            if np.all(np.isfinite(g)):
                continue
            fin = g[np.isfinite(g)]
            states = "any" if fin.size == 0 else "every"
            out[name] = {"best_wait_s": round(float(fin.min() / self.fps_), 3) if fin.size else None,
                         "reachable_from": round(float(np.isfinite(g).mean()), 3),
                         "why": (f"not reachable from {states} state within the smoothness budget"
                                 if isinstance(self.theta, str) else f"not reachable from {states} state at this theta")}
        return out

    # -- persistence ---------------------------------------------------------------
    def save(self, path: str | Path, reference_sources: bool = False) -> None:
        """Write the model to one ``.npz`` file, atomically (:mod:`mimic.modelfile`).

        ``reference_sources``: store the input files' paths and hashes instead of their content
        (video models; loading then needs the files, unchanged).
        """
        self._check()
        modelfile.save(self, path, reference_sources=reference_sources)

    @classmethod
    def load(cls, path: str | Path) -> "MotionModel":
        """Read a model written by :meth:`save`, checked against the schema first (never unpickles)."""
        meta, arrays, source = modelfile.load(path)
        m = cls(**meta["params"])
        m.pose_space_ = PoseSpace(energy=m.energy, random_state=m.seed)
        m.segmentation_ = object.__new__(Segmentation)
        m.speed_ = None
        m.contacts_ = None
        m.pose_space_.components_ = None         # not stored for wide (video) frames: modelfile.WIDE_FEATURES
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
