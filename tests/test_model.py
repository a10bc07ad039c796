"""MotionModel end to end on a format-free frame set: fit, save/load, determinism, errors."""
import json

import numpy as np
import pytest

import fixture_models
from mimic import MimicError, MotionModel


def styles_frameset():
    """The viewer tests' three cyclic styles, with a source_meta entry to round-trip."""
    fs = fixture_models.styles_frameset()
    fs.source_meta = {"k": 1}
    return fs


@pytest.fixture(scope="module")
def model():
    return MotionModel(seed=1).fit(styles_frameset())


def test_fit_reports_a_connected_model(model):
    info = model.info()
    assert info["dims_kept"] >= 2 and info["cut_points"] > 10 and info["clusters"] >= 2
    assert info["segmentation"]["labels_covered"] == 3
    json.dumps(info)  # JSON-able


def test_save_load_round_trip_gives_identical_synthesis(model, tmp_path):
    path = tmp_path / "m.npz"
    model.save(path)
    with np.load(path, allow_pickle=False) as z:      # no object arrays in the file
        assert "meta_json" in z.files and all(z[k].dtype != object for k in z.files)
    again = MotionModel.load(path)
    cmds = [(0.0, "a"), (3.0, "c"), (6.0, "b")]
    t1 = model.synthesize(10, cmds, seed=4)
    t2 = again.synthesize(10, cmds, seed=4)
    np.testing.assert_array_equal(t1.pos, t2.pos)
    np.testing.assert_array_equal(t1.label, t2.label)
    assert again.source_meta_ == {"k": 1}
    np.testing.assert_array_equal(again.source_["x"], np.arange(1500.0))


def test_commands_are_obeyed(model):
    cmds = [(0.0, "a"), (4.0, "b"), (8.0, "c"), (12.0, "a")]
    tl = model.synthesize(16, cmds, seed=0)
    for t, name in cmds:
        f0 = int(t * tl.fps)
        lab = model.label_names_.index(name)
        hit = np.flatnonzero(tl.label[f0:] == lab)
        assert hit.size and hit[0] / tl.fps < 3.0, f"{name} not reached within 3 s of {t} s"


def test_two_commands_on_one_output_frame_are_refused_unless_not_strict(model):
    step = 0.4 / model.fps_                        # both round to the same frame
    with pytest.raises(MimicError, match=r"^the commands a@4 and b@4\.\d+ fall on the same output frame"):
        model.synthesize(8, [(4.0, "a"), (4.0 + step, "b")], seed=0)
    tl = model.synthesize(8, [(4.0, "a"), (4.0 + step, "b")], seed=0, strict=False)    # the later one stands
    assert model.label_names_[tl.command[int(round(4.0 * tl.fps))]] == "b"


def test_timeline_csv_has_the_documented_columns(model):
    tl = model.synthesize(2, seed=0)
    lines = tl.to_csv().splitlines()
    assert lines[0].split(",")[:8] == ["frame", "time_s", "source_clip", "source_frame", "blend", "cluster", "label",
                                       "command"]
    assert len(lines) == len(tl) + 1


def test_unknown_label_and_bad_seconds(model):
    with pytest.raises(MimicError, match="unknown label"):
        model.synthesize(2, [(0.0, "nope")])
    with pytest.raises(MimicError):
        model.synthesize(-1)


@pytest.mark.parametrize("content", [b"", b"not a zip", b"PK\x03\x04garbage"], ids=["empty", "text", "bad-zip"])
def test_corrupt_model_files(tmp_path, content):
    p = tmp_path / "bad.npz"
    p.write_bytes(content)
    with pytest.raises(MimicError):
        MotionModel.load(p)


