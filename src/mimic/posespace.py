"""Pose space: PCA keeping a fixed share of the energy (paper §V, eq. 1).

``y_i = Vᵀ(x_i − μ)`` with ``V`` the leading eigenvectors of the frames'
covariance, keeping the smallest ``d`` whose eigenvalues sum to at least
``energy`` of the total variance.

Three solvers, chosen by shape:

* ``covariance`` — eigen-decomposition of the D×D covariance, built in row
  blocks (never a float32 ``X @ X.T`` over all frames).  Exact; used when D
  is moderate (mocap, landmarks).
* ``gram`` — for few, very wide frames (video: D ≈ 10⁵, n ≤ 8192): the n×n
  Gram matrix, accumulated over column blocks; exact, and its memory is
  n² rather than D².
* ``randomized`` — randomized SVD of the centred frames for very wide data
  with many frames, grown until the kept components reach ``energy``.  The
  total variance is computed exactly from per-feature variances, so the
  energy criterion is exact even though only the top components are found.
"""
from __future__ import annotations

import numpy as np

from .errors import MimicError
from .ops.parallel import BLOCK_ROWS as _BLOCK_ROWS
from .ops.parallel import LocalMapper, map_blocks, map_runs

_COVARIANCE_MAX_DIM = 4096
#: Power iterations of the out-of-core randomized solver (each is two passes over the frames).
POWER_ITERATIONS = 2
_GRAM_MAX_ROWS = 8192
_BLOCK_COLS = 4096


#: Tasks of one back-projection pass of the out-of-core PCA (each sums a run of blocks): bounds how
#: many D × (k + 20) partial sums are held at once.
BACK_TASKS = 8


