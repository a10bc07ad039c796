"""Controllable candle flame (paper §IX-B): steer a real flame left, right and back to rest.

    python tools/candle_dev.py                      # candle_tealight.mp4 from ../shared/data/video (dev only)
    python tools/candle_dev.py --video candle_three_wick.mp4 --size 80x140 --theta 0.6
    python tools/candle_dev.py --video my_candle.mp4 --out /tmp/candle

What it does
------------
1. Reads the video, resized, and labels every frame by the horizontal lean of
   its bright mass (``--auto-labels lean``: "left", "centre", "right", with the
   default dead zone of 2 % of the frame width around the clip's resting
   position; :func:`mimic.inputs.quantise.flame_lean`).
2. Fits the MIMiC model (seeded), then synthesizes a clip while commanding
   left, right, left, centre, right at fixed times.
3. Measures how long each command takes to be reached, and whether switches
   between left and right pass through the neutral state (as the paper's
   candle has to: "if the animation is at a blow right state, it has to
   travel to the stationary state before a blow left state can be reached"),
   both in the source video and in the synthesized one.
4. Writes the video (H.264), its timeline and a contact sheet (PNG) of the
   frames around the first blended transition after a command.

The candle recordings are development data (no licence to redistribute):
they are read from ``../shared/data/video`` beside the repository and never
copied into it.  The script stops with a clear message when they are absent.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data" / "video"
COMMANDS = [(2.0, "left"), (10.0, "right"), (18.0, "left"), (26.0, "centre"), (32.0, "right")]


def runs(names):
    """Collapse a label sequence into runs: ['a','a','b'] -> ['a','b']."""
    out = []
    for n in names:
        if not out or out[-1] != n:
            out.append(n)
    return out


def side_switches(names):
    """Count left<->right switches that are direct or pass through 'centre' (runs of labels)."""
    r = [n for n in runs(names) if n]
    direct = via = 0
    last_side, seen_centre = None, False
    for n in r:
        if n == "centre":
            seen_centre = True
            continue
        if last_side is not None and n != last_side:
            if seen_centre:
                via += 1
            else:
                direct += 1
        last_side, seen_centre = n, False
    return direct, via


def contact_sheet(frames, captions, path, scale=2, columns=6):
    """Tile frames (list of (H, W, 3) uint8) in a grid, with a caption under each."""
    from PIL import Image, ImageDraw

    H, W = frames[0].shape[:2]
    w, h, cap = W * scale, H * scale, 30
    n_rows = -(-len(frames) // columns)
    sheet = Image.new("RGB", (min(len(frames), columns) * w, n_rows * (h + cap)), "white")
    draw = ImageDraw.Draw(sheet)
    for i, (f, text) in enumerate(zip(frames, captions)):
        x, y = (i % columns) * w, (i // columns) * (h + cap)
        sheet.paste(Image.fromarray(f).resize((w, h), Image.Resampling.NEAREST), (x, y))
        for j, line in enumerate(text.split("\n")):
            draw.text((x + 3, y + h + 2 + 13 * j), line, fill="black")
    sheet.save(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--video", default="candle_tealight.mp4",
                    help="video file, or a name in ../shared/data/video (default candle_tealight.mp4)")
    ap.add_argument("--size", default="112x112", help="analysis and output size WxH (default 112x112)")
    ap.add_argument("--medoids", default="16")
    ap.add_argument("--theta", default="0.4")
    ap.add_argument("--seconds", type=float, default=40.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("mimic-candle"), help="output folder")
    a = ap.parse_args(argv)

    video = Path(a.video)
    if not video.is_file():
        video = SHARED / a.video
    if not video.is_file():
        print(f"candle_dev.py: {a.video} not found (looked in the current folder and {SHARED}).\n"
              "The candle videos are development data kept outside the repository; give --video PATH "
              "to any video of a flame.", file=sys.stderr)
        return 2

    from mimic.errors import MimicError
    from mimic.formats import read_inputs
    from mimic.formats.video import compose_frames
    from mimic.model import MotionModel

    try:
        t0 = time.perf_counter()
        fs = read_inputs([video], size=a.size, auto_labels="lean")
        t_read = time.perf_counter() - t0
        med = a.medoids if a.medoids == "auto" else int(a.medoids)
        th = a.theta if a.theta == "auto" else float(a.theta)
        model = MotionModel(medoids=med, theta=th, seed=a.seed).fit(fs)
        t_fit = time.perf_counter() - t0 - t_read
    except MimicError as exc:
        print(f"candle_dev.py: {exc}", file=sys.stderr)
        return 2
    info = model.info()
    names = model.label_names_
    print(f"{video.name}: {fs.n_frames} frames at {fs.fps:g} fps, {a.size}; read {t_read:.1f} s, fit {t_fit:.1f} s")
    print("lean labels in the source: " + ", ".join(f"{n} {c}" for n, c in info["labels"].items()))
    print(f"model: {info['dims_kept']} PCA dims, {info['clusters']} clusters, {info['cut_points']} cut points, "
          f"{info['playable_subsequences']} playable subsequences")
    src_names = [names[i] for i in fs.labels]
    d, v = side_switches(src_names)
    print(f"source: {d + v} left/right switches, {v} through centre, {d} direct")
    W = model.symbol_probs_
    share = {n: float(np.mean(np.array(src_names) == n)) for n in names}

    usable = [n for n in names if np.any(W[names.index(n)] > 0)]
    cmds = [(t, c) for t, c in COMMANDS if c in usable and t < a.seconds]
    tl = model.synthesize(a.seconds, cmds, seed=a.seed)
    lab = [names[i] if i >= 0 else "" for i in tl.label]
    print(f"synthesized {len(tl)} frames, {len(tl.transitions())} blended transitions")
    reached = []
    for i, (t, c) in enumerate(cmds):
        f0 = int(round(t * tl.fps))
        f1 = int(round(cmds[i + 1][0] * tl.fps)) if i + 1 < len(cmds) else len(tl)
        hit = [k for k in range(f0, f1) if lab[k] == c]
        held = float(np.mean([x == c for x in lab[f0:f1]]))
        if not hit:
            print(f"  {c:>6s} requested at {t:5.1f} s -> not reached before the next command")
            continue
        reached.append((hit[0] - f0) / tl.fps)
        path = runs(lab[f0:hit[0] + 1])
        if len(path) > 6:
            path = path[:2] + [f"... {len(path) - 4} more ..."] + path[-2:]
        route = " -> ".join(path) if len(path) > 1 else "already there"
        print(f"  {c:>6s} requested at {t:5.1f} s -> reached after {(hit[0] - f0) / tl.fps:.2f} s ({route}); "
              f"shown {held:.0%} of the time until the next command (source: {share[c]:.0%})")
    d, v = side_switches(lab)
    print(f"synthesized: {d + v} left/right switches, {v} through centre, {d} direct")

    out = a.out
    out.mkdir(parents=True, exist_ok=True)
    mp4 = out / "candle.mp4"
    model.render(tl, mp4)
    (out / "candle_timeline.csv").write_text(tl.to_csv())
    # contact sheet: the first blended transition after the first command
    starts = tl.transitions()
    f_cmd = int(round(cmds[0][0] * tl.fps)) if cmds else 0
    later = starts[starts >= f_cmd]
    t_tr = int(later[0] if len(later) else (starts[0] if len(starts) else 0))
    L = model.blend_frames_
    lo, hi = max(0, t_tr - 3), min(len(tl), t_tr + L + 3)
    frames = list(compose_frames(model.source_["frames"], tl, lo, hi))
    fi = tl.frame_index()
    caps = []
    for k in range(lo, hi):
        b = float(tl.blend[k]) if not np.isnan(tl.prev_pos[k]) else 0.0
        caps.append(f"out {k} src {fi[k]}\n{lab[k]} b={b:.2f}")
    sheet = out / "candle_contact_sheet.png"
    contact_sheet(frames, caps, sheet)
    print(f"wrote {mp4}, {out / 'candle_timeline.csv'} and {sheet} (output frames {lo}..{hi - 1}, "
          f"transition at {t_tr})")
    if reached:
        print(f"median time to reach a command: {np.median(reached):.2f} s over {len(reached)} commands")
    return 0


if __name__ == "__main__":
    sys.exit(main())
