"""Unsupervised segmentation into cut points and subsequences (paper §VII-A).

1. k-medoids (FasterPAM, ``kmedoids`` package) finds ``Nc`` medoids in pose
   space, on a sample of the frames stratified over time (one frame drawn
   from each of s equal stretches; s = max(1000, 8 Nc), every frame when
   there are fewer): consecutive frames are nearly alike, and the sampled
   medoids cost within a few per cent of FasterPAM on every frame.  One
   sample and one dissimilarity matrix serve every candidate Nc, so the cost
   does not grow with the number of frames.  Every frame is then assigned
   to its nearest medoid (float32 products in blocks, the winner's distance
   in float64): never an N×N matrix.
2. Medoids closer than θ to each other are merged into one cluster: in dense
   regions they would compete for the same cut points (the "pruning based on
   similarity" the paper's conclusion asks for).
3. Every frame closer than θ to its nearest medoid is a cut-point candidate.
   One trajectory pass through a medoid's ball gives a run of consecutive
   candidates; the run's closest frame is the cut point (Fig. 6: one cut
   point per local minimum of the distance curve).  Cut points of one clip
   closer than ``min_gap`` frames are thinned, keeping the closer one, so
   every subsequence is long enough to blend into.
4. Sparsely populated clusters (fewer than ``min_cluster_size`` cut points:
   nothing to branch to) are pruned.
5. Frames within θ of a cut point of their own cluster are *waypoints* of
   it: under a command the planner may branch there instead of finishing a
   long subsequence.

θ is given relative to the data's scale: ``theta_abs = theta * rms_radius``
with ``rms_radius = sqrt(total variance of the pose space)``, so one value
means the same across data sets.  ``"auto"`` picks, per Nc, the smallest θ
within the smoothness budget (``max_jump``: no two cut points of a cluster
further apart, so no transition adds more per frame than the source's own
p99 step) for which the cut-point graph is strongly connected over
``min_coverage``
of its transitions, has at least ``min_cut_points`` cut points and a mean
subsequence no longer than 4 × ``target_segment_s``, reaches every label,
and from every cluster some
subsequence of every label can start within ``max_reach_s`` of playing time
along the shortest route (good transitions need small θ, control needs
connectivity), found coarse to fine (every 4th θ of the grid, then the ones skipped below
the first acceptable one), and picks the Nc that best trades a mean
subsequence duration close to ``target_segment_s`` (the paper's four data
sets: 0.4–1 s) against a small θ: cost = |log(segment / target)| +
log(θ / smallest connected θ).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .cutgraph import label_hold, live_clusters, route_times, subsequences
from .errors import MimicError
from .ops.parallel import LocalMapper, Pending

_BLOCK = 2048
WAYPOINT_RADIUS = 1.0   # waypoints lie within this share of θ of a cut point
_TILE_BYTES = 4 << 20   # a tile of frame-to-cut-point distances in the waypoint search (float32)
#: Frames of one cluster per waypoint task (a large cluster is several tasks, so the workers stay even).
WAYPOINT_TASK_FRAMES = 1 << 16
#: Largest slope of the transition decay (the quintic h0 of mimic.ops.inertialize, at half-way): 15/8.
DECAY_SLOPE = 1.875


def smoothness_budget(Z: np.ndarray, clip_starts, clip_stops, blend_frames: int, q: float = 99.0) -> float:
    """The largest jump (pose+velocity distance) a transition may make: spread over a blend of
    ``blend_frames`` by the decay, at its steepest it must add no more per frame than the source's own
    ``q``-th percentile frame-to-frame step, i.e. ``step_q × blend_frames / DECAY_SLOPE``."""
    steps = [np.linalg.norm(np.diff(Z[int(a):int(b)].astype(np.float64), axis=0), axis=1)
             for a, b in zip(clip_starts, clip_stops) if b - a > 1]
    steps = np.concatenate(steps) if steps else np.zeros(1)
    return float(np.percentile(steps, q)) * max(int(blend_frames), 1) / DECAY_SLOPE


def largest_jump(Z: np.ndarray, cut_frames: np.ndarray, cut_cluster: np.ndarray, limit: float | None = None,
                 block: int = 1024) -> float:
    """The largest distance between two cut points of one cluster: the largest jump a transition can make.

    Exact, by pruning: a cluster whose cut points all lie within ``r`` of their mean cannot hold two
    further apart than ``2r``, so clusters are taken in decreasing ``2r`` and the search stops once that
    bound is no more than the largest distance found.  Within a cluster, a few farthest-point steps give
    a large pair first; two points at ``r_p`` and ``r_q`` from the mean are at most ``r_p + r_q`` apart,
    so only pairs with ``r_p + r_q`` above the largest distance found are compared: the cut points are
    taken in decreasing ``r``, each row block against the points after it whose ``r`` is large enough,
    until ``2 r`` of the next row is no more than that distance.  Row blocks have ``block`` cut points
    (memory ``block`` × cluster size).  With ``limit``, the search stops at the first pair found
    further apart than ``limit`` and returns that distance (a lower bound of the largest: enough to know
    the budget is exceeded).
    """
    order = np.argsort(cut_cluster, kind="stable")
    bounds = np.flatnonzero(np.diff(cut_cluster[order])) + 1
    groups = [g for g in np.split(cut_frames[order], bounds) if len(g) > 1]
    if not groups:
        return 0.0
    X_of = [Z[g].astype(np.float64) for g in groups]
    r_of = [np.sqrt(((X - X.mean(axis=0)) ** 2).sum(axis=1)) for X in X_of]
    reach = np.array([2.0 * r.max() for r in r_of])
    worst = 0.0
    for k in np.argsort(-reach, kind="stable"):
        if reach[k] <= worst:
            break
        o = np.argsort(-r_of[k], kind="stable")
        X, r = X_of[k][o], r_of[k][o]
        p = 0
        for _ in range(3):                               # farthest-point steps from the outermost point
            d = np.sqrt(((X - X[p]) ** 2).sum(axis=1))
            p = int(np.argmax(d))
            worst = max(worst, float(d[p]))
            if limit is not None and worst > limit:
                return worst
        sq = np.einsum("ij,ij->i", X, X)
        for a in range(0, len(X), block):
            if 2.0 * r[a] <= worst:
                break
            stop = int(np.searchsorted(-r, -(worst - r[a]), side="left"))     # the points with r > worst - r[a]
            if stop <= a:
                continue
            d2 = sq[a:a + block, None] + sq[None, a:stop] - 2.0 * (X[a:a + block] @ X[a:stop].T)
            worst = max(worst, float(np.sqrt(max(d2.max(), 0.0))))
            if limit is not None and worst > limit:
                return worst
    return worst


@dataclass
class Segmentation:
    """Result of :func:`segment` (all frame indices are global)."""

    medoids: np.ndarray        # (Nc,) frame index of each cluster's medoid
    cut_frames: np.ndarray     # (K,) sorted frame indices of cut points
    cut_cluster: np.ndarray    # (K,) cluster id of each cut point, 0..Nc-1
    cut_dist: np.ndarray       # (K,) distance of each cut point to its medoid
    theta: float               # relative threshold
    theta_abs: float           # threshold in pose-space units
    scale: float               # rms radius of the pose space
    n_medoids: int             # medoids found by k-medoids (before merge/prune)
    waypoint_cut: np.ndarray = None   # (n_frames,) cut point a frame may stand in for (-1: none)
    report: dict = field(default_factory=dict)

    @property
    def n_clusters(self) -> int:
        return int(len(self.medoids))


# -- distances ---------------------------------------------------------------
def _sq_dist_block(A: np.ndarray, B: np.ndarray, sqB: np.ndarray) -> np.ndarray:
    d2 = np.einsum("ij,ij->i", A, A)[:, None] + sqB[None, :] - 2.0 * (A @ B.T)
    np.maximum(d2, 0.0, out=d2)
    return d2


def _pairwise(Z: np.ndarray) -> np.ndarray:
    """Full N×N Euclidean distances, float32, built in row blocks (float64 math)."""
    Z64 = Z.astype(np.float64)
    sq = np.einsum("ij,ij->i", Z64, Z64)
    n = len(Z)
    D = np.empty((n, n), dtype=np.float32)
    for a in range(0, n, _BLOCK):
        D[a:a + _BLOCK] = np.sqrt(_sq_dist_block(Z64[a:a + _BLOCK], Z64, sq))
    np.fill_diagonal(D, 0.0)
    return D


def _nearest(Z: np.ndarray, centres: np.ndarray, mapper=None, Z_shared=None) -> tuple[np.ndarray, np.ndarray]:
    """Index of and distance to the nearest centre for every row.

    The argmin comes from float32 products in row blocks (fast); the distance
    to the chosen centre is then computed directly in float64, so it is exact
    (a float32 near-tie may pick either of two centres at the same distance).
    Blocks are independent tasks of ``mapper``; ``Z_shared`` is ``Z`` as the
    mapper shares it (computed here when not given).
    """
    return _nearest_submit(Z, centres, mapper, Z_shared).result()


def _nearest_submit(Z: np.ndarray, centres: np.ndarray, mapper=None, Z_shared=None) -> Pending:
    """:func:`_nearest`'s tasks, started now (see ``submit`` in :mod:`mimic.ops.parallel`)."""
    mapper = mapper or LocalMapper()
    step = max(1, (32 << 20) // (4 * max(len(centres), 1)))
    shared = Z_shared if Z_shared is not None else mapper.share(Z)
    parts = mapper.submit(_nearest_task, range(0, len(Z), step), Z=shared, centres=np.asarray(centres), step=step)

    def joined():
        p = parts.result()
        return (np.concatenate([q[0] for q in p]) if p else np.zeros(0, np.int64),
                np.concatenate([q[1] for q in p]) if p else np.zeros(0))
    return Pending(joined)


def _nearest_task(a: int, Z: np.ndarray, centres: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
    A = np.asarray(Z[a:a + step], dtype=np.float32)
    C32 = np.ascontiguousarray(centres, dtype=np.float32)
    d2 = A @ C32.T
    d2 *= -2.0
    d2 += np.einsum("ij,ij->i", C32, C32)[None, :]     # ‖a‖² is the same for every centre: not needed
    idx = d2.argmin(axis=1)
    diff = A.astype(np.float64) - np.asarray(centres, dtype=np.float64)[idx]
    return idx.astype(np.int64), np.sqrt(np.einsum("ij,ij->i", diff, diff))


def _strata(n: int, s: int, rng: np.random.Generator) -> np.ndarray:
    """``s`` frames of ``n``, one drawn at random from each of ``s`` equal consecutive strata (sorted)."""
    if s >= n:
        return np.arange(n)
    edges = np.linspace(0, n, s + 1)
    lo = np.ceil(edges[:-1]).astype(np.int64)
    hi = np.maximum(np.ceil(edges[1:]).astype(np.int64), lo + 1)
    return lo + (rng.random(s) * (hi - lo)).astype(np.int64)


# -- k-medoids -----------------------------------------------------------------
#: k-medoids runs on a sample of the frames: at least this many, ...
MIN_SAMPLE = 1000
#: ... and this many per medoid (the sampled medoids' cost over all frames stays within a few per cent of
#: FasterPAM on every frame: docs/benchmarks.md)
SAMPLE_PER_MEDOID = 8


class _Medoids:
    """FasterPAM on a stratified sample of the frames, one sample shared by every candidate Nc.

    The largest sample needed (``max(MIN_SAMPLE, SAMPLE_PER_MEDOID · Nc)``
    for the largest candidate, at most every frame) is drawn once, stratified
    over time, and its dissimilarity matrix built once; a smaller Nc runs on
    an evenly spaced subset of it.  Memory is that one matrix (at most 2400²
    float32 for the default grid), whatever the number of frames.
    """

    def __init__(self, Z: np.ndarray, seed: int, ks):
        self.Z = Z
        self.seed = seed
        n = len(Z)
        self.size = lambda k: min(n, max(MIN_SAMPLE, SAMPLE_PER_MEDOID * int(k)))
        self.sample = _strata(n, self.size(max(ks)), np.random.default_rng(seed))
        self.D = _pairwise(Z[self.sample])

    @property
    def method(self) -> str:
        n, s = len(self.Z), len(self.sample)
        return "fasterpam" if s == n else f"fasterpam(stratified sample of {s} of {n} frames)"

    def find_all(self, ks, mapper) -> list[np.ndarray]:
        """Medoids (frame indices, sorted) for every Nc in ``ks``: one task per Nc."""
        items = [(int(k), np.unique(np.linspace(0, len(self.sample) - 1, self.size(k)).round().astype(np.int64)))
                 for k in ks]
        # the largest first (its FasterPAM costs most by far), so the others run beside it
        order = sorted(range(len(items)), key=lambda i: -items[i][0])
        found = [None] * len(items)
        for i, med in zip(order, mapper.map(_fasterpam_task, [items[i] for i in order], D=self.D, seed=self.seed)):
            found[i] = med
        return [np.sort(self.sample[sub[med]]) for (_, sub), med in zip(items, found)]


def _fasterpam_task(item, D: np.ndarray, seed: int) -> np.ndarray:
    """FasterPAM (single-threaded, seeded) for ``k`` medoids on the sub-sample ``sub`` of the sample."""
    import kmedoids

    k, sub = item
    Ds = D if len(sub) == len(D) else D[np.ix_(sub, sub)]
    res = kmedoids.fasterpam(Ds, k, max_iter=100, init="random", random_state=seed, n_cpu=1)
    return np.asarray(res.medoids, dtype=np.int64)


# -- cut points ----------------------------------------------------------------
def _merge_close(Z: np.ndarray, medoids: np.ndarray, theta_abs: float) -> np.ndarray:
    """Cluster id per medoid after merging medoids within theta_abs (union-find)."""
    from scipy.spatial import cKDTree

    parent = np.arange(len(medoids))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in sorted(cKDTree(Z[medoids]).query_pairs(theta_abs)):
        ri, rj = root(i), root(j)
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    roots = np.array([root(i) for i in range(len(medoids))])
    _, cid = np.unique(roots, return_inverse=True)
    return cid


def _cut_points(near_idx: np.ndarray, near_dist: np.ndarray, medoid_cluster: np.ndarray, clip_of: np.ndarray,
                theta_abs: float, min_gap: int, min_cluster_size: int):
    n = len(near_idx)
    cl = medoid_cluster[near_idx]
    inside = near_dist < theta_abs
    # runs of consecutive inside frames with the same cluster and clip
    brk = np.ones(n, dtype=bool)
    brk[1:] = (~inside[1:]) | (~inside[:-1]) | (cl[1:] != cl[:-1]) | (clip_of[1:] != clip_of[:-1])
    run = np.cumsum(brk) - 1
    cand = np.flatnonzero(inside)
    if cand.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    # the closest frame of each run (the first of them on a tie); runs are consecutive in ``cand``
    cr = run[cand]
    heads = np.flatnonzero(np.r_[True, cr[1:] != cr[:-1]])
    dist = near_dist[cand]
    low = np.minimum.reduceat(dist, heads)
    at = np.flatnonzero(dist == np.repeat(low, np.diff(np.r_[heads, len(cand)])))
    cand = cand[at[np.r_[True, cr[at[1:]] != cr[at[:-1]]]]]
    # thin cut points closer than min_gap frames within a clip, keeping the closer one
    if min_gap > 1 and len(cand) > 1:
        # greedy by distance; a candidate with no other within min_gap - 1 frames of its clip is kept
        # whatever the order and blocks nobody, so the greedy runs over the others only
        cand = np.sort(cand)
        near = (np.diff(cand) < min_gap) & (clip_of[cand[1:]] == clip_of[cand[:-1]])
        alone = np.ones(len(cand), dtype=bool)
        alone[1:] &= ~near
        alone[:-1] &= ~near
        rest = cand[~alone]
        cand = np.sort(np.concatenate([cand[alone], rest[_greedy_thin(rest, clip_of[rest], near_dist[rest], min_gap)]]))
    cc = cl[cand]
    counts = np.bincount(cc, minlength=int(medoid_cluster.max()) + 1)
    ok = counts[cc] >= min_cluster_size
    return cand[ok], cc[ok], near_dist[cand[ok]]


def _greedy_thin(pos: np.ndarray, clip: np.ndarray, dist: np.ndarray, gap: int) -> np.ndarray:
    """Which of the candidates ``pos`` (sorted frames; ``clip`` and ``dist`` of each) the greedy thinning keeps.

    The greedy takes the candidates in order of distance (ties: earlier frame first) and keeps one when no
    kept candidate of its clip lies fewer than ``gap`` frames away.  It is computed in rounds: a candidate
    still undecided that comes before every undecided neighbour in that order is one the greedy keeps (its
    earlier neighbours are all dropped), and its neighbours are dropped; each round keeps at least the
    first undecided candidate, and the result is the greedy's exactly.  Neighbours are at most ``gap - 1``
    places apart in ``pos``, so a round is ``gap`` vector operations over the undecided candidates.
    """
    n = len(pos)
    rank = np.empty(n, dtype=np.int64)
    rank[np.argsort(dist, kind="stable")] = np.arange(n)
    kept = np.zeros(n, dtype=bool)
    idx = np.arange(n)
    while len(idx):
        p, c, r = pos[idx], clip[idx], rank[idx]
        later = np.zeros(len(idx), dtype=bool)          # an undecided neighbour comes first
        edges = []
        for k in range(1, min(gap, len(idx))):
            e = (p[k:] - p[:-k] < gap) & (c[k:] == c[:-k])
            if not e.any():                              # positions increase: no pair further apart is closer
                break
            edges.append((k, e))
            first = r[:-k] < r[k:]
            later[k:] |= e & first
            later[:-k] |= e & ~first
        sel = ~later
        done = sel.copy()
        for k, e in edges:
            done[k:] |= e & sel[:-k]
            done[:-k] |= e & sel[k:]
        kept[idx[sel]] = True
        idx = idx[~done]
    return kept


def _waypoints(Z: np.ndarray, cut_frames: np.ndarray, theta_abs: float, frame_cluster: np.ndarray,
               cut_cluster: np.ndarray, mapper=None, Z_shared=None, near_dist: np.ndarray | None = None) -> np.ndarray:
    """For every frame, the nearest cut point of its own cluster within WAYPOINT_RADIUS·θ (-1: none).

    A waypoint lets a commanded stream leave a long subsequence early: the
    frame is close enough to a cut point of its cluster to branch like it.
    ``frame_cluster`` is each frame's cluster (that of its nearest medoid),
    ``cut_cluster`` each cut point's.  Cut points stand for themselves.  Each
    cluster's frames are compared with its own cut points only (tasks of at
    most :data:`WAYPOINT_TASK_FRAMES` frames of one cluster), so the cost is
    (frames) × (cut points per cluster), not (frames) × (cut points).  With
    ``near_dist`` (each frame's distance to its nearest medoid) frames at
    least θ + radius from it are skipped: every cut point lies within θ of
    its own medoid, and no medoid is nearer to the frame than its nearest,
    so such a frame is at least the radius away from every cut point.
    """
    mapper = mapper or LocalMapper()
    radius = WAYPOINT_RADIUS * theta_abs
    out = np.full(len(Z), -1, dtype=np.int64)
    if len(cut_frames) == 0:
        return out
    order = np.argsort(cut_cluster, kind="stable")
    bounds = np.searchsorted(cut_cluster[order], np.arange(int(cut_cluster.max()) + 2))
    may = frame_cluster >= 0 if near_dist is None else (frame_cluster >= 0) & (near_dist < theta_abs + radius)
    items = []
    for c in range(len(bounds) - 1):
        if bounds[c + 1] > bounds[c]:
            frames, cuts = np.flatnonzero(may & (frame_cluster == c)), order[bounds[c]:bounds[c + 1]]
            items += [(frames[a:a + WAYPOINT_TASK_FRAMES], cuts) for a in range(0, len(frames), WAYPOINT_TASK_FRAMES)]
    shared = Z_shared if Z_shared is not None else mapper.share(Z)
    for (frames, _), (hit, cut) in zip(items, mapper.map(_waypoint_task, items, Z=shared, cut_frames=cut_frames,
                                                          radius=radius)):
        out[frames[hit]] = cut
    out[cut_frames] = np.arange(len(cut_frames))
    return out


def _waypoint_task(item, Z: np.ndarray, cut_frames: np.ndarray, radius: float):
    """Frames of one cluster: which lie within ``radius`` of one of its cut points, and the nearest.

    The nearest is the argmin of ``‖y‖² − 2 f·y`` over the cluster's cut points ``y`` (a frame's own
    ``‖f‖²`` is the same for all), from one float32 product per tile of frames with the cut points
    augmented by their ``‖y‖²`` (``[f, 1]·[−2y, ‖y‖²]``); a tile is about ``_TILE_BYTES`` of distances
    and its buffers are reused.  As in :func:`_nearest`, a float32 near-tie may pick either of two cut
    points at the same distance; the distance to the chosen one is then computed in float64, and that
    is what is compared with the radius.
    """
    frames, cuts = item
    d = Z.shape[1]
    Y = Z[cut_frames[cuts]].astype(np.float64)
    Yaug = np.empty((d + 1, len(cuts)), dtype=np.float32)
    Yaug[:d] = (-2.0 * Y).T
    Yaug[d] = np.einsum("ij,ij->i", Y, Y)
    step = max(16, _TILE_BYTES // (4 * len(cuts)))
    Faug = np.ones((min(step, max(len(frames), 1)), d + 1), dtype=np.float32)
    d2 = np.empty((len(Faug), len(cuts)), dtype=np.float32)
    hit, near_cut = [], []
    for a in range(0, len(frames), step):
        f = frames[a:a + step]
        k = len(f)
        Faug[:k, :d] = Z[f]
        np.matmul(Faug[:k], Yaug, out=d2[:k])
        j = d2[:k].argmin(axis=1)
        diff = Faug[:k, :d].astype(np.float64) - Y[j]
        ok = np.einsum("ij,ij->i", diff, diff) < radius * radius
        hit.append(np.flatnonzero(ok) + a)
        near_cut.append(cuts[j[ok]])
    return (np.concatenate(hit) if hit else np.zeros(0, np.int64),
            np.concatenate(near_cut) if near_cut else np.zeros(0, np.int64))


def _graph_stats(cut_frames: np.ndarray, cut_cluster: np.ndarray, clip_starts: np.ndarray,
                 labels: np.ndarray, n_clusters: int) -> dict:
    """Connectivity and controllability of the cut-point graph (:mod:`mimic.cutgraph`)."""
    sub = subsequences(cut_frames, clip_starts)
    if sub.size == 0:
        return {"coverage": 0.0, "labels_covered": 0, "n_transitions": 0}
    a, b = cut_cluster[sub], cut_cluster[sub + 1]
    live, _ = live_clusters(n_clusters, a, b)
    in_big = live[a] & live[b]
    start_frames = cut_frames[sub]
    dur = cut_frames[sub + 1] - start_frames
    tlab = labels[(start_frames + cut_frames[sub + 1]) // 2]      # label shown by each subsequence
    lab = tlab[in_big]
    # worst case, over the clusters of the live component and the labels, of the shortest playing
    # time (frames) until a subsequence of that label can start: how controllable the graph is
    nodes = np.flatnonzero(live)
    reach = 0.0
    for r in np.unique(lab[lab >= 0]):
        goals = np.unique(a[in_big][lab == r])
        d = route_times(n_clusters, a[in_big], b[in_big], dur[in_big].astype(float), goals)
        reach = max(reach, float(np.max(d[nodes])))
    return {"coverage": float(in_big.mean()), "labels_covered": int(np.unique(lab[lab >= 0]).size),
            "n_transitions": int(a.size), "reach_frames": reach,
            "hold": label_hold(n_clusters, a[in_big], b[in_big], lab),
            "mean_segment": float(np.mean(dur))}


def _relabel(medoids: np.ndarray, medoid_cluster: np.ndarray, cut_frames: np.ndarray, cut_cluster: np.ndarray):
    """Make cluster ids contiguous over the clusters that kept cut points."""
    used = np.unique(cut_cluster)
    lut = np.full(int(medoid_cluster.max()) + 1, -1, dtype=np.int64)
    lut[used] = np.arange(len(used))
    # representative medoid of a merged cluster: its first member medoid
    reps = np.array([medoids[np.flatnonzero(medoid_cluster == u)[0]] for u in used], dtype=np.int64)
    return reps, lut[cut_cluster], lut


def _medoid_grid(n: int) -> np.ndarray:
    """Candidate Nc values of the automatic choice for ``n`` frames (5 on a geometric grid).

    The grid starts at n/200 but no higher than 50, so that large sets still get a real grid
    (not Nc ≈ n/200, which reaches the CLARA sample size at 1M frames); it ends at n/8, at most 300.
    """
    lo = max(8, min(int(round(n / 200)), 50))
    hi = max(lo + 1, min(int(n / 8), 300))
    return np.unique(np.round(np.geomspace(lo, hi, 5)).astype(int))


def segment(Z: np.ndarray, clip_starts: np.ndarray, clip_stops: np.ndarray, labels: np.ndarray | None = None,
            *, fps: float = 30.0, n_medoids: int | str = "auto", theta: float | str = "auto",
            seed: int = 0, min_gap: int = 4, min_cluster_size: int = 2, min_coverage: float = 0.9,
            target_segment_s: float = 0.5, max_reach_s: float = 3.0, min_hold: float = 0.5,
            min_cut_points: int = 8, max_jump: float | None = None, progress=None, mapper=None) -> Segmentation:
    """Find medoids, cut points and clusters in pose space.

    Parameters
    ----------
    Z : ndarray of shape (n_frames, d)
        Pose-space points (possibly velocity-augmented).
    clip_starts, clip_stops : ndarray of shape (n_clips,)
    labels : ndarray of shape (n_frames,) or None
        Label ids (-1 none); used by the automatic θ to keep every label reachable.
    n_medoids : int or "auto"
    theta : float (relative to the rms radius) or "auto"
    min_gap : int
        Minimum frames between two cut points of one clip.
    max_reach_s, min_hold : float
        The automatic θ makes every label reachable within ``max_reach_s`` of playing time from every
        cluster, and holdable: at least ``min_hold`` of the subsequences showing a label lie on a loop of
        subsequences that all show it (:func:`~mimic.cutgraph.label_hold`), so a held command keeps
        being met instead of touching its label once.
    max_jump : float or None
        The smoothness budget of the automatic θ (:func:`smoothness_budget`): a θ whose clusters hold two
        cut points further apart (:func:`largest_jump`) is not accepted (unless no θ is: then the
        smallest) — reachability of labels is secondary.  None: no budget.
    progress : callable(str) or None
        Called with a short message at each step.
    mapper : see :mod:`mimic.ops.parallel` (default: threads of this process)
        Runs the independent tasks: FasterPAM per candidate Nc, assignment
        of row blocks to medoids, waypoints per cluster.

    Returns
    -------
    Segmentation
    """
    Z = np.ascontiguousarray(Z, dtype=np.float32)
    mapper = mapper or LocalMapper()
    n = len(Z)
    clip_starts = np.asarray(clip_starts, dtype=np.int64)
    clip_stops = np.asarray(clip_stops, dtype=np.int64)
    clip_of = np.repeat(np.arange(len(clip_starts)), clip_stops - clip_starts)
    labels = np.full(n, -1, np.int32) if labels is None else np.asarray(labels)
    n_labels = int(np.unique(labels[labels >= 0]).size)
    if isinstance(n_medoids, str) and n_medoids != "auto":
        raise MimicError(f"medoids must be a whole number or 'auto', got {n_medoids!r}")
    if isinstance(theta, str) and theta != "auto":
        raise MimicError(f"theta must be a number or 'auto', got {theta!r}")
    if not isinstance(n_medoids, str):
        n_medoids = int(n_medoids)
        if n_medoids < 2:
            raise MimicError(f"medoids must be at least 2, got {n_medoids}")
        if n_medoids >= n // 2:
            raise MimicError(f"medoids ({n_medoids}) must be fewer than half the frames ({n // 2} of {n})")
    if not isinstance(theta, str) and not (theta > 0):
        raise MimicError(f"theta must be positive, got {theta}")
    if n < 8:
        raise MimicError(f"too few frames to segment: {n}")

    scale = float(np.sqrt(Z.astype(np.float64).var(axis=0).sum()))
    ks = _medoid_grid(n) if n_medoids == "auto" else np.array([n_medoids])
    thetas = np.geomspace(0.02, 1.5, 24) if theta == "auto" else np.array([float(theta)])
    if progress:
        progress("k-medoids sample")
    km = _Medoids(Z, seed, ks)
    if progress:
        progress(f"k-medoids for Nc in {', '.join(map(str, ks))}")
    # the candidate Nc are independent tasks, each single-threaded and seeded, so the result does not
    # depend on where or in which order they run
    all_medoids = km.find_all(ks, mapper)
    Z_shared = mapper.share(Z)
    need_cuts = max(min_cut_points, n / (fps * 4 * target_segment_s))
    tries = []
    # every Nc's assignment is started at once: on a cluster the workers assign for the next Nc while
    # this process searches θ for one (in threads they run one at a time, when asked for)
    pending = [_nearest_submit(Z, Z[med], mapper, Z_shared) for med in all_medoids]
    for k, med, assigned in zip(ks, all_medoids, pending):
        if progress:
            progress(f"assignment to medoids, Nc={k}")
        near_idx, near_dist = assigned.result()
        if progress:
            progress(f"θ search for Nc={k}")

        def evaluate(th):
            th_abs = th * scale
            mc = _merge_close(Z, med, th_abs)
            cf, cc, cd = _cut_points(near_idx, near_dist, mc, clip_of, th_abs, min_gap, min_cluster_size)
            st = _graph_stats(cf, cc, clip_starts, labels, int(mc.max()) + 1)
            st["jump"] = largest_jump(Z, cf, cc, limit=max_jump if len(thetas) > 1 else None)
            over = max_jump is not None and len(thetas) > 1 and st["jump"] > max_jump
            st["shortfall"] = _shortfall(len(cf), st, fps, need_cuts, min_coverage, n_labels, max_reach_s, min_hold,
                                         over)
            if over:
                # over the smoothness budget: accepted only when no θ is within it (then the least over);
                # a larger θ only merges more, so the scan stops here
                return None, (-1, -st["jump"], 0.0), (th, mc, cf, cc, cd, st)
            reach_s = st.get("reach_frames", np.inf) / fps
            score = (st["labels_covered"], min(st["coverage"], min_coverage), -reach_s)
            return not st["shortfall"], score, (th, mc, cf, cc, cd, st)

        chosen, ok = _scan_thetas(thetas, evaluate)
        th, mc, cf, cc, cd, st = chosen
        seg_s = st.get("mean_segment", np.inf) / fps
        tries.append({"medoids": int(k), "theta": round(float(th), 4), "cut_points": int(len(cf)),
                      "coverage": round(st["coverage"], 3), "labels_covered": st["labels_covered"],
                      "mean_segment_s": round(float(seg_s), 3),
                      "reach_s": round(float(st.get("reach_frames", np.inf) / fps), 3),
                      "hold": round(float(st.get("hold", 0.0)), 3), "connected": ok,
                      "jump": round(float(st["jump"]), 6),
                      "within_budget": None if max_jump is None else bool(st["jump"] <= max_jump)})
        tries[-1]["_cand"] = (k, med, chosen, near_idx, near_dist)

    # choose Nc: among the connected tries, trade the distance of the mean subsequence length from
    # the target against θ (small θ = good blends), both in log units; unconnected tries only if none is
    connected = [t for t in tries if t["connected"]]
    if connected:
        th_min = min(t["theta"] for t in connected)

        def cost(t):
            seg = max(t["mean_segment_s"], 1e-6)
            return abs(np.log(seg / target_segment_s)) + np.log(max(t["theta"], 1e-9) / max(th_min, 1e-9))

        pick = min(connected, key=cost)
    else:   # no Nc meets every criterion: take the most usable graph
        pick = max(tries, key=lambda t: (t["labels_covered"], min(t["coverage"], min_coverage), t["cut_points"]))
    for t in tries:
        t["chosen"] = t is pick
    k, med, (th, mc, cf, cc, cd, st), near_idx, near_dist = pick["_cand"]
    # what the chosen graph misses of the criteria, and what that does to the output (said by the fit)
    unmet = [] if pick["connected"] else st["shortfall"]
    for t in tries:
        del t["_cand"]
    if len(cf) < 2:
        raise MimicError("segmentation found fewer than 2 cut points; try a larger theta, fewer medoids or a "
                         "shorter blend (cut points must lie a blend apart)")
    reps, cc, lut = _relabel(med, mc, cf, cc)
    report = {"k_medoids": km.method, "tries": tries, "auto_medoids": n_medoids == "auto",
              "auto_theta": theta == "auto", "coverage": st["coverage"], "labels_covered": st["labels_covered"],
              "max_jump": None if max_jump is None else float(max_jump), "jump": float(st["jump"]),
              "merged_medoids": int(len(med) - (mc.max() + 1)), "unmet": unmet,
              "pruned_clusters": int(mc.max() + 1 - len(reps))}
    if progress:
        progress("waypoints")
    waypoint = _waypoints(Z, cf, th * scale, lut[mc[near_idx]], cc, mapper, Z_shared, near_dist)
    report["waypoints"] = int((waypoint >= 0).sum())
    return Segmentation(medoids=reps, cut_frames=cf, cut_cluster=cc, cut_dist=cd, theta=float(th),
                        waypoint_cut=waypoint,
                        theta_abs=float(th * scale), scale=scale, n_medoids=int(k), report=report)


def _shortfall(n_cuts: int, st: dict, fps: float, need_cuts: float, min_coverage: float, n_labels: int,
               max_reach_s: float, min_hold: float, over_budget: bool) -> list[str]:
    """The criteria of the automatic θ (see :func:`segment`) that a cut-point graph with the statistics
    ``st`` misses, each said with what it does to the output; empty: the graph is accepted."""
    coverage, hold = round(st["coverage"], 3), round(float(st.get("hold", 0.0)), 3)
    reach_s = round(float(st.get("reach_frames", np.inf) / fps), 3)
    # a graph of a handful of cut points is "connected" but only loops: ask for enough of them
    return [m for m, bad in (
        (f"{n_cuts} cut points, {int(np.ceil(need_cuts))} wanted (the output loops a few subsequences)",
         n_cuts < need_cuts),
        (f"{coverage:.0%} of the transitions in one strongly connected graph, {min_coverage:.0%} wanted "
         "(the rest of the data is not played)", st["coverage"] < min_coverage),
        (f"{st['labels_covered']} of {n_labels} labels shown in that graph (commands for the others are not "
         "followed)", st["labels_covered"] < n_labels),
        (f"a label {reach_s:g} s away from some cluster, at most {max_reach_s:g} s wanted (a command can "
         "take that long)" if np.isfinite(reach_s) else "a label no route reaches from some cluster "
         "(commands for it are not followed from there)", st.get("reach_frames", np.inf) / fps > max_reach_s),
        ("a largest jump over the smoothness budget (transitions show)", over_budget),
        (f"{hold:.0%} of the subsequences showing a label on a loop that keeps showing it, "
         f"{min_hold:.0%} wanted (a held command is not kept up)", st.get("hold", 0.0) < min_hold),
    ) if bad]


def _scan_thetas(thetas: np.ndarray, evaluate, stride: int = 4):
    """The smallest θ of the grid that meets every criterion, found coarse to fine.

    Every ``stride``-th θ is tried in increasing order until one is
    acceptable; the θ skipped just below it are then tried in increasing
    order, and the first acceptable one wins.  When none is, the tried θ with
    the best score is returned.  ``evaluate(θ) -> (ok, score, candidate)``;
    ``ok`` None means no θ from this one up can be accepted (the skipped θ
    below it are still tried).  Returns ``(candidate, ok)``.
    """
    best = None

    def keep(score, cand):
        nonlocal best
        if best is None or score > best[0]:
            best = (score, cand)

    coarse = list(range(0, len(thetas), stride))
    if coarse[-1] != len(thetas) - 1:
        coarse.append(len(thetas) - 1)
    prev = -1
    for i in coarse:
        ok, score, cand = evaluate(thetas[i])
        keep(score, cand)
        if ok is not False:
            for j in range(prev + 1, i):
                ok_j, score_j, cand_j = evaluate(thetas[j])
                keep(score_j, cand_j)
                if ok_j:
                    return cand_j, True
                if ok_j is None:
                    break
            if ok:
                return cand, True
            return best[1], False
        prev = i
    return best[1], False
