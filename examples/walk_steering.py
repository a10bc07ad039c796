"""Steer a walking character by direction, as motion-matching users do: turn left, go straight, turn right.

    python examples/walk_steering.py                 # the bundled CMU walks, 60 s, writes ./mimic-walk/
    python examples/walk_steering.py --fast          # a quick run on two walks (what CI runs)

What it does
------------
1. Reads the bundled CMU walks and labels every frame by its turn rate (``--auto-labels heading:3``:
   "left", "straight", "right"; :mod:`mimic.inputs.steering`).  Turn classes read every walk's
   left-right mirror image too, by default: the walks circle mostly clockwise; mirrored, every turn
   exists both ways.
2. Fits the model with the automatic Nc and θ (the θ search keeps every label reachable and holdable;
   docs/steering.md).
3. Synthesizes motion while commanding left, straight, right every 5 s, as a player holding the
   arrow keys would, and measures with ``mimic evaluate``'s functions how soon each command was
   reached and whether the character then turned the commanded way.
4. Writes the motion as BVH and as glTF 2.0 (``.glb``, for Blender, three.js and game engines) with
   its timeline.  ``mimic serve mimic-walk/walks.npz`` steers the same model live with the arrow
   keys, WASD or a gamepad.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("mimic-walk"), help="output folder")
    ap.add_argument("--fast", action="store_true", help="two walks at 15 fps, 20 s (a smoke test)")
    a = ap.parse_args(argv)

    from mimic import MotionModel
    from mimic.demo import demo_paths
    from mimic.evaluation.evaluate import evaluate
    from mimic.formats import read_inputs

    paths, _ = demo_paths()
    fps = None
    seconds = a.seconds
    if a.fast:
        paths, fps, seconds = paths[2:4], 15.0, min(a.seconds, 20.0)
    frames = read_inputs(paths, fps=fps, auto_labels="heading:3")      # mirrored by default
    print(f"{len(paths)} walks and their mirror images: {frames.n_frames} frames at {frames.fps:g} fps; "
          "turn classes " + ", ".join(f"{n} {np.sum(frames.labels == i)}" for i, n in enumerate(frames.label_names))
          + f" (|turn rate| threshold {frames.source_meta['steering']['heading']['thresholds_deg_s'][0]:.1f} deg/s)")
    model = MotionModel(seed=a.seed).fit(frames)
    info = model.info()
    print(f"model: {info['clusters']} clusters, {info['cut_points']} cut points, "
          f"{info['playable_subsequences']} playable subsequences")

    order = [n for n in ("left", "straight", "right") if n in model.label_names_]
    commands = [(5.0 * k, order[k % len(order)]) for k in range(int(seconds // 5))]
    tl = model.synthesize(seconds, commands, seed=a.seed)
    out = a.out
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "walks.npz")
    model.render(tl, out / "walk.bvh")
    model.render(tl, out / "walk.glb")
    (out / "walk_timeline.csv").write_text(tl.to_csv())

    rep = evaluate(model, out / "walk.bvh", tl)
    steer = rep["steering"]
    for d, r in zip(steer["per_command"], rep["responsiveness"]["per_command"]):
        lat = "not reached" if r["latency_s"] is None else f"reached after {r['latency_s']:.2f} s"
        print(f"  {d['label']:>8s} at {d['time_s']:5.1f} s: {lat}, heading {d['heading_change_deg']:+5.0f} deg "
              f"in {d['window_s']:.1f} s")
    share = steer["right_sign_share"]
    print(f"turn commands that turned the commanded way: "
          f"{'—' if share is None else f'{share:.0%}'} of {steer['turn_commands']}; mean turn rate "
          + ", ".join(f"{k} {v:+.0f} deg/s" for k, v in steer["mean_turn_rate_deg_s"].items()))
    print(f"wrote {out / 'walk.bvh'}, {out / 'walk.glb'} (glTF 2.0), {out / 'walk_timeline.csv'} and "
          f"{out / 'walks.npz'} (try: mimic serve {out / 'walks.npz'}, then hold the arrow keys)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
