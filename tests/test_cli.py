"""The command line on the bundled CMU walks: fit, synth with commands, determinism, bad input."""
import csv
import json
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from runner import run_cli

from mimic.errors import MimicError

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


# --------------------------------------------------------------------------- a CLI that feels finished

COMMANDS = ["fit", "synth", "info", "evaluate", "plot", "serve", "demo"]
ONE_WALK = WALKS[2]                                  # 142_08: 759 frames, happy


def click_app():
    import typer.main

    from mimic.cli import app

    return typer.main.get_command(app)


def quick_fit(out, *extra):
    """One walk with Nc and θ given (no search): well under a second."""
    return mimic("fit", ONE_WALK, "-o", out, "--medoids", "12", "--theta", "0.5", *extra)


def test_version():
    from mimic import __version__

    r = mimic("--version")
    assert (r.stdout, r.stderr) == (f"mimic {__version__}\n", "")


def test_no_arguments_prints_the_help_and_exits_0():
    r = run_cli()
    assert (r.returncode, r.stderr) == (0, "")
    assert r.stdout == mimic("--help").stdout
    assert r.stdout.startswith("Usage: mimic [OPTIONS] COMMAND [ARGS]...\n")
    for c in COMMANDS:
        assert f"\n  {c} " in r.stdout
    assert "--version" in r.stdout and "MIMIC_PROGRESS" in r.stdout


@pytest.mark.parametrize("command", ["", *COMMANDS], ids=["app", *COMMANDS])
def test_help_is_clean_and_documents_every_parameter(command, monkeypatch):
    import re

    args = [command] if command else []
    r = mimic(*args, "--help")
    text = r.stdout
    assert r.stderr == ""
    for artefact in ("<", "{", "list[", "[required]\n  [", "Path]"):
        assert artefact not in text, f"{artefact!r} in the help of {command or 'mimic'}"
    cmd = click_app() if not command else click_app().commands[command]
    assert text.startswith(f"Usage: mimic {command + ' ' if command else ''}[OPTIONS]")
    for p in cmd.params:
        assert " ".join((p.help or "").split()), f"{command} {p.name}: no help text"
        if p.param_type_name == "argument":
            assert f"\n  {p.metavar}" in text
            continue
        row = (", ".join(p.opts) + "".join(f" / {o}" for o in p.secondary_opts)
               + ("" if p.is_flag else " " + (p.metavar or p.name.upper())))
        assert re.search(rf"^  {re.escape(row)}(  |\n)", text, re.M), f"{row!r} not in the help of {command}"
    assert "--help  " in text or "--help\n" in text
    monkeypatch.setenv("COLUMNS", "40")                  # the same text on any terminal
    assert mimic(*args, "--help").stdout == text


def test_help_reads_like_a_finished_tool():
    fit = mimic("fit", "--help").stdout
    assert fit.startswith("Usage: mimic fit [OPTIONS] INPUT...\n")
    assert "\n  -o, --output PATH " in fit and "\n  --mirror / --no-mirror  " in fit and "\n  -q, --quiet  " in fit
    assert "\n  --medoids INTEGER|auto " in fit and "[default: 0.95]" in fit
    assert mimic("synth", "--help").stdout.startswith("Usage: mimic synth [OPTIONS] MODEL\n")
    assert mimic("evaluate", "--help").stdout.startswith("Usage: mimic evaluate [OPTIONS] MODEL SYNTH_OUTPUT\n")
    assert "\n  --command LABEL@SECONDS  " in mimic("synth", "--help").stdout


def test_every_command_has_quiet_and_verbose():
    group = click_app()
    for name in COMMANDS:
        opts = {o: p for p in group.commands[name].params for o in p.opts}
        assert opts["-q"] is opts["--quiet"] and opts["-v"] is opts["--verbose"], name
        assert opts["-q"].is_flag and opts["-v"].is_flag


