"""Fit time on the bundled CMU walks and synthesis throughput at m = 1, 3, 5.

Run:  python benchmarks/bench_core.py [--repeats 5] [--seconds 600]

Prints medians over repeats.  Synthesis throughput is measured three ways
for each lookahead m: planning only (timeline), planning + rendering to BVH
channel values (``render_channels``: slerp blends, root re-integration), and
planning + rendering + writing the BVH text file.  The real-time factor is
output seconds per wall-clock second.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from importlib import resources
from pathlib import Path

import numpy as np

from mimic import MotionModel
from mimic.formats import read_inputs
from mimic.formats.bvh import render_channels


def median_time(fn, repeats):
    ts = []
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=600.0, help="length of each synthesized output")
    args = ap.parse_args()
    root = Path(str(resources.files("mimic") / "data" / "cmu"))
    files = [root / f for f in ("142_02.bvh", "142_03.bvh", "142_08.bvh", "142_09.bvh", "142_11.bvh")]
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}, numpy {np.__version__}")

    t_read, fs = median_time(lambda: read_inputs(files, labels_csv=root / "labels.csv"), args.repeats)
    print(f"read 5 bundled walks: {fs.n_frames} frames at {fs.fps:g} fps, median {t_read * 1000:.0f} ms")
    t_fit, model = median_time(lambda: MotionModel().fit(fs), args.repeats)
    i = model.info()
    print(f"fit (auto Nc and theta): median {t_fit:.2f} s over {args.repeats} runs -> medoids {i['medoids']}, "
          f"theta {i['theta']:.3f}, cut points {i['cut_points']}, subsequences {i['subsequences']}")
    fixed = dict(medoids=i["medoids"], theta=i["theta"])
    t_fix, _ = median_time(lambda: MotionModel(**fixed).fit(fs), args.repeats)
    print(f"fit (fixed Nc={i['medoids']}, theta={i['theta']:.3f}): median {t_fix:.2f} s")

    labels = model.label_names_
    step = 5.0
    cmds = [(step * (k + 1), labels[k % len(labels)]) for k in range(int(args.seconds / step) - 1)]
    src = model.source()
    print(f"synthesis of {args.seconds:g} s ({int(args.seconds * model.fps_)} frames) with a command every {step:g} s:")
    print(f"{'m':>2} {'plan fr/s':>12} {'plan+channels fr/s':>20} {'RT factor':>10} {'+BVH text fr/s':>15} {'RT factor':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        for m in (1, 3, 5):
            pl = model.planner(lookahead=m)
            pl.tables(-1)          # table build is part of loading, not of each synthesis call
            for k in range(len(labels)):
                pl.tables(k)
            t_plan, tl = median_time(lambda: model.synthesize(args.seconds, cmds, seed=1, planner=pl), args.repeats)
            t_ch, _ = median_time(lambda: render_channels(src, model.synthesize(args.seconds, cmds, seed=1, planner=pl)),
                                  args.repeats)
            out = Path(tmp) / "o.bvh"
            t_txt, _ = median_time(lambda: model.render(model.synthesize(args.seconds, cmds, seed=1, planner=pl), out),
                                   max(1, args.repeats // 2))
            n = len(tl)
            print(f"{m:>2} {n / t_plan:>12,.0f} {n / t_ch:>20,.0f} {n / t_ch / model.fps_:>9,.0f}x "
                  f"{n / t_txt:>15,.0f} {n / t_txt / model.fps_:>9,.0f}x")


if __name__ == "__main__":
    main()
