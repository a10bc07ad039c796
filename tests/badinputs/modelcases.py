"""Broken model files generated from the schema tables themselves (mimic.modelfile, each adapter's source_schema).

For every array: removed, retyped, reshaped, NaN / infinite (floats), below / above its range, its rule
broken; for every metadata key (nested fields and list items too): removed, retyped, NaN, out of range,
a fraction where a whole number is due, its rule broken; every cross rule broken; an unknown key added.
A new key or rule in a table therefore gets its cases without anyone writing them.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mimic.modelfile import SCHEMA, SOURCE_PREFIX
from mimic.schema import Context, MetaSpec

from badinputs import models


@dataclass(frozen=True)
class ModelCase:
    fmt: str            # which fixture model is corrupted
    table: str          # "core" (mimic.modelfile) or "source" (the adapter's source_schema)
    key: str            # array key (with its prefix) or metadata path ("params.alpha", "clips[0].file")
    kind: str           # remove, retype, reshape, nan, inf, huge, below, above, fraction, rule, cross, extra
    valid: bool = False     # the change is allowed (an optional key removed): the file must still load

    @property
    def id(self) -> str:
        return f"{self.fmt}:{self.table}:{self.key}:{self.kind}"

    def names(self) -> list[str]:
        """Strings of which the error message must contain at least one."""
        if self.kind == "cross":
            if not CROSS_KEYS:
                model_cases()
            return list(CROSS_KEYS[(self.fmt, self.table, self.key)])
        if self.key.endswith("[0]") and self.kind == "retype":      # an item of the wrong type was appended
            return [self.key[:-2]]
        return [self.key, self.key.rpartition("/")[2]] if self.key.startswith("source/") else [self.key]


CROSS_KEYS: dict = {}


def _schemas():
    from mimic.formats.registry import known_formats

    yield "none", "core", SCHEMA
    for name, cls in sorted(known_formats().items()):
        yield name, "source", cls.source_schema


def _meta_cases(fmt: str, table: str, spec: MetaSpec, path: str):
    """Cases for one metadata spec at ``path`` (nested fields and the first item of a list included)."""
    out = []
    if not path.endswith("]"):
        out.append(ModelCase(fmt, table, path, "remove", valid=spec.optional))
    if spec.type is not object or spec.number is not None:
        out.append(ModelCase(fmt, table, path, "retype"))
    p = spec.number
    if p is not None:
        out.append(ModelCase(fmt, table, path, "nan"))
        if p.low is not None:
            out.append(ModelCase(fmt, table, path, "below"))
        if p.high is not None:
            out.append(ModelCase(fmt, table, path, "above"))
        if p.kind is int:
            out.append(ModelCase(fmt, table, path, "fraction"))
    if spec.rule is not None:
        out.append(ModelCase(fmt, table, path, "rule"))
    if spec.closed:
        out.append(ModelCase(fmt, table, path, "extra"))
    for f in spec.fields:
        out += _meta_cases(fmt, table, f, f"{path}.{f.key}")
    if spec.items is not None:
        out.append(ModelCase(fmt, table, f"{path}[0]", "retype"))      # a wrong item appended
        if spec.items.fields or spec.items.number is not None:
            out += [c for c in _meta_cases(fmt, table, spec.items, f"{path}[0]") if c.kind != "retype"]
    return out


def model_cases() -> list[ModelCase]:
    """Every case of every schema, from the tables alone (the fixture models are built when a case runs)."""
    out = []
    for fmt, table, schema in _schemas():
        pre = schema.prefix
        for a in schema.arrays:
            key = pre + a.key
            out.append(ModelCase(fmt, table, key, "remove", valid=a.optional))
            out += [ModelCase(fmt, table, key, k) for k in ("retype", "reshape")]
            if a.kind == "f":
                out += [ModelCase(fmt, table, key, k) for k in ("nan", "inf", "huge")]
            if a.low is not None:
                out.append(ModelCase(fmt, table, key, "below"))
            if a.high is not None:
                out.append(ModelCase(fmt, table, key, "above"))
            if a.rule is not None:
                out.append(ModelCase(fmt, table, key, "rule"))
        for m in schema.meta:
            out += _meta_cases(fmt, table, m, m.key)
        for c in schema.cross:
            if c.violate is not None:
                CROSS_KEYS[(fmt, table, c.text)] = c.keys
                out.append(ModelCase(fmt, table, c.text, "cross"))
        if not schema.extra_arrays:
            out.append(ModelCase(fmt, table, pre + "surplus", "extra"))
        if table == "core":
            out.append(ModelCase(fmt, table, "surplus_key", "extra"))
    return out


def spec_of(case: ModelCase):
    schema = dict(((f, t), s) for f, t, s in _schemas())[(case.fmt, case.table)]
    if case.kind == "cross" or case.key == "surplus_key":
        return schema, None
    key = case.key[len(schema.prefix):] if case.key.startswith(schema.prefix) and schema.prefix else case.key
    for a in schema.arrays:
        if a.key == key:
            return schema, a
    spec = None
    specs = schema.meta
    for part in _parts(case.key):
        if part == 0:
            spec = spec.items
            specs = spec.fields
            continue
        spec = next((s for s in specs if s.key == part), None)
        if spec is None:
            return schema, None
        specs = spec.fields
    return schema, spec


def _parts(path: str) -> list:
    out = []
    for seg in path.split("."):
        if seg.endswith("[0]"):
            out += [seg[:-3], 0]
        else:
            out.append(seg)
    return out


def _bad_type(spec) -> object:
    if spec.number is not None:
        return "fast"
    return {str: 5, list: 5, dict: [1], bool: "yes"}.get(spec.type, object())


def apply(case: ModelCase) -> dict[str, np.ndarray]:
    """The fixture model's arrays with the case's corruption applied."""
    data = models.model_data(case.fmt)
    meta = json.loads(data["meta_json"].tobytes().decode())
    schema, spec = spec_of(case)
    root = meta if case.table == "core" else meta["source_meta"]
    arrays = {k: v for k, v in data.items() if k != "meta_json" and k.startswith(SOURCE_PREFIX) == (case.table != "core")}
    pre = schema.prefix
    if case.kind == "extra":
        if case.key == "surplus_key":
            meta["surplus_key"] = 1
        elif spec is not None:                                # a closed dict: one unknown field
            _get(root, _parts(case.key))["surplus_field"] = 1
        else:
            data[case.key] = np.zeros(3)
    elif case.kind == "cross":
        local = {k[len(pre):]: v for k, v in arrays.items()} if pre else dict(arrays)
        ctx = Context("bad.npz", root, local)
        cross = next(c for c in schema.cross if c.text == case.key)
        cross.violate(ctx)
        for k in list(arrays):
            del data[k]
        for k, v in local.items():
            data[pre + k] = v
    elif hasattr(spec, "shape"):                               # an array
        k = case.key
        v = data[k]
        if case.kind == "remove":
            del data[k]
        elif case.kind == "retype":
            data[k] = v.astype("U8") if spec.kind == "f" else (v.astype(np.float64) + 0.5 if spec.kind == "i"
                                                                   else v.astype(np.int16))
        elif case.kind == "reshape":
            data[k] = np.concatenate([v.ravel(), v.ravel()[:1]])
        elif case.kind in ("nan", "inf", "huge"):
            w = v.astype(np.float64).copy()
            huge = 1e300 if v.dtype == np.float64 else 1e30          # finite in the array's own dtype
            w.flat[len(w.flat) // 2] = {"nan": math.nan, "inf": math.inf, "huge": huge}[case.kind]
            data[k] = w.astype(v.dtype)
        elif case.kind in ("below", "above"):
            sizes = _sizes(case, meta, data)
            b = spec.low if case.kind == "below" else spec.high
            b = sizes[b] - 1 if isinstance(b, str) else b
            w = v.astype(np.float64 if spec.kind == "f" else np.int64).copy()
            w.flat[len(w.flat) // 2] = b - 1 if case.kind == "below" else b + 1
            data[k] = w.astype(v.dtype if spec.kind == "f" else np.int64)
        elif case.kind == "rule":
            local = {kk[len(pre):]: vv for kk, vv in data.items() if kk.startswith(pre)} if pre else data
            data[k] = spec.rule.violate(v, Context("bad.npz", root, local, sizes=_sizes(case, meta, data)))
    else:                                                      # a metadata key
        parts = _parts(case.key)
        parent = _get(root, parts[:-1])
        last = parts[-1]
        if case.kind == "remove":
            parent.pop(last, None)            # an optional key the fixture lacks: nothing to remove
        elif case.kind == "retype" and last == 0:
            parent.append(_bad_type(spec))
        elif case.kind == "retype":
            parent[last] = _bad_type(spec)
        elif case.kind == "nan":
            parent[last] = math.nan
        elif case.kind in ("below", "above"):
            p = spec.number
            if case.kind == "below":
                parent[last] = p.low if p.low_open else p.low - 1
            else:
                parent[last] = p.high if p.high_open else p.high + 1
        elif case.kind == "fraction":
            parent[last] = (spec.number.low or 0) + 0.5
        elif case.kind == "rule":
            parent[last] = spec.rule.violate(parent[last], Context("bad.npz", root, arrays))
    data["meta_json"] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    return data


def _get(root, parts):
    for p in parts:
        root = root[p]
    return root


def _sizes(case, meta, data) -> dict:
    """The fixture's named sizes (core and source) for range bounds."""
    from mimic.schema import Context as Ctx, check

    good = models.model_data(case.fmt)
    m = json.loads(good["meta_json"].tobytes().decode())
    core = {k: v for k, v in good.items() if k != "meta_json" and not k.startswith(SOURCE_PREFIX)}
    ctx = Ctx("fixture", m, core)
    sizes = check(SCHEMA, ctx)
    if case.table == "source":
        schema, _ = spec_of(case)
        src = {k[len(SOURCE_PREFIX):]: v for k, v in good.items() if k.startswith(SOURCE_PREFIX)}
        sizes = check(schema, Ctx("fixture", m["source_meta"], src, sizes={"n_frames": sizes["n_frames"]}))
    return sizes


def write(case: ModelCase, directory) -> Path:
    """The corrupted model written as ``directory/bad.npz``."""
    p = Path(directory) / "bad.npz"
    with open(p, "wb") as fh:
        np.savez(fh, **apply(case))
    return p