@pytest.mark.slow
def test_quiet_prints_nothing_and_verbose_adds_the_stage_times(model, tmp_path, monkeypatch):
    import re

    q = quick_fit(tmp_path / "q.npz", "-q")
    assert (q.stdout, q.stderr) == ("", "") and (tmp_path / "q.npz").is_file()
    v = quick_fit(tmp_path / "v.npz", "-v")
    assert "Nc / theta search" in v.stdout and re.search(r"^\*\s+12\s", v.stdout, re.M)
    stages = re.findall(r"^mimic: (.+): (\d+\.\d\d) s$", v.stderr, re.M)
    names = [s for s, _ in stages]
    assert names[:2] == ["reading inputs", "PCA pose space"] and names[-1] == "writing the model file", names
    assert v.stderr.splitlines()[-1].endswith(" s, done")

    out = tmp_path / "o.bvh"
    r = mimic("synth", model, "-o", out, "--seconds", 8, "--command", "joy@2", "--command", "happy@5", "-q")
    assert (r.stdout, r.stderr) == ("", "") and out.is_file()
    r = mimic("synth", model, "-o", tmp_path / "v.bvh", "--seconds", 8, "--command", "joy@2", "--command", "happy@5",
              "-v")
    assert re.search(r"^\s+joy requested at\s+2\.00 s -> (reached after \d+\.\d\d s|not reached)$", r.stdout, re.M)
    assert [s for s, _ in re.findall(r"^mimic: (.+): (\d+\.\d\d) s$", r.stderr, re.M)] == [
        "loading the model", "planning", "rendering frames", "locking feet", "writing BVH"]

    assert mimic("info", model, "-q").stdout == ""
    assert "Nc / theta search" in mimic("info", model, "-v").stdout
    assert mimic("evaluate", model, out, "-q").stdout == ""
    assert "mimic: measuring the output: " in mimic("evaluate", model, out, "-v").stderr

    seen = {}
    monkeypatch.setattr("mimic.viewer.server.serve", lambda m, **kw: seen.update(kw))
    mimic("serve", model, "--no-browser", "--port", 0, "-v")
    assert seen["verbose"] is True and "ready" not in seen
    mimic("serve", model, "--no-browser", "--port", 0, "-q")
    assert seen["verbose"] is False and seen["ready"]("http://x/") is None        # no address printed


PROGRESS_LINE = r"^mimic: (\d+\.\d) s, (.+)$"


def progress_lines(stderr: str) -> list[tuple[float, str]]:
    import re

    return [(float(t), rest) for t, rest in re.findall(PROGRESS_LINE, stderr, re.M)]


@pytest.mark.slow
def test_plain_progress_lines_name_the_stage_and_count_frames(model, tmp_path, monkeypatch):
    import re

    monkeypatch.setenv("MIMIC_PROGRESS", "lines")
    monkeypatch.setattr("mimic.cli.LINE_PERIOD_S", 0.0)          # a line at every beat
    monkeypatch.setattr("mimic.cli.BEAT_S", 0.005)
    r = mimic("synth", model, "-o", tmp_path / "o.bvh", "--seconds", 300)
    lines = progress_lines(r.stderr)
    assert len(lines) >= 3 and lines[-1][1] == "done", r.stderr
    stamps = [t for t, _ in lines]
    assert stamps == sorted(stamps)
    counted = [m for _, rest in lines for m in [re.match(r"(.+): (\d+)/(\d+) \((\d+)%\)", rest)] if m]
    assert counted, r.stderr
    for m in counted:
        assert m.group(1) in ("rendering frames", "writing BVH")
        assert 0 <= int(m.group(2)) <= int(m.group(3))
    order = ["loading the model", "planning", "rendering frames", "locking feet", "writing BVH"]
    seen = [next(i for i, s in enumerate(order) if rest.startswith(s)) for _, rest in lines[:-1]]
    assert seen == sorted(seen)
    monkeypatch.setenv("MIMIC_PROGRESS", "lines")
    q = mimic("synth", model, "-o", tmp_path / "q.bvh", "--seconds", 300, "-q")
    assert q.stderr == ""


def test_a_bar_with_eta_when_progress_is_a_bar(model, tmp_path, monkeypatch):
    monkeypatch.setenv("MIMIC_PROGRESS", "bar")            # (tests/test_cli.py's slow tests: a real terminal)
    r = mimic("synth", model, "-o", tmp_path / "o.bvh", "--seconds", 60)
    assert "\x1b[" in r.stderr and "ETA" in r.stderr and "in all" in r.stderr
    assert "written to" in r.stdout and "\x1b[" not in r.stdout


