"""Pose-space PDF: Gaussian KDE with per-dimension widths α·√λ (paper §VI), exact first.

``P(y) = (1/N) Σ_i G(y; y_i, Σ)`` with ``Σ = diag((α σ_j)²)`` and ``σ_j`` the
standard deviation of pose-space dimension j (``√λ_j`` for a PCA axis).  In
the whitened space ``w = y / (α σ)`` every kernel is the unit Gaussian, so
``log P(q) = log Σ_i exp(-‖w(q) − w_i‖² / 2) + log_norm − log N``.

Two ways to evaluate it, both in float64 and in log space:

**Exact** (:meth:`PoseDensity.log_pdf_exact`): squared distances to every
kernel by blocked BLAS (``‖q‖² + ‖w‖² − 2 q·w``, blocks sized by memory),
then a log-sum-exp per query whose terms more than 60 nats below the
largest are clipped there (not left to underflow into subnormals, which
costs about 40× per term): their total is below ``N e⁻⁶⁰`` of the result,
far under float64 rounding for any N this library handles.

**Pruned** (:meth:`PoseDensity.log_pdf`, the default path): queries come in
groups (for P′ at the cut points: the cut-point clusters, whose points lie
near their medoid).  Let ``d₁`` be a query's distance to its nearest kernel.
Every kernel farther than ``R = √(d₁² + 2τ)`` adds at most ``e^{-R²/2}``,
and all of them together at most ``N e^{-τ}`` times the nearest kernel's
term, so leaving them out changes ``log P`` by at most
``bound = log(1 + N e^{-τ})``.  ``τ`` is chosen from the tolerance:
``tolerance = 0`` gives ``τ = log N + 37``: what is left out is below
``e⁻³⁷ ≈ 8.5·10⁻¹⁷`` of the result, under float64 rounding, so the result is
the exact sum to float64 precision;
``tolerance = ε > 0`` gives ``bound = ε`` nats.  For a group with centre
``c`` and radius ``ρ`` (every query within ``ρ`` of ``c``) only kernels
within ``ρ + r`` of ``c`` can be within ``r`` of a query, so distances to
the centre select the candidates once per group, and each query's result
is certified when its ``R ≤ r``; the few queries whose nearest candidate is
too far are redone with a larger ``r`` (at worst, against every kernel).
The bound actually achieved is reported in ``last_bound_``.

Excluding a point's own pass (:meth:`log_pdf_excluding`): kernels of the
same clip within ``window`` frames of the query point are left out, so P′
measures how well *other* passes through the data support the pose.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import MimicError

__all__ = ["PoseDensity", "CLIP_NATS"]

#: Log-sum-exp terms this many nats below the largest are clipped there (e^-60 ≈ 9e-27).
CLIP_NATS = 60.0
#: With tolerance 0, far kernels are dropped only below N e^-37 of the result: under float64 rounding.
EXACT_NATS = 37.0
_BLOCK_BYTES = 64 << 20            # working memory of one block of squared distances


def _lse_rows(d2: np.ndarray) -> np.ndarray:
    """``log Σ_j exp(-d2[i, j] / 2)`` per row, terms below the largest by CLIP_NATS clipped (in place)."""
    m = d2.min(axis=1, keepdims=True)
    np.subtract(m, d2, out=d2)
    d2 *= 0.5
    np.maximum(d2, -CLIP_NATS, out=d2)
    np.exp(d2, out=d2)
    return np.log(d2.sum(axis=1)) - 0.5 * m[:, 0]


class PoseDensity:
    """Kernel density over pose space, evaluated exactly or with a certified bound.

    Parameters
    ----------
    alpha : float > 0
        Kernel width as a fraction of each dimension's standard deviation.
    tolerance : float >= 0
        Largest change of ``log P`` (nats) the pruned path may make by leaving
        far kernels out; 0: exact to float64 precision.

    Attributes
    ----------
    bandwidth_ : ndarray of shape (d,)
        Kernel standard deviation per dimension, ``α σ_j``.
    white_ : ndarray of shape (n_kernels, d), float64
        The kernels' centres in whitened units.
    n_kernels_ : int
    log_norm_ : float
        Log of one kernel's normalising constant.
    last_bound_ : float
        Largest certified |Δ log P| of the last pruned evaluation (0 for exact).
    """

    def __init__(self, alpha: float = 0.25, tolerance: float = 0.0):
        self.alpha = alpha
        self.tolerance = tolerance

    def fit(self, Y: np.ndarray) -> "PoseDensity":
        """Place a kernel on every row of ``Y`` (n_frames, d)."""
        if not (self.alpha > 0 and math.isfinite(self.alpha)):
            raise MimicError(f"alpha must be positive, got {self.alpha}")
        if not (self.tolerance >= 0 and math.isfinite(self.tolerance)):
            raise MimicError(f"tolerance must be >= 0, got {self.tolerance}")
        Y = np.asarray(Y, dtype=np.float64)
        if Y.ndim != 2 or len(Y) == 0:
            raise MimicError(f"the density needs a non-empty (n, d) array, got shape {Y.shape}")
        sd = Y.std(axis=0)
        sd[sd <= 0] = 1.0
        self.bandwidth_ = self.alpha * sd
        self.n_kernels_, self.dim_ = Y.shape
        self.white_ = Y / self.bandwidth_
        self.sq_ = np.einsum("ij,ij->i", self.white_, self.white_)
        self.log_norm_ = -float(np.log(self.bandwidth_).sum()) - 0.5 * self.dim_ * np.log(2 * np.pi)
        self.last_bound_ = 0.0
        return self

    def _check(self) -> None:
        if not hasattr(self, "white_"):
            raise MimicError("PoseDensity is not fitted; call fit() first")

    def _rows(self, width: int) -> int:
        return max(1, min(4096, _BLOCK_BYTES // (8 * max(width, 1))))

    def _finish(self, lse: np.ndarray) -> np.ndarray:
        return lse + self.log_norm_ - np.log(self.n_kernels_)

    # -- exact ---------------------------------------------------------------------
    def _d2(self, Qw: np.ndarray, sqq: np.ndarray, cols: np.ndarray | None) -> np.ndarray:
        K = self.white_ if cols is None else self.white_[cols]
        sqk = self.sq_ if cols is None else self.sq_[cols]
        d2 = Qw @ K.T
        d2 *= -2.0
        d2 += sqq[:, None]
        d2 += sqk[None, :]
        np.maximum(d2, 0.0, out=d2)
        return d2

    def _exact_rows(self, Qw, sqq, index=None, group=None, window=-1) -> np.ndarray:
        """Log-sum-exp over every kernel for whitened queries (optionally excluding own passes)."""
        out = np.empty(len(Qw))
        step = self._rows(self.n_kernels_)
        for a in range(0, len(Qw), step):
            d2 = self._d2(Qw[a:a + step], sqq[a:a + step], None)
            if index is not None:
                _exclude(d2, index[a:a + step], np.arange(self.n_kernels_), group, window)
            out[a:a + step] = _lse_rows(d2)
        return out

    def log_pdf_exact(self, Q: np.ndarray) -> np.ndarray:
        """Exact ``log P(q)`` for query rows ``Q`` (n, d): every kernel, blocked BLAS (eq. 2)."""
        self._check()
        Qw = np.asarray(Q, dtype=np.float64) / self.bandwidth_
        return self._finish(self._exact_rows(Qw, np.einsum("ij,ij->i", Qw, Qw)))

    # -- pruned with a certified bound -------------------------------------------------
    def _tau(self) -> float:
        """Far kernels are dropped once they total at most ``N e^-τ`` of the nearest kernel's term."""
        n = self.n_kernels_
        if self.tolerance <= 0:
            return math.log(n) + EXACT_NATS
        return math.log(n) - math.log(math.expm1(self.tolerance))

    def _candidates(self, centres: np.ndarray, reach: np.ndarray) -> list[np.ndarray]:
        """Per centre, the sorted kernel indices within ``reach`` of it (blocked BLAS over the kernels)."""
        sqc = np.einsum("ij,ij->i", centres, centres)
        out: list[list[np.ndarray]] = [[] for _ in range(len(centres))]
        step = self._rows(len(centres))
        margin = 1e-9 * (1.0 + float(self.sq_.max()))
        for a in range(0, self.n_kernels_, step):
            d2 = self.white_[a:a + step] @ centres.T
            d2 *= -2.0
            d2 += self.sq_[a:a + step, None]
            d2 += sqc[None, :]
            hit = d2 < (reach * reach)[None, :] + margin
            rows, gs = np.nonzero(hit)
            order = np.argsort(gs, kind="stable")
            rows, gs = rows[order] + a, gs[order]
            cuts = np.searchsorted(gs, np.arange(len(centres) + 1))
            for g in np.flatnonzero(np.diff(cuts)):
                out[g].append(rows[cuts[g]:cuts[g + 1]])
        return [np.concatenate(c) if c else np.zeros(0, dtype=np.int64) for c in out]

    def _pruned(self, Qw, groups, index=None, group=None, window=-1) -> np.ndarray:
        tau = self._tau()
        sqq = np.einsum("ij,ij->i", Qw, Qw)
        out = np.full(len(Qw), np.nan)
        labels, inv = np.unique(groups, return_inverse=True)
        members = [np.flatnonzero(inv == g) for g in range(len(labels))]
        centres = np.stack([Qw[m].mean(axis=0) for m in members])
        rho = np.array([np.sqrt(((Qw[m] - c) ** 2).sum(axis=1).max()) for m, c in zip(members, centres)])
        r = np.full(len(labels), math.sqrt(2.0 * tau) * 1.25)
        todo = members
        while any(t.size for t in todo):
            live = [g for g, t in enumerate(todo) if t.size]
            cands = self._candidates(centres[live], rho[live] + r[live])
            nxt = [np.zeros(0, dtype=np.int64)] * len(labels)
            for g, cols in zip(live, cands):
                rows_all = todo[g]
                if cols.size == 0:                           # no kernel within reach yet: look further
                    nxt[g], r[g] = rows_all, r[g] * 2.0
                    continue
                if cols.size >= self.n_kernels_ // 2:       # hardly anything to prune: every kernel
                    out[rows_all] = self._exact_rows(Qw[rows_all], sqq[rows_all],
                                                     None if index is None else index[rows_all], group, window)
                    continue
                step = self._rows(cols.size)
                redo = []
                for a in range(0, rows_all.size, step):
                    rows = rows_all[a:a + step]
                    d2 = self._d2(Qw[rows], sqq[rows], cols)
                    if index is not None:
                        _exclude(d2, index[rows], cols, group, window)
                    ok = np.sqrt(d2.min(axis=1) + 2.0 * tau) <= r[g]   # every kernel that matters is a candidate
                    if not ok.all():
                        redo.append(rows[~ok])
                    if ok.any():
                        out[rows[ok]] = _lse_rows(d2[ok])
                if redo:
                    nxt[g] = np.concatenate(redo)
                    r[g] *= 2.0
            todo = nxt
        self.last_bound_ = float(self.tolerance) if self.tolerance > 0 else 0.0
        return out

    def log_pdf(self, Q: np.ndarray, groups: np.ndarray | None = None) -> np.ndarray:
        """``log P(q)`` for query rows ``Q`` (n, d), within ``tolerance`` nats (0: exact).

        ``groups`` (n,) puts nearby queries together (any labels; default:
        one group per block of queries in the given order), which is what
        lets far kernels be skipped.
        """
        self._check()
        Qw = np.asarray(Q, dtype=np.float64) / self.bandwidth_
        if groups is None:
            groups = np.arange(len(Qw)) // 256
        return self._finish(self._pruned(Qw, np.asarray(groups)))

    def log_pdf_excluding(self, index: np.ndarray, group: np.ndarray, window: int,
                          query_groups: np.ndarray | None = None) -> np.ndarray:
        """``log P`` at data points, leaving out kernels of the point's own pass.

        For data point ``i`` the kernels ``j`` with ``group[j] == group[i]``
        and ``|j - i| <= window`` (the same clip, nearby in time) are skipped.
        With ``window < 0`` nothing is excluded.  ``query_groups`` as in
        :meth:`log_pdf` (the cut points' clusters are a good choice).
        """
        self._check()
        index = np.asarray(index, dtype=np.int64)
        group = np.asarray(group)
        if len(index) and (index.min() < 0 or index.max() >= self.n_kernels_):
            raise MimicError("query indices out of range")
        if window >= 0 and self.n_kernels_ <= 2 * window + 1 and np.unique(group).size == 1:
            raise MimicError("every kernel belongs to the queried point's own pass: nothing to compare with")
        Qw = self.white_[index]
        if query_groups is None:
            query_groups = np.arange(len(index)) // 256
        if window < 0:
            return self._finish(self._pruned(Qw, np.asarray(query_groups)))
        out = self._pruned(Qw, np.asarray(query_groups), index, group, window)
        return self._finish(out)


def _exclude(d2: np.ndarray, rows_index: np.ndarray, cols: np.ndarray, group: np.ndarray, window: int) -> None:
    """Set to +inf the squared distances from data point ``rows_index[r]`` to kernels of its own pass.

    ``cols`` are the (sorted) kernel indices of the columns of ``d2``.
    """
    if window < 0:
        return
    lo = np.searchsorted(cols, rows_index - window, side="left")
    hi = np.searchsorted(cols, rows_index + window, side="right")
    for r in range(len(rows_index)):
        a, b = lo[r], hi[r]
        if b > a:
            same = group[cols[a:b]] == group[rows_index[r]]
            d2[r, a:b][same] = np.inf
