"""Diagnostic plots of a fitted model (the only module that imports matplotlib).

``mimic plot MODEL --out DIR [--timeline FILE] [--format png|svg|pdf] [--dpi N]`` writes one file per
figure (PNG by default; SVG and PDF are vector).  As in a paper's figures, legends sit outside the
axes (never on the data) and axes that count things (commands, cluster indices) have whole-number
ticks.

``pose_space.<format>``
    every frame on the first two PCA dimensions, coloured by label, with the
    cut points and the cluster medoids (paper Fig. 3 row A / Fig. 5);
``distance_to_medoid.<format>``
    pose-space L2 distance of the frames of one clip to the medoids of the
    two clusters with most cut points in it, with θ and the cut points
    (paper Fig. 6);
``transition_matrix.<format>``
    log10 of the Markov matrix P(C_t | C_t-1);
``responsiveness.<format>`` (with a timeline)
    histogram of the time from each command to the requested label.

matplotlib is an optional dependency (``pip install 'mimic-motion[plot]'``).
Figures are drawn on a :class:`matplotlib.figure.Figure` with the Agg canvas;
pyplot and the global backend are never touched.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import MimicError, warn


def _mpl():
    try:
        import matplotlib  # noqa: F401
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise MimicError("mimic plot needs matplotlib: pip install 'mimic-motion[plot]'") from None
    return Figure, FigureCanvasAgg


#: Output formats of :func:`plot_model` (matplotlib backends that need nothing else installed).
FORMATS = ("png", "svg", "pdf")
#: Default resolution of raster output, dots per inch.
DPI = 110


def _figure(w: float, h: float):
    Figure, Canvas = _mpl()
    fig = Figure(figsize=(w, h), dpi=DPI, layout="constrained")
    Canvas(fig)
    return fig


def _legend_outside(fig, ax, **kw):
    """The axes' legend to the right of the figure, outside the data (constrained layout makes room)."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside right upper", fontsize=7, frameon=False, **kw)


def _integer_ticks(axis):
    from matplotlib.ticker import MaxNLocator

    axis.set_major_locator(MaxNLocator(integer=True))


def _save(fig, path: Path, fmt: str = "png", dpi: int = DPI) -> Path:
    from ..formats.base import atomic_output

    import matplotlib

    # no dates, no random SVG ids: the same model gives the same bytes
    metadata = {"png": {"Software": None}, "svg": {"Date": None}, "pdf": {"CreationDate": None}}[fmt]
    with atomic_output(path) as tmp, matplotlib.rc_context({"svg.hashsalt": "mimic"}):
        fig.savefig(tmp, format=fmt, dpi=dpi, metadata=metadata)
    return path


def _label_colours(n: int):
    _mpl()
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def pose_space_figure(model):
    """Frames on PCA dims 1–2 by label, cut points and medoids (Fig. 3/5)."""
    Z = model.Z_
    fig = _figure(7.0, 5.6)
    ax = fig.add_subplot()
    cols = _label_colours(len(model.label_names_))
    for i, name in enumerate(model.label_names_):
        m = model.labels_ == i
        ax.scatter(Z[m, 0], Z[m, 1], s=3, color=cols[i], alpha=0.35, linewidths=0, label=f"{name} frames")
    m = model.labels_ < 0
    if m.any():
        ax.scatter(Z[m, 0], Z[m, 1], s=3, color="0.6", alpha=0.35, linewidths=0, label="unlabelled")
    cf = model.segmentation_.cut_frames
    ax.scatter(Z[cf, 0], Z[cf, 1], s=9, marker="x", color="k", linewidths=0.7, label=f"cut points ({len(cf)})")
    md = model.segmentation_.medoids
    ax.scatter(Z[md, 0], Z[md, 1], s=70, marker="*", color="red", edgecolors="k", linewidths=0.5,
               label=f"cluster medoids ({len(md)})")
    ax.set_xlabel("pose-space dimension 1 (PCA)")
    ax.set_ylabel("pose-space dimension 2 (PCA)")
    ax.set_title(f"Pose space: {len(Z)} frames, {model.pose_space_.n_components_} PCA dims kept, θ = {model.segmentation_.theta:.3g} "
                 f"(rel.)", fontsize=10)
    _legend_outside(fig, ax, markerscale=2)
    return fig


