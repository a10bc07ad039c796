"""A state you steer both ways: a flower scrubbed open and closed, from a time-lapse that only opens.

    python examples/flower_states.py                 # ./mimic-flower/
    python examples/flower_states.py --fast          # smaller frames (what CI runs)

What it does
------------
1. Reads the bundled CC0 time-lapse of a bud opening with ``--reverse`` (every clip is also learnt
   played backwards, so the flower can close again) and labels its frames "bud", "opening", "open"
   from ``flower_bloom.labels.csv`` (time ranges).
2. Fits the model and commands open, bud, open, opening; prints how soon each was reached.
3. Writes the result as mp4.  ``mimic serve mimic-flower/flower.npz`` shows it in the browser, where
   dragging the pointer from left to right asks for bud → opening → open.
"""
from __future__ import annotations

import argparse
import sys
from importlib import resources
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("mimic-flower"), help="output folder")
    ap.add_argument("--fast", action="store_true", help="96x54 frames (a smoke test)")
    a = ap.parse_args(argv)

    from mimic import MotionModel
    from mimic.evaluation.metrics import command_compliance, command_latencies
    from mimic.formats import read_inputs

    root = Path(str(resources.files("mimic") / "data" / "video"))
    frames = read_inputs([root / "flower_bloom_mdn_cc0.webm"], size="96x54" if a.fast else "192x108",
                         labels_csv=root / "flower_bloom.labels.csv", reverse=True)
    model = MotionModel(seed=a.seed).fit(frames)
    info = model.info()
    print(f"flower, forwards and backwards: {frames.n_frames} frames; model: {info['clusters']} clusters, "
          f"{info['cut_points']} cut points; labels {', '.join(model.label_names_)}")
    commands = [(0.0, "open"), (5.0, "bud"), (10.0, "open"), (15.0, "opening")]
    tl = model.synthesize(20.0, commands, seed=a.seed)
    for d in command_latencies(tl.command, tl.label, tl.fps):
        name = model.label_names_[d["label"]]
        print(f"  {name:>8s} at {d['time_s']:5.1f} s: "
              + ("not reached" if d["latency_s"] is None else f"reached after {d['latency_s']:.2f} s"))
    print(f"frames showing the requested state: {command_compliance(tl.command, tl.label):.0%}")
    out = a.out
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "flower.npz")
    model.render(tl, out / "flower.mp4")
    print(f"wrote {out / 'flower.mp4'} and {out / 'flower.npz'} (try: mimic serve {out / 'flower.npz'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
