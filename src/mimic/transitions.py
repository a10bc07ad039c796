"""Markov transition matrix over cut-point clusters (paper §VII-B).

Counts how often cluster ``l``'s cut point follows cluster ``k``'s in the
data (a subsequence, :mod:`mimic.cutgraph`), adds a small ``nominal`` value to
every entry so unseen transitions keep a non-zero probability, and
normalises each row to sum to one.
"""
from __future__ import annotations

import numpy as np

from .cutgraph import subsequences
from .errors import MimicError


def transition_matrix(cut_cluster: np.ndarray, cut_frames: np.ndarray, clip_starts: np.ndarray,
                      n_clusters: int, nominal: float = 0.01) -> np.ndarray:
    """Row-stochastic matrix ``P[k, l] = P(C_t = l | C_{t-1} = k)``.

    Parameters
    ----------
    cut_cluster : ndarray of shape (K,)
        Cluster of each cut point, in frame order.
    cut_frames : ndarray of shape (K,)
        Sorted global frame of each cut point.
    clip_starts : ndarray of shape (n_clips,)
        First frame of each clip; pairs across clips are not transitions.
    n_clusters : int
    nominal : float > 0
        Added to every count before normalising.

    Returns
    -------
    ndarray of shape (n_clusters, n_clusters), float64
    """
    if not (nominal > 0):
        raise MimicError(f"nominal transition value must be positive, got {nominal}")
    cut_cluster = np.asarray(cut_cluster, dtype=np.int64)
    counts = np.zeros((n_clusters, n_clusters), dtype=np.float64)
    sub = subsequences(cut_frames, clip_starts)
    np.add.at(counts, (cut_cluster[sub], cut_cluster[sub + 1]), 1.0)
    counts += nominal
    return counts / counts.sum(axis=1, keepdims=True)