def test_a_bad_progress_setting_is_one_line(model, tmp_path, monkeypatch):
    monkeypatch.setenv("MIMIC_PROGRESS", "sideways")
    r = mimic("synth", model, "-o", tmp_path / "o.bvh", "--seconds", 2, check=False)
    assert r.returncode == 2 and r.stderr == ("mimic: error: MIMIC_PROGRESS must be auto, bar, lines or off, "
                                              "got 'sideways'\n")
    assert not (tmp_path / "o.bvh").exists()


def test_fit_json_is_one_object_with_the_output_and_timings(tmp_path):
    r = quick_fit(tmp_path / "m.npz", "--json")
    assert r.stderr == ""
    d = json.loads(r.stdout)
    assert d["output"] == str(tmp_path / "m.npz") and d["format"] == "bvh" and d["medoids"] == 12
    assert d["cut_points"] > 0 and d["elapsed_s"] > 0
    names = [s["stage"] for s in d["stages"]]
    assert names[0] == "reading inputs" and "pose-space PDF at cut points" in names
    assert names[-1] == "writing the model file" and all(s["seconds"] >= 0 for s in d["stages"])
    assert d["elapsed_s"] >= sum(s["seconds"] for s in d["stages"]) - 1e-3


def test_synth_json_reports_files_frames_and_reach_times(model, tmp_path):
    out, tl = tmp_path / "o.bvh", tmp_path / "t.csv"
    r = mimic("synth", model, "-o", out, "--seconds", 12, "--command", "joy@2", "--command", "marching@7",
              "--timeline", tl, "--json")
    d = json.loads(r.stdout)
    assert d["files"] == [str(out), str(tl)] and out.is_file() and tl.is_file()
    assert (d["frames"], d["fps"], d["seconds"]) == (360, 30.0, 12.0)
    rows = read_timeline(tl)
    from mimic import MotionModel, Timeline

    m = MotionModel.load(model)
    back = m.read_timeline(tl)
    assert d["transitions"] == len(back.transitions()) > 0
    assert [(c["label"], c["time_s"]) for c in d["commands"]] == [("joy", 2.0), ("marching", 7.0)]
    for c in d["commands"]:                      # the reach time, checked against the timeline itself
        f0, stop = int(c["time_s"] * 30), 360 if c["label"] == "marching" else 210
        hit = next((i for i in range(f0, stop) if rows[i]["label"] == c["label"]), None)
        assert c["reached_after_s"] == (None if hit is None else round((hit - f0) / 30, 3))
    assert [s["stage"] for s in d["stages"]] == ["loading the model", "planning", "rendering frames", "locking feet",
                                                 "writing BVH", "writing the timeline"]


def _other_value(p):
    """A valid value of a fit parameter other than its default."""
    if p.auto:
        return "12" if p.kind is int else "0.5"
    if p.default is None:
        return "1"
    if p.kind is str:
        return next(c for c in p.choices if c != p.default)
    return str(p.default + 1) if p.kind is int else f"{(p.default or 0.125) * 0.8:g}"


def test_every_fit_parameter_reaches_the_model_from_the_command_line(tmp_path):
    from mimic import MotionModel
    from mimic.params import PARAMS

    args = [a for p in PARAMS.values() for a in (p.option, _other_value(p))]
    mimic("fit", ONE_WALK, "-o", tmp_path / "m.npz", "-q", *args)
    got = MotionModel.load(tmp_path / "m.npz").get_params()
    assert got == {n: p.check(_other_value(p)) for n, p in PARAMS.items()}
    assert all(got[n] != p.default for n, p in PARAMS.items())


def test_config_file_sets_parameters_and_the_command_line_overrides_it(tmp_path):
    from mimic import MotionModel
    from mimic.params import defaults

    cfg = tmp_path / "fit.toml"
    cfg.write_text('# fit parameters\nalpha = 0.3\nmedoids = 12\ntheta = 0.5\nnominal = 0.02\nblend_s = 0.3\n'
                   'min_cluster_size = 3\npdf_weight = 1.0\nseed = 4\n')
    mimic("fit", ONE_WALK, "-o", tmp_path / "m.npz", "--config", cfg, "--alpha", "0.35", "--seed", "5", "-q")
    got = MotionModel.load(tmp_path / "m.npz").get_params()
    assert got == {**defaults(), "alpha": 0.35, "medoids": 12, "theta": 0.5, "nominal": 0.02, "blend_s": 0.3,
                   "min_cluster_size": 3, "pdf_weight": 1.0, "seed": 5}
    cfg.write_text('medoids = "auto"\ntheta = "AUTO"\n')
    mimic("fit", ONE_WALK, "-o", tmp_path / "a.npz", "--config", cfg, "-q")
    assert MotionModel.load(tmp_path / "a.npz").get_params() == defaults()


