"""The cut-point graph, shared by segmentation (to score θ), the Markov matrix and the planner.

Vocabulary
----------
subsequence
    Two consecutive cut points of one clip, ``(y, z)``: playing it shows the
    frames ``y .. z`` (the paper's triplet, Fig. 7, without its cluster).
    Cut points of different clips are never consecutive.
cluster graph
    One node per cut-point cluster and one edge ``C(y) → C(z)`` per
    subsequence, weighted by its duration in frames.
live component
    The strongly connected component of the cluster graph holding the most
    subsequences.  Inside it every cluster stays reachable from every other,
    so a walk restricted to it never runs into the end of a clip and no
    closed set of clusters can trap it.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

__all__ = ["clip_index", "subsequences", "live_clusters", "route_times"]


def clip_index(frames: np.ndarray, clip_starts: np.ndarray) -> np.ndarray:
    """Clip of each global frame index, given the clips' first frames (sorted)."""
    return np.searchsorted(np.asarray(clip_starts), np.asarray(frames), side="right") - 1


def subsequences(cut_frames: np.ndarray, clip_starts: np.ndarray) -> np.ndarray:
    """Index (into ``cut_frames``) of the start of every subsequence; its end is the next index.

    ``cut_frames`` (K,) are the cut points' global frames in increasing order and
    ``clip_starts`` (n_clips,) the clips' first frames.  Returns every ``i``
    (int64) such that cut points ``i`` and ``i + 1`` lie in one clip.
    """
    cut_frames = np.asarray(cut_frames)
    if len(cut_frames) < 2:
        return np.zeros(0, dtype=np.int64)
    clip = clip_index(cut_frames, clip_starts)
    return np.flatnonzero(clip[1:] == clip[:-1]).astype(np.int64)


def label_hold(n_clusters: int, src: np.ndarray, dst: np.ndarray, label: np.ndarray) -> float:
    """How well every label can be held: over the labels, the smallest share of the subsequences showing it
    (edges ``src[e] → dst[e]`` with ``label[e] >= 0``) that lie on a loop of subsequences all showing it.

    An edge lies on such a loop when both its ends are in one strongly connected component of the graph
    of that label's edges (a self-loop included).  1.0 without labels.
    """
    src, dst, label = (np.asarray(x, dtype=np.int64) for x in (src, dst, label))
    shares = []
    for r in np.unique(label[label >= 0]):
        e = label == r
        g = csr_matrix((np.ones(int(e.sum())), (src[e], dst[e])), shape=(n_clusters, n_clusters))
        _, comp = connected_components(g, directed=True, connection="strong")
        shares.append(float(np.mean(comp[src[e]] == comp[dst[e]])))
    return min(shares) if shares else 1.0


def live_clusters(n_clusters: int, src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, bool]:
    """The live component of a cluster graph given by its edges ``src[e] → dst[e]``.

    Returns
    -------
    live : ndarray of shape (n_clusters,), bool
        Membership of the strongly connected component with the most inner
        edges (the first such component on ties).
    has_cycle : bool
        False when no edge lies inside any component (every path ends).
    """
    src = np.asarray(src, dtype=np.int64)
    dst = np.asarray(dst, dtype=np.int64)
    g = coo_matrix((np.ones(len(src)), (src, dst)), shape=(n_clusters, n_clusters)).tocsr()
    _, comp = connected_components(g, directed=True, connection="strong")
    inner = comp[src] == comp[dst]
    sizes = np.bincount(comp[src[inner]], minlength=comp.max() + 1)
    return comp == int(sizes.argmax()), bool(inner.any())


def route_times(n_clusters: int, src: np.ndarray, dst: np.ndarray, weight: np.ndarray,
                goals: np.ndarray) -> np.ndarray:
    """Shortest total weight from every cluster to any of ``goals`` along the edges (Dijkstra).

    Parallel edges keep their smallest weight; ``inf`` where no goal is
    reachable, 0 at the goals.

    Returns
    -------
    ndarray of shape (n_clusters,), float64
    """
    W = np.full((n_clusters, n_clusters), np.inf)
    np.minimum.at(W, (np.asarray(src, dtype=np.int64), np.asarray(dst, dtype=np.int64)),
                  np.asarray(weight, dtype=np.float64))
    G = csr_matrix(np.where(np.isfinite(W), W, 0.0))
    return dijkstra(G.T, indices=np.asarray(goals), min_only=True)
