"""Hypothesis fuzzing of the BVH parser and of the model loader.

Random edits give a clean MimicError or a valid result — never another exception.  A model that
loads after an edit must also synthesize and render (or refuse cleanly): the schema has to stop
everything the rest of the library cannot use.
"""
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mimic import MimicError, MotionModel
from mimic.formats.bvh import parse_bvh

from badinputs import cases as C
from badinputs import models

TOKENS = ["{", "}", "\n", " ", "JOINT", "ROOT", "End Site", "OFFSET", "CHANNELS", "MOTION", "Frames:", "Frame Time:",
          "nan", "inf", "-", "1e308", "1e-300", "0", "7", "-1", "9" * 30, "Xrotation", "Zposition", "\x00", "\r\n"]

edits = st.lists(st.tuples(st.floats(0, 1), st.sampled_from(["delete", "insert", "replace", "truncate"]),
                           st.one_of(st.sampled_from(TOKENS), st.binary(min_size=1, max_size=4).map(
                               lambda b: b.decode("latin-1")))), min_size=1, max_size=6)


def apply_edits(text: str, ops) -> str:
    for where, op, tok in ops:
        i = int(where * len(text))
        if op == "delete":
            text = text[:i] + text[i + len(tok):]
        elif op == "insert":
            text = text[:i] + tok + text[i:]
        elif op == "replace":
            text = text[:i] + tok + text[i + len(tok):]
        else:
            text = text[:i]
    return text


FAST = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
LONG = settings(max_examples=600, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _check_bvh(ops):
    text = apply_edits(C.bvh_text(60), ops)
    try:
        skel, ch, ft = parse_bvh(text, "fuzz.bvh")
    except MimicError as exc:
        assert "\n" not in str(exc)
        return
    assert ch.shape == (ch.shape[0], skel.n_channels) and ch.shape[0] >= 1
    assert np.all(np.isfinite(ch)) and 1e-3 <= ft <= 1.0
    assert len(set(skel.names)) == len(skel.names)


@FAST
@given(edits)
def test_bvh_parser_edits_give_a_clean_error_or_a_valid_file(ops):
    _check_bvh(ops)


@pytest.mark.slow
@LONG
@given(edits)
def test_bvh_parser_edits_long(ops):
    _check_bvh(ops)


# --------------------------------------------------------------------------- model files

VALUES = [np.nan, np.inf, -1, 0, 1, 2 ** 31, -2 ** 31, 1e300, 1e-300, 0.5, 10 ** 6]
JSON_VALUES = st.one_of(st.none(), st.booleans(), st.integers(-2 ** 70, 2 ** 70), st.floats(allow_nan=True),
                        st.text(max_size=8), st.lists(st.integers(-3, 3), max_size=3),
                        st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


def _paths(obj, prefix=()):
    """Every path into a JSON value (dict keys and list indices), depth-first, leaves included."""
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:3]):
            yield from _paths(v, prefix + (i,))


def _set(obj, path, value):
    for p in path[:-1]:
        obj = obj[p]
    obj[path[-1]] = value


def _load_and_use(path: Path, tmp: Path, fmt: str) -> None:
    try:
        m = MotionModel.load(path)
    except MimicError as exc:
        assert "\n" not in str(exc) and str(exc)
        return
    suffix = {"bvh": ".bvh", "c3d": ".c3d", "landmarks": ".npz", "video": ".mp4", "none": None}[fmt]
    try:
        tl = m.synthesize(1.0, seed=0)
        if suffix:
            m.render(tl, tmp / f"out{suffix}")
    except MimicError as exc:
        assert "\n" not in str(exc)


@st.composite
def model_edit(draw, fmt: str):
    data = models.model_data(fmt)
    kind = draw(st.sampled_from(["array", "meta", "bytes"]))
    if kind == "array":
        keys = sorted(k for k in data if k != "meta_json")
        k = draw(st.sampled_from(keys))
        a = data[k].copy()
        if a.size:
            i = draw(st.integers(0, a.size - 1))
            v = draw(st.sampled_from(VALUES))
            try:
                with np.errstate(over="ignore", invalid="ignore"):     # 1e300 into float32 is inf: on purpose
                    a.flat[i] = v
            except (OverflowError, ValueError):
                pass
            if a.dtype.kind == "f":
                a = np.where(np.isfinite(a) | ~np.isfinite(np.asarray(v, dtype=np.float64)), a, 0).astype(a.dtype)
        data[k] = a
        return "npz", data
    if kind == "meta":
        meta = json.loads(data["meta_json"].tobytes().decode())
        paths = [p for p in _paths(meta) if p]
        p = draw(st.sampled_from(paths))
        _set(meta, p, draw(JSON_VALUES))
        data["meta_json"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
        return "npz", data
    raw = bytearray(models.model_path(fmt).read_bytes())
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(raw) - 1))
        raw[i] = draw(st.integers(0, 255))
    return "raw", bytes(raw)


def _write(edit, path: Path) -> Path:
    kind, payload = edit
    if kind == "raw":
        path.write_bytes(payload)
    else:
        with open(path, "wb") as fh:
            np.savez(fh, **payload)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["none", "bvh"])
@FAST
@given(data=st.data())
def test_model_edits_give_a_clean_error_or_a_usable_model(tmp_path, fmt, data):
    edit = data.draw(model_edit(fmt))
    _load_and_use(_write(edit, tmp_path / "fuzz.npz"), tmp_path, fmt)


@pytest.mark.slow
@pytest.mark.parametrize("fmt", models.FORMATS)
@LONG
@given(data=st.data())
def test_model_edits_long(tmp_path, fmt, data):
    edit = data.draw(model_edit(fmt))
    _load_and_use(_write(edit, tmp_path / "fuzz.npz"), tmp_path, fmt)
