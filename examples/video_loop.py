"""A seamless video loop (Schödl's Video Textures): endless water from three seconds of it.

    python examples/video_loop.py                    # 10 s loop of the bundled stream, ./mimic-loop/
    python examples/video_loop.py --fast             # a quick run (what CI runs)

What it does
------------
1. Reads the bundled CC0 water stream (90 frames, 3 s) at 96×72 and fits a model with two medoids
   (the clip is short: more medoids leave no cluster with two cut points).
2. ``synthesize(loop=True)`` (``mimic synth --loop``): a walk over the cut-point graph of exactly the
   asked length whose last frame leads back to its first through a real, blended transition.
3. Writes it as H.264 MP4, VP9 WebM and an animated GIF, and checks the seam: the change from the last
   frame to the first, decoded from the file, next to the source's own frame-to-frame changes.
"""
from __future__ import annotations

import argparse
import sys
from importlib import resources
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("mimic-loop"), help="output folder")
    ap.add_argument("--fast", action="store_true", help="a 3 s loop (a smoke test)")
    a = ap.parse_args(argv)

    from mimic import MotionModel
    from mimic.evaluation.metrics import clipwise, frame_change
    from mimic.formats import read_inputs
    from mimic.formats.video import read_video_frames

    water = Path(str(resources.files("mimic") / "data" / "video" / "water_stream_mdn_cc0.webm"))
    frames = read_inputs([water], size="96x72")
    model = MotionModel(medoids=2, seed=a.seed).fit(frames)
    info = model.info()
    print(f"{water.name}: {frames.n_frames} frames at {frames.fps:.2f} fps; model: {info['clusters']} clusters, "
          f"{info['cut_points']} cut points, {info['playable_subsequences']} playable subsequences")
    seconds = 3.0 if a.fast else a.seconds
    tl = model.synthesize(seconds, seed=a.seed, loop=True)
    print(f"loop: {len(tl)} frames ({len(tl) / tl.fps:.2f} s), {len(tl.transitions())} blended transitions")
    out = a.out
    out.mkdir(parents=True, exist_ok=True)
    src = model.source_["frames"]
    change = clipwise(frame_change, src, model.clip_starts_, model.clip_stops_)
    print(f"source frame-to-frame change: median {np.median(change):.2f}, p99 {np.percentile(change, 99):.2f} "
          "(mean |difference| per pixel, 0-255)")
    for suffix in (".mp4", ".webm", ".gif"):
        path = out / f"water_loop{suffix}"
        model.render(tl, path)
        shown, _, _ = read_video_frames(path)
        seam = frame_change([shown[-1], shown[0]])[0]
        print(f"  {path}: {path.stat().st_size / 1024:.0f} KB, seam (last -> first) {seam:.2f}, "
              f"its own frame changes p99 {np.percentile(frame_change(shown), 99):.2f}")
    (out / "water_loop_timeline.csv").write_text(tl.to_csv())
    return 0


if __name__ == "__main__":
    sys.exit(main())
