"""Declarative schemas of stored data: arrays, metadata keys, named sizes and the rules between them.

The model file's tables (:mod:`mimic.modelfile`) and every format adapter's
``source_schema`` (its ``source/…`` arrays and ``source_meta``) are written
with these classes and checked by :func:`check`, before anything uses the
data.  A failure is one :class:`~mimic.errors.MimicError` line naming the
key and the rule, e.g. ``model.npz: transition has shape (2, 2), expected
(12, 12) (n_clusters x n_clusters; n_clusters from medoids)``.

Every rule carries a counter-example (``violate``): the schema tests build
a broken file for every key and every rule from the tables themselves, so a
key cannot be added without a rule that the tests exercise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import MimicError
from .params import Param

__all__ = ["Rule", "Cross", "ArraySpec", "MetaSpec", "Schema", "Context", "number", "check", "check_meta_value",
           "describe", "one_of", "INCREASING", "DISTINCT", "STOCHASTIC", "ROWS_SUM_TO_1_OR_0", "UNIQUE_STRINGS",
           "NAME", "UNIT_NORM", "non_empty"]


#: Largest magnitude of a stored float: squares and sums of such values stay finite in float32 and float64.
MAX_FLOAT = 1e15


@dataclass
class Context:
    """What a rule may look at: the file's display name, its metadata, arrays and sizes so far."""

    name: str
    meta: dict
    arrays: dict
    sizes: dict = field(default_factory=dict)
    origins: dict = field(default_factory=dict)   # size name -> the key it is read from
    base: dict = field(default_factory=dict)      # the enclosing file's checked meta (for source schemas)


@dataclass(frozen=True)
class Rule:
    """A rule beyond type, shape and range.

    ``check(value, ctx)`` returns None when the value is fine, else the reason (a phrase that
    follows the key's name, e.g. ``"must be strictly increasing"``).  ``violate(value, ctx)``
    returns a value of the right type and shape that breaks the rule (for the schema tests).
    """

    text: str
    check: Callable
    violate: Callable


@dataclass(frozen=True)
class Cross:
    """A rule tying keys together: ``check(ctx)`` → None or the message; ``violate(ctx)`` breaks it in
    place (``ctx.meta`` / ``ctx.arrays`` are the file's, for the schema tests)."""

    text: str
    keys: tuple
    check: Callable
    violate: Callable


@dataclass(frozen=True)
class ArraySpec:
    """One array.

    ``kind`` is ``"f"`` (floating point, always finite and within :data:`MAX_FLOAT`), ``"i"`` (integer) or ``"u"`` (unsigned
    integer); ``shape`` names each axis's size (a key of the schema's sizes, or a fixed int);
    ``low`` / ``high`` bound every value (a size name means that size minus one, e.g. an index);
    ``rule`` is a :class:`Rule`.
    """

    key: str
    attr: str
    kind: str
    shape: tuple
    low: object = None
    high: object = None
    rule: Rule | None = None
    optional: bool = False


@dataclass(frozen=True)
class MetaSpec:
    """One metadata key (JSON).

    ``type`` is the JSON type (``str``, ``list``, ``dict``, ``bool``; numbers use ``number``, a
    :class:`~mimic.params.Param`, the same check as the fit parameters').  A dict may list its
    ``fields`` (each a MetaSpec; ``closed``: no other field allowed); a list may give the spec of
    its ``items``.  ``optional``: the key may be absent; ``nullable``: its value may be null.
    """

    key: str
    attr: str = ""
    type: type = object
    rule: Rule | None = None
    number: Param | None = None
    fields: tuple = ()
    closed: bool = False
    items: "MetaSpec | None" = None
    optional: bool = False
    nullable: bool = False


@dataclass(frozen=True)
class Schema:
    """Arrays, metadata keys, named sizes and cross rules of one record.

    ``sizes``: name → ``("array", key, axis)`` (an array's length along an axis), ``("meta", key,
    None)`` (a list's length), ``("meta", key, "value")`` (an integer's value) or ``("meta", key,
    f)`` (``f(value)``).  ``prefix`` is how array keys appear in the file (``"source/"``),
    ``meta_name`` how the metadata is named in messages.
    """

    arrays: tuple = ()
    meta: tuple = ()
    sizes: dict = field(default_factory=dict)
    cross: tuple = ()
    prefix: str = ""
    meta_name: str = "metadata"
    extra_arrays: bool = False        # arrays not in the table are allowed (and left unchecked)


def number(kind: type, low: float | None = None, high: float | None = None, low_open: bool = False,
           high_open: bool = False) -> Param:
    """A number rule (a nameless :class:`~mimic.params.Param`)."""
    return Param("", None, kind, "", low=low, high=high, low_open=low_open, high_open=high_open)


# --------------------------------------------------------------------------- common rules

