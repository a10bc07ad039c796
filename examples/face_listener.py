"""An audio-driven face (paper §IX-C): a listener whose face responds to a speaker's voice.

    python examples/face_listener.py                 # five GRID clips, driven by a sixth; ./mimic-face/
    python examples/face_listener.py --fast          # three clips, 8 audio classes (what CI runs)

What it does
------------
1. Reads the bundled GRID landmark tracks (MediaPipe, 468 points, kept as the 44-point contour) with
   their speech and labels every frame with the audio class heard during it (12 MFCC + energy,
   k-means).
2. Fits the model: P(cluster | audio class) is learnt from the labels of the cut points (eq. 9).
3. Drives it with held-out speech: the new audio's classes become commands, and the listener's face
   is synthesized from the original frames; written as an mp4 with the driving audio and as
   landmarks (npz).  The GRID heads barely move, so this shows the pipeline, not convincing nods.
"""
from __future__ import annotations

import argparse
import sys
from importlib import resources
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--classes", type=int, default=25, help="audio classes Ns")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("mimic-face"), help="output folder")
    ap.add_argument("--fast", action="store_true", help="three clips, 8 classes (a smoke test)")
    a = ap.parse_args(argv)

    from mimic import MotionModel
    from mimic.evaluation.metrics import command_compliance
    from mimic.inputs.audio import audio_commands, read_with_audio

    grid = Path(str(resources.files("mimic") / "data" / "face" / "grid"))
    train = ["bbaf2n", "brbk7n", "lbax4n", "lwbsza", "pwij3p"]
    classes = a.classes
    if a.fast:
        train, classes = train[:3], 8
    frames = read_with_audio([grid / f"{c}_mediapipe468.npz" for c in train], [grid / f"{c}.wav" for c in train],
                             points="contour44", n_classes=classes, seed=a.seed)
    model = MotionModel(seed=a.seed).fit(frames)
    info = model.info()
    print(f"{len(train)} GRID clips: {frames.n_frames} frames at {frames.fps:g} fps, {len(model.label_names_)} "
          f"audio classes seen; model: {info['clusters']} clusters, {info['cut_points']} cut points")
    speech = grid / "sbia1a.wav"
    seconds, commands = audio_commands(model, speech)
    tl = model.synthesize(seconds, commands, seed=a.seed, strict=False)
    share = command_compliance(tl.command, tl.label)
    print(f"driven by {speech.name} ({seconds:.2f} s): {len(commands)} audio-class changes (one every "
          f"{seconds / max(len(commands), 1):.2f} s, faster than any subsequence); frames whose own audio class is "
          f"the one being heard: {'—' if share is None else f'{share:.0%}'}")
    out = a.out
    out.mkdir(parents=True, exist_ok=True)
    model.render(tl, out / "listener.mp4", audio=speech)
    model.render(tl, out / "listener.npz")
    (out / "listener_timeline.csv").write_text(tl.to_csv())
    print(f"wrote {out / 'listener.mp4'} (with the driving speech), {out / 'listener.npz'} and the timeline")
    return 0


if __name__ == "__main__":
    sys.exit(main())
