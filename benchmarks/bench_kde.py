"""kd-tree Nn-neighbour KDE (eq. 4) against the exact KDE (eq. 2).

Run:  python benchmarks/bench_kde.py [--n 50000] [--queries 2000] [--repeats 3]

Data: the pose space Z of the demo model (the five bundled CMU walks, PCA +
velocity, exactly as the model uses it; N ≈ 3.3k), and Z tiled to ``--n``
points: every copy adds Gaussian noise of ``--jitter`` × the median
nearest-neighbour distance of the original points (so copies interleave
with the data rather than stacking on it) and counts as its own clip.

Two kinds of query, both compared against a brute-force sum over every
kernel (blocks of 256 queries, float64), for each Nn:

``P′ at cut points`` — what the model computes at fit time:
    ``PoseDensity.log_pdf_excluding`` at the cut points (for the tiled set:
    copies of them), leaving out the kernels of the point's own pass (same
    clip, within ``pdf_exclude_s``); the exact reference leaves out the
    same kernels.
``off-data poses`` — data points moved by Gaussian noise of one kernel
    width per dimension: what a density query at a new pose looks like.
    (At a data point itself the KDE is that point's own kernel and nothing
    else, so both methods agree trivially; that case is not shown.)

Printed per Nn: median time (kd-tree query + logsumexp; the tree is built
once, timed separately), speed-up exact / kd-tree, and Δ = log p_exact −
log p_Nn (≥ 0: the Nn sum is a lower bound) as p50, p99 and max.  Target:
≥ 20× faster with |Δ log p| ≤ 0.1 (p99).  The planner uses only
differences of log P′ between candidates (eq. 5 normalises), so a bias
shared by all points cancels; the spread p99 − p50 is printed too.

A last block shows what approximate neighbour search (``cKDTree.query``
with ``eps``: each returned neighbour within (1+eps) of the true k-th
distance) would give at Nn = 64 on the off-data poses; PoseDensity does
not use it.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import logsumexp

from mimic.density import PoseDensity
from mimic.demo import fit_demo  # the demo model, fitted afresh (a cached one may be older)




def median_time(fn, repeats):
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def exact(dens: PoseDensity, Qw: np.ndarray, index=None, group=None, window=-1, block=256) -> np.ndarray:
    """Brute-force log P at whitened queries, optionally leaving out each query's own pass."""
    K = dens.white_
    sq = np.einsum("ij,ij->i", K, K)
    out = np.empty(len(Qw))
    j = np.arange(len(K))
    for a in range(0, len(Qw), block):
        q = Qw[a:a + block]
        d2 = np.einsum("ij,ij->i", q, q)[:, None] + sq[None, :] - 2.0 * (q @ K.T)
        np.maximum(d2, 0.0, out=d2)
        lk = -0.5 * d2
        if window >= 0:
            i = index[a:a + block]
            own = (group[None, :] == group[i][:, None]) & (np.abs(j[None, :] - i[:, None]) <= window)
            lk[own] = -np.inf
        out[a:a + block] = logsumexp(lk, axis=1)
    return out + dens.log_norm_ - np.log(dens.n_kernels_)


