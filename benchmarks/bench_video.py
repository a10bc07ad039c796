"""Video textures: fit cost at the paper's scale, render throughput, transition quality.

Run:  python benchmarks/bench_video.py [--repeats 3] [--json FILE] [--only fit,render,quality]

Data
----
* ``fit`` and ``render`` use a 3000-frame 185×140 video (the paper's candle
  set: 3000 frames at 185×140, 77,700 values per frame) *built* from real
  frames: ``candle_tealight.mp4`` (796 frames, dev only, read from
  ``../shared/data/video``; ``MIMIC_SHARED_DATA`` may point elsewhere) is
  centre-cropped to the 185:140 aspect, scaled to 185×140 and looped (the
  clip played 3.77 times, plain concatenation) into an H.264 file (crf 18)
  in a temporary folder.  Without the dev data the bundled fire_front.mp4
  (720 frames) is looped instead, and the report says so.
* ``quality`` uses the bundled fire_front.mp4 and, when present, the two
  dev-only candle clips.

Method
------
fit
    In a fresh Python process per repeat: ``read_inputs`` (decode + resize
    + features) and ``MotionModel.fit`` with the paper's candle settings
    (Nc = 90, θ = 0.25; other parameters at their defaults), timed
    separately; peak resident memory from ``resource.getrusage`` (ru_maxrss
    of that process).  One extra process runs the same under ``tracemalloc``
    for the peak of traced allocations (numpy reports its buffers to it).
    Median over ``--repeats``.
render
    The fitted model synthesizes 100 s (3000 frames at 30 fps, no commands,
    seed 0); ``model.render`` composes (copies / cross-dissolves) and
    encodes them to H.264 (libx264 crf 18, presets ``veryfast``,
    ``superfast`` and ``ultrafast`` (the default), 2 frame threads).
    Frames per second = output frames / wall time.  Decoding
    is timed on the 3000-frame file (``read_video_frames``, decode + RGB
    conversion, no resize).  "Decoded-to-encoded" = 1 / (1/decode rate +
    1/render rate): frames per second of a pipeline that decodes a source
    frame and encodes an output frame for every frame.
quality
    For each clip: fit, synthesize 60 s (seed 0), compose the output frames
    (before H.264, so that coding noise does not enter) and measure the
    mean absolute pixel change between consecutive output frames (0–255
    units, all channels).  Transition frames are the blended frames of each
    transition plus the first frame after it.  The reference is the
    source's distribution of the same change between consecutive frames
    inside a clip.  Reported: source p50 / p95 / p99; transition-frame
    median, p95 and max; the share of transition frames and of transitions
    (their largest change) at or below the source's p99; and, for contrast,
    the change a hard cut (no blend) would have made at the same jumps.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("MIMIC_SHARED_DATA", ROOT.parent / "shared" / "data")) / "video"
BUNDLED = ROOT / "src" / "mimic" / "data" / "video" / "fire_front.mp4"
PAPER = dict(medoids=90, theta=0.25)      # the paper's candle set-up (§IX-B)

# clip, size, fit parameters (the same as docs/video.md and tools/candle_dev.py)
QUALITY_SETS = [
    ("fire_front (bundled), defaults", BUNDLED, "128x122", dict()),
    ("fire_front (bundled)", BUNDLED, "128x122", dict(energy=0.8, theta=0.7)),
    ("candle_tealight (dev)", SHARED / "candle_tealight.mp4", "112x112", dict(medoids=16, theta=0.4)),
    ("candle_three_wick (dev)", SHARED / "candle_three_wick.mp4", "80x140", dict(medoids=16, theta=0.6)),
]


def machine() -> dict:
    import av
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"date": time.strftime("%Y-%m-%d %H:%M %Z"), "python": platform.python_version(),
            "platform": f"{platform.system()} {platform.machine()}", "cpu": cpu, "cores": os.cpu_count(),
            "numpy": np.__version__, "av": av.__version__}


# -- the 3000-frame video -------------------------------------------------------------
def build_long_video(out: Path, n: int = 3000, size=(185, 140)) -> str:
    """Loop real frames into an n-frame H.264 video of the given size; return a description."""
    import av
    from mimic.formats.mp4 import write_mp4

    src = SHARED / "candle_tealight.mp4"
    if not src.is_file():
        src = BUNDLED
    W, H = size
    frames = []
    with av.open(str(src)) as c:
        st = c.streams.video[0]
        for f in c.decode(st):
            a = f.to_ndarray(format="rgb24")
            h, w = a.shape[:2]
            if w / h > W / H:                      # centre crop to the target aspect
                cw = int(round(h * W / H))
                a = a[:, (w - cw) // 2:(w - cw) // 2 + cw]
            else:
                ch = int(round(w * H / W))
                a = a[(h - ch) // 2:(h - ch) // 2 + ch]
            g = av.VideoFrame.from_ndarray(np.ascontiguousarray(a), format="rgb24")
            frames.append(g.reformat(width=W, height=H, format="rgb24", interpolation="AREA").to_ndarray())
    loop = (frames[i % len(frames)] for i in range(n))
    # H.264 needs an even width: the file is 186x140 (last column repeated); the fit reads it back with
    # size=185x140, i.e. decode + swscale resize, the work a user's `--size 185x140` does.
    padded = (np.concatenate([f, f[:, -1:]], axis=1) if W % 2 else f for f in loop)
    write_mp4(out, padded, 30.0, W + W % 2, H, crf=18, preset="veryfast")
    return (f"{src.name} ({len(frames)} frames) centre-cropped to {W}:{H}, scaled to {W}x{H} and looped "
            f"{n / len(frames):.2f} times (plain concatenation) to {n} frames; stored as H.264 crf 18 at "
            f"{W + W % 2}x{H} (last column repeated) and read back with size {W}x{H}")


def _child_fit(path: str, model_out: str, trace: bool) -> None:
    """Runs in a fresh process: time read + fit, print JSON."""
    import tracemalloc
    from mimic.formats import read_inputs
    from mimic.model import MotionModel

    if trace:
        tracemalloc.start()
    t0 = time.perf_counter()
    fs = read_inputs([path], size="185x140")
    t1 = time.perf_counter()
    res = {}
    if trace:
        res["tracemalloc_read_peak_mb"] = tracemalloc.get_traced_memory()[1] / 2 ** 20
        res["tracemalloc_after_read_mb"] = tracemalloc.get_traced_memory()[0] / 2 ** 20
        tracemalloc.reset_peak()
    model = MotionModel(**PAPER).fit(fs)
    t2 = time.perf_counter()
    res.update({"read_s": t1 - t0, "fit_s": t2 - t1, "frames": fs.n_frames, "features": int(fs.features.shape[1])})
    if trace:
        res["tracemalloc_fit_peak_mb"] = tracemalloc.get_traced_memory()[1] / 2 ** 20
        res["tracemalloc_peak_mb"] = max(res["tracemalloc_fit_peak_mb"], res["tracemalloc_read_peak_mb"])
        tracemalloc.stop()
    res["maxrss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    i = model.info()
    res.update({"dims": i["dims_kept"], "clusters": i["clusters"], "cut_points": i["cut_points"],
                "subsequences": i["subsequences"]})
    if model_out:
        t3 = time.perf_counter()
        model.save(model_out)
        res["save_s"] = time.perf_counter() - t3
        res["model_mb"] = Path(model_out).stat().st_size / 2 ** 20
    print(json.dumps(res))


def run_child(args: list[str]) -> dict:
    r = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True, check=False)
    if r.returncode != 0:
        raise RuntimeError(r.stderr)
    return json.loads(r.stdout.strip().splitlines()[-1])


def bench_fit(video: Path, model_out: Path, repeats: int) -> dict:
    runs = [run_child(["_fit", str(video), str(model_out) if i == 0 else "", "0"]) for i in range(repeats)]
    traced = run_child(["_fit", str(video), "", "1"])
    med = lambda k: float(np.median([r[k] for r in runs]))  # noqa: E731
    out = {k: med(k) for k in ("read_s", "fit_s", "maxrss_mb")}
    out["runs"] = runs
    for k in ("tracemalloc_peak_mb", "tracemalloc_read_peak_mb", "tracemalloc_after_read_mb",
              "tracemalloc_fit_peak_mb"):
        out[k] = traced[k]
    out.update({k: runs[0][k] for k in ("frames", "features", "dims", "clusters", "cut_points", "subsequences",
                                        "model_mb")})
    return out


def bench_render(video: Path, model_path: Path, repeats: int) -> dict:
    from mimic.formats.video import read_video_frames
    from mimic.model import MotionModel

    dec = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fr, _, _ = read_video_frames(video)
        dec.append(len(fr) / (time.perf_counter() - t0))
        del fr
    t0 = time.perf_counter()
    model = MotionModel.load(model_path)
    load_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    tl = model.synthesize(100.0, seed=0)
    synth_s = time.perf_counter() - t0
    res = {"decode_fps": float(np.median(dec)), "decode_runs": dec, "load_s": load_s, "synth_s": synth_s,
           "frames": len(tl), "transitions": int(len(tl.transitions()))}
    with tempfile.TemporaryDirectory() as d:
        for preset in ("veryfast", "superfast", "ultrafast"):
            rates = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                model.render(tl, Path(d) / "o.mp4", preset=preset, threads=2)
                rates.append(len(tl) / (time.perf_counter() - t0))
            r = float(np.median(rates))
            res[f"render_fps_{preset}"] = r
            res[f"render_runs_{preset}"] = rates
            res[f"pipeline_fps_{preset}"] = 1.0 / (1.0 / res["decode_fps"] + 1.0 / r)
            res[f"mp4_kb_{preset}"] = (Path(d) / "o.mp4").stat().st_size / 1024
    return res


# -- transition quality -------------------------------------------------------------------
def frame_change(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a.astype(np.int16) - b.astype(np.int16)).mean())


def bench_quality(seconds: float = 60.0) -> list[dict]:
    from mimic.formats import read_inputs
    from mimic.formats.video import compose_frames
    from mimic.model import MotionModel

    out = []
    for name, path, size, params in QUALITY_SETS:
        if not path.is_file():
            out.append({"clip": name, "skipped": f"{path} not found"})
            continue
        fs = read_inputs([path], size=size)
        model = MotionModel(**params).fit(fs)
        F = model.source_["frames"]
        src = []
        for a, b in zip(fs.clip_starts, fs.clip_stops):
            d = np.abs(np.diff(F[a:b].astype(np.int16), axis=0)).mean(axis=(1, 2, 3))
            src.append(d)
        src = np.concatenate(src)
        tl = model.synthesize(seconds, seed=0)
        frames = list(compose_frames(F, tl))
        change = np.array([frame_change(frames[t], frames[t - 1]) for t in range(1, len(frames))])
        inb = ~np.isnan(tl.prev_pos)
        starts = tl.transitions()
        in_tr = np.zeros(len(tl), dtype=bool)
        tr_frames, tr_max, hard = [], [], []
        for s in starts:
            e = s
            while e < len(tl) and inb[e]:
                e += 1
            idx = [t for t in range(s, min(e + 1, len(tl))) if t >= 1]     # blended frames + first after
            in_tr[idx] = True
            if not idx:
                continue
            c = change[np.array(idx) - 1]
            tr_frames.extend(c.tolist())
            tr_max.append(float(c.max()))
            # hard cut: the old stream's frame at s-1 followed directly by the new stream's frame at s
            hard.append(frame_change(F[int(round(tl.pos[s]))], frames[s - 1]) if s >= 1 else np.nan)
        tr_frames, tr_max, hard = np.array(tr_frames), np.array(tr_max), np.array(hard)
        p50, p95, p99 = np.percentile(src, [50, 95, 99])
        i = model.info()
        out.append({
            "clip": name, "size": size, "params": params, "frames": fs.n_frames, "clusters": i["clusters"],
            "cut_points": i["cut_points"], "blend_frames": model.blend_frames_, "output_frames": len(tl),
            "transitions": int(len(tr_max)),
            "source_p50": p50, "source_p95": p95, "source_p99": p99,
            "transition_frame_median": float(np.median(tr_frames)) if len(tr_frames) else None,
            "transition_frame_p95": float(np.percentile(tr_frames, 95)) if len(tr_frames) else None,
            "transition_frame_max": float(tr_frames.max()) if len(tr_frames) else None,
            "share_frames_within_p99": float(np.mean(tr_frames <= p99)) if len(tr_frames) else None,
            "share_transitions_within_p99": float(np.mean(tr_max <= p99)) if len(tr_max) else None,
            "hard_cut_median": float(np.nanmedian(hard)) if len(hard) else None,
            "hard_cut_share_within_p99": float(np.mean(hard <= p99)) if len(hard) else None,
            "other_frames_median": float(np.median(change[~in_tr[1:]])),
        })
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "_fit":
        _child_fit(argv[1], argv[2], argv[3] == "1")
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", default="fit,render,quality")
    ap.add_argument("--json", type=Path, default=None, help="also write the results as JSON")
    a = ap.parse_args(argv)
    only = set(a.only.split(","))
    res = {"machine": machine()}
    print(json.dumps(res["machine"]))
    with tempfile.TemporaryDirectory() as d:
        video, model = Path(d) / "long.mp4", Path(d) / "long.npz"
        if only & {"fit", "render"}:
            res["video"] = build_long_video(video)
            print("video:", res["video"])
            res["fit"] = bench_fit(video, model, a.repeats)
            f = res["fit"]
            print(f"fit: read {f['read_s']:.1f} s + fit {f['fit_s']:.1f} s (median of {a.repeats}); "
                  f"peak RSS {f['maxrss_mb']:.0f} MB, tracemalloc peak {f['tracemalloc_peak_mb']:.0f} MB "
                  f"(read {f['tracemalloc_read_peak_mb']:.0f}, held after read {f['tracemalloc_after_read_mb']:.0f}, "
                  f"fit {f['tracemalloc_fit_peak_mb']:.0f}); "
                  f"{f['frames']} frames x {f['features']} features -> {f['dims']} dims, {f['clusters']} clusters, "
                  f"{f['cut_points']} cut points; model file {f['model_mb']:.0f} MB")
        if "render" in only:
            r = res["render"] = bench_render(video, model, a.repeats)
            print(f"decode {r['decode_fps']:.0f} fps; synth {r['frames']} frames in {r['synth_s']:.2f} s "
                  f"({r['transitions']} transitions)")
            for pr in ("veryfast", "superfast", "ultrafast"):
                print(f"  {pr:>9s}: render {r[f'render_fps_{pr}']:.0f} fps, decoded-to-encoded "
                      f"{r[f'pipeline_fps_{pr}']:.0f} fps, {r[f'mp4_kb_{pr}']:.0f} KB")
    if "quality" in only:
        res["quality"] = bench_quality()
        for q in res["quality"]:
            if "skipped" in q:
                print(f"quality {q['clip']}: skipped ({q['skipped']})")
                continue
            print(f"quality {q['clip']} {q['size']}: source change p50 {q['source_p50']:.2f} p95 {q['source_p95']:.2f} "
                  f"p99 {q['source_p99']:.2f}; {q['transitions']} transitions: frames median "
                  f"{q['transition_frame_median']:.2f} p95 {q['transition_frame_p95']:.2f} max "
                  f"{q['transition_frame_max']:.2f}; within p99: {q['share_frames_within_p99']:.0%} of frames, "
                  f"{q['share_transitions_within_p99']:.0%} of transitions; hard cut median "
                  f"{q['hard_cut_median']:.2f} ({q['hard_cut_share_within_p99']:.0%} within p99)")
    if a.json:
        a.json.write_text(json.dumps(res, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
