"""Ablations of the planner on the bundled CMU walks: quality and responsiveness.

Run:  python benchmarks/bench_ablation.py [--seeds 12] [--seconds 60] [--every 6] [--json FILE]

Conditions (one fitted model: the demo model of ``mimic demo``, fitted afresh):

  (a) full      φ = P(Cᶻ|k) · P′(z) · ω, trellis m = 3 (the default)
  (b) no-pdf    P′ term off (``use_pdf=False``)
  (c) no-trans  transition-matrix term off (``use_transitions=False``)
  (d) m=1       greedy choice (the paper's eq. 5–6 without lookahead)
  (e) m=5       deeper trellis
  (f) graph     plain motion graph / video texture: uniform choice among the
                same candidates (``uniform=True``, which also ignores ω),
                m = 1.  Commands are still issued, so its latency is the
                "chance" baseline of a walk that does not listen.

Every condition gets the same seeds and the same command script per seed:
a command every ``--every`` seconds, starting at ``--every / 2``, to a label
drawn (seeded) from the model's labels, never the one just requested.
Rendering is ``render_channels`` (the BVH writer's channel values) followed
by forward kinematics: exactly what ``mimic evaluate`` measures on a BVH
file, minus the text round trip.

Reported per condition: medians over seeds of the transition-frame and
all-frame acceleration p99 and the transition jerk p99 (output / source
p99), foot-skating mean speed in contact (output, and output / source),
root jumps (total over seeds), longest copied run and transitions per
minute (medians), the latency statistics pooled over all commands of all
seeds, the share of commanded frames showing the requested label (median)
and the longest loop (frames re-shown within 5 s; max over seeds).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import numpy as np

from mimic.evaluation.evaluate import evaluate_bvh_channels
from mimic.evaluation.metrics import evaluate_timeline, latency_summary
from mimic.demo import fit_demo  # the demo model, fitted afresh (a cached one may be older)
from mimic.formats.bvh import render_channels

CONDITIONS = [
    ("a full", dict()),
    ("b no-pdf", dict(use_pdf=False)),
    ("c no-trans", dict(use_transitions=False)),
    ("d m=1", dict(lookahead=1)),
    ("e m=5", dict(lookahead=5)),
    ("f graph", dict(lookahead=1, uniform=True)),
]




def command_script(labels: list[str], seconds: float, every: float, seed: int) -> list[tuple[float, str]]:
    """Seeded commands every ``every`` s from ``every/2``; never the same label twice in a row."""
    rng = np.random.default_rng(10_000 + seed)
    out, last = [], None
    t = every / 2
    while t < seconds - 1e-9:
        choices = [x for x in labels if x != last]
        last = choices[int(rng.integers(len(choices)))]
        out.append((round(t, 3), last))
        t += every
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=12)
    ap.add_argument("--first-seed", type=int, default=0, help="seeds are first-seed .. first-seed + seeds - 1")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--every", type=float, default=6.0)
    ap.add_argument("--json", default=None, help="also write the per-seed figures here")
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}, "
          f"numpy {np.__version__}")
    model = fit_demo()
    print(f"model: the demo model (five bundled walks, default parameters); {len(model.labels_)} source frames at "
          f"{model.fps_:g} fps, {len(model.segmentation_.cut_frames)} cut points, {len(model.segmentation_.medoids)} clusters, "
          f"labels {', '.join(model.label_names_)}")
    src = model.source()
    print(f"{args.seeds} seeds ({args.first_seed}..{args.first_seed + args.seeds - 1}) × {args.seconds:g} s, "
          f"a command every {args.every:g} s "
          f"({len(command_script(model.label_names_, args.seconds, args.every, 0))} per run)")
    results = {}
    t0 = time.perf_counter()
    for name, opts in CONDITIONS:
        opts = dict(opts)
        m = opts.pop("lookahead", None)
        pl = model.planner(lookahead=m if m is not None else model.lookahead, **opts)
        runs = []
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            cmds = command_script(model.label_names_, args.seconds, args.every, seed)
            tl = model.synthesize(args.seconds, cmds, seed=seed, planner=pl)
            q = evaluate_bvh_channels(model, render_channels(src, tl), tl)
            r = evaluate_timeline(tl, len(model.labels_))
            runs.append({"seed": seed, "quality": q, "timeline": r})
        results[name] = runs
    elapsed = time.perf_counter() - t0

    def med(runs, fn):
        vals = [fn(r) for r in runs]
        vals = [v for v in vals if v is not None]
        return statistics.median(vals) if vals else None

    hdr = (f"{'condition':<11} {'acc p99':>8} {'acc p99':>8} {'jerk p99':>9} {'skate':>7} {'skate':>6} {'root':>5} "
           f"{'longest':>8} {'trans':>6} {'lat med':>8} {'lat p95':>8} {'lat max':>8} {'success':>8} {'on':>6} "
           f"{'loop':>6}")
    sub = (f"{'':<11} {'trans/src':>8} {'all/src':>8} {'trans/src':>9} {'out':>7} {'/src':>6} {'jumps':>5} "
           f"{'copy s':>8} {'/min':>6} {'s':>8} {'s':>8} {'s':>8} {'≤5 s':>8} {'label':>6} {'max s':>6}")
    print()
    print(hdr)
    print(sub)
    table = {}
    for name, runs in results.items():
        lat = [d for r in runs for d in r["timeline"]["responsiveness"]["per_command"]]
        ls = latency_summary(lat)
        row = {
            "acc_p99_transition_ratio": med(runs, lambda r: r["quality"]["acceleration"]["transition"]["ratio"]["p99"]),
            "acc_p99_all_ratio": med(runs, lambda r: r["quality"]["acceleration"]["all"]["ratio"]["p99"]),
            "jerk_p99_transition_ratio": med(runs, lambda r: r["quality"]["jerk"]["transition"]["ratio"]["p99"]),
            "skate_mean_speed": med(runs, lambda r: r["quality"]["foot_skating"]["output"]["mean_speed"]),
            "skate_ratio": med(runs, lambda r: r["quality"]["foot_skating"]["output"]["mean_speed"]
                               / r["quality"]["foot_skating"]["source"]["mean_speed"]),
            "root_jumps": sum(r["quality"]["root"]["jumps"] for r in runs),
            "longest_copy_s": med(runs, lambda r: r["timeline"]["novelty"]["longest_copy_s"]),
            "transitions_per_min": med(runs, lambda r: r["timeline"]["novelty"]["transitions_per_min"]),
            "stall_runs": sum(r["timeline"]["stalls"]["runs"] for r in runs),
            "on_label_share": med(runs, lambda r: r["timeline"]["responsiveness"]["on_label_share"]),
            "loop_longest_s_max": max(r["timeline"]["repetition"]["longest_s"] for r in runs),
            "latency": ls,
        }
        table[name] = row
        f = lambda v, nd=2: "—" if v is None else f"{v:.{nd}f}"  # noqa: E731
        print(f"{name:<11} {f(row['acc_p99_transition_ratio']):>8} {f(row['acc_p99_all_ratio']):>8} "
              f"{f(row['jerk_p99_transition_ratio']):>9} {f(row['skate_mean_speed'], 1):>7} {f(row['skate_ratio']):>6} "
              f"{row['root_jumps']:>5d} {f(row['longest_copy_s']):>8} {f(row['transitions_per_min'], 1):>6} "
              f"{f(ls['median_s']):>8} {f(ls['p95_s']):>8} {f(ls['max_s']):>8} "
              f"{'—' if ls['success'] is None else format(ls['success'], '.0%'):>8} "
              f"{f(row['on_label_share']):>6} {f(row['loop_longest_s_max'], 1):>6}")
    r0 = results[CONDITIONS[0][0]][0]["quality"]
    print()
    print(f"source reference (all source frames, file units): acceleration p99 "
          f"{r0['acceleration']['all']['source']['p99']:.1f} /s², jerk p99 {r0['jerk']['all']['source']['p99']:.1f} /s³, "
          f"skating mean speed in contact {r0['foot_skating']['source']['mean_speed']:.2f} /s, "
          f"root step p99.9 {r0['root']['source_p99.9_step']:.3f} (jump > {r0['root']['threshold']:.3f})")
    print(f"commands pooled over seeds: {table[CONDITIONS[0][0]]['latency']['commands']} per condition; "
          f"stall runs (all conditions): {sum(t['stall_runs'] for t in table.values())}; total {elapsed:.1f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"args": vars(args), "table": table}, fh, indent=2)


if __name__ == "__main__":
    main()
