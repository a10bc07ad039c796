"""MotionModel: the MIMiC pipeline composed from its stages (paper Fig. 2).

``fit``: frames → PCA pose space (+ velocity) → k-medoids cut points →
pose PDF at the cut points → Markov matrix → P(cluster | symbol).
``synthesize``: planner → :class:`~mimic.timeline.Timeline`.
``render``: the frame set's own adapter writes the timeline from the
original frames.

Model file: one ``.npz`` holding plain arrays and a JSON metadata record
(``meta_json``, UTF-8 bytes) with ``format_version``.  It is read with
``allow_pickle=False``.  The model carries the source payload its adapter
needs to render (for mocap: every channel of every source frame), so a
model file is self-contained.
"""
from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass, asdict
from pathlib import Path

import numpy as np

from .control import symbol_cluster_probs
from .density import PoseDensity
from .dynamics import augment_with_velocity
from .errors import MimicError
from .formats import Source, adapter_for_name, atomic_output
from .frames import FrameSet
from .planner import Planner
from .posespace import PoseSpace
from .segmentation import segment
from .timeline import Timeline

FORMAT_VERSION = 1


@dataclass
class FitParams:
    """Parameters of :meth:`MotionModel.fit` (defaults follow the paper where it gives one)."""

    energy: float = 0.95             # PCA energy kept (§V)
    alpha: float = 0.25              # kernel width factor (§VI)
    neighbours: int = 128            # Nn kernels per kd-tree query (eq. 4); see docs/benchmarks.md
    medoids: int | str = "auto"      # Nc, or "auto"
    theta: float | str = "auto"      # cut-point threshold relative to the pose space's rms radius
    velocity_weight: float = 0.5     # second-order term (0 = the paper's pose-only space)
    nominal: float = 0.01            # added to every transition count (§VII-B)
    lookahead: int = 3               # trellis levels m (§VII-D)
    blend_s: float = 0.2             # length of a blended transition, seconds
    pdf_exclude_s: float = 0.25      # P′ at a cut point leaves out its own pass within ± this time
    target_segment_s: float = 0.5    # automatic Nc aims at this mean subsequence duration
    max_reach_s: float = 3.0         # automatic θ: every label reachable within this playing time
    goal_tau_s: float = 0.25         # with a command, routes to the goal are preferred by exp(-time / this)
    min_cluster_size: int = 2        # sparser clusters are pruned
    pdf_weight: float | None = None  # exponent β on P′ in φ; None: 1/d (per-dimension density), 1.0 = paper
    seed: int = 0

    def validate(self) -> None:
        def bad(msg):
            raise MimicError(msg)
        if not (0 < self.energy <= 1):
            bad(f"--energy must be in (0, 1], got {self.energy}")
        if not (self.alpha > 0 and math.isfinite(self.alpha)):
            bad(f"--alpha must be positive, got {self.alpha}")
        if int(self.neighbours) < 1:
            bad(f"--neighbours must be >= 1, got {self.neighbours}")
        if int(self.lookahead) < 1 or int(self.lookahead) > 12:
            bad(f"--lookahead must be between 1 and 12, got {self.lookahead}")
        if self.velocity_weight < 0:
            bad(f"velocity weight must be >= 0, got {self.velocity_weight}")
        if not (self.nominal > 0):
            bad(f"nominal must be positive, got {self.nominal}")
        if self.pdf_weight is not None and not (self.pdf_weight >= 0):
            bad(f"pdf weight must be >= 0, got {self.pdf_weight}")
        if self.blend_s < 0:
            bad(f"blend time must be >= 0, got {self.blend_s}")
        if not isinstance(self.medoids, str) and int(self.medoids) < 2:
            bad(f"--medoids must be at least 2 or 'auto', got {self.medoids}")
        if not isinstance(self.theta, str) and not (float(self.theta) > 0):
            bad(f"--theta must be positive or 'auto', got {self.theta}")


