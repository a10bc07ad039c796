"""Fit cost and peak memory at 10k, 100k and 1M frames.

Run:  python benchmarks/bench_scale.py [--sizes 10000 100000 1000000] [--noise 0.02]

Data: the features of the five bundled CMU walks, reduced to their first 30
principal components (30-dim real features, the paper's mocap d), tiled
until N frames.  Every copy adds Gaussian noise of ``--noise`` × each
dimension's standard deviation, keeps the clip boundaries (each copy of a
walk is its own clip, the last one is cut at N) and the labels.  The frame
set has no render payload (format "none"), so only the model is measured.

Each size is fitted in a fresh subprocess with the default parameters
(automatic Nc and θ; k-medoids is sampled (CLARA) beyond 5000 frames and
all distances are blocked).  Wall time per stage comes from the fit's
progress messages; peak memory is the child's VmHWM (peak resident set,
read from /proc/self/status at the end of the child), which includes the
input features themselves.  Baseline RSS before the fit is also printed.
Targets: 1M frames in ≤ 5 min and ≤ 4 GB peak.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path

import numpy as np


def _status_kb(key: str) -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return -1


def build_frameset(n: int, noise: float, seed: int = 0, dims: int = 30):
    """The tiled 30-dim frame set of ``n`` frames (see the module docstring)."""
    from mimic import FrameSet
    from mimic.formats import read_inputs

    root = Path(str(resources.files("mimic") / "data" / "cmu"))
    files = sorted(root.glob("*.bvh"))
    fs = read_inputs(files, labels_csv=root / "labels.csv")
    X = fs.features.astype(np.float64)
    X -= X.mean(axis=0)
    _, _, Vt = np.linalg.svd(X, full_matrices=False)
    F0 = (X @ Vt[:dims].T).astype(np.float32)
    sd = F0.std(axis=0)
    rng = np.random.default_rng(seed)
    reps = int(np.ceil(n / fs.n_frames))
    feats = np.empty((n, dims), dtype=np.float32)
    labels = np.empty(n, dtype=np.int32)
    starts, stops, names = [], [], []
    off = 0
    for r in range(reps):
        for c, (a, b) in enumerate(zip(fs.clip_starts, fs.clip_stops)):
            if off >= n:
                break
            m = min(int(b - a), n - off)
            feats[off:off + m] = F0[a:a + m] + (noise * sd * rng.standard_normal((m, dims))).astype(np.float32)
            labels[off:off + m] = fs.labels[a:a + m]
            starts.append(off)
            stops.append(off + m)
            names.append(f"{fs.clip_names[c]}#{r}")
            off += m
    return FrameSet(features=feats, fps=fs.fps, clip_starts=starts, clip_stops=stops, clip_names=names,
                    labels=labels, label_names=fs.label_names, format="none"), fs.n_frames


def child(n: int, noise: float) -> None:
    from mimic import MotionModel

    t0 = time.perf_counter()
    fs, n0 = build_frameset(n, noise)
    t_build = time.perf_counter() - t0
    rss0 = _status_kb("VmRSS")
    marks = []

    def progress(msg):
        marks.append((time.perf_counter(), msg))
        print(f"  [N={n}] {marks[-1][0] - t1:7.1f} s  {msg}", file=sys.stderr, flush=True)

    t1 = time.perf_counter()
    model = MotionModel().fit(fs, progress=progress)
    t_fit = time.perf_counter() - t1
    marks.append((time.perf_counter(), "end"))
    stages: dict[str, float] = {}
    for (ta, ma), (tb, _) in zip(marks[:-1], marks[1:]):
        key = ("k-medoids" if ma.startswith("k-medoids") else
               "cut points + θ search + waypoints" if ma.startswith("cut points") else ma)
        stages[key] = stages.get(key, 0.0) + (tb - ta)
    i = model.info()
    print(json.dumps({
        "n": n, "source_frames": n0, "clips": fs.n_clips, "build_s": t_build, "fit_s": t_fit, "stages": stages,
        "rss_before_fit_mb": rss0 / 1024, "peak_rss_mb": _status_kb("VmHWM") / 1024,
        "medoids": i["medoids"], "theta": i["theta"], "cut_points": i["cut_points"], "clusters": i["clusters"],
        "pose_space_dims": i["pose_space_dims"], "k_medoids": i["segmentation"]["k_medoids"],
        "tries": i["segmentation"]["tries"],
    }))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--noise", type=float, default=0.02)
    ap.add_argument("--verbose", action="store_true", help="show each stage as it starts")
    ap.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        child(args.child, args.noise)
        return
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}, "
          f"numpy {np.__version__}")
    print(f"30-dim features of the bundled walks, tiled with noise {args.noise:g} × per-dim std; default parameters "
          f"(auto Nc, auto θ); one subprocess per size")
    rows = []
    for n in args.sizes:
        r = subprocess.run([sys.executable, __file__, "--child", str(n), "--noise", str(args.noise)],
                           stdout=subprocess.PIPE, stderr=None if args.verbose else subprocess.PIPE, text=True)
        if r.returncode != 0:
            print(f"N={n}: failed (exit {r.returncode})\n{(r.stderr or '')[-3000:]}")
            continue
        d = json.loads(r.stdout.strip().splitlines()[-1])
        rows.append(d)
        st = ", ".join(f"{k} {v:.1f} s" for k, v in d["stages"].items())
        print(f"N={n:>9,}: fit {d['fit_s']:7.1f} s, peak RSS {d['peak_rss_mb']:7.0f} MB "
              f"(before fit {d['rss_before_fit_mb']:.0f} MB); Nc {d['medoids']}, θ {d['theta']:.3g}, "
              f"{d['cut_points']} cut points, {d['clusters']} clusters, d' = {d['pose_space_dims']}, "
              f"{d['k_medoids']}\n              stages: {st}", flush=True)
    print()
    print(f"{'N':>10} {'fit s':>8} {'x per 10x':>10} {'peak MB':>8} {'x per 10x':>10}")
    for k, d in enumerate(rows):
        if k and rows[k - 1]["n"] * 10 == d["n"]:
            gt = f"{d['fit_s'] / rows[k - 1]['fit_s']:.1f}"
            gm = f"{d['peak_rss_mb'] / rows[k - 1]['peak_rss_mb']:.1f}"
        else:
            gt = gm = "—"
        print(f"{d['n']:>10,} {d['fit_s']:>8.1f} {gt:>10} {d['peak_rss_mb']:>8.0f} {gm:>10}")
    big = [d for d in rows if d["n"] >= 1_000_000]
    for d in big:
        print(f"target at N={d['n']:,}: ≤ 300 s and ≤ 4096 MB -> measured {d['fit_s']:.0f} s, {d['peak_rss_mb']:.0f} MB "
              f"({'met' if d['fit_s'] <= 300 and d['peak_rss_mb'] <= 4096 else 'MISSED'})")


if __name__ == "__main__":
    main()