BAD_CONFIG = {
    "unknown-key": ("alpha = 0.3\nalfa = 0.2\n", "unknown key 'alfa'"),
    "string-for-a-number": ('alpha = "0.3"\n', "alpha must be a number > 0, got the string '0.3'"),
    "bool": ("lookahead = true\n", "lookahead must be a whole number in [1, 12]"),
    "out-of-range": ("energy = 1.5\n", "energy must be a number in (0, 1], got 1.5"),
    "not-whole": ("seed = 2.5\n", "seed must be a whole number"),
    "array": ("alpha = [0.3]\n", "alpha must be a number > 0, got list"),
    "table": ("[fit]\nalpha = 0.3\n", "unknown key 'fit'"),
    "not-toml": ("alpha = \n", "not valid TOML"),
    "not-utf8": (b"alpha = 0.3 # \xff\n", "must be UTF-8 text"),
}


@pytest.mark.parametrize("case", sorted(BAD_CONFIG))
def test_a_bad_config_file_is_one_line_and_exit_2(case, tmp_path):
    text, message = BAD_CONFIG[case]
    cfg = tmp_path / "fit.toml"
    (cfg.write_bytes if isinstance(text, bytes) else cfg.write_text)(text)
    r = mimic("fit", ONE_WALK, "-o", tmp_path / "out.npz", "--config", cfg, check=False)
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1, r.stderr
    assert r.stderr.startswith(f"mimic: error: {cfg}: ") and message in r.stderr, r.stderr
    assert not (tmp_path / "out.npz").exists() and r.stdout == ""


def test_the_demo_headline_is_the_measured_switches_and_the_worst_case_comes_second():
    from mimic.cli import _switch_headline, _worst_case

    lat = [{"label": s, "time_s": t, "reached_after_s": r}
           for s, t, r in [("a", 8, 1.2), ("b", 16, 0.4), ("c", 24, 3.1), ("d", 32, 2.0), ("e", 40, 0.9)]]
    assert _switch_headline(lat, 48) == "style switches took 0.4–3.1 s, median 1.2 s over 5 requests in a 48 s run"
    lat.append({"label": "f", "time_s": 46, "reached_after_s": None})
    assert _switch_headline(lat, 48).endswith("; 1 not reached before the next request")
    assert _switch_headline(lat[:1], 10) == "style switches took 1.2 s, median 1.2 s over 1 request in a 10 s run"
    assert _worst_case({"a": 8.5, "b": 18.1, "c": None}) == (
        "worst case from the model's graph: up to 18.1 s (b) from the least favourable subsequence along the "
        "shortest route; c not reachable from every subsequence")


@pytest.mark.slow
def test_demo_summary_leads_with_the_measured_switches(tmp_path, monkeypatch):
    import re

    monkeypatch.setenv("MIMIC_CACHE", str(tmp_path / "cache"))
    r = mimic("demo", "--out", tmp_path / "d", "--seconds", 30)
    lines = r.stdout.splitlines()
    took = sorted(float(x) for x in re.findall(r"reached after (\d+\.\d\d) s", r.stdout))
    m = re.match(r"style switches took (\d+\.\d)–(\d+\.\d) s, median (\d+\.\d) s over (\d+) requests in a 30 s run$",
                 lines[0])
    assert m, lines[0]
    assert (float(m.group(1)), float(m.group(2)), int(m.group(4))) == (round(took[0], 1), round(took[-1], 1),
                                                                       len(took))
    assert abs(float(m.group(3)) - float(np.median(took))) <= 0.05 + 1e-9
    assert lines[1].startswith("worst case from the model's graph: up to ")
    q = mimic("demo", "--out", tmp_path / "q", "--seconds", 30, "-q")
    assert (q.stdout, q.stderr) == ("", "") and (tmp_path / "q" / "demo.bvh").is_file()
    assert (tmp_path / "q" / "demo.bvh").read_bytes() == (tmp_path / "d" / "demo.bvh").read_bytes()