def tile(Z: np.ndarray, group: np.ndarray, n: int, jitter: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    d_nn = cKDTree(Z).query(Z, k=2)[0][:, 1]
    s = jitter * float(np.median(d_nn))
    reps = int(np.ceil(n / len(Z)))
    n_groups = int(group.max()) + 1
    parts = [Z] + [Z + rng.normal(scale=s, size=Z.shape) for _ in range(reps - 1)]
    groups = [group + r * n_groups for r in range(reps)]
    return np.concatenate(parts)[:n], np.concatenate(groups)[:n], s


def report(title, t_exact, n_q, rows):
    print(f"  {title}: exact {t_exact:.2f} s ({t_exact / n_q * 1e3:.2f} ms/query)")
    print(f"  {'Nn':>6} {'time s':>8} {'ms/query':>9} {'speed-up':>9} {'Δ p50':>8} {'Δ p99':>8} {'Δ max':>8} "
          f"{'p99-p50':>8}  target (≥20x, Δ p99 ≤ 0.1)")
    for r in rows:
        ok = r["speedup"] >= 20 and r["d_p99"] <= 0.1
        print(f"  {r['Nn']:>6} {r['time_s']:>8.3f} {r['time_s'] / n_q * 1e3:>9.3f} {r['speedup']:>8.1f}x "
              f"{r['d_p50']:>8.4f} {r['d_p99']:>8.4f} {r['d_max']:>8.4f} {r['d_p99'] - r['d_p50']:>8.4f}  "
              f"{'met' if ok else 'missed'}")


def stats(t, t_exact, ex, fast, nn):
    d = ex - fast
    return {"Nn": nn, "time_s": t, "speedup": t_exact / t, "d_p50": float(np.median(d)),
            "d_p99": float(np.percentile(d, 99)), "d_max": float(d.max())}


def run_case(name, Y, group, cut_index, window, n_queries, nns, repeats, alpha):
    rng = np.random.default_rng(1)
    t_fit, dens = median_time(lambda: PoseDensity(alpha=alpha, n_neighbours=64).fit(Y), repeats)
    print(f"\n{name}: N = {len(Y):,} kernels in {Y.shape[1]} dims, α = {alpha:g}; tree build {t_fit:.2f} s")
    nns = [n for n in nns if n < len(Y)]
    # P' at cut points, own pass excluded
    idx = np.sort(rng.choice(cut_index, size=min(n_queries, len(cut_index)), replace=False))
    t_ex, ex = median_time(lambda: exact(dens, dens.white_[idx], idx, group, window), repeats)
    rows = []
    for nn in nns:
        dens.n_neighbours = nn
        t, fast = median_time(lambda: dens.log_pdf_excluding(idx, group, window), repeats)
        rows.append(stats(t, t_ex, ex, fast, nn))
    report(f"P′ at {len(idx):,} cut points, own pass (±{window} frames) left out", t_ex, len(idx), rows)
    # off-data poses
    pick = rng.choice(len(Y), size=min(n_queries, len(Y)), replace=False)
    Q = Y[pick] + rng.normal(size=(len(pick), Y.shape[1])) * dens.bandwidth_
    Qw = Q / dens.bandwidth_
    t_ex2, ex2 = median_time(lambda: exact(dens, Qw), repeats)
    rows2 = []
    for nn in nns:
        dens.n_neighbours = nn
        t, fast = median_time(lambda: dens.log_pdf(Q), repeats)
        rows2.append(stats(t, t_ex2, ex2, fast, nn))
    report(f"{len(Q):,} off-data poses (data point + one kernel width of noise)", t_ex2, len(Q), rows2)
    # not a PoseDensity option: what approximate neighbour search (cKDTree eps) would give at Nn = 64
    k = min(64, len(Y))
    print(f"  approximate search, Nn = {k} (cKDTree.query eps; not used by PoseDensity), same off-data poses:")
    for eps in (0.5, 1.0, 2.0):
        def approx():
            dist, _ = dens.tree_.query(Qw, k=k, eps=eps, workers=-1)
            return logsumexp(-0.5 * dist.reshape(len(Qw), k) ** 2, axis=1) + dens.log_norm_ - np.log(dens.n_kernels_)
        t, fast = median_time(approx, repeats)
        r = stats(t, t_ex2, ex2, fast, k)
        print(f"  eps {eps:>4}: {t:>7.3f} s {t / len(Q) * 1e3:>8.3f} ms/query {r['speedup']:>7.1f}x  "
              f"Δ p50 {r['d_p50']:.4f}  p99 {r['d_p99']:.4f}  max {r['d_max']:.4f}")
    return rows, rows2


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=50_000)
    ap.add_argument("--queries", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--jitter", type=float, default=0.5)
    ap.add_argument("--nn", type=int, nargs="+", default=[8, 16, 32, 64, 128, 256, 512])
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}, "
          f"numpy {np.__version__} (kd-tree queries use workers=-1)")
    model = fit_demo()
    Z = np.asarray(model.Z_, dtype=np.float64)
    group = np.repeat(np.arange(len(model.clip_starts_)), model.clip_stops_ - model.clip_starts_)
    window = int(round(model.pdf_exclude_s * model.fps_))
    alpha = model.alpha
    cuts = np.asarray(model.segmentation_.cut_frames, dtype=np.int64)
    run_case("bundled walks as they are", Z, group, cuts, window, args.queries, args.nn, args.repeats, alpha)
    Yt, gt, s = tile(Z, group, args.n, args.jitter)
    reps = int(np.ceil(args.n / len(Z)))
    cut_t = np.concatenate([cuts + r * len(Z) for r in range(reps)])
    cut_t = cut_t[cut_t < len(Yt)]
    run_case(f"bundled walks tiled to {args.n:,} (noise σ = {s:.3g}, {args.jitter:g} × median NN distance)",
             Yt, gt, cut_t, window, args.queries, args.nn, args.repeats, alpha)


if __name__ == "__main__":
    main()
