"""The pose PDF at scale: a plain exact sum, the exact blocked-BLAS path, and the pruned paths.

Run:  python benchmarks/bench_kde.py [--sizes 50000 500000 1000000] [--queries 2000] [--plain 200]

Data: the pose space of the bundled walks' tiled 30-dim features (as in
bench_scale.py: PCA + velocity, 26 dims), at N frames.  Queries are data
points, evaluated as the fit evaluates P′ at its cut points: leaving out the
kernels of the point's own pass (same clip, within 7 frames).  They are
grouped as the fit groups cut points, by their nearest medoid (FasterPAM on
a 2,000-frame stratified sample, 200 medoids).

Methods, all float64:

plain
    For each query, the squared distance to every kernel written out
    (``((q - X)**2).sum(1)``), then a log-sum-exp: the textbook sum, no
    BLAS and no blocking.  Timed on ``--plain`` queries (it is slow).
exact
    :meth:`PoseDensity.log_pdf_exact`-style blocked BLAS over every kernel
    (``‖q‖² + ‖x‖² − 2 q·x`` in blocks sized by memory, single-threaded BLAS
    per worker thread, clipped log-sum-exp).
pruned, tolerance 0
    The default path of the fit: far kernels skipped only where what they
    could add is below float64 rounding (certified bound 0).
pruned, tolerance 0.1
    Far kernels skipped where they could change log p by at most 0.1 nats
    (certified bound 0.1).

Printed per N: seconds per 1,000 queries (median of ``--repeats``), the
speed-up over the plain sum, and |Δ log p| against the exact path (max and
p99) with the certified bound.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from bench_scale import build_frameset  # noqa: E402

from mimic.density import PoseDensity  # noqa: E402
from mimic.dynamics import augment_with_velocity  # noqa: E402
from mimic.posespace import PoseSpace  # noqa: E402


def median_time(fn, repeats):
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def plain(dens: PoseDensity, index, group, window) -> np.ndarray:
    """The textbook sum: every kernel's squared distance written out, one query at a time."""
    W = dens.white_
    j = np.arange(len(W))
    out = np.empty(len(index))
    for k, i in enumerate(index):
        e = -0.5 * ((W - W[i]) ** 2).sum(axis=1)
        e[(group == group[i]) & (np.abs(j - i) <= window)] = -np.inf
        m = e.max()
        out[k] = m + np.log(np.exp(e - m).sum())
    return dens._finish(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[50_000, 500_000, 1_000_000])
    ap.add_argument("--queries", type=int, default=2000)
    ap.add_argument("--plain", type=int, default=200, help="queries timed for the plain sum")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}, "
          f"numpy {np.__version__}")
    from mimic.segmentation import _Medoids, _nearest

    for n in args.sizes:
        fs, _ = build_frameset(n, 0.02)
        Y = PoseSpace().fit(fs.features, starts=fs.clip_starts).transform(fs.features, starts=fs.clip_starts)
        Z, _ = augment_with_velocity(Y, fs.clip_starts, fs.clip_stops, 0.5)
        clip = fs.clip_of()
        rng = np.random.default_rng(0)
        index = np.sort(rng.choice(n, args.queries, replace=False))
        from mimic.ops.parallel import LocalMapper

        med = _Medoids(Z[::max(1, n // 2000)], 0, [200]).find_all([200], LocalMapper())[0] * max(1, n // 2000)
        groups, _ = _nearest(Z[index], Z[med])
        print(f"\nN = {n:,} kernels in {Z.shape[1]}-D, {len(index)} queries (own pass excluded, window 7), "
              f"{len(np.unique(groups))} query groups")
        exact = PoseDensity().fit(Z)
        t_exact, ref = median_time(lambda: exact._finish(exact._exact(exact.white_[index], None, index, clip, 7)),
                                   args.repeats)
        pi = index[:args.plain]
        t_plain, pv = median_time(lambda: plain(exact, pi, clip, 7), 1)
        per_plain = t_plain / len(pi) * 1000
        per_exact = t_exact / len(index) * 1000
        dp = np.abs(pv - ref[:len(pi)])
        print(f"  {'method':<26} {'s / 1000 q':>11} {'× plain':>8} {'max |Δ|':>10} {'p99 |Δ|':>10} {'bound':>7}")
        print(f"  {'plain sum':<26} {per_plain:>11.3f} {1.0:>8.1f} {dp.max():>10.1e} {np.percentile(dp, 99):>10.1e} "
              f"{'—':>7}")
        print(f"  {'exact, blocked BLAS':<26} {per_exact:>11.3f} {per_plain / per_exact:>8.1f} {0.0:>10.1e} "
              f"{0.0:>10.1e} {0:>7}")
        for tol in (0.0, 0.1):
            d = PoseDensity(tolerance=tol).fit(Z)
            t, v = median_time(lambda: d.log_pdf_excluding(index, clip, 7, groups), args.repeats)
            per = t / len(index) * 1000
            dv = np.abs(v - ref)
            print(f"  {f'pruned, tolerance {tol:g}':<26} {per:>11.3f} {per_plain / per:>8.1f} {dv.max():>10.1e} "
                  f"{np.percentile(dv, 99):>10.1e} {d.last_bound_:>7g}")


if __name__ == "__main__":
    main()
