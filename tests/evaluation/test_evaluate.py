"""mimic.evaluation.evaluate and `mimic evaluate` / `mimic plot` on synthesized output of bundled data."""
import csv
import json
import sys

import numpy as np
import pytest
from runner import run_cli

from mimic import MimicError
from mimic.evaluation.metrics import transition_spans


# --------------------------------------------------------------------------- CLI on a bundled walk

def _run(cli, *args):
    """Run the CLI in-process; returns (exit code, stdout, stderr)."""
    r = cli(*args)
    return r.returncode, r.stdout, r.stderr


@pytest.fixture(scope="module")
def synthesized(tmp_path_factory):
    from importlib import resources
    from pathlib import Path

    root = Path(str(resources.files("mimic") / "data" / "cmu"))
    d = tmp_path_factory.mktemp("eval")
    r = run_cli("fit", root / "142_02.bvh", root / "142_08.bvh", "-o", d / "m.npz", "--medoids", "56",
                "--theta", "0.25", "-q")
    assert r.returncode == 0, r.stderr
    r = run_cli("synth", d / "m.npz", "-o", d / "out.bvh", "--seconds", "20", "--command", "142_08@2",
                "--command", "142_02@9", "--command", "142_08@15", "--timeline", d / "tl.csv", "--seed", "3")
    assert r.returncode == 0, r.stderr
    return d


def test_cli_evaluate_json_on_a_synthesized_bundled_walk(synthesized, cli):
    d = synthesized
    code, out, err = _run(cli, "evaluate", d / "m.npz", d / "out.bvh", "--timeline", d / "tl.csv",
                          "--json")
    assert code == 0, err
    rep = json.loads(out)
    assert rep["format"] == "bvh" and rep["frames"] == 600 and rep["seconds"] == pytest.approx(20, abs=0.01)
    q = rep["quality"]
    for key in ("acceleration", "jerk"):
        for part in ("all", "transition"):
            dist = q[key][part]
            assert dist["n"] > 0 and dist["output"]["p50"] <= dist["output"]["p99"] <= dist["output"]["p99.9"]
            assert dist["source"]["p99"] > 0
    assert set(q["foot_skating"]["joints"]) == {"LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"}
    assert q["root"]["jumps"] == 0            # blends and root re-integration keep the root continuous
    assert rep["responsiveness"]["commands"] == 3
    assert [c["label"] for c in rep["responsiveness"]["per_command"]] == ["142_08", "142_02", "142_08"]
    nv = rep["novelty"]
    assert 0 < nv["longest_copy_frames"] <= 600 and 0 < nv["source_share"] <= 1
    assert rep["stalls"]["runs"] == 0
    # the timeline's transitions are what synth reported
    tl_rows = (d / "tl.csv").read_text().splitlines()[1:]
    blend = np.array([float(row.split(",")[4]) for row in tl_rows])
    assert nv["transitions"] == len(transition_spans(blend))


def test_cli_evaluate_table_and_errors(synthesized, cli):
    d = synthesized
    code, out, err = _run(cli, "evaluate", d / "m.npz", d / "out.bvh", "--timeline", d / "tl.csv")
    assert code == 0, err
    for word in ("acceleration", "jerk", "foot skating", "travel joint (Hips) trajectory", "floor", "novelty", "responsiveness",
                 "transition", "latency median"):
        assert word in out
    code, out, err = _run(cli, "evaluate", d / "m.npz", d / "out.bvh")   # no timeline: quality only
    assert code == 0 and "--timeline" in out and "latency median" not in out
    short = d / "short.csv"
    short.write_text("\n".join((d / "tl.csv").read_text().splitlines()[:100]) + "\n")
    code, out, err = _run(cli, "evaluate", d / "m.npz", d / "out.bvh", "--timeline", short)
    assert code == 2 and err.count("\n") == 1 and "timeline has 99 frames" in err
    code, out, err = _run(cli, "evaluate", d / "m.npz", d / "missing.bvh")
    assert code == 2 and "no such output file" in err
    # the timeline of another run of the same model: as many frames, other source frames
    code, _, err = _run(cli, "synth", d / "m.npz", "-o", d / "other.bvh", "--seconds", "20", "--seed", "9",
                        "--timeline", d / "other.csv", "-q")
    assert code == 0, err
    code, out, err = _run(cli, "evaluate", d / "m.npz", d / "out.bvh", "--timeline", d / "other.csv")
    assert (code, out) == (2, "") and err.strip().splitlines() == [
        f"mimic: error: the timeline does not match {d / 'out.bvh'}: outside its transitions the file does not "
        "show the source frames the timeline names (a timeline of another run?)"]
    assert _run(cli, "evaluate", d / "m.npz", d / "other.bvh", "--timeline", d / "other.csv", "-q")[0] == 0
    # an output shorter than the check's window (a blend on either side of a frame) is measured as before,
    # with a blend in it or none (seed 5: none, so every frame is checked)
    for seed in ("2", "5"):
        code, _, err = _run(cli, "synth", d / "m.npz", "-o", d / "tiny.bvh", "--seconds", "0.4", "--seed", seed,
                            "--timeline", d / "tiny.csv", "-q")
        assert code == 0, err
        blends = [float(row["blend"]) for row in csv.DictReader((d / "tiny.csv").open())]
        assert len(blends) == 12 and (max(blends) > 0) == (seed == "2")
        code, out, err = _run(cli, "evaluate", d / "m.npz", d / "tiny.bvh", "--timeline", d / "tiny.csv", "--json")
        assert code == 0 and json.loads(out)["frames"] == 12, err