class MotionModel:
    """The MIMiC motion model plus multimodal controller tables.

    Attributes (after ``fit`` or ``load``)
    --------------------------------------
    params_ : FitParams
    fps_ : float
    Z_ : ndarray (n_frames, d')      pose space (PCA coordinates + scaled velocity)
    n_components_ : int              PCA dimensions d kept
    cut_frames_, cut_cluster_, cut_logp_ : ndarray (K,)
    medoids_ : ndarray (Nc,)
    transition_ : ndarray (Nc, Nc)
    symbol_probs_ : ndarray (Ns, Nc)
    label_names_ : list[str]
    """

    def __init__(self, params: FitParams | None = None):
        self.params = params or FitParams()

    # -- fitting -----------------------------------------------------------------
    def fit(self, fs: FrameSet, progress=None) -> "MotionModel":
        p = self.params
        p.validate()
        say = progress or (lambda msg: None)
        say("PCA pose space")
        pca = PoseSpace(energy=p.energy, random_state=p.seed).fit(fs.features)
        Y = pca.transform(fs.features)
        Z, vscale = augment_with_velocity(Y, fs.clip_starts, fs.clip_stops, p.velocity_weight)
        blend_frames = int(round(p.blend_s * fs.fps))
        n_med = p.medoids if isinstance(p.medoids, str) else int(p.medoids)
        if not isinstance(n_med, str) and n_med >= fs.n_frames // 2:
            raise MimicError(f"--medoids {n_med} is too many for {fs.n_frames} frames (use fewer than {fs.n_frames // 2})")
        seg = segment(Z, fs.clip_starts, fs.clip_stops, fs.labels, fps=fs.fps, n_medoids=n_med,
                      theta=p.theta, seed=p.seed, min_gap=blend_frames + 2,
                      min_cluster_size=p.min_cluster_size, target_segment_s=p.target_segment_s,
                      max_reach_s=p.max_reach_s, progress=say)
        say("pose-space PDF at cut points")
        dens = PoseDensity(alpha=p.alpha, n_neighbours=p.neighbours).fit(Z)
        clip_of = fs.clip_of()
        cut_logp = dens.log_pdf_excluding(seg.cut_frames, clip_of, int(round(p.pdf_exclude_s * fs.fps)))
        say("transition matrix")
        from .transitions import transition_matrix
        P = transition_matrix(seg.cut_cluster, clip_of[seg.cut_frames], seg.n_clusters, p.nominal)
        W = symbol_cluster_probs(fs.labels[seg.cut_frames], seg.cut_cluster, len(fs.label_names), seg.n_clusters)

        self.fps_ = float(fs.fps)
        self.format_ = fs.format
        self.Z_ = Z
        self.n_components_ = int(pca.n_components_)
        self.pca_mean_ = pca.mean_.astype(np.float32)
        self.pca_components_ = pca.components_
        self.pca_variance_ = pca.explained_variance_
        self.pca_total_variance_ = float(pca.total_variance_)
        self.velocity_scale_ = float(vscale)
        self.n_features_ = int(fs.features.shape[1])
        self.medoids_ = seg.medoids
        self.cut_frames_ = seg.cut_frames
        self.cut_cluster_ = seg.cut_cluster
        self.cut_logp_ = cut_logp
        self.cut_dist_ = seg.cut_dist
        self.waypoint_cut_ = seg.waypoint_cut
        self.theta_ = seg.theta
        self.theta_abs_ = seg.theta_abs
        self.scale_ = seg.scale
        self.n_medoids_ = seg.n_medoids
        self.segmentation_report_ = seg.report
        self.transition_ = P
        self.symbol_probs_ = W
        self.labels_ = fs.labels
        self.label_names_ = list(fs.label_names)
        self.clip_starts_ = fs.clip_starts
        self.clip_stops_ = fs.clip_stops
        self.clip_names_ = list(fs.clip_names)
        self.speed_ = fs.speed
        self.source_ = dict(fs.source)
        self.source_meta_ = dict(fs.source_meta)
        self.blend_frames_ = blend_frames
        self._planner = None
        say("planner tables")
        self.planner()
        return self

    def _check(self) -> None:
        if not hasattr(self, "cut_frames_"):
            raise RuntimeError("MotionModel is not fitted; call fit() or load() first")

    # -- generation --------------------------------------------------------------
    def planner(self, lookahead: int | None = None, **overrides) -> Planner:
        """The planner over this model's tables (cached for default settings)."""
        self._check()
        if not overrides and lookahead is None and getattr(self, "_planner", None) is not None:
            return self._planner
        pl = Planner(self.cut_frames_, self.cut_cluster_, self.cut_logp_, self.transition_, self.symbol_probs_,
                     self.labels_, self.clip_starts_, self.clip_stops_, self.speed_,
                     lookahead=lookahead or self.params.lookahead, blend_frames=self.blend_frames_,
                     **{"pdf_weight": self.pdf_weight(), "goal_tau": self.params.goal_tau_s * self.fps_,
                        "waypoint_cut": self.waypoint_cut_, "exit_margin": 0.5 * self.fps_, **overrides})
        if not overrides and lookahead is None:
            self._planner = pl
        return pl

    def pdf_weight(self) -> float:
        """Exponent β on P′ in φ = P(Cᶻ|C)·P′(z)^β·ω.

        A KDE's log density scales with the dimension: over the cut points of
        a 24-D pose space log P′ spans tens of nats, so β = 1 (the paper's
        literal eq. 5) makes the density decide every choice on its own and
        the stream becomes repetitive — what eq. 6 exists to avoid.  The
        default β = 1/d uses the per-dimension geometric-mean density.
        """
        p = self.params.pdf_weight
        return 1.0 / self.Z_.shape[1] if p is None else float(p)

    def label_id(self, name: str) -> int:
        if name not in self.label_names_:
            raise MimicError(f"unknown label {name!r}; the model knows: {', '.join(self.label_names_)}")
        i = self.label_names_.index(name)
        if not np.any(self.symbol_probs_[i] > 0):
            raise MimicError(f"label {name!r} has no cut point in the model, so it cannot be requested")
        return i

    def synthesize(self, seconds: float, commands: list[tuple[float, str]] | None = None, seed: int = 0,
                   lookahead: int | None = None, planner: Planner | None = None, strict: bool = True) -> Timeline:
        """Synthesize ``seconds`` of motion; ``commands`` are ``(time_s, label)`` pairs.

        With ``strict=False`` a command whose label is unknown or has no cut
        point becomes "no command" (-1) instead of an error (audio classes
        that never fell on a cut point during training).
        """
        self._check()
        if not (seconds > 0 and math.isfinite(seconds)):
            raise MimicError(f"--seconds must be positive, got {seconds}")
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
        out = pl.synthesize(n, cmds, seed=seed)
        return Timeline(fps=self.fps_, label_names=self.label_names_, clip_names=self.clip_names_,
                        clip_starts=self.clip_starts_, clip_stops=self.clip_stops_, **out)

    def source(self) -> Source:
        self._check()
        return Source(self.format_, self.fps_, self.source_, self.source_meta_, self.clip_starts_,
                      self.clip_stops_, self.clip_names_)

    def render(self, timeline: Timeline, out: str | Path, **options) -> None:
        """Write ``timeline`` with this model's format adapter (suffix must match)."""
        # the model's own adapter decides: two formats may share an output suffix (.mp4: video, landmarks)
        ad = adapter_for_name(self.format_)
        if Path(out).suffix.lower() not in ad.output_suffixes:
            raise MimicError(f"{out}: a {self.format_} model renders to {', '.join(ad.output_suffixes)}, not {Path(out).suffix}")
        ad.render(self.source(), timeline, Path(out), **options)

    # -- inspection --------------------------------------------------------------
    def info(self) -> dict:
        self._check()
        lengths = np.diff(self.cut_frames_)
        same = np.searchsorted(self.clip_starts_, self.cut_frames_[1:], side="right") == \
            np.searchsorted(self.clip_starts_, self.cut_frames_[:-1], side="right")
        pl = self.planner()
        return {
            "format": self.format_, "format_version": FORMAT_VERSION,
            "frames": int(len(self.labels_)), "fps": self.fps_, "clips": self.clip_names_,
            "features": self.n_features_, "dims_kept": self.n_components_, "pose_space_dims": int(self.Z_.shape[1]),
            "energy": self.params.energy, "alpha": self.params.alpha, "neighbours": self.params.neighbours,
            "velocity_weight": self.params.velocity_weight,
            "medoids": self.n_medoids_, "medoids_auto": isinstance(self.params.medoids, str),
            "clusters": int(len(self.medoids_)),
            "theta": self.theta_, "theta_auto": isinstance(self.params.theta, str), "theta_abs": self.theta_abs_,
            "cut_points": int(len(self.cut_frames_)), "subsequences": int(same.sum()),
            "playable_subsequences": int(len(pl.t_start)),
            "mean_subsequence_s": float(lengths[same].mean() / self.fps_) if same.any() else 0.0,
            "labels": {n: int((self.labels_ == i).sum()) for i, n in enumerate(self.label_names_)},
            "worst_wait_s": self._worst_wait(pl),
            "lookahead": self.params.lookahead, "blend_frames": self.blend_frames_,
            "seed": self.params.seed, "segmentation": self.segmentation_report_,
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
    _ARRAYS = ("Z_", "pca_mean_", "pca_components_", "pca_variance_", "medoids_", "cut_frames_", "cut_cluster_",
               "cut_logp_", "cut_dist_", "waypoint_cut_", "transition_", "symbol_probs_", "labels_", "clip_starts_", "clip_stops_")

    def save(self, path: str | Path) -> None:
        """Write the model to one ``.npz`` file (atomically)."""
        self._check()
        arrays = {k.rstrip("_"): np.asarray(getattr(self, k)) for k in self._ARRAYS}
        if self.speed_ is not None:
            arrays["speed"] = self.speed_
        for k, v in self.source_.items():
            arrays[f"source/{k}"] = np.asarray(v)
        meta = {
            "format_version": FORMAT_VERSION, "library": "mimic", "format": self.format_, "fps": self.fps_,
            "params": asdict(self.params), "label_names": self.label_names_, "clip_names": self.clip_names_,
            "n_components": self.n_components_, "pca_total_variance": self.pca_total_variance_,
            "velocity_scale": self.velocity_scale_, "n_features": self.n_features_, "theta": self.theta_,
            "theta_abs": self.theta_abs_, "scale": self.scale_, "n_medoids": self.n_medoids_,
            "segmentation_report": self.segmentation_report_, "blend_frames": self.blend_frames_,
            "source_meta": self.source_meta_,
        }
        for a in arrays.values():
            if a.dtype == object:
                raise TypeError("model arrays must not be object arrays")
        arrays["meta_json"] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
        path = Path(path)
        with atomic_output(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "MotionModel":
        """Read a model written by :meth:`save` (never unpickles)."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except FileNotFoundError:
            raise MimicError(f"{path}: no such model file") from None
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise MimicError(f"{path}: not a mimic model file ({type(exc).__name__})") from None
        if "meta_json" not in data:
            raise MimicError(f"{path}: not a mimic model file (no metadata)")
        try:
            meta = json.loads(bytes(data.pop("meta_json")).decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise MimicError(f"{path}: corrupt model metadata") from None
        if meta.get("library") != "mimic":
            raise MimicError(f"{path}: not a mimic model file")
        if meta.get("format_version") != FORMAT_VERSION:
            raise MimicError(f"{path}: model format version {meta.get('format_version')} is not supported "
                             f"(this mimic reads version {FORMAT_VERSION}); refit the model")
        missing = [k.rstrip("_") for k in cls._ARRAYS if k.rstrip("_") not in data]
        if missing:
            raise MimicError(f"{path}: model file lacks arrays: {', '.join(missing)}")
        m = cls(FitParams(**meta["params"]))
        for k in cls._ARRAYS:
            setattr(m, k, data[k.rstrip("_")])
        m.speed_ = data.get("speed")
        m.source_ = {k[len("source/"):]: v for k, v in data.items() if k.startswith("source/")}
        m.format_ = meta["format"]
        m.fps_ = float(meta["fps"])
        m.label_names_ = list(meta["label_names"])
        m.clip_names_ = list(meta["clip_names"])
        m.n_components_ = int(meta["n_components"])
        m.pca_total_variance_ = float(meta["pca_total_variance"])
        m.velocity_scale_ = float(meta["velocity_scale"])
        m.n_features_ = int(meta["n_features"])
        m.theta_, m.theta_abs_, m.scale_ = float(meta["theta"]), float(meta["theta_abs"]), float(meta["scale"])
        m.n_medoids_ = int(meta["n_medoids"])
        m.segmentation_report_ = meta["segmentation_report"]
        m.blend_frames_ = int(meta["blend_frames"])
        m.source_meta_ = meta["source_meta"]
        m._planner = None
        return m
