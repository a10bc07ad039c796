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
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import MimicError
from .params import PARAMS, Param, validate

__all__ = ["FORMAT_VERSION", "ArraySpec", "MetaSpec", "ARRAYS", "META", "SIZES", "save", "load"]

#: Version of the file layout; a file of another version is refused with a clear message.
FORMAT_VERSION = 1
LIBRARY = "mimic"
SOURCE_PREFIX = "source/"


@dataclass(frozen=True)
class ArraySpec:
    """One array of the model file.

    ``kind`` is the numpy dtype kind (``"f"`` float, ``"i"`` integer);
    ``shape`` names each axis's size (:data:`SIZES`); ``low`` / ``high`` bound
    every value (a size name means that size minus one, e.g. an index);
    ``rule`` names an extra check (:data:`RULES`).
    """

    key: str
    attr: str
    kind: str
    shape: tuple
    low: object = None
    high: object = None
    rule: str = ""
    optional: bool = False


@dataclass(frozen=True)
class MetaSpec:
    """One metadata key: its attribute, JSON type and rule; a number's range is a
    :class:`~mimic.params.Param` (the same check as the fit parameters')."""

    key: str
    attr: str
    type: type
    rule: str = ""
    number: Param | None = None


def _number(kind: type, low: float, high: float | None = None, low_open: bool = False) -> Param:
    return Param("", None, kind, "", low=low, high=high, low_open=low_open)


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

ARRAYS = (
    ArraySpec("Z", "Z_", "f", ("n_frames", "dims"), rule="finite"),
    ArraySpec("pca_mean", "pose_space_.mean_", "f", ("n_features",), rule="finite"),
    ArraySpec("pca_components", "pose_space_.components_", "f", ("n_components", "n_features"), rule="finite"),
    ArraySpec("pca_variance", "pose_space_.explained_variance_", "f", ("n_components",), low=0.0, rule="finite"),
    ArraySpec("medoids", "segmentation_.medoids", "i", ("n_clusters",), low=0, high="n_frames"),
    ArraySpec("cut_frames", "segmentation_.cut_frames", "i", ("n_cut",), low=0, high="n_frames", rule="increasing"),
    ArraySpec("cut_cluster", "segmentation_.cut_cluster", "i", ("n_cut",), low=0, high="n_clusters"),
    ArraySpec("cut_logp", "cut_logp_", "f", ("n_cut",), rule="finite"),
    ArraySpec("cut_dist", "segmentation_.cut_dist", "f", ("n_cut",), low=0.0, rule="finite"),
    ArraySpec("waypoint_cut", "segmentation_.waypoint_cut", "i", ("n_frames",), low=-1, high="n_cut"),
    ArraySpec("transition", "transition_", "f", ("n_clusters", "n_clusters"), low=0.0, high=1.0, rule="stochastic"),
    ArraySpec("symbol_probs", "symbol_probs_", "f", ("n_labels", "n_clusters"), low=0.0, high=1.0,
              rule="rows_sum_to_1_or_0"),
    ArraySpec("labels", "labels_", "i", ("n_frames",), low=-1, high="n_labels"),
    ArraySpec("clip_starts", "clip_starts_", "i", ("n_clips",), low=0, high="n_frames"),
    ArraySpec("clip_stops", "clip_stops_", "i", ("n_clips",), low=1, rule="tiles_frames"),
    ArraySpec("speed", "speed_", "f", ("n_frames",), low=0.0, rule="finite", optional=True),
    ArraySpec("contacts", "contacts_", "i", ("n_frames", "n_contacts"), low=0, high=1, optional=True),
)

META = (
    MetaSpec("format", "format_", str, rule="name"),
    MetaSpec("fps", "fps_", float, number=_number(float, 0, 1000.0, low_open=True)),
    MetaSpec("params", "params", dict, rule="params"),
    MetaSpec("label_names", "label_names_", list, rule="unique_strings"),
    MetaSpec("clip_names", "clip_names_", list, rule="unique_strings"),
    MetaSpec("contact_names", "contact_names_", list, rule="unique_strings"),
    MetaSpec("n_components", "pose_space_.n_components_", int, number=_number(int, 1)),
    MetaSpec("pca_total_variance", "pose_space_.total_variance_", float, number=_number(float, 0, low_open=True)),
    MetaSpec("velocity_scale", "velocity_scale_", float, number=_number(float, 0)),
    MetaSpec("n_features", "n_features_", int, number=_number(int, 1)),
    MetaSpec("theta", "segmentation_.theta", float, number=_number(float, 0, low_open=True)),
    MetaSpec("theta_abs", "segmentation_.theta_abs", float, number=_number(float, 0, low_open=True)),
    MetaSpec("scale", "segmentation_.scale", float, number=_number(float, 0, low_open=True)),
    MetaSpec("n_medoids", "segmentation_.n_medoids", int, number=_number(int, 1)),
    MetaSpec("segmentation_report", "segmentation_.report", dict),
    MetaSpec("blend_frames", "blend_frames_", int, rule="blend_s x fps", number=_number(int, 0)),
    MetaSpec("source_meta", "source_meta_", dict),
)