# --------------------------------------------------------------------------- plots

@pytest.mark.slow
def test_cli_plot_writes_the_pngs(synthesized, cli, monkeypatch):
    pytest.importorskip("matplotlib")
    d = synthesized
    code, out, err = _run(cli, "plot", d / "m.npz", "--out", d / "plots", "--timeline", d / "tl.csv")
    assert code == 0, err
    names = {"pose_space.png", "distance_to_medoid.png", "transition_matrix.png", "responsiveness.png"}
    assert {p.name for p in (d / "plots").iterdir()} == names
    for n in names:
        assert (d / "plots" / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a second plot into the same folder without a timeline says the responsiveness figure is an old one
    code, out, err = _run(cli, "plot", d / "m.npz", "--out", d / "plots")
    assert code == 0 and err.strip().splitlines() == [
        f"mimic: warning: {d / 'plots' / 'responsiveness.png'} is left from an earlier plot (this one has no timeline)"]


def test_plot_without_matplotlib_is_a_clear_error(monkeypatch, tmp_path):
    import mimic.evaluation.plot as mp

    for mod in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setitem(sys.modules, "matplotlib", None)          # makes `import matplotlib` raise ImportError
    with pytest.raises(MimicError, match=r"pip install 'mimic-motion\[plot\]'"):
        mp.plot_model(object(), tmp_path)


@pytest.mark.slow
def test_evaluate_video_output_against_its_source(tmp_path):
    from importlib import resources
    from pathlib import Path

    from mimic import MotionModel
    from mimic.evaluation.evaluate import evaluate
    from mimic.formats import read_inputs

    root = Path(str(resources.files("mimic") / "data" / "video"))
    fs = read_inputs([root / "fire_front.mp4"], size=(32, 24))
    m = MotionModel().fit(fs)
    tl = m.synthesize(6, seed=1)
    m.render(tl, tmp_path / "o.mp4")
    rep = evaluate(m, tmp_path / "o.mp4", tl)
    fc = rep["quality"]["frame_change"]
    assert rep["frames"] == len(tl) and fc["all"]["n"] == len(tl) - 1
    assert fc["all"]["source"]["p50"] > 0
    assert fc["transition"]["n"] > 0
    # the output's frame changes are those of the decoded file: within a few grey levels of the source scale
    assert 0 < fc["all"]["output"]["p50"] < 255
    with pytest.raises(MimicError, match="timeline has"):
        evaluate(m, tmp_path / "o.mp4", m.synthesize(3, seed=1))


@pytest.fixture(scope="module")
def loaded_models(synthesized):
    from mimic import MotionModel

    m = MotionModel.load(synthesized / "m.npz")
    x = MotionModel.load(synthesized / "m.npz").set_params(transition="crossfade")   # time-warped blends
    x._planner = None
    return m, x


from hypothesis import given, settings, strategies as st  # noqa: E402


@pytest.mark.slow
@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), crossfade=st.booleans(), n_cmds=st.integers(0, 4))
def test_evaluate_reads_every_timeline_synth_writes(loaded_models, tmp_path_factory, seed, crossfade, n_cmds):
    """Whatever the seed, commands and blend kind (fractional positions under the crossfade's time warp),
    the timeline CSV synth writes is read back by evaluate exactly."""
    from mimic.evaluation.evaluate import evaluate
    from mimic.timeline import Timeline

    model = loaded_models[1 if crossfade else 0]
    rng = np.random.default_rng(seed)
    # command times on distinct output frames (a time after the last frame, e.g. 5.98 s at 30 fps, is
    # refused, and so are two commands on one frame)
    names = model.label_names_
    frames = rng.choice(int(6.0 * model.fps_), size=n_cmds, replace=False)
    cmds = [(float(f) / model.fps_, names[int(rng.integers(len(names)))]) for f in frames]
    tl = model.synthesize(6.0, cmds, seed=seed)
    d = tmp_path_factory.mktemp("rt")
    (d / "tl.csv").write_text(tl.to_csv())
    back = Timeline.from_csv(d / "tl.csv", fps=model.fps_, label_names=model.label_names_,
                             clip_names=model.clip_names_, clip_starts=model.clip_starts_,
                             clip_stops=model.clip_stops_, contact_names=model.contact_names_)
    assert np.abs(back.pos - tl.pos).max() <= 5e-4
    np.testing.assert_array_equal(back.contacts, tl.contacts)
    np.testing.assert_array_equal(back.command, tl.command)
    if seed % 5 == 0:                   # the whole of `mimic evaluate` now and then (it renders a file)
        model.render(tl, d / "out.bvh")
        rep = evaluate(model, d / "out.bvh", d / "tl.csv")
        assert rep["frames"] == len(tl) and rep["quality"]["foot_skating"] is not None
