"""The model file: one ``.npz`` of plain arrays plus a JSON metadata record, and its schema.

A model file holds every fitted attribute of a
:class:`~mimic.model.MotionModel` and the source payload its format adapter
renders from, so it is self-contained.  It is written and read with
``allow_pickle=False``: nothing is ever unpickled.

:data:`ARRAYS` and :data:`META` are the schema: every array and metadata
key, the model attribute it fills, its type and shape (in the named sizes
of :data:`SIZES`) and its rule.  :func:`save` writes from the table and
:func:`load` checks every entry against it *before* anything uses the data;
a failure is one line naming the key and the rule, e.g.
``model.npz: transition has shape (2, 2), expected (12, 12) (n_clusters x n_clusters)``.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .errors import MimicError, numeric_input
from .params import PARAMS, blend_frames
from .schema import (DISTINCT, INCREASING, NAME, ROWS_SUM_TO_1_OR_0, STOCHASTIC, UNIQUE_STRINGS, ArraySpec,
                     Context, Cross, MetaSpec, Rule, Schema, check, isclose, number)

__all__ = ["FORMAT_VERSION", "ArraySpec", "MetaSpec", "ARRAYS", "META", "SIZES", "CROSS", "SCHEMA", "save", "load"]

#: Frames with more features than this are "wide" (video): their PCA basis is not stored, since nothing
#: that synthesizes or renders needs it and it would dominate the file (``pose_space_.components_`` is
#: None after loading such a model; a refit recomputes it).
WIDE_FEATURES = 4096
#: The arrays a wide model leaves out.
RECOMPUTABLE = ("pca_components",)

#: Version of the file layout; a file of another version is refused with a clear message.
FORMAT_VERSION = 3
LIBRARY = "mimic"
SOURCE_PREFIX = "source/"


#: Named sizes and where each is read: (table, key, axis) — an array's length along an axis, or a
#: metadata list's length (axis None) or value (axis "value").
SIZES = {
    "n_frames": ("array", "labels", 0),
    "dims": ("array", "Z", 1),
    "n_cut": ("array", "cut_frames", 0),
    "n_clusters": ("array", "medoids", 0),
    "n_features": ("meta", "n_features", "value"),
    "n_components": ("meta", "n_components", "value"),
    "n_labels": ("meta", "label_names", None),
    "n_clips": ("meta", "clip_names", None),
    "n_contacts": ("meta", "contact_names", None),
}


def _tiles(v, ctx):
    starts, n = ctx.arrays["clip_starts"], ctx.sizes["n_frames"]
    if starts[0] != 0 or v[-1] != n or np.any(starts[1:] != v[:-1]) or np.any(v <= starts):
        return f"and clip_starts must tile the {n} frames in order"
    return None


def _untile(v, ctx):
    w = v.copy()
    w[-1] -= 1
    return w


TILES_FRAMES = Rule("clips tile the frames", _tiles, _untile)

ARRAYS = (
    ArraySpec("Z", "Z_", "f", ("n_frames", "dims")),
    ArraySpec("pca_mean", "pose_space_.mean_", "f", ("n_features",)),
    ArraySpec("pca_components", "pose_space_.components_", "f", ("n_components", "n_features"), optional=True),
    ArraySpec("pca_variance", "pose_space_.explained_variance_", "f", ("n_components",), low=0.0),
    ArraySpec("medoids", "segmentation_.medoids", "i", ("n_clusters",), low=0, high="n_frames", rule=DISTINCT),
    ArraySpec("cut_frames", "segmentation_.cut_frames", "i", ("n_cut",), low=0, high="n_frames", rule=INCREASING),
    ArraySpec("cut_cluster", "segmentation_.cut_cluster", "i", ("n_cut",), low=0, high="n_clusters"),
    ArraySpec("cut_logp", "cut_logp_", "f", ("n_cut",)),
    ArraySpec("cut_dist", "segmentation_.cut_dist", "f", ("n_cut",), low=0.0),
    ArraySpec("waypoint_cut", "segmentation_.waypoint_cut", "i", ("n_frames",), low=-1, high="n_cut"),
    ArraySpec("transition", "transition_", "f", ("n_clusters", "n_clusters"), low=0.0, high=1.0, rule=STOCHASTIC),
    ArraySpec("symbol_probs", "symbol_probs_", "f", ("n_labels", "n_clusters"), low=0.0, high=1.0,
              rule=ROWS_SUM_TO_1_OR_0),
    ArraySpec("labels", "labels_", "i", ("n_frames",), low=-1, high="n_labels"),
    ArraySpec("clip_starts", "clip_starts_", "i", ("n_clips",), low=0, high="n_frames"),
    ArraySpec("clip_stops", "clip_stops_", "i", ("n_clips",), low=1, rule=TILES_FRAMES),
    ArraySpec("speed", "speed_", "f", ("n_frames",), low=0.0, optional=True),
    ArraySpec("contacts", "contacts_", "i", ("n_frames", "n_contacts"), low=0, high=1, optional=True),
)


#: Fit parameters added after format 3 was first written, with the value a file that lacks them was
#: fitted with (they act during the fit only, so such a file synthesizes as it always did)
ADDED_PARAMS = {"min_hold": 0.0}


def _params_fields() -> tuple:
    return tuple(MetaSpec(name, number=p, optional=name in ADDED_PARAMS) for name, p in PARAMS.items())


def _report_fields() -> tuple:
    count = number(int, 0)
    return (MetaSpec("k_medoids", type=str), MetaSpec("merged_medoids", number=count),
            MetaSpec("pruned_clusters", number=count), MetaSpec("labels_covered", number=count),
            MetaSpec("coverage", number=number(float, 0, 1)), MetaSpec("waypoints", number=count),
            MetaSpec("auto_medoids", type=bool), MetaSpec("auto_theta", type=bool), MetaSpec("tries", type=list),
            # what the kept graph misses of the automatic search's criteria (files before 2026-12-23 lack it)
            MetaSpec("unmet", type=list, rule=UNIQUE_STRINGS, optional=True))


META = (
    MetaSpec("format", "format_", str, rule=NAME),
    MetaSpec("fps", "fps_", number=number(float, 0, 1000.0, low_open=True)),
    MetaSpec("params", "params", dict, fields=_params_fields(), closed=True),
    MetaSpec("label_names", "label_names_", list, rule=UNIQUE_STRINGS),
    MetaSpec("clip_names", "clip_names_", list, rule=UNIQUE_STRINGS),
    MetaSpec("contact_names", "contact_names_", list, rule=UNIQUE_STRINGS),
    MetaSpec("n_components", "pose_space_.n_components_", number=number(int, 1)),
    MetaSpec("pca_total_variance", "pose_space_.total_variance_", number=number(float, 0, low_open=True)),
    MetaSpec("velocity_scale", "velocity_scale_", number=number(float, 0)),
    MetaSpec("n_features", "n_features_", number=number(int, 1)),
    MetaSpec("theta", "segmentation_.theta", number=number(float, 0, low_open=True)),
    MetaSpec("theta_abs", "segmentation_.theta_abs", number=number(float, 0, low_open=True)),
    MetaSpec("scale", "segmentation_.scale", number=number(float, 0, low_open=True)),
    MetaSpec("n_medoids", "segmentation_.n_medoids", number=number(int, 1)),
    MetaSpec("segmentation_report", "segmentation_.report", dict, fields=_report_fields()),
    MetaSpec("blend_frames", "blend_frames_", number=number(int, 0)),
    MetaSpec("source_meta", "source_meta_", dict),      # checked by the adapter's source_schema
)


def _c(text, keys, check_fn, violate_fn) -> Cross:
    return Cross(text, keys, check_fn, violate_fn)


def _set(ctx, key, value):
    ctx.meta[key] = value


def _blend_check(ctx):
    want = blend_frames(ctx.meta["params"]["blend_s"], ctx.meta["fps"])
    b = ctx.meta["blend_frames"]
    return None if b == want else f"blend_frames is {b}, expected {want} (blend_s x fps)"


def _cut_check(ctx):
    s = ctx.sizes
    return None if s["n_cut"] >= 2 else f"the model has {s['n_cut']} cut points (at least 2 are needed)"


def _cluster_use(ctx):
    counts = np.bincount(ctx.arrays["cut_cluster"], minlength=ctx.sizes["n_clusters"])
    empty = np.flatnonzero(counts == 0)
    return None if empty.size == 0 else f"cluster {int(empty[0])} has no cut point (cut_cluster, medoids)"


def _self_waypoints(ctx):
    w, cf = ctx.arrays["waypoint_cut"], ctx.arrays["cut_frames"]
    return None if np.array_equal(w[cf], np.arange(len(cf))) else \
        "waypoint_cut must map every cut frame to its own cut point"


def _velocity_check(ctx):
    s, vw = ctx.sizes, ctx.meta["params"]["velocity_weight"]
    if s["dims"] not in (s["n_components"], 2 * s["n_components"]):
        return (f"Z has {s['dims']} dimensions, expected n_components ({s['n_components']}) or twice that "
                "(with velocity)")
    if (s["dims"] == 2 * s["n_components"]) != (vw > 0):
        return f"Z has {s['dims']} dimensions, which does not fit params velocity_weight {vw:g}"
    return None


def _basis_check(ctx):
    wide = ctx.meta["n_features"] > WIDE_FEATURES
    has = "pca_components" in ctx.arrays
    if has == wide:
        return (f"pca_components is stored but n_features ({ctx.meta['n_features']}) is wide (> {WIDE_FEATURES})"
                if wide else "the model file lacks the array 'pca_components'")
    return None


CROSS = (
    _c("pca_components stored exactly when n_features <= WIDE_FEATURES", ("pca_components", "n_features"),
       _basis_check, lambda ctx: ctx.arrays.pop("pca_components", None)),
    _c("n_components <= n_features", ("n_components", "n_features"),
       lambda ctx: None if ctx.sizes["n_components"] <= ctx.sizes["n_features"] else
       f"n_components ({ctx.sizes['n_components']}) exceeds n_features ({ctx.sizes['n_features']})",
       lambda ctx: _set(ctx, "n_components", ctx.meta["n_features"] + 1)),
    _c("Z has n_components dimensions, twice that with velocity", ("Z", "n_components", "params"),
       _velocity_check, lambda ctx: _set(ctx, "params", {**ctx.meta["params"],
                                                          "velocity_weight": 0.0 if ctx.meta["params"]
                                                          ["velocity_weight"] > 0 else 0.5})),
    _c("at least 2 cut points", ("cut_frames",), _cut_check, None),
    _c("every cluster has a cut point", ("cut_cluster", "medoids"), _cluster_use,
       lambda ctx: ctx.arrays.__setitem__("cut_cluster", np.zeros_like(ctx.arrays["cut_cluster"]))),
    _c("cut points stand for themselves", ("waypoint_cut", "cut_frames"), _self_waypoints,
       lambda ctx: ctx.arrays.__setitem__("waypoint_cut", np.full_like(ctx.arrays["waypoint_cut"], -1))),
    _c("n_clusters <= n_medoids", ("medoids", "n_medoids"),
       lambda ctx: None if ctx.sizes["n_clusters"] <= ctx.meta["n_medoids"] else
       f"the model has {ctx.sizes['n_clusters']} clusters but n_medoids is {ctx.meta['n_medoids']}",
       lambda ctx: _set(ctx, "n_medoids", max(1, len(ctx.arrays["medoids"]) - 1))),
    _c("theta_abs = theta x scale", ("theta", "theta_abs", "scale"),
       lambda ctx: None if isclose(ctx.meta["theta_abs"], ctx.meta["theta"] * ctx.meta["scale"], 1e-5) else
       f"theta_abs ({ctx.meta['theta_abs']:g}) is not theta x scale ({ctx.meta['theta'] * ctx.meta['scale']:g})",
       lambda ctx: _set(ctx, "theta_abs", ctx.meta["theta_abs"] * 2)),
    _c("pca_total_variance >= sum of pca_variance", ("pca_total_variance", "pca_variance"),
       lambda ctx: None if ctx.arrays["pca_variance"].sum() <= ctx.meta["pca_total_variance"] * (1 + 1e-5) else
       f"pca_variance sums to {ctx.arrays['pca_variance'].sum():g}, more than pca_total_variance "
       f"({ctx.meta['pca_total_variance']:g})",
       lambda ctx: _set(ctx, "pca_total_variance", float(ctx.arrays["pca_variance"].sum()) / 2)),
    _c("blend_frames = blend_s x fps", ("blend_frames", "params", "fps"), _blend_check,
       lambda ctx: _set(ctx, "blend_frames", ctx.meta["blend_frames"] + 3)),
)

#: The model file's own record (the adapter's source payload has its own: :func:`source_schema`).
SCHEMA = Schema(arrays=ARRAYS, meta=META, sizes=SIZES, cross=CROSS)


def get_attr(obj, path: str):
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


# --------------------------------------------------------------------------- saving

def save(model, path: str | Path, reference_sources: bool = False) -> None:
    """Write a fitted model to ``path`` (atomically), from the schema.

    The adapter packs its source (:meth:`~mimic.formats.base.FormatAdapter.pack_source`); with
    ``reference_sources`` it stores references to the input files instead of their content.
    """
    from .formats.base import atomic_output
    from .formats.registry import known_formats

    arrays = {}
    wide = model.n_features_ > WIDE_FEATURES
    for a in ARRAYS:
        v = get_attr(model, a.attr)
        if (v is None and a.optional) or (wide and a.key in RECOMPUTABLE):
            continue
        arrays[a.key] = np.asarray(v)
    meta = {"format_version": FORMAT_VERSION, "library": LIBRARY}
    for m in META:
        meta[m.key] = model.get_params() if m.key == "params" else _jsonable(get_attr(model, m.attr))
    adapter = known_formats().get(model.format_)
    stored = model.source_              # a model made from bare arrays (no adapter): its source as it is
    if adapter is not None:
        stored, meta["source_meta"] = adapter().pack_source(model.source_, meta["source_meta"], reference_sources)
    elif reference_sources:
        raise MimicError("--reference-sources: this model was not read from files")
    for k, v in stored.items():
        arrays[SOURCE_PREFIX + k] = np.asarray(v)
    for k, v in arrays.items():
        if v.dtype == object:
            raise TypeError(f"model array {k!r} must not be an object array")
    arrays["meta_json"] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    with atomic_output(Path(path)) as tmp:
        _write_npz(tmp, arrays)


def _write_npz(path: Path, arrays: dict) -> None:
    """An ``.npz`` whose members are deflated where that pays (numbers), stored as they are where it cannot
    (already-compressed streams: uint8 members under ``source/encoded``)."""
    import io
    import zipfile

    from numpy.lib import format as npformat

    with zipfile.ZipFile(path, "w", allowZip64=True) as zf:
        for key, a in arrays.items():
            buf = io.BytesIO()
            npformat.write_array(buf, np.ascontiguousarray(a), allow_pickle=False)
            packed = key.startswith(SOURCE_PREFIX + "encoded") or a.nbytes < 4096
            zf.writestr(zipfile.ZipInfo(key + ".npy", date_time=(1980, 1, 1, 0, 0, 0)), buf.getvalue(),
                        compress_type=zipfile.ZIP_STORED if packed else zipfile.ZIP_DEFLATED, compresslevel=6)


def _jsonable(v):
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating):
        return float(v)
    return v


# --------------------------------------------------------------------------- loading

def load(path: str | Path) -> tuple[dict, dict, dict]:
    """Read and check a model file.

    Returns
    -------
    meta : dict
        Every :data:`META` key (checked).
    arrays : dict
        Every :data:`ARRAYS` key present (checked; an optional one may be missing).
    source : dict
        The adapter's source arrays (``source/…`` keys, prefix removed), checked against the
        adapter's ``source_schema`` (with ``meta["source_meta"]``).
    """
    path = Path(path)
    name = path.name
    data = _read_npz(path)
    if "meta_json" not in data:
        raise MimicError(f"{name}: not a mimic model file (no metadata)")
    raw = data.pop("meta_json")
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise MimicError(f"{name}: corrupt model metadata")
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise MimicError(f"{name}: corrupt model metadata") from None
    if not isinstance(meta, dict) or meta.get("library") != LIBRARY:
        raise MimicError(f"{name}: not a mimic model file")
    version = meta.get("format_version")
    if version != FORMAT_VERSION or isinstance(version, bool):
        newer = isinstance(version, int) and not isinstance(version, bool) and version > FORMAT_VERSION
        raise MimicError(f"{name}: model format version {str(version)[:20]!r} is not supported (this mimic reads "
                         f"version {FORMAT_VERSION}); " + ("upgrade mimic to read it" if newer else "refit the model"))
    extra = sorted(set(meta) - {m.key for m in META} - {"format_version", "library"})
    if extra:
        raise MimicError(f"{name}: unknown metadata key {extra[0][:40]!r}")
    stored = {k[len(SOURCE_PREFIX):]: v for k, v in data.items() if k.startswith(SOURCE_PREFIX)}
    arrays = {k: v for k, v in data.items() if not k.startswith(SOURCE_PREFIX)}
    with numeric_input(name):
        ctx = Context(name, meta, arrays)
        check(SCHEMA, ctx)
        for k, v in ADDED_PARAMS.items():
            meta["params"].setdefault(k, v)
        from .formats.registry import known_formats

        adapter = known_formats().get(meta["format"])
        if adapter is None:              # no adapter reads or renders this source: it is never used
            return meta, arrays, stored
        sctx = Context(name, meta["source_meta"], stored, sizes={"n_frames": ctx.sizes["n_frames"]},
                       origins={"n_frames": "labels"}, base=meta)
        check(adapter.source_schema, sctx)
        source = adapter().unpack_source(stored, meta["source_meta"], path)
    return meta, arrays, source


def _read_npz(path: Path) -> dict:
    from .resources import load_npz

    if not path.exists():
        raise MimicError(f"{path}: no such model file")
    return load_npz(path, kind="mimic model file")