def _increasing(v, ctx):
    return None if np.all(np.diff(v) > 0) else "must be strictly increasing"


INCREASING = Rule("strictly increasing", _increasing, lambda v, ctx: v[::-1].copy())


def _distinct(v, ctx):
    return None if len(np.unique(v)) == v.size else "must hold distinct values"


def _make_repeat(v, ctx):
    w = v.copy()
    w.flat[-1] = w.flat[0]
    return w


DISTINCT = Rule("distinct values", _distinct, _make_repeat)


def _stochastic(v, ctx):
    return None if np.allclose(v.sum(axis=1), 1.0, atol=1e-6) else "must have rows that sum to 1"


STOCHASTIC = Rule("rows that sum to 1", _stochastic, lambda v, ctx: v * 0.5)


def _rows_1_or_0(v, ctx):
    s = v.sum(axis=1)
    ok = np.isclose(s, 1.0, atol=1e-6) | (s == 0)
    return None if np.all(ok) else "must have rows that sum to 1 (or 0 for a symbol without examples)"


ROWS_SUM_TO_1_OR_0 = Rule("rows that sum to 1 or 0", _rows_1_or_0, lambda v, ctx: v * 0.5 + (v == 0) * 0.1)


def _unit_norm(v, ctx):
    n = np.sqrt((v.astype(np.float64) ** 2).sum(axis=-1))
    return None if np.allclose(n, 1.0, atol=1e-3) else "must hold unit quaternions"


UNIT_NORM = Rule("unit quaternions", _unit_norm, lambda v, ctx: v * 2.0)


def _unique_strings(v, ctx):
    if not all(isinstance(s, str) for s in v):
        return "must be a list of strings"
    return None if len(set(v)) == len(v) else "must be a list of distinct strings"


UNIQUE_STRINGS = Rule("distinct strings", _unique_strings, lambda v, ctx: list(v) + list(v[:1]) if v else [1])


def _name(v, ctx):
    import re

    return None if re.fullmatch(r"[a-z][a-z0-9_]{0,31}", v) else f"must be a format name, found {v[:40]!r}"


NAME = Rule("a format name", _name, lambda v, ctx: "Not A Name!")


def one_of(*values) -> Rule:
    """The value must be one of ``values``."""
    def check(v, ctx):
        return None if v in values else f"must be one of {', '.join(map(repr, values))}, found {str(v)[:40]!r}"

    return Rule("one of " + ", ".join(map(repr, values)), check, lambda v, ctx: "\u00bfnone\u00bf")


def _non_empty(v, ctx):
    return None if len(v) else "must not be empty"


non_empty = Rule("not empty", _non_empty, lambda v, ctx: type(v)())


# --------------------------------------------------------------------------- checking

def describe(spec: MetaSpec) -> str:
    """The expected type of a metadata key in words."""
    if spec.number is not None:
        return spec.number.rule()
    return {str: "a string", list: "a list", dict: "an object", bool: "true or false"}.get(spec.type, "a value")


def check_meta_value(spec: MetaSpec, v, path: str, ctx: Context, where: str = "metadata"):
    """A metadata value checked against its spec (numbers normalised to their kind); MimicError if not.

    ``path`` is the key's place (``"params.alpha"``, ``"clips[0].file"``), ``where`` the record's name
    in messages (``"metadata"``, ``"source_meta"``).
    """
    label = f"{ctx.name}: {where} {path!r}"
    if v is None and spec.nullable:
        return None
    if spec.number is not None:
        if isinstance(v, str) and spec.number.kind is not str and not (spec.number.auto and v.strip().lower() == "auto"):
            raise MimicError(f"{label} must be {spec.number.rule()}, got {v[:40]!r}")
        return spec.number.check(v, label)
    if spec.type is bool:
        ok = isinstance(v, bool)
    else:
        ok = isinstance(v, spec.type) and not isinstance(v, bool)
    if not ok:
        raise MimicError(f"{label} must be {describe(spec)}, found {_short(v)}")
    if spec.items is not None:
        v = [check_meta_value(spec.items, x, f"{path}[{i}]", ctx, where) for i, x in enumerate(v)]
    if spec.fields:
        out = dict(v)
        known = {f.key for f in spec.fields}
        if spec.closed:
            extra = sorted(set(v) - known)
            if extra:
                raise MimicError(f"{label} has an unknown field {extra[0][:40]!r}")
        for f in spec.fields:
            if f.key not in v:
                if f.optional:
                    continue
                raise MimicError(f"{ctx.name}: {_lacks(where)} lacks {path + '.' + f.key!r}")
            out[f.key] = check_meta_value(f, v[f.key], f"{path}.{f.key}", ctx, where)
        v = out
    if spec.rule is not None:
        why = spec.rule.check(v, ctx)
        if why:
            raise MimicError(f"{label} {why}")
    return v


