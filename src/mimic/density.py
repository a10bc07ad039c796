"""Pose-space PDF: Gaussian KDE with per-dimension widths α·√λ (paper §VI).

``P(y) = (1/N) Σ_i G(y; y_i, Σ)`` with ``Σ = diag((α σ_j)²)`` and ``σ_j`` the
standard deviation of pose-space dimension j (``√λ_j`` for a PCA axis).

The fast path (eq. 4) sums only the ``n_neighbours`` nearest kernels, found
with a kd-tree built on the whitened points (``y / (α σ)``) so that the
Euclidean distance in the tree is the kernel's Mahalanobis distance.  We
keep the 1/N normalisation of eq. 2, so the fast path approximates the
exact density from below; eq. 4's 1/|Y′| only adds the constant
log(N/Nn), which cancels when candidate likelihoods are normalised (eq. 5).
Everything is computed in log space (logsumexp).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import logsumexp

from .errors import MimicError


class PoseDensity:
    """Kernel density over pose space with a kd-tree neighbour approximation.

    Parameters
    ----------
    alpha : float > 0
        Kernel width as a fraction of each dimension's standard deviation.
    n_neighbours : int >= 1
        Kernels summed per query (Nn).

    Attributes
    ----------
    bandwidth_ : ndarray of shape (d,)
        Kernel standard deviation per dimension, ``α σ_j``.
    tree_ : scipy.spatial.cKDTree over whitened points.
    n_kernels_ : int
    """

    def __init__(self, alpha: float = 0.25, n_neighbours: int = 128):
        self.alpha = alpha
        self.n_neighbours = n_neighbours

    def fit(self, Y: np.ndarray) -> "PoseDensity":
        """Place a kernel on every row of ``Y`` (n_frames, d)."""
        if not (self.alpha > 0):
            raise MimicError(f"alpha must be positive, got {self.alpha}")
        if int(self.n_neighbours) < 1:
            raise MimicError(f"neighbours must be >= 1, got {self.n_neighbours}")
        Y = np.asarray(Y, dtype=np.float64)
        sd = Y.std(axis=0)
        sd[sd <= 0] = 1.0
        self.bandwidth_ = self.alpha * sd
        self.n_kernels_ = Y.shape[0]
        self.dim_ = Y.shape[1]
        self.white_ = Y / self.bandwidth_
        self.tree_ = cKDTree(self.white_)
        # log of the Gaussian's normalising constant, shared by every kernel
        self.log_norm_ = -float(np.log(self.bandwidth_).sum()) - 0.5 * self.dim_ * np.log(2 * np.pi)
        return self

    def _check(self) -> None:
        if not hasattr(self, "tree_"):
            raise MimicError("PoseDensity is not fitted; call fit() first")

    def log_pdf(self, Q: np.ndarray) -> np.ndarray:
        """Approximate ``log P(q)`` for query rows ``Q`` (n, d) over the Nn nearest kernels."""
        self._check()
        k = min(int(self.n_neighbours), self.n_kernels_)
        dist, _ = self.tree_.query(np.asarray(Q, dtype=np.float64) / self.bandwidth_, k=k, workers=-1)
        dist = dist.reshape(len(Q), k)
        return logsumexp(-0.5 * dist ** 2, axis=1) + self.log_norm_ - np.log(self.n_kernels_)

    def log_pdf_exact(self, Q: np.ndarray, block: int = 2048) -> np.ndarray:
        """Exact ``log P(q)`` summing every kernel (eq. 2), in blocks of queries."""
        self._check()
        Qw = np.asarray(Q, dtype=np.float64) / self.bandwidth_
        out = np.empty(len(Qw))
        sq_k = np.einsum("ij,ij->i", self.white_, self.white_)
        for a in range(0, len(Qw), block):
            q = Qw[a:a + block]
            d2 = np.einsum("ij,ij->i", q, q)[:, None] + sq_k[None, :] - 2.0 * (q @ self.white_.T)
            np.maximum(d2, 0.0, out=d2)
            out[a:a + block] = logsumexp(-0.5 * d2, axis=1)
        return out + self.log_norm_ - np.log(self.n_kernels_)

    def log_pdf_excluding(self, index: np.ndarray, group: np.ndarray, window: int) -> np.ndarray:
        """``log P`` at data points, leaving out kernels of the point's own pass.

        For data point ``i`` the kernels ``j`` with ``group[j] == group[i]``
        and ``|j - i| <= window`` (the same clip, nearby in time) are skipped,
        so the value measures how well *other* passes through the data
        support this pose, rather than the point's own trajectory.  With
        ``window < 0`` nothing is excluded.
        """
        self._check()
        index = np.asarray(index, dtype=np.int64)
        if window < 0:
            return self.log_pdf(self.white_[index] * self.bandwidth_)
        nn = int(self.n_neighbours)
        k = min(nn + 2 * window + 1, self.n_kernels_)
        dist, idx = self.tree_.query(self.white_[index], k=k, workers=-1)
        dist = dist.reshape(len(index), k)
        idx = idx.reshape(len(index), k)
        own = (group[idx] == group[index][:, None]) & (np.abs(idx - index[:, None]) <= window)
        logk = np.where(own, -np.inf, -0.5 * dist ** 2)
        # keep at most nn of the remaining nearest kernels (they are sorted by distance)
        rank = np.cumsum(~own, axis=1)
        logk[rank > nn] = -np.inf
        out = logsumexp(logk, axis=1)
        # a point whose neighbourhood is all its own pass: fall back to the nearest other kernel
        bad = ~np.isfinite(out)
        if np.any(bad):
            out[bad] = -0.5 * dist[bad, -1] ** 2
        return out + self.log_norm_ - np.log(self.n_kernels_)