def medoid_distance_figure(model, clip: int | None = None):
    """Distance of one clip's frames to two medoids, with θ and the cut points (Fig. 6).

    The two clusters with most cut points in the clip (default: the longest
    clip) among those not merged from several medoids are shown.  A frame
    becomes a cut point of a cluster only where that medoid is also its
    nearest one, so a dip below θ near another medoid gives none.
    """
    Z = model.Z_.astype(np.float64)
    starts, stops = model.clip_starts_, model.clip_stops_
    if clip is None:
        clip = int(np.argmax(stops - starts))
    a, b = int(starts[clip]), int(stops[clip])
    cf, cc = model.segmentation_.cut_frames, model.segmentation_.cut_cluster
    inclip = (cf >= a) & (cf < b)
    # clusters whose cut points all lie at their recorded distance from the representative medoid
    # (i.e. not merged from several medoids), so the curve and the cut points agree
    d_rep = np.linalg.norm(Z[cf] - Z[model.segmentation_.medoids[cc]], axis=1)
    agree = np.abs(d_rep - np.asarray(model.segmentation_.cut_dist, dtype=np.float64)) <= 1e-3 * max(model.segmentation_.theta_abs, 1e-12)
    plain = np.ones(len(model.segmentation_.medoids), dtype=bool)
    np.logical_and.at(plain, cc, agree)
    counts = np.bincount(cc[inclip], minlength=len(model.segmentation_.medoids)) * plain
    top = [int(k) for k in np.argsort(-counts, kind="stable")[:2] if counts[k] > 0]
    fig = _figure(9.0, 4.2)
    ax = fig.add_subplot()
    t = np.arange(a, b) - a
    t_s = t / model.fps_
    for k, col in zip(top, ("tab:blue", "tab:orange")):
        d = np.linalg.norm(Z[a:b] - Z[model.segmentation_.medoids[k]], axis=1)
        ax.plot(t_s, d, color=col, lw=1.0, label=f"distance to medoid of cluster {k}")
        c = cf[inclip & (cc == k)]
        ax.scatter((c - a) / model.fps_, d[c - a], color=col, edgecolors="k", s=28, zorder=3,
                   label=f"cut points of cluster {k} ({len(c)})")
    ax.axhline(model.segmentation_.theta_abs, color="k", ls="--", lw=1.0, label=f"θ = {model.segmentation_.theta_abs:.3g} (pose-space units)")
    ax.set_xlabel(f"time in clip {model.clip_names_[clip]} (s)")
    ax.set_ylabel("L2 distance in pose space")
    ax.set_ylim(bottom=0)
    ax.set_title(f"Distance to {'two medoids' if len(top) == 2 else 'a medoid'} over time; one cut point per dip "
                 "below θ", fontsize=10)
    _legend_outside(fig, ax)
    return fig


def transition_figure(model):
    """Heatmap of log10 P(C_t | C_t-1)."""
    P = np.asarray(model.transition_, dtype=np.float64)
    fig = _figure(6.4, 5.4)
    ax = fig.add_subplot()
    im = ax.imshow(np.log10(P), cmap="viridis", interpolation="nearest", vmin=max(np.log10(P.min()), -4), vmax=0)
    fig.colorbar(im, ax=ax, label="log10 probability")
    ax.set_xlabel("next cluster C_t")
    ax.set_ylabel("current cluster C_t-1")
    _integer_ticks(ax.xaxis)
    _integer_ticks(ax.yaxis)
    ax.set_title(f"Transition matrix ({P.shape[0]} clusters, nominal {model.nominal:g})", fontsize=10)
    return fig


def responsiveness_figure(model, timeline):
    """Histogram of command → label latencies of a timeline."""
    from .metrics import SUCCESS_S, command_latencies, latency_summary

    lat = command_latencies(timeline.command, timeline.label, timeline.fps)
    summ = latency_summary(lat)
    x = np.array([d["latency_s"] for d in lat if d["latency_s"] is not None])
    fig = _figure(6.4, 4.0)
    ax = fig.add_subplot()
    if x.size:
        bins = np.linspace(0, max(float(x.max()), SUCCESS_S) + 1e-9, 26)
        ax.hist(x, bins=bins, color="tab:blue", edgecolor="k", lw=0.5)
    ax.axvline(SUCCESS_S, color="r", ls="--", lw=1, label=f"{SUCCESS_S:g} s")
    med = "—" if summ["median_s"] is None else f"{summ['median_s']:.2f} s"
    p95 = "—" if summ["p95_s"] is None else f"{summ['p95_s']:.2f} s"
    ax.set_title(f"{summ['commands']} commands, {summ['reached']} reached; median {med}, p95 {p95}", fontsize=10)
    ax.set_xlabel("command → requested label shown (s)")
    ax.set_ylabel("commands")
    ax.set_xlim(left=0)
    _integer_ticks(ax.yaxis)
    _legend_outside(fig, ax)
    return fig


def plot_model(model, out_dir: str | Path, timeline=None, fmt: str = "png", dpi: int = DPI) -> list[Path]:
    """Write the diagnostic figures of ``model`` into ``out_dir``; returns their paths.

    Parameters
    ----------
    model : MotionModel
    out_dir : str or Path
        Created if missing.
    timeline : Timeline or None
        Adds ``responsiveness.<fmt>``.
    fmt : {"png", "svg", "pdf"}
    dpi : int in 20 .. 1200
        Resolution of PNG output (and of the raster parts of SVG / PDF).
    """
    fmt = str(fmt).lower()
    if fmt not in FORMATS:
        raise MimicError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if isinstance(dpi, bool) or int(dpi) != dpi or not (20 <= int(dpi) <= 1200):
        raise MimicError(f"--dpi must be a whole number from 20 to 1200, got {dpi!r}")
    _mpl()
    from ..formats.base import output_dir

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise MimicError(f"{out}: not a directory")
    output_dir(out)                  # the folder itself may be new; its parent must exist
    figures = [(pose_space_figure(model), "pose_space"), (medoid_distance_figure(model), "distance_to_medoid"),
               (transition_figure(model), "transition_matrix")]
    if timeline is not None:
        figures.append((responsiveness_figure(model, timeline), "responsiveness"))
    elif (out / f"responsiveness.{fmt}").exists():
        warn(f"{out / f'responsiveness.{fmt}'} is left from an earlier plot (this one has no timeline)")
    return [_save(fig, out / f"{name}.{fmt}", fmt, int(dpi)) for fig, name in figures]
