"""The command line on the bundled CMU walks: fit, synth with commands, determinism, bad input."""
import csv
from importlib import resources
from pathlib import Path

import pytest
from runner import run_cli

DATA = Path(str(resources.files("mimic") / "data" / "cmu"))
WALKS = [DATA / f for f in ("142_02.bvh", "142_03.bvh", "142_08.bvh", "142_09.bvh", "142_11.bvh")]


def mimic(*args, check=True):
    r = run_cli(*args)
    if check and r.returncode != 0:
        raise AssertionError(f"mimic {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr}")
    return r


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    out = d / "walks.npz"
    r = mimic("fit", *WALKS, "--labels", DATA / "labels.csv", "-o", out, "--seed", "3")
    assert "medoids" in r.stdout and "cut points" in r.stdout and "dims kept" in r.stdout
    return out


def read_timeline(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_commands_are_reached_and_no_clip_is_copied_whole(model, tmp_path):
    cmds = [("happy", 4), ("marching", 14), ("clumsy", 24), ("joy", 34), ("happy", 44)]
    args = [a for c, t in cmds for a in ("--command", f"{c}@{t}")]
    mimic("synth", model, "-o", tmp_path / "o.bvh", "--seconds", 54, "--seed", 1,
          "--timeline", tmp_path / "t.csv", *args)
    rows = read_timeline(tmp_path / "t.csv")
    assert len(rows) == 54 * 30
    assert list(rows[0].keys())[:8] == ["frame", "time_s", "source_clip", "source_frame", "blend", "cluster",
                                        "label", "command"]
    for label, t in cmds:
        f0 = t * 30
        assert rows[f0]["command"] == label
        later = [int(r["frame"]) for r in rows[f0:f0 + 10 * 30] if r["label"] == label]
        assert later, f"{label} requested at {t}s never shown within 10 s"
    # novelty: the longest stretch played straight from one clip is shorter than that clip
    runs, cur = [], 1
    for a, b in zip(rows, rows[1:]):
        same = a["source_clip"] == b["source_clip"] and int(b["source_frame"]) == int(a["source_frame"]) + 1
        cur = cur + 1 if same else 1
        runs.append(cur)
    lengths = {p.stem: int(open(p).read().split("Frames:")[1].split()[0]) for p in WALKS}
    assert max(runs) < min(lengths.values())
    assert len({r["source_clip"] for r in rows}) >= 3


def test_same_seed_gives_byte_identical_bvh(model, tmp_path):
    for name in ("a", "b"):
        mimic("synth", model, "-o", tmp_path / f"{name}.bvh", "--seconds", 10, "--seed", 7, "--command", "joy@3")
    mimic("synth", model, "-o", tmp_path / "c.bvh", "--seconds", 10, "--seed", 8, "--command", "joy@3")
    a, b, c = ((tmp_path / f"{n}.bvh").read_bytes() for n in "abc")
    assert a == b
    assert a != c


def test_info_json(model):
    import json

    info = json.loads(mimic("info", model, "--json").stdout)
    assert info["format"] == "bvh" and info["cut_points"] > 0 and set(info["labels"]) == {"clumsy", "happy", "joy",
                                                                                          "marching"}
    assert mimic("info", model).stdout.count("medoids") >= 1


@pytest.mark.slow
def test_demo_writes_a_bvh_and_timeline(tmp_path):
    r = mimic("demo", "--out", tmp_path, "--seconds", 20)
    assert (tmp_path / "demo.bvh").stat().st_size > 0
    rows = read_timeline(tmp_path / "demo_timeline.csv")
    assert len(rows) == 600
    assert len({r["label"] for r in rows}) >= 3, "the demo should switch between styles"
    assert "reached after" in r.stdout
    # an independent parser sees the source skeleton and every frame
    import bvh as bvh_pkg

    out = bvh_pkg.Bvh((tmp_path / "demo.bvh").read_text())
    src = bvh_pkg.Bvh((DATA / "142_08.bvh").read_text())
    assert out.get_joints_names() == src.get_joints_names()
    assert out.nframes == 600 and abs(out.frame_time - 1 / 30) < 1e-5
    for j in ("Hips", "LeftFoot", "Head"):
        assert out.joint_offset(j) == src.joint_offset(j)
        assert out.joint_channels(j) == src.joint_channels(j)


def _bad_bvh(tmp_path):
    text = (DATA / "142_08.bvh").read_text()
    p = tmp_path / "broken.bvh"
    p.write_text(text[: int(len(text) * 0.6)])  # truncated motion section
    return p


BAD = {
    "missing-input": lambda d, m: ["fit", d / "nope.bvh", "-o", d / "out.npz"],
    "truncated-bvh": lambda d, m: ["fit", _bad_bvh(d), "-o", d / "out.npz"],
    "not-a-bvh": lambda d, m: ["fit", _write(d / "x.bvh", "hello"), "-o", d / "out.npz"],
    "unsupported-suffix": lambda d, m: ["fit", _write(d / "x.xyz", "1 2 3"), "-o", d / "out.npz"],
    "alpha-negative": lambda d, m: ["fit", WALKS[0], "-o", d / "out.npz", "--alpha", "-1"],
    "medoids-word": lambda d, m: ["fit", WALKS[0], "-o", d / "out.npz", "--medoids", "lots"],
    "theta-zero": lambda d, m: ["fit", WALKS[0], "-o", d / "out.npz", "--theta", "0"],
    "energy-above-one": lambda d, m: ["fit", WALKS[0], "-o", d / "out.npz", "--energy", "2"],
    "labels-bad-header": lambda d, m: ["fit", WALKS[0], "-o", d / "out.npz", "--labels", _write(d / "l.csv", "a,b\n")],
    "labels-unknown-file": lambda d, m: ["fit", WALKS[0], "-o", d / "out.npz", "--labels",
                                         _write(d / "l.csv", "file,start_s,end_s,label\nzzz.bvh,0,1,x\n")],
    "unknown-label": lambda d, m: ["synth", m, "-o", d / "out.bvh", "--seconds", "3", "--command", "skip@1"],
    "command-format": lambda d, m: ["synth", m, "-o", d / "out.bvh", "--seconds", "3", "--command", "happy"],
    "command-time": lambda d, m: ["synth", m, "-o", d / "out.bvh", "--seconds", "3", "--command", "happy@soon"],
    "seconds-zero": lambda d, m: ["synth", m, "-o", d / "out.bvh", "--seconds", "0"],
    "lookahead-zero": lambda d, m: ["synth", m, "-o", d / "out.bvh", "--seconds", "3", "--lookahead", "0"],
    "model-not-npz": lambda d, m: ["synth", WALKS[0], "-o", d / "out.bvh", "--seconds", "3"],
    "model-missing": lambda d, m: ["info", d / "none.npz"],
    "wrong-output-format": lambda d, m: ["synth", m, "-o", d / "out.c3d", "--seconds", "3"],
    "points-on-bvh": lambda d, m: ["fit", WALKS[0], "-o", d / "out.npz", "--points", "contour44"],
    "size-on-bvh": lambda d, m: ["fit", WALKS[0], "-o", d / "out.npz", "--size", "64x64"],
    "usage-missing-output": lambda d, m: ["fit", WALKS[0]],
    "usage-unknown-option": lambda d, m: ["synth", m, "-o", d / "out.bvh", "--seconds", "3", "--speed", "2"],
    "usage-extra-argument": lambda d, m: ["info", m, m],
    "usage-not-a-number": lambda d, m: ["synth", m, "-o", d / "out.bvh", "--seconds", "three"],
    "usage-unknown-command": lambda d, m: ["fitt", WALKS[0]],
}


def _write(p, text):
    p.write_text(text)
    return p


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_exits_2_with_one_line_and_no_output(case, model, tmp_path):
    r = mimic(*BAD[case](tmp_path, model), check=False)
    assert r.returncode == 2, (r.returncode, r.stderr)
    err = r.stderr.strip().splitlines()
    assert "Traceback" not in r.stderr
    assert len(err) == 1 and err[0].startswith("mimic: error:"), r.stderr
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(("out", ".out"))]
    assert leftovers == []


def test_an_interrupt_anywhere_is_one_line_and_exit_130(monkeypatch, tmp_path):
    """Not typer's handling: KeyboardInterrupt reaches mimic.cli.run, whatever typer does with it."""
    from mimic import MotionModel

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(MotionModel, "load", classmethod(lambda cls, p: interrupted()))
    r = run_cli("synth", tmp_path / "m.npz", "-o", tmp_path / "o.bvh", "--seconds", 2)
    assert (r.returncode, r.stderr) == (130, "mimic: interrupted\n")
    assert list(tmp_path.iterdir()) == []


def test_library_warnings_are_one_line_through_warn(monkeypatch, model, tmp_path):
    import warnings

    from mimic import MotionModel

    real = MotionModel.load.__func__

    def noisy(cls, p):
        warnings.warn("something odd\nover two lines", RuntimeWarning)
        return real(cls, p)

    monkeypatch.setattr(MotionModel, "load", classmethod(noisy))
    r = run_cli("info", model)
    assert r.returncode == 0
    assert r.stderr == "mimic: warning: RuntimeWarning: something odd over two lines\n"