class PoseSpace:
    """PCA projection into pose space.

    Parameters
    ----------
    energy : float in (0, 1]
        Share of the total variance to keep (paper: 0.95).
    solver : {"auto", "covariance", "gram", "randomized"}
    max_components : int or None
        Upper bound on d (None: no bound beyond the data's rank).
    random_state : int
        Seed of the randomized solver.

    Attributes
    ----------
    mean_ : ndarray of shape (n_features,)
    components_ : ndarray of shape (d, n_features)
        Rows are the eigenvectors ``T_i``.
    explained_variance_ : ndarray of shape (d,)
        Eigenvalues ``λ_i``.
    total_variance_ : float
    n_components_ : int
    """

    def __init__(self, energy: float = 0.95, solver: str = "auto", max_components: int | None = None,
                 random_state: int = 0):
        self.energy = energy
        self.solver = solver
        self.max_components = max_components
        self.random_state = random_state

    def fit(self, X, mapper=None, starts=None) -> "PoseSpace":
        """Fit on frames ``X``: an array of shape (n_frames, n_features), or :class:`RowBlocks`.

        The covariance solver sums one partial product per row block, in
        block order (tasks of consecutive blocks: :func:`~mimic.ops.parallel.map_blocks`),
        so the fit is the same wherever the blocks are (this process or a
        cluster: ``mapper``, see :mod:`mimic.ops.parallel`).  An
        array is cut into blocks of at most 8192 rows that never cross
        ``starts`` (the clips' first frames).
        """
        if not (0.0 < float(self.energy) <= 1.0):
            raise MimicError(f"energy must be in (0, 1], got {self.energy}")
        if self.solver not in ("auto", "covariance", "gram", "randomized"):
            raise MimicError(f"unknown PCA solver {self.solver!r}")
        mapper = mapper or LocalMapper()
        blocks = mapper.blocks_of(X, starts)
        n, D = blocks.n_rows, blocks.n_features
        if n < 2:
            raise MimicError("need at least 2 frames to build a pose space")
        sums = map_blocks(mapper, _sum_task, blocks, "sum")
        self.mean_ = np.sum(np.stack(sums), axis=0) / n
        solver = self.solver
        if solver == "auto":
            solver = ("covariance" if D <= _COVARIANCE_MAX_DIM else
                      "gram" if n <= _GRAM_MAX_ROWS else "randomized")
        in_memory = isinstance(X, np.ndarray)
        if solver == "gram" and not in_memory:
            solver = "randomized"                # the Gram matrix needs every frame at once
        if solver == "covariance":
            C = sum(map_blocks(mapper, _centred_gram_task, blocks, "sum", mean=self.mean_))
            lam, V = _eigh_sorted(C / (n - 1))
            total = float(max(lam.sum(), 0.0))
        elif solver == "gram":
            lam, V, total = self._fit_gram(np.asarray(X))
        elif in_memory:
            total = float(self._total_variance(X))
            lam, V = self._fit_randomized(X, total)
        else:
            lam, V, total = self._fit_randomized_blocks(blocks, mapper)
        lam = np.maximum(lam, 0.0)
        if total <= 0:
            raise MimicError("all frames are identical: nothing to model")
        cum = np.cumsum(lam) / total
        d = int(np.searchsorted(cum, float(self.energy) - 1e-12) + 1)
        d = min(d, len(lam))
        if self.max_components:
            d = min(d, int(self.max_components))
        self.components_ = np.ascontiguousarray(V[:, :d].T, dtype=np.float32)
        self.explained_variance_ = lam[:d].astype(np.float64)
        self.total_variance_ = total
        self.n_components_ = d
        self.solver_ = solver
        return self

    # -- solvers -----------------------------------------------------------
    def _fit_gram(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Exact PCA of few, very wide frames through the n×n Gram matrix.

        ``G = Xc Xcᵀ`` is accumulated over column blocks (float64), its
        eigenvectors ``U`` give the principal axes ``V = Xcᵀ U / √μ``; the
        total variance is ``trace(G) / (n − 1)``.
        """
        n, D = X.shape
        mu = self.mean_
        G = np.zeros((n, n), dtype=np.float64)
        mu32 = mu.astype(np.float32)
        for a in range(0, D, _BLOCK_COLS):
            # float32 products (twice the speed), summed per block into float64
            B = np.asarray(X[:, a:a + _BLOCK_COLS], dtype=np.float32) - mu32[a:a + _BLOCK_COLS]
            G += (B @ B.T).astype(np.float64)
        total = float(np.trace(G)) / (n - 1)
        ev, U = np.linalg.eigh(G)
        order = np.argsort(ev)[::-1]
        ev, U = np.maximum(ev[order], 0.0), U[:, order]
        keep = ev > ev[0] * 1e-12 if ev[0] > 0 else np.zeros(len(ev), bool)
        ev, U = ev[keep], U[:, keep]
        cum = np.cumsum(ev) / max(ev.sum(), 1e-300)
        d = min(len(ev), int(np.searchsorted(cum, float(self.energy) - 1e-12) + 1))
        if self.max_components:
            d = min(d, int(self.max_components))
        ev, U = ev[:d], U[:, :d]
        V = np.empty((D, d), dtype=np.float64)
        U32 = U.astype(np.float32)
        for a in range(0, D, _BLOCK_COLS):
            B = np.asarray(X[:, a:a + _BLOCK_COLS], dtype=np.float32) - mu32[a:a + _BLOCK_COLS]
            V[a:a + _BLOCK_COLS] = B.T @ U32
        V /= np.sqrt(ev)
        s = np.sign(V[np.abs(V).argmax(axis=0), np.arange(V.shape[1])])
        s[s == 0] = 1
        return ev / (n - 1), V * s, total

    def _total_variance(self, X: np.ndarray) -> float:
        n = X.shape[0]
        acc = 0.0
        for a in range(0, n, _BLOCK_ROWS):
            B = np.asarray(X[a:a + _BLOCK_ROWS], dtype=np.float64) - self.mean_
            acc += float(np.einsum("ij,ij->", B, B))
        return acc / (n - 1)

    def _fit_randomized(self, X: np.ndarray, total: float) -> tuple[np.ndarray, np.ndarray]:
        from sklearn.utils.extmath import randomized_svd

        n, D = X.shape
        Xc = np.asarray(X, dtype=np.float32) - self.mean_.astype(np.float32)
        k = min(64, n - 1, D)
        while True:
            _, S, Vt = randomized_svd(Xc, n_components=k, n_oversamples=20, n_iter=5,
                                      random_state=self.random_state)
            lam = (S.astype(np.float64) ** 2) / (n - 1)
            if lam.sum() >= float(self.energy) * total - 1e-9 * total or k >= min(n - 1, D) \
                    or (self.max_components and k >= self.max_components):
                break
            k = min(2 * k, n - 1, D)
        V = Vt.T.astype(np.float64)
        s = np.sign(V[np.abs(V).argmax(axis=0), np.arange(V.shape[1])])
        s[s == 0] = 1
        return lam, V * s

    def _fit_randomized_blocks(self, blocks, mapper) -> tuple[np.ndarray, np.ndarray, float]:
        """Randomized PCA out of core (Halko, Martinsson & Tropp 2011), one pass over the blocks at a time.

        For frames that do not fit in memory (or live on a cluster): the
        blocks are read (decoded) once per pass and never held together.
        The total variance is exact (per-feature sums of squares); a random
        range of ``k + 20`` columns is refined by ``POWER_ITERATIONS`` power
        iterations (two passes each), then ``k`` doubles until the kept
        eigenvalues reach the energy share.  Memory: ``n × (k + 20)`` and
        ``(k + 20) × D`` float64 matrices.
        """
        n, D = blocks.n_rows, blocks.n_features
        mean = self.mean_
        sq = np.sum(np.stack(map_blocks(mapper, _sum_sq_task, blocks, "sum")), axis=0)
        total = float(max((sq - n * mean * mean).sum(), 0.0)) / (n - 1)
        rng = np.random.default_rng(self.random_state)
        k = min(64, n - 1, D)
        cuts = np.concatenate([[0], np.cumsum(blocks.rows)])
        while True:
            ell = min(k + 20, n, D)
            Y = np.concatenate(map_blocks(mapper, _range_task, blocks, "concat", mean=mean,
                                          omega=rng.standard_normal((D, ell)).astype(np.float32)))
            for _ in range(POWER_ITERATIONS):
                Q = np.linalg.qr(Y)[0]
                parts = [Q[a:b] for a, b in zip(cuts[:-1], cuts[1:])]
                W = _back_projection(mapper, blocks.blocks, parts, mean)                  # Xcᵀ Q: D × ℓ
                Qw = np.linalg.qr(W)[0]
                Y = np.concatenate(map_blocks(mapper, _range_task, blocks, "concat", mean=mean,
                                              omega=Qw.astype(np.float32)))
            Q = np.linalg.qr(Y)[0]
            parts = [Q[a:b] for a, b in zip(cuts[:-1], cuts[1:])]
            B = _back_projection(mapper, blocks.blocks, parts, mean).T                     # Qᵀ Xc: ℓ × D
            _, S, Vt = np.linalg.svd(B, full_matrices=False)
            lam = (S[:k] ** 2) / (n - 1)
            if lam.sum() >= float(self.energy) * total - 1e-9 * total or k >= min(n - 1, D) \
                    or (self.max_components and k >= self.max_components):
                break
            k = min(2 * k, n - 1, D)
        V = Vt[:k].T
        s = np.sign(V[np.abs(V).argmax(axis=0), np.arange(V.shape[1])])
        s[s == 0] = 1
        return lam, V * s, total

    # -- projection --------------------------------------------------------
    def _check(self) -> None:
        if not hasattr(self, "components_"):
            raise MimicError("PoseSpace is not fitted; call fit() first")
        if self.components_ is None:
            raise MimicError("this pose space's basis was not stored (a model of wide frames, such as video, "
                             "keeps only the projected frames); refit the model to project new frames")

    def transform(self, X, mapper=None, starts=None) -> np.ndarray:
        """Project frames (an array or :class:`RowBlocks`) to pose space: shape (n, d), float32."""
        self._check()
        mapper = mapper or LocalMapper()
        blocks = mapper.blocks_of(X, starts)
        parts = map_blocks(mapper, _project_task, blocks, "concat", mean=self.mean_.astype(np.float32),
                           components=self.components_)
        return np.concatenate(parts) if parts else np.zeros((0, self.n_components_), dtype=np.float32)

    def inverse_transform(self, Y: np.ndarray) -> np.ndarray:
        """Reconstruct frames from pose space (eq. 8): ``μ + V y``."""
        self._check()
        return np.asarray(Y, dtype=np.float32) @ self.components_ + self.mean_.astype(np.float32)


def _sum_task(block) -> np.ndarray:
    return np.asarray(block).sum(axis=0, dtype=np.float64)       # float64 sums, no float64 copy of the block


def _centred_gram_task(block, mean: np.ndarray) -> np.ndarray:
    B = np.asarray(block, dtype=np.float64) - mean
    return B.T @ B


def _sum_sq_task(block) -> np.ndarray:
    B = np.asarray(block)
    return np.einsum("ij,ij->j", B, B, dtype=np.float64)


def _range_task(block, mean: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """``(X_b − μ) Ω`` for one block (float32 products, float64 result)."""
    B = np.asarray(block, dtype=np.float32)
    return (B @ omega - mean.astype(np.float32) @ omega).astype(np.float64)


def _back_projection(mapper, blocks, parts, mean: np.ndarray) -> np.ndarray:
    """``Σ_b (X_b − μ)ᵀ Q_b`` (D × ℓ) in at most ``BACK_TASKS`` tasks, each summing a run of blocks in order:
    at most that many D × ℓ partial sums exist at once, whatever the number of blocks (and the runs
    depend only on the number of blocks, so every mapper sums in the same order)."""
    items = list(zip(blocks, parts))
    size = -(-len(items) // BACK_TASKS)
    runs = [items[a:a + size] for a in range(0, len(items), size)]
    out = None
    for r in map_runs(mapper, _back_task, runs, "sum", mean=mean):
        out = r if out is None else out + r
    return out


def _back_task(item, mean: np.ndarray) -> np.ndarray:
    """``(X_b − μ)ᵀ Q_b`` for one block and its rows of ``Q`` (D × ℓ, float64)."""
    block, Qb = item
    B = np.asarray(block, dtype=np.float32)
    Q32 = Qb.astype(np.float32)
    return (B.T @ Q32).astype(np.float64) - np.outer(mean, Qb.sum(axis=0))


def _project_task(block, mean: np.ndarray, components: np.ndarray) -> np.ndarray:
    return (np.asarray(block, dtype=np.float32) - mean) @ components.T


def _eigh_sorted(C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues in decreasing order and eigenvectors with a deterministic sign (largest entry positive)."""
    lam, V = np.linalg.eigh(C)
    order = np.argsort(lam)[::-1]
    lam, V = lam[order], V[:, order]
    s = np.sign(V[np.abs(V).argmax(axis=0), np.arange(V.shape[1])])
    s[s == 0] = 1
    return lam, V * s