def get_attr(obj, path: str):
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


# --------------------------------------------------------------------------- saving

def save(model, path: str | Path) -> None:
    """Write a fitted model to ``path`` (atomically), from the schema."""
    from .formats.base import atomic_output

    arrays = {}
    for a in ARRAYS:
        v = get_attr(model, a.attr)
        if v is None and a.optional:
            continue
        arrays[a.key] = np.asarray(v)
    for k, v in model.source_.items():
        arrays[SOURCE_PREFIX + k] = np.asarray(v)
    for k, v in arrays.items():
        if v.dtype == object:
            raise TypeError(f"model array {k!r} must not be an object array")
    meta = {"format_version": FORMAT_VERSION, "library": LIBRARY}
    for m in META:
        meta[m.key] = model.get_params() if m.key == "params" else _jsonable(get_attr(model, m.attr))
    arrays["meta_json"] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    with atomic_output(Path(path)) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)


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
        The adapter's source arrays (``source/…`` keys, prefix removed).
    """
    path = Path(path)
    name = path.name
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise MimicError(f"{path}: no such model file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise MimicError(f"{path}: not a mimic model file ({type(exc).__name__})") from None
    if "meta_json" not in data:
        raise MimicError(f"{name}: not a mimic model file (no metadata)")
    try:
        meta = json.loads(bytes(data.pop("meta_json")).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, ValueError, RecursionError):
        raise MimicError(f"{name}: corrupt model metadata") from None
    if not isinstance(meta, dict) or meta.get("library") != LIBRARY:
        raise MimicError(f"{name}: not a mimic model file")
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        newer = isinstance(version, int) and not isinstance(version, bool) and version > FORMAT_VERSION
        raise MimicError(f"{name}: model format version {version!r} is not supported (this mimic reads version "
                         f"{FORMAT_VERSION}); " + ("upgrade mimic to read it" if newer else "refit the model"))
    for m in META:
        if m.key not in meta:
            raise MimicError(f"{name}: the model metadata lacks {m.key!r}")
        meta[m.key] = _check_meta(name, m, meta[m.key])
    source = {k[len(SOURCE_PREFIX):]: v for k, v in data.items() if k.startswith(SOURCE_PREFIX)}
    arrays = {k: v for k, v in data.items() if not k.startswith(SOURCE_PREFIX)}
    known = {a.key for a in ARRAYS}
    extra = sorted(set(arrays) - known)
    if extra:
        raise MimicError(f"{name}: unknown array {extra[0]!r} in the model file")
    for a in ARRAYS:
        if a.key not in arrays and not a.optional:
            raise MimicError(f"{name}: the model file lacks the array {a.key!r}")
    sizes = _sizes(name, meta, arrays)
    for a in ARRAYS:
        if a.key in arrays:
            _check_array(name, a, arrays[a.key], sizes, arrays)
    _check_cross(name, meta, arrays, sizes)
    return meta, arrays, source


def _sizes(name: str, meta: dict, arrays: dict) -> dict[str, int]:
    sizes = {}
    for size, (table, key, axis) in SIZES.items():
        if table == "array":
            v = arrays[key]
            if v.ndim <= axis:
                raise MimicError(f"{name}: {key} has shape {v.shape}, which has no axis {axis} ({size})")
            sizes[size] = int(v.shape[axis])
        else:
            v = meta[key]
            sizes[size] = int(v) if axis == "value" else len(v)
    return sizes


def _bound(b, sizes: dict) -> float | None:
    if b is None:
        return None
    return sizes[b] - 1 if isinstance(b, str) else b


def _check_array(name: str, a: ArraySpec, v: np.ndarray, sizes: dict, arrays: dict) -> None:
    want = tuple(sizes[s] if isinstance(s, str) else s for s in a.shape)
    if v.dtype.kind not in (a.kind + ("u" if a.kind == "i" else "")) or v.dtype.kind == "b":
        kind = {"f": "floating-point", "i": "integer"}[a.kind]
        raise MimicError(f"{name}: {a.key} must hold {kind} numbers, found dtype {v.dtype}")
    if v.shape != want:
        names = " x ".join(str(s) for s in a.shape)
        where = ", ".join(f"{s} from {SIZES[s][1]}" for s in dict.fromkeys(a.shape)
                          if isinstance(s, str) and SIZES[s][1] != a.key)
        raise MimicError(f"{name}: {a.key} has shape {v.shape}, expected {want} ({names}"
                         + (f"; {where}" if where else "") + ")")
    if v.size == 0:
        return
    if a.kind == "f" and not np.all(np.isfinite(v)):
        raise MimicError(f"{name}: {a.key} holds NaN or infinite values")
    lo, hi = _bound(a.low, sizes), _bound(a.high, sizes)
    if lo is not None and v.min() < lo:
        raise MimicError(f"{name}: {a.key} holds {v.min()!r}, below its minimum {lo!r}")
    if hi is not None and v.max() > hi:
        what = f" ({a.high} is {sizes[a.high]})" if isinstance(a.high, str) else ""
        raise MimicError(f"{name}: {a.key} holds {v.max()!r}, above its maximum {hi!r}{what}")
    if a.rule == "increasing" and np.any(np.diff(v) <= 0):
        raise MimicError(f"{name}: {a.key} must be strictly increasing")
    if a.rule == "stochastic" and not np.allclose(v.sum(axis=1), 1.0, atol=1e-6):
        raise MimicError(f"{name}: {a.key} must have rows that sum to 1")
    if a.rule == "rows_sum_to_1_or_0":
        s = v.sum(axis=1)
        if not np.all(np.isclose(s, 1.0, atol=1e-6) | (s == 0)):
            raise MimicError(f"{name}: {a.key} must have rows that sum to 1 (or 0 for a symbol without examples)")
    if a.rule == "tiles_frames":
        starts = arrays["clip_starts"]
        if (starts[0] != 0 or v[-1] != sizes["n_frames"] or np.any(starts[1:] != v[:-1]) or np.any(v <= starts)):
            raise MimicError(f"{name}: clip_starts and clip_stops must tile the {sizes['n_frames']} frames in order")


def _check_meta(name: str, m: MetaSpec, v):
    """The value of a metadata key, checked (numbers normalised to their kind)."""
    if m.number is not None:
        if isinstance(v, str):                      # a model file stores numbers, never their text
            raise MimicError(f"{name}: metadata {m.key!r} must be {m.number.rule()}, got {v[:40]!r}")
        return m.number.check(v, f"{name}: metadata {m.key!r}")
    what = {str: "a string", list: "a list", dict: "an object"}[m.type]
    if not isinstance(v, m.type):
        raise MimicError(f"{name}: metadata {m.key!r} must be {what}, found {v!r}"[:300])
    if m.rule == "unique_strings":
        if not all(isinstance(s, str) for s in v) or len(set(v)) != len(v):
            raise MimicError(f"{name}: metadata {m.key!r} must be a list of distinct strings")
    if m.rule == "name" and not re.fullmatch(r"[a-z][a-z0-9_]{0,31}", v):
        raise MimicError(f"{name}: metadata {m.key!r} must be a format name, found {v[:40]!r}")
    if m.rule == "params":
        missing = [k for k in PARAMS if k not in v]
        if missing:
            raise MimicError(f"{name}: the model's params lack {missing[0]!r}")
        try:
            return validate(v)
        except MimicError as exc:
            raise MimicError(f"{name}: params: {exc}") from None
    return v


def _check_cross(name: str, meta: dict, arrays: dict, sizes: dict) -> None:
    """Rules that tie keys together."""
    if sizes["n_components"] > sizes["n_features"]:
        raise MimicError(f"{name}: n_components ({sizes['n_components']}) exceeds n_features ({sizes['n_features']})")
    if sizes["dims"] not in (sizes["n_components"], 2 * sizes["n_components"]):
        raise MimicError(f"{name}: Z has {sizes['dims']} dimensions, expected n_components ({sizes['n_components']}) "
                         "or twice that (with velocity)")
    if sizes["n_cut"] < 2 or sizes["n_clusters"] < 1:
        raise MimicError(f"{name}: the model has {sizes['n_cut']} cut points and {sizes['n_clusters']} clusters")
    want = int(round(meta["params"]["blend_s"] * meta["fps"]))
    if meta["blend_frames"] != want:
        raise MimicError(f"{name}: blend_frames is {meta['blend_frames']}, expected {want} (blend_s x fps)")
