"""Motion quality on every BVH set and on synthetic variants of its rig (issue 10).

Run:  python benchmarks/bench_rigs.py [--data ../shared/data/mocap] [--minutes 10] [--every 10]
                                      [--sets cmu142,cmu-other,reactidle] [--variants plain,z-up,...]
                                      [--json FILE] [--write DIR] [--seed 0]

Sets (every BVH set in the data folder):

* ``cmu142``: the five CMU 142 walks at 120 fps, labelled by style (clumsy ×2, happy, joy, marching;
  ``src/mimic/data/cmu/labels.csv``);
* ``cmu-other``: CMU 02_01 (walk) and 05_06 (modern dance), labelled by file;
* ``reactidle``: ReActIdle's genuine and acted idle of one person (another rig: 6 channels, metres,
  two calibrations), labelled by file.

Variants (``mimic.formats.bvh.variants``): the files as they are, a static wrapper joint above the root,
Z-up (turned 90° about X), metres (× 0.01), each of the six Euler orders, 6-channel joints.

Each case is fitted with the default parameters, then synthesizes ``--minutes`` of output with a command
every ``--every`` seconds (a label other than the last, seeded) and renders it with inertialized
transitions and with the crossfade (both with foot locks).  Reported per case and transition mode
(``mimic.evaluation.evaluate.evaluate_bvh_channels``, definitions in docs/evaluate.md):

* acceleration and jerk p99.9 at transition frames ÷ the source's p99.9 (and, in brackets, ÷ the p99.9 of
  the source's own values at the source frames those transition frames show);
* skating in contact, output ÷ source, and inside ÷ outside transitions;
* largest step of the travel joint ÷ the source's p99.9 step;
* each second's lowest foot height: the output's p5–p95 against the source's, and the share of seconds
  within the source's [min, max] ± 1 % of body height;
* commands reached within 5 s, as a share of the commands whose label the fit reports reachable;
* net travel over the first 60 s ÷ (the source's mean speed × 60 s).

``--write DIR`` also writes the inertialized output BVH of every case (and its timeline) there, for
``tools/blender_check.py`` and the independent ``bvh`` parser (``--readers`` runs both on each and reports
bone and frame counts, then deletes the file unless ``--keep``).  Fit parameters other than the
defaults, per set, are in ``SETS`` (reactidle: ``blend_s`` 0.5) and printed with every case.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mimic import MotionModel
from mimic.evaluation.evaluate import evaluate_bvh_channels, mocap_rig
from mimic.evaluation.metrics import latency_summary, command_latencies
from mimic.formats import read_inputs
from mimic.formats.bvh import BVHRenderer, read_bvh, write_bvh, frame_time_for
from mimic.formats.bvh import variants as V

ROOT = Path(__file__).resolve().parents[1]
SETS = {   # files, labels CSV, fit parameters other than the defaults
    "cmu142": (["cmu/142_02.bvh", "cmu/142_03.bvh", "cmu/142_08.bvh", "cmu/142_09.bvh", "cmu/142_11.bvh"],
               ROOT / "src" / "mimic" / "data" / "cmu" / "labels.csv", {}),
    "cmu-other": (["cmu/02_01.bvh", "cmu/05_06.bvh"], None, {}),
    # idle motion is slow: within the smoothness budget a 0.2 s blend hides no transition between the two
    # styles (at the defaults the fit connects them or not depending on the file order); 0.5 s does
    "reactidle": (["reactidle/idle_genuine_003_reactidle_mit.bvh", "reactidle/idle_acted_003_reactidle_mit.bvh"],
                  None, {"blend_s": 0.5}),
}
MODES = ("inertialize", "crossfade")


def command_script(labels: list[str], seconds: float, every: float, seed: int) -> list[tuple[float, str]]:
    """A command every ``every`` s from ``every/2`` on, never the label just requested (seeded)."""
    rng = np.random.default_rng(10_000 + seed)
    out, last, t = [], None, every / 2
    while t < seconds - 1e-9 and len(labels) > 1:
        choices = [x for x in labels if x != last]
        last = choices[int(rng.integers(len(choices)))]
        out.append((round(t, 3), last))
        t += every
    return out


def variant_files(paths: list[Path], variant: str, out_dir: Path) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    res = []
    for p in paths:
        skel, ch, ft = read_bvh(p)
        sk, c = V.VARIANTS[variant](skel, ch)
        q = out_dir / p.name
        write_bvh(q, sk, c, ft)
        res.append(q)
    return res


def net_travel(model, ch: np.ndarray, seconds: float = 60.0) -> float:
    """Horizontal distance of the travel joint from the first frame to ``seconds`` later ÷ source mean speed × s."""
    skel, rig = mocap_rig(model)
    n = min(len(ch), int(round(seconds * model.fps_)) + 1)
    P = rig.positions(ch[:n])[:, rig.travel]
    S = rig.positions(model.source_["channels"])[:, rig.travel]
    v = []
    for a, b in zip(model.clip_starts_, model.clip_stops_):
        d = np.linalg.norm(np.diff(S[a:b, [0, 2]], axis=0), axis=1)
        v.append(d)
    mean_speed = float(np.concatenate(v).sum() / (len(S) / model.fps_))
    return float(np.linalg.norm(P[-1, [0, 2]] - P[0, [0, 2]]) / max(mean_speed * (n - 1) / model.fps_, 1e-12))


def run_case(files: list[Path], labels_csv, minutes: float, every: float, seed: int, write: Path | None, tag: str,
             params: dict | None = None, write_all: bool = False):
    t0 = time.perf_counter()
    fs = read_inputs(files, labels_csv=labels_csv)
    model = MotionModel(**(params or {})).fit(fs)
    t_fit = time.perf_counter() - t0
    info = model.info()
    requestable = [n for n in model.label_names_ if np.any(model.symbol_probs_[model.label_names_.index(n)] > 0)]
    reachable = [n for n, w in info["worst_wait_s"].items() if w is not None]
    seconds = minutes * 60.0
    cmds = command_script(requestable, seconds, every, seed)
    tl = model.synthesize(seconds, cmds, seed=seed)
    res = {"params": params or {}, "fit_s": round(t_fit, 2), "frames": len(tl), "fps": model.fps_, "labels": model.label_names_,
           "requestable": requestable, "reachable": reachable, "theta": info["theta"], "clusters": info["clusters"],
           "cut_points": info["cut_points"], "transitions_per_min": None, "source": info["source"],
           "unreachable": info.get("unreachable_labels", {}), "modes": {}}
    lat = command_latencies(tl.command, tl.label, tl.fps)
    lat_r = [d for d in lat if model.label_names_[d["label"]] in reachable]
    res["commands"] = {"all": latency_summary(lat), "reachable": latency_summary(lat_r)}
    res["transitions_per_min"] = len(tl.transitions()) / minutes
    for mode in MODES:
        t1 = time.perf_counter()
        ch = BVHRenderer(model.source(), transition=mode).render(tl)
        t_render = time.perf_counter() - t1
        q = evaluate_bvh_channels(model, ch, tl)
        sk = q["foot_skating"]
        fl = q["floor"]
        res["modes"][mode] = {
            "render_s": round(t_render, 2),
            "acc_p999_transition": q["acceleration"]["transition"]["ratio"]["p99.9"],
            "jerk_p999_transition": q["jerk"]["transition"]["ratio"]["p99.9"],
            "acc_p999_transition_vs_shown": q["acceleration"]["transition_vs_shown"]["ratio"]["p99.9"],
            "jerk_p999_transition_vs_shown": q["jerk"]["transition_vs_shown"]["ratio"]["p99.9"],
            "skating_ratio": None if sk is None else sk["ratio"],
            "skating_blend_ratio": None if sk is None else sk["output"]["blend_ratio"],
            "skating_out": None if sk is None else sk["output"]["mean_speed"],
            "skating_src": None if sk is None else sk["source"]["mean_speed"],
            "root_step_ratio": q["root"]["max_ratio"],
            "floor": None if fl is None else {k: fl[k] for k in ("output_p5", "output_p95", "source_p5", "source_p95",
                                                                 "source_min", "source_max", "within", "allowed")},
            "net_travel_60s": net_travel(model, ch),
        }
        if write is not None and (mode == MODES[0] or write_all):
            write.mkdir(parents=True, exist_ok=True)
            out = write / f"{tag}-{mode}.bvh"
            skel, _ = mocap_rig(model)
            write_bvh(out, skel, ch, frame_time_for(model.fps_))
            (write / f"{tag}-{mode}.csv").write_text(tl.to_csv())
            res["modes"][mode]["file"] = str(out)
    return res


def check_readers(path: Path, n_bones: int, n_frames: int) -> dict:
    """Blender (tools/blender_check.py) and the `bvh` package on one output file."""
    out = {}
    import bvh
    b = bvh.Bvh(path.read_text())
    out["bvh_package"] = {"joints": len(b.get_joints_names()), "frames": b.nframes,
                          "ok": len(b.get_joints_names()) == n_bones and b.nframes == n_frames}
    blender = shutil.which("blender")
    if blender:
        r = subprocess.run([blender, "-b", "--factory-startup", "--python", str(ROOT / "tools" / "blender_check.py"),
                            "--", str(path)], capture_output=True, text=True, timeout=3600)
        line = next((x for x in r.stdout.splitlines() if x.startswith("BLENDER-CHECK bones=")), "")
        bones = int(line.split("bones=")[1].split()[0]) if line else -1
        fr = line.split("frames=")[1].split()[0] if line else ""
        first, last = (int(x) for x in fr.split("-")) if fr else (0, -1)
        # Blender's importer sets the scene to frames 1 .. n+1 for n frames (it does so for the source files too)
        out["blender"] = {"bones": bones, "frames": fr, "ok": bones == n_bones and last - first + 1 == n_frames}
    return out


def fmt(v, nd=2):
    return "—" if v is None else f"{v:.{nd}f}"


def markdown(results: dict) -> str:
    """The table of docs/benchmarks.md from the results (``--table FILE`` prints it from a ``--json`` file)."""
    head = ("| case | transition | acc p99.9 ÷ src (÷ shown) | jerk p99.9 ÷ src (÷ shown) | skating ÷ src | "
            "in/out blends | largest step ÷ src p99.9 | lowest foot p5–p95: out / src | seconds in range | "
            "commands ≤ 5 s | net travel 60 s |")
    rows = [head, "|" + "---|" * 11]
    for tag, r in results.items():
        c = r["commands"]["reachable"]
        for mode, m in r["modes"].items():
            fl = m["floor"] or {}
            rng = (f"{fmt(fl.get('output_p5'), 3)}–{fmt(fl.get('output_p95'), 3)} / "
                   f"{fmt(fl.get('source_p5'), 3)}–{fmt(fl.get('source_p95'), 3)}") if fl else "—"
            cmd = "—" if c["success"] is None else f"{c['success']:.0%} of {c['commands'] - c['censored']}"
            rows.append(f"| {tag} | {mode} | {fmt(m['acc_p999_transition'])} ({fmt(m['acc_p999_transition_vs_shown'])}) | "
                        f"{fmt(m['jerk_p999_transition'])} ({fmt(m['jerk_p999_transition_vs_shown'])}) | "
                        f"{fmt(m['skating_ratio'])} | {fmt(m['skating_blend_ratio'])} | {fmt(m['root_step_ratio'])} | "
                        f"{rng} | {'—' if fl.get('within') is None else format(fl['within'], '.1%')} | {cmd} | "
                        f"{fmt(m['net_travel_60s'])} |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "mocap"))
    ap.add_argument("--sets", default=",".join(SETS))
    ap.add_argument("--variants", default=",".join(V.VARIANTS))
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--every", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--write", default=None, help="write every output BVH and timeline into this folder")
    ap.add_argument("--readers", action="store_true", help="with --write: run Blender and the bvh package on the "
                    "inertialized output of every case (then delete it unless --keep)")
    ap.add_argument("--keep", action="store_true", help="keep the files --readers checked")
    ap.add_argument("--table", default=None, help="print the markdown table of a --json file and exit")
    args = ap.parse_args()
    if args.table:
        print(markdown(json.loads(Path(args.table).read_text())["results"]))
        return
    data = Path(args.data)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}, "
          f"numpy {np.__version__}; load {os.getloadavg()[0]:.1f}")
    print(f"{args.minutes:g} min of output per case, a command every {args.every:g} s, seed {args.seed}")
    results = {}
    tmp = Path(tempfile.mkdtemp(prefix="bench_rigs_"))
    write = Path(args.write) if args.write else None
    try:
        for set_name in args.sets.split(","):
            rel, labels, params = SETS[set_name]
            paths = [data / r for r in rel]
            for variant in args.variants.split(","):
                tag = f"{set_name}-{variant}"
                files = variant_files(paths, variant, tmp / tag)
                r = run_case(files, labels, args.minutes, args.every, args.seed, write, tag, params)
                if args.readers and write is not None:
                    n_bones = len(read_bvh(files[0])[0].names)
                    for mode in MODES:
                        if "file" in r["modes"][mode]:
                            r["modes"][mode]["readers"] = rd = check_readers(Path(r["modes"][mode]["file"]), n_bones,
                                                                             r["frames"])
                            print(f"{tag:<28} {mode:<11} readers: " + ", ".join(f"{k} {v}" for k, v in rd.items()),
                                  flush=True)
                            if not args.keep:
                                Path(r["modes"][mode]["file"]).unlink()
                results[tag] = r
                for mode in MODES:
                    m = r["modes"][mode]
                    fl = m["floor"] or {}
                    print(f"{tag:<28} {mode:<11} acc {fmt(m['acc_p999_transition'])} ({fmt(m['acc_p999_transition_vs_shown'])}) "
                          f"jerk {fmt(m['jerk_p999_transition'])} ({fmt(m['jerk_p999_transition_vs_shown'])}) "
                          f"skate {fmt(m['skating_ratio'])} blend/plain {fmt(m['skating_blend_ratio'])} "
                          f"root {fmt(m['root_step_ratio'])} floor {fmt(fl.get('within'))} "
                          f"cmds {fmt(r['commands']['reachable']['success'])} travel60 {fmt(m['net_travel_60s'])} "
                          f"[fit {r['fit_s']} s, render {m['render_s']} s, θ {r['theta']:.3f}, "
                          f"{r['transitions_per_min']:.0f} tr/min{', ' + str(params) if params else ''}]", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"args": vars(args), "results": results}, indent=1, default=float))


if __name__ == "__main__":
    main()
