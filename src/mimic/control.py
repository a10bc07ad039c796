"""Multimodal controller: input symbols → P(cluster | symbol) (paper §VIII).

Each symbol ``r`` has training examples ``E_r``: the cut points whose frames
carry label ``r``.  Eq. 9: ``p[q, r] = |C_q ∩ E_r| / N_r``.  At run time the
requested symbol's column re-weights candidate transitions (eq. 10–11).
"""
from __future__ import annotations

import numpy as np


def symbol_cluster_probs(cut_label: np.ndarray, cut_cluster: np.ndarray, n_symbols: int,
                         n_clusters: int) -> np.ndarray:
    """``W[r, q] = P(C_q | input_r) = |C_q ∩ E_r| / N_r`` (eq. 9).

    Parameters
    ----------
    cut_label : ndarray of shape (K,)
        Symbol of each cut point (-1: not a training example).
    cut_cluster : ndarray of shape (K,)
    n_symbols, n_clusters : int

    Returns
    -------
    ndarray of shape (n_symbols, n_clusters); each row with N_r > 0 sums to 1,
    rows of symbols with no example are all zero.
    """
    cut_label = np.asarray(cut_label, dtype=np.int64)
    cut_cluster = np.asarray(cut_cluster, dtype=np.int64)
    W = np.zeros((n_symbols, n_clusters), dtype=np.float64)
    ok = cut_label >= 0
    np.add.at(W, (cut_label[ok], cut_cluster[ok]), 1.0)
    n_r = W.sum(axis=1, keepdims=True)
    np.divide(W, n_r, out=W, where=n_r > 0)
    return W
