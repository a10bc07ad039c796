"""Markov transition matrix over cut-point clusters (paper §VII-B).

Counts how often cluster ``l``'s cut point follows cluster ``k``'s in the
data (consecutive cut points of one clip), adds a small ``nominal`` value to
every entry so unseen transitions keep a non-zero probability, and
normalises each row to sum to one.
"""
from __future__ import annotations

import numpy as np

from .errors import MimicError


def transition_matrix(cut_cluster: np.ndarray, cut_clip: np.ndarray, n_clusters: int,
                      nominal: float = 0.01) -> np.ndarray:
    """Row-stochastic matrix ``P[k, l] = P(C_t = l | C_{t-1} = k)``.

    Parameters
    ----------
    cut_cluster : ndarray of shape (K,)
        Cluster of each cut point, in frame order.
    cut_clip : ndarray of shape (K,)
        Clip of each cut point; pairs across clips are not transitions.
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
    cut_clip = np.asarray(cut_clip)
    counts = np.zeros((n_clusters, n_clusters), dtype=np.float64)
    if len(cut_cluster) > 1:
        same = cut_clip[1:] == cut_clip[:-1]
        np.add.at(counts, (cut_cluster[:-1][same], cut_cluster[1:][same]), 1.0)
    counts += nominal
    return counts / counts.sum(axis=1, keepdims=True)
