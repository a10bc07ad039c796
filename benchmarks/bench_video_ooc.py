"""A video fit over more frames than fit in memory, under a hard memory cap.

Run:  python benchmarks/bench_video_ooc.py [--shifts 14] [--size 185x140] [--cap-gb 4] [--energy 0.8]
                                           [--workdir DIR] [--dask local:2]

Inputs are made from the dev videos in ../shared/data/video (candles, fire
front, DynTex, the mdn clips): each video is decoded once at ``--size`` and
written ``--shifts`` times as a new clip that starts at a different offset
(offset j·n/shifts, the frames before it appended at the end), so the set is
many distinct clips, not one clip tiled.  They are H.264 files at 30 fps in
``--workdir`` (kept between runs).

The fit runs in a child process whose address space is capped with
``RLIMIT_AS`` at ``--cap-gb`` (the kernel refuses any allocation beyond it).
The clips are read lazily (``mimic.formats.video.read_video_lazily``: each is
decoded once to count its frames, then only when a pass of the
out-of-core randomized PCA, or the projection, needs it), so neither the
frames nor their float32 features are ever held together.  Reported: frames,
the bytes their features and their uint8 frames would take, peak RSS
(VmHWM), the time per stage, and the model (PCA dims, cut points).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "video"     # ../shared beside the repo
SOURCES = ["candle_tealight.mp4", "candle_three_wick.mp4", "fire_front.mp4", "dyntex/flashing_light.avi",
           "dyntex/grass_wind.avi", "dyntex/flag.avi", "dyntex/fountain.avi", "mdn/water_stream_mdn_cc0.webm",
           "mdn/flower_bloom_mdn_cc0.webm"]


sys.path.insert(0, str(Path(__file__).parent))
from bench_scale import _status_kb  # noqa: E402  (one reader of /proc/self/status for the benchmarks)


def make_inputs(data: Path, workdir: Path, shifts: int, size) -> list[Path]:
    from mimic.formats.mp4 import write_mp4
    from mimic.formats.video import read_video_frames

    workdir.mkdir(parents=True, exist_ok=True)
    out = []
    for name in SOURCES:
        src = data / name
        if not src.is_file():
            continue
        frames = None
        for j in range(shifts):
            p = workdir / f"{Path(name).stem}_shift{j:02d}.mp4"
            out.append(p)
            if p.is_file():
                continue
            if frames is None:
                frames, _, _ = read_video_frames(src, size=size)
            o = j * len(frames) // shifts
            H, W = frames.shape[1:3]
            # every clip is written at 30 fps (one model needs one rate; the frames are the source's)
            write_mp4(p, (frames[(o + i) % len(frames)] for i in range(len(frames))), 30.0, W - W % 2, H - H % 2,
                      crf=18, preset="ultrafast")
    return out


def child(paths: list[str], cap_gb: float, energy: float, dask: str | None) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (int(cap_gb * 2 ** 30), int(cap_gb * 2 ** 30)))
    from mimic import MotionModel
    from mimic.formats.video import read_video_lazily
    from mimic.frames import concat_clips

    t0 = time.perf_counter()
    fs = concat_clips([read_video_lazily(p) for p in paths])
    t_read = time.perf_counter() - t0
    client = None
    if dask:
        from mimic.distributed import connect

        client = connect(dask)
    marks = []
    t1 = time.perf_counter()
    def stage(msg, done=None, total=None):            # stage starts only (not the ticks within one)
        if done is None:
            marks.append((time.perf_counter(), msg))

    model = MotionModel(energy=energy).fit(fs, progress=stage, client=client)
    t_fit = time.perf_counter() - t1
    marks.append((time.perf_counter(), "end"))
    stages = {}
    for (ta, ma), (tb, _) in zip(marks[:-1], marks[1:]):
        key = ma.split(" for ")[0].split(",")[0]
        stages[key] = stages.get(key, 0.0) + tb - ta
    t2 = time.perf_counter()
    out = Path(paths[0]).parent / "ooc_model.npz"
    model.save(out)                       # the clips are stored as their files: nothing is decoded
    t_save = time.perf_counter() - t2
    i = model.info()
    H, W = fs.source_meta["height"], fs.source_meta["width"]
    print(json.dumps({"clips": fs.n_clips, "frames": fs.n_frames, "width": W, "height": H,
                      "features_gb": fs.n_frames * fs.n_features * 4 / 2 ** 30,
                      "uint8_frames_gb": fs.n_frames * H * W * 3 / 2 ** 30, "read_s": t_read, "fit_s": t_fit,
                      "stages": stages, "peak_rss_mb": _status_kb("VmHWM") / 1024, "cap_gb": cap_gb,
                      "dims_kept": i["dims_kept"], "cut_points": i["cut_points"], "clusters": i["clusters"],
                      "solver": model.pose_space_.solver_, "save_s": t_save, "model_mb": out.stat().st_size / 2 ** 20,
                      "sources_mb": sum(Path(p).stat().st_size for p in paths) / 2 ** 20}))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shifts", type=int, default=14)
    ap.add_argument("--size", default="185x140")
    ap.add_argument("--cap-gb", type=float, default=4.0)
    ap.add_argument("--energy", type=float, default=0.8)
    ap.add_argument("--workdir", default="/tmp/mimic-ooc-clips")
    ap.add_argument("--data", default=str(DATA), help="the shared dev videos (default: ../shared/data/video)")
    ap.add_argument("--dask", default=None)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("paths", nargs="*", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.paths, args.cap_gb, args.energy, args.dask)
        return
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}, "
          f"numpy {np.__version__}")
    t0 = time.perf_counter()
    paths = make_inputs(Path(args.data), Path(args.workdir), args.shifts, args.size)
    if not paths:
        print(f"no dev videos found in {args.data}")
        sys.exit(1)
    print(f"{len(paths)} time-shifted clips from {len(SOURCES)} dev videos at {args.size} in {args.workdir} "
          f"({time.perf_counter() - t0:.0f} s to make or find)", flush=True)
    cmd = [sys.executable, __file__, "--child", "--cap-gb", str(args.cap_gb), "--energy", str(args.energy)]
    cmd += (["--dask", args.dask] if args.dask else []) + [str(p) for p in paths]
    r = subprocess.run(cmd, stdout=subprocess.PIPE, text=True)
    if r.returncode != 0:
        print(f"the capped fit failed (exit {r.returncode})")
        sys.exit(1)
    d = json.loads(r.stdout.strip().splitlines()[-1])
    print(f"{d['clips']} clips, {d['frames']:,} frames of {d['width']}x{d['height']}: features would take "
          f"{d['features_gb']:.1f} GB (float32), the frames {d['uint8_frames_gb']:.1f} GB (uint8); "
          f"address space capped at {d['cap_gb']:g} GB")
    print(f"read (decode once to count) {d['read_s']:.0f} s; fit {d['fit_s']:.0f} s; peak RSS {d['peak_rss_mb']:.0f} MB")
    print("stages (s): " + ", ".join(f"{k} {v:.0f}" for k, v in d["stages"].items()))
    print(f"model: PCA {d['solver']}, {d['dims_kept']} dims kept, {d['cut_points']} cut points, "
          f"{d['clusters']} clusters; saved in {d['save_s']:.1f} s: {d['model_mb']:.0f} MB for "
          f"{d['sources_mb']:.0f} MB of source videos")


if __name__ == "__main__":
    main()