# --------------------------------------------------------------------------- real processes

def start_mimic(*args, tmp, stderr, env=None):
    import os
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(root / "src"), MIMIC_CACHE=str(tmp / "cache"), **(env or {}))
    return subprocess.Popen([sys.executable, "-m", "mimic", *map(str, args)], stdout=subprocess.PIPE, stderr=stderr,
                            env=env, cwd=tmp, text=True)


@pytest.mark.slow
def test_a_long_fit_without_a_terminal_prints_a_progress_line_at_least_every_5_s(tmp_path):
    """150 copies of the five walks (~100k frames): lines every 2 s through reading, k-medoids, the PDF and saving."""
    import subprocess

    src = tmp_path / "walks"
    src.mkdir()
    rows = read_timeline(DATA / "labels.csv")
    with open(src / "labels.csv", "w") as fh:
        fh.write("file,start_s,end_s,label\n")
        for r in range(30):
            for w in WALKS:
                (src / f"r{r}_{w.name}").symlink_to(w)
            for row in rows:
                fh.write(f"r{r}_{row['file']},{row['start_s']},{row['end_s']},{row['label']}\n")
    inputs = sorted(src.glob("r*.bvh"))
    proc = start_mimic("fit", *inputs, "--labels", src / "labels.csv", "-o", tmp_path / "big.npz", tmp=tmp_path,
                       stderr=subprocess.PIPE, env={"MIMIC_PROGRESS": "auto"})
    out, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, err
    lines = progress_lines(err)
    # nothing but progress lines on stderr (and warnings: this data set misses the reach criterion)
    assert len([ln for ln in err.splitlines() if not ln.startswith("mimic: warning:")]) == len(lines), err
    assert len(lines) >= 4 and lines[-1][1] == "done", err
    stamps = [t for t, _ in lines]
    assert stamps[0] <= 5.0
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    # stamps are printed to 0.1 s: a stage that ends within it shares its stamp with the next line
    assert all(0 <= g <= 5.0 for g in gaps), (min(gaps), max(gaps), err)
    order = ["reading inputs", "PCA pose space", "k-medoids", "assignment", "θ search", "waypoints",
             "pose-space PDF", "transition matrix", "planner tables", "writing the model file"]
    seen = [next(i for i, s in enumerate(order) if rest.startswith(s)) for _, rest in lines[:-1]]
    assert seen == sorted(seen), err
    assert any(rest.startswith("reading inputs: ") and "/150 (" in rest for _, rest in lines), err
    assert "model written to" in out


@pytest.mark.slow
def test_on_a_terminal_progress_is_a_bar_and_stdout_stays_clean(model, tmp_path):
    import os
    import pty
    import select

    master, slave = pty.openpty()
    proc = start_mimic("synth", model, "-o", tmp_path / "o.bvh", "--seconds", 3600, tmp=tmp_path, stderr=slave,
                       env={"MIMIC_PROGRESS": "auto", "COLUMNS": "120"})
    os.close(slave)
    seen = b""
    while True:
        ready, _, _ = select.select([master], [], [], 1.0)
        if ready:
            try:
                chunk = os.read(master, 65536)
            except OSError:                    # the child closed the terminal
                break
            if not chunk:
                break
            seen += chunk
        elif proc.poll() is not None:
            break
    os.close(master)
    out = proc.stdout.read()
    assert proc.wait(timeout=60) == 0
    text = seen.decode("utf-8", "replace")
    assert "\x1b[" in text and "ETA" in text and "%" in text and "in all" in text
    assert "rendering frames" in text and "writing BVH" in text
    assert "mimic: " not in text                           # no plain lines on a terminal
    assert out.startswith("108000 frames (3600.00 s)") and "\x1b" not in out


@pytest.mark.slow
def test_a_closed_pipe_is_quiet(tmp_path):
    import subprocess

    proc = start_mimic("--help", tmp=tmp_path, stderr=subprocess.PIPE)
    proc.stdout.close()                                    # the reader leaves before mimic writes
    _, err = proc.communicate(timeout=60)
    assert (proc.returncode, err) == (141, "")


