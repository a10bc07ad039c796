"""Fit cost, peak memory and the per-stage profile from 3k to 1M frames, serially and on Dask.

Run:  python benchmarks/bench_scale.py [--sizes 3324 10000 30000 100000 300000 1000000]
                                      [--noise 0.02] [--dask local:2] [--dask-sizes 1000000] [--repeats 1]
                                      [--warm]

Data: the features of the five bundled CMU walks, reduced to their first 30
principal components (30-dim real features, the paper's mocap d), tiled
until N frames.  Every copy adds Gaussian noise of ``--noise`` × each
dimension's standard deviation, keeps the clip boundaries (each copy of a
walk is its own clip, the last one is cut at N) and the labels.  The frame
set has no render payload (format "none"), so only the model is measured.

Each size is fitted in a fresh subprocess with the default parameters
(automatic Nc and θ, exact pose PDF).  Wall time per stage comes from the
fit's progress messages; peak memory is the child's VmHWM (peak resident
set, read from /proc/self/status at the end of the child), which includes
the input features themselves.  With ``--dask`` the sizes in
``--dask-sizes`` are fitted again on that cluster (workers' memory is not
included), each Dask fit right after a serial one, and each pair's models are
compared array by array; of ``--repeats`` pairs, the one with the median
ratio (Dask ÷ serial) is reported.  The frames are placed on the
workers before the fit's clock starts (timed apart), as they are when the workers read their
own files.  The fit's clock includes the first import of the k-medoids package (about 1 s,
as a user's ``mimic fit`` pays it) unless ``--warm`` imports it before.
Targets: ≤ 0.5 s for the walks (3,324 frames), ≤ 2 s at 10k, ≤ 10 s at 100k,
≤ 60 s and ≤ 2 GB at 1M; ≤ 10× per 10× frames above 10k.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path

import numpy as np

STAGES = (("PCA", "PCA pose space"), ("k-medoids", "k-medoids"), ("assignment", "assignment to medoids"),
          ("θ search", "θ search"), ("waypoints", "waypoints"), ("PDF", "pose-space PDF"),
          ("graph + tables", "transition matrix"), ("graph + tables", "planner tables"))


def _status_kb(key: str) -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return -1


def build_frameset(n: int, noise: float, seed: int = 0, dims: int = 30):
    """The tiled 30-dim frame set of ``n`` frames (see the module docstring)."""
    from mimic import FrameSet
    from mimic.formats import read_inputs

    root = Path(str(resources.files("mimic") / "data" / "cmu"))
    files = [root / f for f in ("142_02.bvh", "142_03.bvh", "142_08.bvh", "142_09.bvh", "142_11.bvh")]
    fs = read_inputs(files, labels_csv=root / "labels.csv")
    X = fs.features.astype(np.float64)
    X -= X.mean(axis=0)
    _, _, Vt = np.linalg.svd(X, full_matrices=False)
    F0 = (X @ Vt[:dims].T).astype(np.float32)
    if n == fs.n_frames:
        F, labels = F0, fs.labels
        starts, stops, names = list(fs.clip_starts), list(fs.clip_stops), list(fs.clip_names)
        return FrameSet(features=F, fps=fs.fps, clip_starts=starts, clip_stops=stops, clip_names=names,
                        labels=labels, label_names=fs.label_names, format="none"), fs.n_frames
    sd = F0.std(axis=0)
    rng = np.random.default_rng(seed)
    reps = int(np.ceil(n / fs.n_frames))
    feats = np.empty((n, dims), dtype=np.float32)
    labels = np.empty(n, dtype=np.int32)
    starts, stops, names = [], [], []
    off = 0
    for r in range(reps):
        for c, (a, b) in enumerate(zip(fs.clip_starts, fs.clip_stops)):
            if off >= n:
                break
            m = min(int(b - a), n - off)
            feats[off:off + m] = F0[a:a + m] + (noise * sd * rng.standard_normal((m, dims))).astype(np.float32)
            labels[off:off + m] = fs.labels[a:a + m]
            starts.append(off)
            stops.append(off + m)
            names.append(f"{fs.clip_names[c]}#{r}")
            off += m
    return FrameSet(features=feats, fps=fs.fps, clip_starts=starts, clip_stops=stops, clip_names=names,
                    labels=labels, label_names=fs.label_names, format="none"), fs.n_frames


def _digest(model) -> str:
    from mimic.modelfile import ARRAYS

    h = hashlib.sha256()
    for spec in ARRAYS:
        v = model
        for part in spec.attr.split("."):
            v = getattr(v, part)
        if v is not None:
            h.update(np.ascontiguousarray(v).tobytes())
    return h.hexdigest()[:16]


def child(n: int, noise: float, dask: str | None, pdf_tolerance: float = 0.0, warm: bool = False) -> None:
    from mimic import MotionModel

    if warm:                        # the k-medoids package imports scikit-learn: about 1 s, once per process
        import kmedoids  # noqa: F401

    t0 = time.perf_counter()
    fs, n0 = build_frameset(n, noise)
    t_build = time.perf_counter() - t0
    client, placed = None, None
    if dask:
        from mimic.distributed import DaskMapper, connect

        client = connect(dask)
        # the frames start on the workers, as they do when the workers read their own files (and as the
        # serial fit's start in its own memory): placing them is timed on its own, not as part of the fit
        t0 = time.perf_counter()
        fs.features = DaskMapper(client).blocks_of(fs.features, fs.clip_starts)
        placed = {"s": time.perf_counter() - t0, "mb": n * fs.features.n_features * 4 / 2 ** 20}
    rss0 = _status_kb("VmRSS")
    marks = []

    def progress(msg, done=None, total=None):
        if done is None:                 # a stage starts (ticks within a stage are not timed)
            marks.append((time.perf_counter(), msg))

    t1 = time.perf_counter()
    model = MotionModel(pdf_tolerance=pdf_tolerance).fit(fs, progress=progress, client=client)
    t_fit = time.perf_counter() - t1
    marks.append((time.perf_counter(), "end"))
    stages: dict[str, float] = {}
    for (ta, ma), (tb, _) in zip(marks[:-1], marks[1:]):
        key = next((name for name, prefix in STAGES if ma.startswith(prefix)), ma)
        stages[key] = stages.get(key, 0.0) + (tb - ta)
    i = model.info()
    print(json.dumps({
        "n": n, "source_frames": n0, "clips": fs.n_clips, "build_s": t_build, "fit_s": t_fit, "stages": stages,
        "rss_before_fit_mb": rss0 / 1024, "peak_rss_mb": _status_kb("VmHWM") / 1024, "digest": _digest(model),
        "medoids": i["medoids"], "theta": i["theta"], "cut_points": i["cut_points"], "clusters": i["clusters"],
        "pose_space_dims": i["pose_space_dims"], "k_medoids": i["segmentation"]["k_medoids"], "dask": dask,
        "traffic_mb": {k: v / 2 ** 20 for k, v in (model.fit_traffic_ or {}).items()}, "placed": placed,
    }))
    if client is not None:
        cluster = client.cluster
        client.close()
        cluster.close()


def run(n: int, noise: float, dask: str | None, verbose: bool, pdf_tolerance: float = 0.0, warm: bool = False):
    args = [sys.executable, __file__, "--child", str(n), "--noise", str(noise), "--pdf-tolerance", str(pdf_tolerance)] + \
        (["--dask", dask] if dask else []) + (["--warm"] if warm else [])
    r = subprocess.run(args, stdout=subprocess.PIPE, stderr=None if verbose else subprocess.PIPE, text=True)
    if r.returncode != 0:
        print(f"N={n}{' on ' + dask if dask else ''}: failed (exit {r.returncode})\n{(r.stderr or '')[-3000:]}")
        return None
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[3324, 10_000, 30_000, 100_000, 300_000, 1_000_000])
    ap.add_argument("--noise", type=float, default=0.02)
    ap.add_argument("--dask", default=None, help="also fit on this cluster (e.g. local:2)")
    ap.add_argument("--dask-sizes", type=int, nargs="+", default=[1_000_000])
    ap.add_argument("--pdf-tolerance", type=float, default=0.0,
                    help="the fit's certified PDF tolerance in nats (default 0: exact)")
    ap.add_argument("--repeats", type=int, default=1,
                    help="fits per size (fresh processes); the run with the median fit time is reported")
    ap.add_argument("--warm", action="store_true",
                    help="import the k-medoids package before the clock starts (the fit without its first import)")
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        child(args.child, args.noise, args.dask, args.pdf_tolerance, args.warm)
        return
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}, "
          f"numpy {np.__version__}")
    print(f"30-dim features of the bundled walks, tiled with noise {args.noise:g} × per-dim std; default parameters "
          f"(auto Nc, auto θ, PDF {'exact' if args.pdf_tolerance == 0 else f'within {args.pdf_tolerance:g} nats'}); "
          f"one subprocess per fit")
    rows = []
    for n in args.sizes:
        on_dask = bool(args.dask) and n in args.dask_sizes
        runs, pairs = [], []             # on Dask: serial and Dask fits alternate, each pair one ratio
        for _ in range(max(1, args.repeats)):
            d = run(n, args.noise, None, args.verbose, args.pdf_tolerance, args.warm)
            e = run(n, args.noise, args.dask, args.verbose, args.pdf_tolerance, args.warm) if on_dask else None
            if d is not None:
                runs.append(d)
                if e is not None:
                    pairs.append((d, e))
        if not runs:
            continue
        runs.sort(key=lambda d: d["fit_s"])
        d = runs[(len(runs) - 1) // 2]           # the median run (the lower one of an even count)
        rows.append(d)
        st = ", ".join(f"{k} {v:.2f}" for k, v in d["stages"].items())
        if len(runs) > 1:
            print(f"N={n:>9,}: fits of {len(runs)} runs: " + ", ".join(f"{r['fit_s']:.2f}" for r in runs) + " s; median run:")
        print(f"N={n:>9,}: fit {d['fit_s']:7.2f} s, peak RSS {d['peak_rss_mb']:6.0f} MB; Nc {d['medoids']}, "
              f"θ {d['theta']:.3g}, {d['cut_points']} cut points, {d['clusters']} clusters; {d['k_medoids']}\n"
              f"              stages (s): {st}", flush=True)
        if pairs:
            by_ratio = sorted(pairs, key=lambda p: p[1]["fit_s"] / p[0]["fit_s"])
            ds, e = by_ratio[(len(pairs) - 1) // 2]          # the pair with the median ratio
            if len(pairs) > 1:
                print(f"   on {args.dask}, {len(pairs)} pairs in the order run (serial, then Dask): "
                      + ", ".join(f"{a['fit_s']:.2f} / {b['fit_s']:.2f} s ({b['fit_s'] / a['fit_s']:.2f}×)" for a, b in pairs)
                      + "; the median pair:")
            st = ", ".join(f"{k} {v:.2f}" for k, v in e["stages"].items())
            print(f"   on {args.dask}: fit {e['fit_s']:7.2f} s ({e['fit_s'] / ds['fit_s']:.2f}× its serial run's "
                  f"{ds['fit_s']:.2f} s), client peak RSS {e['peak_rss_mb']:.0f} MB; same model as serial: "
                  f"{e['digest'] == ds['digest']}; client sent {e['traffic_mb']['sent']:.0f} MB, received "
                  f"{e['traffic_mb']['received']:.0f} MB (frames placed on the workers before the clock: "
                  f"{e['placed']['mb']:.0f} MB in {e['placed']['s']:.1f} s)\n"
                  f"              stages (s): {st}", flush=True)
    print()
    print(f"{'N':>10} {'fit s':>8} {'growth':>8} {'peak MB':>8}")
    for k, d in enumerate(rows):
        g = "—"
        prev = [r for r in rows[:k] if r["n"] >= 10_000 and d["n"] >= 10 * r["n"] * 0.99]
        if prev and d["n"] > 10_000:
            r = max(prev, key=lambda r: r["n"])
            g = f"{(d['fit_s'] / r['fit_s']) / (d['n'] / r['n']) * 10:.1f}×/10×"
        print(f"{d['n']:>10,} {d['fit_s']:>8.2f} {g:>8} {d['peak_rss_mb']:>8.0f}")


if __name__ == "__main__":
    main()
