"""Audio-driven listener vs random play on the dev-only news-anchor clip (stand-in for the paper's Table I).

Run:  python benchmarks/bench_face.py [--seeds 50] [--split 0.7] [--out benchmarks/out] [--json FILE]

Data: ``../shared/data/face/dfrf/cnn2_25fps`` (71 s, 25 fps, MediaPipe 468
landmarks + 16 kHz audio; dev only, never copied into the repository; set
``MIMIC_SHARED_DATA`` to its ``data`` folder if it lives elsewhere).

Method
------
1. Split the clip in time: the first ``--split`` (70 %) of the frames and the
   matching audio train the model (``read_with_audio``: contour44 points,
   Ns = 25 audio classes, core defaults otherwise); the remaining 30 % is
   held out.
2. Drive the model with the held-out audio (``audio_commands`` →
   ``synthesize(strict=False)``), for seeds 0..N-1, and compare with
   *random play*: the same model and seeds with the commands ignored.  A
   third condition, *shifted audio*, drives the model with the held-out
   audio's commands circularly shifted by half its length (right audio,
   wrong timing): a control for whether any gain comes from timing.
3. Head-motion energy of a landmark sequence = mean frame-to-frame speed of
   the rigid points (face oval, eye corners and lids, nose: not brows or
   lips, which move with speech articulation), smoothed with a 1 s moving
   average.  Score of a synthesis = Pearson correlation of its head-motion
   energy with the real held-out clip's, over the held-out duration.
   Secondary: the same with vertical speed only (a nod proxy) and with
   0.5 s / 2 s smoothing.
4. Ceiling for reference: a predictor that knows, for each audio class,
   the mean real head-motion speed of the training frames labelled with it,
   applied to the held-out audio's classes.  It shows how much of the
   held-out head-motion energy the audio classes can explain at all.

Reported: median (and IQR) over seeds per condition, the driven / random
ratio of medians (unstable when the medians are near 0), the share of
paired seeds where driven beats random and vice versa with their ratio
(the analogue of Table I's normalised preference, 0.62 / 0.37), a sign-test
and a paired Wilcoxon signed-rank p-value.  Also a PNG of head-motion energy over
time (real, audio-driven seed 0, random seed 0).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from mimic.inputs.audio import audio_commands, read_with_audio
from mimic.inputs.codebook import AudioCodebook, align_to_video
from mimic.inputs.mfcc import mfcc_file
from mimic.formats.landmarks import CONTOUR44_GROUPS, landmarks_from_timeline
from mimic.model import MotionModel

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("MIMIC_SHARED_DATA", ROOT.parent / "shared" / "data"))
CLIP = SHARED / "face" / "dfrf"


def rigid_points() -> list[int]:
    """Positions in contour44 of the points that move with the head, not with speech."""
    idx, off = [], 0
    for name, pts, _ in CONTOUR44_GROUPS:
        if name in ("face_oval", "right_eye", "left_eye", "nose"):
            idx += list(range(off, off + len(pts)))
        off += len(pts)
    return idx


RIGID = rigid_points()


def head_speed(P: np.ndarray, vertical: bool = False) -> np.ndarray:
    """Mean speed of the rigid points per frame, shape (T,), from landmarks (T, 44, C)."""
    d = np.diff(P[:, RIGID, :2], axis=0)
    s = np.abs(d[..., 1]).mean(1) if vertical else np.linalg.norm(d, axis=2).mean(1)
    return np.concatenate([s[:1], s])


def smooth(v: np.ndarray, frames: int) -> np.ndarray:
    frames = max(1, int(frames))
    pad = np.pad(v, (frames // 2, frames - 1 - frames // 2), mode="edge")
    return np.convolve(pad, np.ones(frames) / frames, mode="valid")


def corr(a: np.ndarray, b: np.ndarray) -> float:
    k = min(len(a), len(b))
    a, b = a[:k], b[:k]
    if a.std() < 1e-12 or b.std() < 1e-12:
        return 0.0
    return float(np.corrcoef(a, b)[0, 1])


def summary(v) -> dict:
    v = np.asarray(v)
    return {"median": float(np.median(v)), "q25": float(np.percentile(v, 25)), "q75": float(np.percentile(v, 75)),
            "mean": float(v.mean()), "sd": float(v.std())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--split", type=float, default=0.7)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()

    import soundfile as sf
    from scipy.stats import binomtest, wilcoxon

    lm_path, wav_path = CLIP / "cnn2_25fps_mediapipe468.npz", CLIP / "cnn2_25fps.wav"
    if not lm_path.is_file() or not wav_path.is_file():
        raise SystemExit(f"dev-only data not found under {CLIP} (set MIMIC_SHARED_DATA)")
    t_start = time.perf_counter()
    with np.load(lm_path, allow_pickle=False) as z:
        L, fps, size = z["landmarks_px"], float(z["fps"]), z["frame_size"]
    x, sr = sf.read(str(wav_path))
    n = len(L)
    n_train = int(round(args.split * n))
    t_split = n_train / fps
    s_split = int(round(t_split * sr))

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        np.savez(tmp / "train.npz", landmarks_px=L[:n_train], fps=fps, frame_size=size)
        np.savez(tmp / "test.npz", landmarks_px=L[n_train:], fps=fps, frame_size=size)
        sf.write(tmp / "train.wav", x[:s_split], sr)
        sf.write(tmp / "test.wav", x[s_split:], sr)
        fs = read_with_audio([tmp / "train.npz"], [tmp / "train.wav"])
        t0 = time.perf_counter()
        model = MotionModel().fit(fs)
        fit_s = time.perf_counter() - t0
        dur, cmds = audio_commands(model, tmp / "test.wav")
        from mimic.formats import adapter_for_name
        real = adapter_for_name("landmarks").read(tmp / "test.npz").source["landmarks_px"].astype(np.float64)
        # ceiling: per-class mean training head speed applied to the held-out classes
        cb = AudioCodebook.from_arrays(model.source_)
        F_tr, _ = mfcc_file(tmp / "train.wav")
        F_te, _ = mfcc_file(tmp / "test.wav")
    c_tr = align_to_video(cb.predict(F_tr), n_train, fps)
    c_te = align_to_video(cb.predict(F_te), n - n_train, fps)
    train_speed = head_speed(fs.source["landmarks_px"].astype(np.float64))
    class_mean = np.array([train_speed[c_tr == c].mean() if np.any(c_tr == c) else train_speed.mean()
                           for c in range(cb.n_classes)])

    # shifted control: same commands, circularly shifted by half the held-out duration
    half = dur / 2
    shifted = sorted(((t + half) % dur, lab) for t, lab in cmds)
    if shifted[0][0] > 0:
        shifted.insert(0, (0.0, [lab for t, lab in cmds if t <= half][-1]))
    src = model.source()
    conds = {"audio-driven": cmds, "random play": None, "shifted audio": shifted}
    metrics = {"speed_1s": (False, 1.0), "vertical_1s": (True, 1.0), "speed_0.5s": (False, 0.5),
               "speed_2s": (False, 2.0)}
    real_e = {k: smooth(head_speed(real, v), w * fps) for k, (v, w) in metrics.items()}
    scores = {c: {k: [] for k in metrics} for c in conds}
    curves = {}
    t_syn = 0.0
    for seed in range(args.seeds):
        for c, cm in conds.items():
            t0 = time.perf_counter()
            tl = model.synthesize(dur, cm, seed=seed, strict=False)
            P = landmarks_from_timeline(src, tl)
            t_syn += time.perf_counter() - t0
            for k, (v, w) in metrics.items():
                e = smooth(head_speed(P, v), w * fps)
                scores[c][k].append(corr(e, real_e[k]))
                if seed == 0 and k == "speed_1s":
                    curves[c] = e
    ceiling = {k: corr(smooth(class_mean[c_te], w * fps), real_e[k]) for k, (v, w) in metrics.items()
               if not v}
    res = {"clip": "dfrf/cnn2_25fps", "frames": n, "fps": fps, "train_frames": n_train,
           "test_seconds": dur, "seeds": args.seeds, "commands": len(cmds),
           "model": {k: model.info()[k] for k in ("dims_kept", "medoids", "clusters", "cut_points",
                                                   "subsequences", "mean_subsequence_s")},
           "classes_with_cut_points": int((model.symbol_probs_.sum(1) > 0).sum()),
           "fit_s": fit_s, "synth_s_per_run": t_syn / (args.seeds * len(conds)),
           "scores": {c: {k: summary(v) for k, v in d.items()} for c, d in scores.items()},
           "ceiling_class_mean_predictor": ceiling}
    for k in metrics:
        d, r = np.array(scores["audio-driven"][k]), np.array(scores["random play"][k])
        md, mr = float(np.median(d)), float(np.median(r))
        try:
            p = float(wilcoxon(d, r).pvalue)
        except ValueError:
            p = float("nan")
        wins, losses = int(np.sum(d > r)), int(np.sum(d < r))
        res.setdefault("comparison", {})[k] = {
            "driven_median": md, "random_median": mr,
            "ratio_of_medians": md / mr if abs(mr) > 1e-9 else None,
            # Table I analogue: share of paired seeds where each condition tracks the real motion better
            "driven_preferred": wins / len(d), "random_preferred": losses / len(d),
            "preference_ratio": wins / losses if losses else None,
            "sign_test_p": float(binomtest(wins, wins + losses).pvalue) if wins + losses else float("nan"),
            "wilcoxon_p": p}
    res["machine"] = {"platform": platform.platform(), "python": platform.python_version(),
                      "cpus": os.cpu_count()}
    res["date"] = time.strftime("%Y-%m-%d")
    try:
        import subprocess
        res["git"] = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"], capture_output=True,
                                    text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        res["git"] = None
    res["wall_s"] = time.perf_counter() - t_start

    args.out.mkdir(parents=True, exist_ok=True)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(len(real_e["speed_1s"])) / fps
    fig, ax = plt.subplots(figsize=(10, 3.6))
    ax.plot(t, real_e["speed_1s"], color="k", lw=2, label="real (held out)")
    ax.plot(t[:len(curves["audio-driven"])], curves["audio-driven"][:len(t)], color="tab:blue",
            label=f"audio-driven, seed 0 (r = {scores['audio-driven']['speed_1s'][0]:.2f})")
    ax.plot(t[:len(curves["random play"])], curves["random play"][:len(t)], color="tab:orange", ls="--",
            label=f"random play, seed 0 (r = {scores['random play']['speed_1s'][0]:.2f})")
    ax.set_xlabel("time in the held-out 30 % (s)")
    ax.set_ylabel("head-motion energy (px/frame, 1 s mean)")
    ax.set_title("News anchor (dfrf cnn2): head-motion energy, real vs synthesized listener")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    png = args.out / "bench_face.png"
    fig.savefig(png, dpi=110)
    res["plot"] = str(png)

    print(json.dumps(res, indent=2))
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