def test_fit_imports_kmedoids_without_scikit_learn_and_gives_the_same_model(tmp_path):
    """`mimic fit` loads kmedoids with its sklearn import made to fail (about 1 s of start-up); the
    model is byte for byte the one a process with scikit-learn loaded first writes."""
    import subprocess
    import sys

    from mimic.demo import demo_paths

    paths, labels = demo_paths()
    args = [str(p) for p in paths] + ["--labels", str(labels), "-q"]
    probe = ("import sys, runpy; sys.argv = ['mimic', 'fit', *sys.argv[2:]]; {pre}"
             "from mimic.cli import main\ntry:\n    main()\nexcept SystemExit:\n    pass\n"
             "print('SKLEARN', 'sklearn' in sys.modules, 'scipy.stats' in sys.modules, file=sys.stderr)")
    out = {}
    for tag, pre in (("alone", ""), ("with", "import sklearn.base; ")):
        model = tmp_path / f"{tag}.npz"
        r = subprocess.run([sys.executable, "-c", probe.format(pre=pre), "x", *args, "-o", str(model)],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-2000:]
        out[tag] = (model.read_bytes(), r.stderr.strip().splitlines()[-1])
    assert out["alone"][1] == "SKLEARN False False"          # neither scikit-learn nor scipy.stats was loaded
    assert out["with"][1].startswith("SKLEARN True")
    assert out["alone"][0] == out["with"][0]


# --------------------------------------------------------------------------- what a user must be told

def test_a_command_not_reached_is_a_warning_whatever_quiet_or_json_say(model, tmp_path):
    # a request 0.1 s before the end cannot be shown in time
    r = mimic("synth", model, "-o", tmp_path / "o.bvh", "--seconds", 8, "--command", "joy@7.9")
    warn = [ln for ln in r.stderr.splitlines() if ln.startswith("mimic: warning:")]
    assert warn == ["mimic: warning: 1 of 1 commands not reached before the next one or the end: joy@7.9 "
                    "(mimic info MODEL says how long each label can take to reach)"], r.stderr
    for flag in ("-q", "--json"):         # a warning is printed whatever -q or --json say
        r = mimic("synth", model, "-o", tmp_path / "q.bvh", "--seconds", 8, "--command", "joy@7.9", flag)
        assert [ln for ln in r.stderr.splitlines() if ln.startswith("mimic: warning:")] == warn, flag
        assert r.stdout == "" if flag == "-q" else json.loads(r.stdout)["commands"][0]["reached_after_s"] is None
    r = mimic("synth", model, "-o", tmp_path / "p.bvh", "--seconds", 8, "--command", "joy@2")
    assert "warning" not in r.stderr


def test_two_commands_on_one_frame_are_refused(model, tmp_path):
    r = mimic("synth", model, "-o", tmp_path / "o.bvh", "--seconds", 8, "--command", "joy@1",
              "--command", "happy@1.01", check=False)        # 30 fps: both on frame 30
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        "mimic: error: the commands joy@1 and happy@1.01 fall on the same output frame; give each command "
        "a time of its own"]
    assert not (tmp_path / "o.bvh").exists()


def test_evaluate_of_a_mocap_glb_says_to_evaluate_the_bvh(model, tmp_path):
    mimic("synth", model, "-o", tmp_path / "o.glb", "--seconds", 2)
    r = mimic("evaluate", model, tmp_path / "o.glb", check=False)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "measured from its BVH" in r.stderr and "Traceback" not in r.stderr


def test_unreachable_label_warning_names_it_and_the_remedy(capsys):
    from mimic.cli import _warn_unreachable

    class Stub:
        def __init__(self, auto):
            self.auto = auto

        def info(self):
            return {"theta_auto": self.auto, "unreachable_labels": {
                "dance": {"best_wait_s": None, "reachable_from": 0.0, "why": "not reachable from any state "
                          "within the smoothness budget"},
                "walk": {"best_wait_s": 2.0, "reachable_from": 0.5, "why": "..."}}}

    _warn_unreachable(Stub(True))
    err = capsys.readouterr().err.splitlines()
    assert err == ["mimic: warning: label dance: not reachable from any state within the smoothness budget; "
                   "commands for it will not be followed: a larger --theta trades smoothness for reach"]          # walk is reachable from half: the summary says so
    _warn_unreachable(Stub(False))
    assert "fewer --medoids" in capsys.readouterr().err