def _lacks(where: str) -> str:
    return "the model metadata" if where == "metadata" else f"the model's {where}"


def _short(v) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _sizes(schema: Schema, ctx: Context) -> dict:
    sizes = dict(ctx.sizes)
    pre = schema.prefix
    for size, (table, key, axis) in schema.sizes.items():
        if table == "array":
            if key not in ctx.arrays:        # an optional array that is absent defines nothing
                continue
            v = ctx.arrays[key]
            if v.ndim <= axis:
                raise MimicError(f"{ctx.name}: {pre}{key} has shape {v.shape}, which has no axis {axis} ({size})")
            sizes[size] = int(v.shape[axis])
            ctx.origins[size] = pre + key
        else:
            if key not in ctx.meta:
                continue
            v = ctx.meta[key]
            sizes[size] = int(v) if axis == "value" else len(v) if axis is None else int(axis(v))
            ctx.origins[size] = key
    return sizes


def _bound(b, sizes: dict):
    if b is None:
        return None
    return sizes[b] - 1 if isinstance(b, str) else b


_KINDS = {"f": ("f",), "i": ("i", "u"), "u": ("u",)}
_KIND_WORDS = {"f": "floating-point", "i": "integer", "u": "unsigned integer"}


def check_array(schema: Schema, a: ArraySpec, v: np.ndarray, ctx: Context) -> None:
    name, sizes, key = ctx.name, ctx.sizes, schema.prefix + a.key
    if v.dtype.kind not in _KINDS[a.kind]:
        raise MimicError(f"{name}: {key} must hold {_KIND_WORDS[a.kind]} numbers, found dtype {v.dtype}")
    want = tuple(sizes[s] if isinstance(s, str) else s for s in a.shape)
    if v.shape != want:
        names = " x ".join(str(s) for s in a.shape)
        where = ", ".join(f"{s} from {ctx.origins.get(s, 'the model')}" for s in dict.fromkeys(a.shape)
                          if isinstance(s, str) and ctx.origins.get(s) != key)
        raise MimicError(f"{name}: {key} has shape {v.shape}, expected {want} ({names}"
                         + (f"; {where}" if where else "") + ")")
    if v.size == 0:
        return
    if a.kind == "f" and not np.all(np.isfinite(v)):
        raise MimicError(f"{name}: {key} holds NaN or infinite values")
    if a.kind == "f" and np.abs(v).max() > MAX_FLOAT:
        raise MimicError(f"{name}: {key} holds {np.abs(v).max().item():.3g}, beyond +-{MAX_FLOAT:g}")
    lo, hi = _bound(a.low, sizes), _bound(a.high, sizes)
    if lo is not None and v.min() < lo:
        raise MimicError(f"{name}: {key} holds {v.min().item()!r}, below its minimum {lo!r}")
    if hi is not None and v.max() > hi:
        what = f" ({a.high} is {sizes[a.high]})" if isinstance(a.high, str) else ""
        raise MimicError(f"{name}: {key} holds {v.max().item()!r}, above its maximum {hi!r}{what}")
    if a.rule is not None:
        why = a.rule.check(v, ctx)
        if why:
            raise MimicError(f"{name}: {key} {why}")


def check(schema: Schema, ctx: Context) -> dict:
    """Check ``ctx.meta`` and ``ctx.arrays`` against ``schema``; returns the sizes (MimicError if a rule fails).

    ``ctx.meta`` is updated in place with normalised values.  Order: metadata (types, ranges,
    rules), then the sizes, then every array (dtype, shape, finite, range, rule), then the cross rules.
    """
    name, pre = ctx.name, schema.prefix
    for m in schema.meta:
        if m.key not in ctx.meta:
            if m.optional:
                continue
            raise MimicError(f"{name}: {_lacks(schema.meta_name)} lacks {m.key!r}")
        ctx.meta[m.key] = check_meta_value(m, ctx.meta[m.key], m.key, ctx, schema.meta_name)
    known = {a.key for a in schema.arrays}
    if not schema.extra_arrays:
        extra = sorted(set(ctx.arrays) - known)
        if extra:
            raise MimicError(f"{name}: unknown array {pre + extra[0]!r} in the model file")
    for a in schema.arrays:
        if a.key not in ctx.arrays and not a.optional:
            raise MimicError(f"{name}: the model file lacks the array {pre + a.key!r}")
    ctx.sizes = _sizes(schema, ctx)
    for a in schema.arrays:
        if a.key in ctx.arrays:
            check_array(schema, a, ctx.arrays[a.key], ctx)
    for c in schema.cross:
        why = c.check(ctx)
        if why:
            raise MimicError(f"{name}: {why}")
    return ctx.sizes


def isclose(a: float, b: float, rel: float = 1e-6) -> bool:
    return math.isclose(a, b, rel_tol=rel, abs_tol=1e-12)
