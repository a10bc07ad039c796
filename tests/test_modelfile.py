"""mimic.modelfile: the schema drives save and load; every key's absence or bad shape is named."""
import json

import numpy as np
import pytest

from mimic import MimicError, MotionModel
from mimic.modelfile import ARRAYS, META, SIZES

from fixture_models import styles_frameset


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    path = tmp_path_factory.mktemp("mf") / "m.npz"
    fs = styles_frameset()
    fs.speed = np.abs(np.sin(np.arange(fs.n_frames) / 10.0)).astype(np.float32)   # every optional array present
    fs.contacts = (np.arange(fs.n_frames)[:, None] // np.array([[7, 11]])) % 2 == 0
    fs.contact_names = ["left", "right"]
    MotionModel(seed=1).fit(fs).save(path)
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    return data


def write(tmp_path, data, meta=None):
    data = dict(data)
    if meta is not None:
        data["meta_json"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    p = tmp_path / "bad.npz"
    np.savez(p, **data)
    return p


def meta_of(data):
    return json.loads(bytes(data["meta_json"]).decode())


def test_the_file_holds_exactly_the_schema(saved):
    keys = {k for k in saved if not k.startswith("source/")} - {"meta_json"}
    assert keys == {a.key for a in ARRAYS}
    assert set(meta_of(saved)) == {"format_version", "library"} | {m.key for m in META}
    assert all(t in ("array", "meta") for t, _, _ in SIZES.values())


@pytest.mark.parametrize("spec", [a for a in ARRAYS if not a.optional], ids=lambda a: a.key)
def test_a_missing_array_is_named(saved, tmp_path, spec):
    data = {k: v for k, v in saved.items() if k != spec.key}
    with pytest.raises(MimicError, match=f"bad.npz: .*{spec.key}"):
        MotionModel.load(write(tmp_path, data))


@pytest.mark.parametrize("spec", ARRAYS, ids=lambda a: a.key)
def test_a_reshaped_array_is_named_with_its_sizes(saved, tmp_path, spec):
    data = dict(saved)
    data[spec.key] = np.concatenate([saved[spec.key].ravel(), saved[spec.key].ravel()[:1]])
    with pytest.raises(MimicError, match=r"^bad.npz: ") as e:
        MotionModel.load(write(tmp_path, data))
    # the array itself, or the size it defines ("... expected (124,) (n_cut; n_cut from cut_frames)")
    assert spec.key in str(e.value)


@pytest.mark.parametrize("spec", META, ids=lambda m: m.key)
def test_a_missing_metadata_key_is_named(saved, tmp_path, spec):
    meta = meta_of(saved)
    del meta[spec.key]
    with pytest.raises(MimicError, match=f"bad.npz: the model metadata lacks '{spec.key}'"):
        MotionModel.load(write(tmp_path, saved, meta))


def test_round_trip_keeps_every_schema_value(saved, tmp_path):
    m = MotionModel.load(write(tmp_path, saved))
    for a in ARRAYS:
        if a.key in saved:
            obj = m
            for part in a.attr.split("."):
                obj = getattr(obj, part)
            np.testing.assert_array_equal(obj, saved[a.key])
    assert m.get_params()["seed"] == 1 and isinstance(m.fps_, float)


# --------------------------------------------------------------------------- cases from the tables

from badinputs import modelcases  # noqa: E402

CASES = modelcases.model_cases()
# the fast subset: one case of every kind for the format-free and the BVH model, and their cross rules;
# the rest (every key of every format) run with the slow tests
_FIRST = {}
for _c in CASES:
    if _c.fmt in ("none", "bvh"):
        _FIRST.setdefault((_c.fmt, _c.kind), _c)
FAST = set(_FIRST.values()) | {c for c in CASES if c.kind == "cross" and c.fmt in ("none", "bvh")}


def test_the_generated_cases_cover_every_key_and_rule():
    from mimic.formats.registry import known_formats

    keys = {(c.fmt, c.key) for c in CASES}
    assert all(("none", a.key) in keys for a in ARRAYS) and all(("none", m.key) in keys for m in META)
    for name, cls in known_formats().items():
        s = cls.source_schema
        assert s is not None, f"the {name} adapter declares no source_schema"
        assert all((name, "source/" + a.key) in keys for a in s.arrays)
        assert all((name, m.key) in keys for m in s.meta)
        assert sum(c.kind == "cross" for c in CASES if c.fmt == name) == sum(x.violate is not None for x in s.cross)
    # every integer array has a range or a rule; every rule and cross rule has a counter-example
    for _, _, schema in modelcases._schemas():
        for a in schema.arrays:
            assert a.kind == "f" or a.low is not None or a.high is not None or a.rule is not None, a.key
    assert len(CASES) >= 300


@pytest.mark.parametrize("case", [c if c in FAST else pytest.param(c, marks=pytest.mark.slow) for c in CASES],
                         ids=lambda c: c.id)
def test_every_broken_key_is_one_line_naming_it(case, tmp_path):
    path = modelcases.write(case, tmp_path)
    try:
        MotionModel.load(path)
    except MimicError as exc:
        msg = str(exc)
    else:
        assert case.valid, f"{case.id} was accepted"
        return
    assert msg.startswith("bad.npz: ") and "\n" not in msg and len(msg) < 400, msg
    assert any(n in msg for n in case.names()), f"{case.id}: {msg}"


@pytest.mark.slow
def test_every_key_an_adapter_writes_is_declared():
    from mimic.formats.registry import known_formats

    from badinputs import models

    for name, cls in known_formats().items():
        data = models.model_data(name)
        meta = meta_of(data)["source_meta"]
        declared = {m.key: m for m in cls.source_schema.meta}
        assert set(meta) <= set(declared), f"{name}: undeclared source_meta keys {set(meta) - set(declared)}"
        arrays = {k[len("source/"):] for k in data if k.startswith("source/")}
        assert arrays <= {a.key for a in cls.source_schema.arrays}, name
        for k, v in meta.items():
            spec = declared[k]
            if spec.fields and isinstance(v, dict):
                assert set(v) <= {f.key for f in spec.fields}, f"{name}: {k} has undeclared fields"


def test_a_file_written_before_min_hold_loads_as_fitted_without_it(saved, tmp_path):
    """Format-3 files written before the fit parameter min_hold existed lack it: they load, report the
    value they were fitted with (0: no hold rule) and synthesize exactly as a file that has it."""
    meta = meta_of(saved)
    assert "min_hold" in meta["params"]
    older = {**meta, "params": {k: v for k, v in meta["params"].items() if k != "min_hold"}}
    m_old = MotionModel.load(write(tmp_path, saved, older))
    assert m_old.min_hold == 0.0
    new = tmp_path / "new.npz"
    np.savez(new, **saved)
    m_new = MotionModel.load(new)
    a, b = m_old.synthesize(10.0, seed=3), m_new.synthesize(10.0, seed=3)
    assert np.array_equal(a.pos, b.pos) and np.array_equal(a.prev_pos, b.prev_pos, equal_nan=True)