def test_a_fit_whose_automatic_search_kept_a_graph_that_misses_its_criteria_says_what_it_misses(capsys):
    from mimic.cli import _warn_unreachable

    class Stub:
        def __init__(self, unmet, auto=True):
            self.seg = {"unmet": unmet, "auto_medoids": auto, "auto_theta": False}

        def info(self):
            return {"segmentation": self.seg, "mean_subsequence_s": 9.21, "unreachable_labels": {}}

    _warn_unreachable(Stub(["19 cut points, 101 wanted (the output loops a few subsequences)"]))
    assert capsys.readouterr().err.splitlines() == [
        "mimic: warning: no Nc / theta tried meets every criterion of the automatic search; the graph kept has "
        "19 cut points, 101 wanted (the output loops a few subsequences); mean subsequence 9.21 s "
        "(mimic fit -v lists every Nc tried)"]
    for quiet in (Stub([]), Stub(["x"], auto=False)):         # met; or Nc and theta both given by the user
        _warn_unreachable(quiet)
        assert capsys.readouterr().err == ""


def test_demo_on_a_busy_port_fails_before_it_fits_and_a_free_one_is_served_as_bound(monkeypatch):
    import socket

    from mimic import demo

    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen(1)
    port = busy.getsockname()[1]
    fits = []
    monkeypatch.setattr(demo, "demo_model", lambda *a, **k: fits.append(1) or (_ for _ in ()).throw(AssertionError))
    try:
        r = mimic("demo", "--no-browser", "--port", port, check=False)
    finally:
        busy.close()
    assert (r.returncode, r.stdout, fits) == (2, "", [])
    assert r.stderr.strip().splitlines() == [f"mimic: error: cannot listen on 127.0.0.1:{port}: Address already in use"]
    # a free port: bound before the demo runs, and that very socket is what the viewer serves
    import mimic.viewer.server as server

    seen = {}
    real_bind = server.bind_socket
    monkeypatch.setattr(server, "bind_socket", lambda *a, **k: seen.setdefault("bound", real_bind(*a, **k)))
    monkeypatch.setattr("mimic.cli._demo_run", lambda *a: seen.setdefault("ran_after_bind", "bound" in seen) and "M")
    monkeypatch.setattr(server, "serve", lambda m, **kw: seen.update(model=m, served=kw["sock"]))
    assert mimic("demo", "--no-browser", "--port", 0).returncode == 0
    try:
        assert seen["ran_after_bind"] is True and seen["model"] == "M" and seen["served"] is seen["bound"]
    finally:
        seen["bound"].close()
    # the demo fails after binding: its socket is closed, the port free again
    seen.clear()

    def fail(*a):
        raise MimicError("no demo today")

    monkeypatch.setattr("mimic.cli._demo_run", fail)
    r = mimic("demo", "--no-browser", "--port", 0, check=False)
    assert (r.returncode, r.stderr.strip()) == (2, "mimic: error: no demo today") and seen["bound"].fileno() == -1


def test_demo_cache_in_a_missing_folder_is_not_created(tmp_path, monkeypatch):
    from mimic import demo

    monkeypatch.setenv("MIMIC_CACHE", str(tmp_path / "no" / "such" / "cache"))
    monkeypatch.setattr(demo, "fit_demo", lambda progress=None: type("M", (), {"save": lambda self, p: None})())
    model, cached, why = demo.demo_model()
    assert cached is None and "no/such/cache" in why and not (tmp_path / "no").exists()
    monkeypatch.setenv("MIMIC_CACHE", str(tmp_path / "cache"))           # a new folder in one that exists: made
    saved = []
    monkeypatch.setattr(demo, "fit_demo", lambda progress=None: type("M", (), {"save": lambda self, p: saved.append(p)})())
    model, cached, hit = demo.demo_model()
    assert hit is False and cached.parent == tmp_path / "cache" and saved == [cached]
    (tmp_path / "file").write_text("x")
    monkeypatch.setenv("MIMIC_CACHE", str(tmp_path / "file"))            # a file, not a folder
    model, cached, why = demo.demo_model()
    assert cached is None and str(tmp_path / "file") in why
