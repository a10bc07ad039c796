"""Steering the bundled CMU walks by direction: how often is a command reached, and does the walker turn?

Run:  python benchmarks/bench_steering.py [--seeds 8] [--json FILE]

For each configuration (with / without mirroring, θ automatic or fixed) the five bundled walks are
read with ``--auto-labels heading:3`` (which mirrors by default) and fitted once (seed 0); then for every seed, 60 s with the
commands left, straight, right in turn every 5 s (the cycle starts at a different command per seed),
rendered and measured with ``mimic evaluate``'s functions:

* ``reach3``: share of all commands whose label is shown within 3 s;
* ``sign``: share of the left / right commands after which the heading (from the command to the next
  one) changed in the commanded direction;
* ``on_label``: share of commanded frames showing the requested label (median over seeds);
* mean turn rate under each command (deg/s, + = left), pooled over seeds.

It is a function of the data, the segmentation and the planner only: timing does not enter.
"""
from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

CONFIGS = [("no mirror, θ auto", False, "auto", {}), ("no mirror, θ 0.4", False, 0.4, {}),
           ("**mirror, θ auto (the defaults)**", True, "auto", {}),
           ("mirror, θ auto without the hold rule (min_hold 0)", True, "auto", {"min_hold": 0.0}),
           ("mirror, θ 0.35", True, 0.35, {}), ("mirror, θ 0.4", True, 0.4, {}), ("mirror, θ 0.45", True, 0.45, {}),
           ("mirror, θ 0.5", True, 0.5, {})]


def run(mirror, theta, seeds, **params):
    from mimic import MotionModel
    from mimic.demo import demo_paths
    from mimic.evaluation.evaluate import evaluate
    from mimic.formats import read_inputs

    paths, _ = demo_paths()
    fs = read_inputs(paths, auto_labels="heading:3", mirror=mirror)
    m = MotionModel(seed=0, theta=theta, **params).fit(fs)
    info = m.info()
    seq = ["left", "straight", "right"]
    lat, signs, on, rates = [], [], [], {}
    with tempfile.TemporaryDirectory() as d:
        for seed in range(seeds):
            cmds = [(5.0 * k, seq[(k + seed) % 3]) for k in range(12)]
            tl = m.synthesize(60.0, cmds, seed=seed)
            m.render(tl, Path(d) / "o.bvh")
            rep = evaluate(m, Path(d) / "o.bvh", tl)
            lat += [x["latency_s"] for x in rep["responsiveness"]["per_command"]]
            signs += [x["right_sign"] for x in rep["steering"]["per_command"] if x["sign"] != 0]
            on.append(rep["responsiveness"]["on_label_share"])
            for x in rep["steering"]["per_command"]:
                rates.setdefault(x["label"], []).append(x["turn_rate_deg_s"])
    return {"frames": int(fs.n_frames), "clusters": info["clusters"], "cut_points": info["cut_points"],
            "theta": round(info["theta"], 3), "commands": len(lat),
            "reach3": float(np.mean([x is not None and x <= 3.0 for x in lat])),
            "sign": float(np.mean(signs)), "turn_commands": len(signs), "on_label": float(np.median(on)),
            "turn_rate_deg_s": {k: round(float(np.mean(v)), 1) for k, v in rates.items()}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    out = {}
    print("| configuration | clusters | cut points | θ | reached ≤ 3 s | right sign | on label | turn rate L / S / R (deg/s) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, mirror, theta, params in CONFIGS:
        r = run(mirror, theta, a.seeds, **params)
        out[name] = r
        t = r["turn_rate_deg_s"]
        print(f"| {name} | {r['clusters']} | {r['cut_points']} | {r['theta']} | {r['reach3']:.0%} of {r['commands']} | "
              f"{r['sign']:.0%} of {r['turn_commands']} | {r['on_label']:.0%} | "
              f"{t.get('left', float('nan')):+.0f} / {t.get('straight', float('nan')):+.0f} / "
              f"{t.get('right', float('nan')):+.0f} |", flush=True)
    if a.json:
        a.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