def test_foreign_npz_and_wrong_version(tmp_path, model):
    p = tmp_path / "foreign.npz"
    np.savez(p, a=np.arange(3))
    with pytest.raises(MimicError, match="not a mimic model"):
        MotionModel.load(p)
    good = tmp_path / "m.npz"
    model.save(good)
    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(bytes(arrays["meta_json"]).decode())
    meta["format_version"] = 999
    arrays["meta_json"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    np.savez(tmp_path / "v.npz", **arrays)
    with pytest.raises(MimicError, match="version"):
        MotionModel.load(tmp_path / "v.npz")


def test_pickled_object_arrays_are_refused(tmp_path):
    p = tmp_path / "evil.npz"
    np.savez(p, meta_json=np.array([{"library": "mimic"}], dtype=object))
    with pytest.raises(MimicError):
        MotionModel.load(p)


def test_a_label_out_of_reach_within_the_smoothness_budget_is_reported():
    """Two nearby loops (a, b) and a third one far away (c): under the budget no transition reaches c,
    and fit and info say so instead of widening θ."""
    from mimic import FrameSet
    from mimic.cli import _summary

    rng = np.random.default_rng(0)
    A = rng.normal(size=(3, 12))
    parts = []
    for r, w, off in [(1.0, 0.21, 0.0), (1.1, 0.24, 0.0), (1.0, 0.22, 6.0)]:
        t = np.arange(400) * w
        base = np.stack([r * np.cos(t), r * np.sin(t), 0.3 * np.sin(2 * t)], 1) + [off, 0, 0]
        parts.append(base @ A + rng.normal(scale=0.02, size=(400, 12)))
    fs = FrameSet(features=np.concatenate(parts), fps=30, clip_starts=[0, 400, 800], clip_stops=[400, 800, 1200],
                  clip_names=["a", "b", "c"], labels=np.repeat([0, 1, 2], 400), label_names=["a", "b", "c"],
                  format="none", source={}, source_meta={})
    m = MotionModel(seed=1).fit(fs)
    info = m.info()
    assert info["segmentation"]["jump"] <= info["segmentation"]["max_jump"]
    assert list(info["unreachable_labels"]) == ["c"] and info["worst_wait_s"]["a"] is not None
    assert info["unreachable_labels"]["c"]["best_wait_s"] is None             # from no state at all
    # the automatic search kept a graph that misses its criteria, and the report says which
    assert info["segmentation"]["unmet"] == [
        "70% of the transitions in one strongly connected graph, 90% wanted (the rest of the data is not played)",
        "2 of 3 labels shown in that graph (commands for the others are not followed)"]
    assert "label c: not reachable from any state within the smoothness budget (best wait none)" in _summary(m)
# --------------------------------------------------------------------------- progress callbacks

class Recorder:
    """A progress callable that keeps every call."""

    def __init__(self):
        self.calls = []

    def __call__(self, stage, done=None, total=None):
        self.calls.append((stage, done, total))

    def stages(self):
        out = []
        for s, _, _ in self.calls:
            if not out or out[-1] != s:
                out.append(s)
        return out


def test_fit_progress_names_the_stages_in_order_and_counts_tasks_without_changing_the_model(model):
    rec = Recorder()
    m = MotionModel(seed=1).fit(styles_frameset(), progress=rec)
    stages = rec.stages()
    order = ["PCA pose space", "k-medoids sample", "k-medoids for Nc", "assignment to medoids", "θ search",
             "waypoints", "pose-space PDF at cut points", "transition matrix", "planner tables"]
    firsts = [next(i for i, s in enumerate(stages) if s.startswith(o)) for o in order]
    assert firsts == sorted(firsts), stages
    ticks = [(s, d, t) for s, d, t in rec.calls if d is not None]
    assert ticks and all(0 <= d and (t is None or d <= t) for _, d, t in ticks)
    # the PCA runs several passes: after the first its total is not known, and it is not said to be
    pca = [(d, t) for s, d, t in ticks if s == "PCA pose space"]
    first_pass = [t for d, t in pca if t is not None]
    assert first_pass and pca[:len(first_pass)] == [(d, t) for d, t in pca if t is not None]
    assert any(t is None for d, t in pca)
    assert any(s.startswith("k-medoids for Nc") and d == t for s, d, t in ticks)    # the FasterPAM tasks finish
    for a, b in zip(ticks, ticks[1:]):            # within a stage counts never go back, over all its passes
        if a[0] == b[0]:
            assert b[1] >= a[1] and (b[2] is None or a[2] is not None and b[2] >= a[2]), (a, b)
    np.testing.assert_array_equal(m.Z_, model.Z_)
    np.testing.assert_array_equal(m.cut_logp_, model.cut_logp_)
    np.testing.assert_array_equal(m.transition_, model.transition_)
    assert m.info() == model.info()
