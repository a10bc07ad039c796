"""Pose-space PDF: Gaussian KDE with per-dimension widths α·√λ (paper §VI), exact first.

``P(y) = (1/N) Σ_i G(y; y_i, Σ)`` with ``Σ = diag((α σ_j)²)`` and ``σ_j`` the
standard deviation of pose-space dimension j (``√λ_j`` for a PCA axis).  In
the whitened space ``w = y / (α σ)`` every kernel is the unit Gaussian, so
``log P(q) = log Σ_i exp(-‖w(q) − w_i‖² / 2) + log_norm − log N``.

Both ways of evaluating it below work in float64 and in log space, and
both leave a kernel out only when it provably cannot matter.  Let ``d₁`` be
a query's distance to its nearest kernel.  A kernel farther than
``R = √(d₁² + 2τ)`` adds less than ``e^{-τ}`` times the nearest kernel's
term, so all of them together change ``log P`` by at most
``bound = log(1 + N e^{-τ})``.  ``τ`` comes from the tolerance:
``tolerance = 0`` gives ``τ = log N + 37``: what is left out is below
``e⁻³⁷ ≈ 8.5·10⁻¹⁷`` of the result, under float64 rounding, so the result is
the exact sum to float64 precision; ``tolerance = ε > 0`` gives
``bound = ε`` nats.

**Exact** (:meth:`PoseDensity.log_pdf_exact`): the exponents
``−‖q − w‖²/2`` to every kernel by blocked BLAS (``q·w − ‖w‖²/2``, one
product with the kernels augmented by their norms, less ``‖q‖²/2``), in
tiles that stay in cache, with an online log-sum-exp per query (exponents
more than 500 below the query's largest so far are raised to that: they
would otherwise take the C library's slow path or underflow towards
subnormals, which costs about 40× per term, and add nothing float64 can
show).

**Pruned** (:meth:`PoseDensity.log_pdf`, the default path): queries come in
groups (for P′ at the cut points: the cut-point clusters, whose points lie
near their medoid).  For a group with centre ``c`` and radius ``ρ`` (every
query within ``ρ`` of ``c``) only kernels within ``ρ + r`` of ``c`` can be
within ``r`` of a query.  The reach is ``r = √(2τ + NEAR²)``: enough for
every query whose nearest kernel is within ``NEAR`` kernel widths.  Groups
are split (at the median of their widest axis) to radius ``r``; a task takes
a batch of them and chooses each one's candidates with one product of the
kernels with the batch's centres; each group is split again into subgroups
of radius ``SUBGROUP · r``, whose candidates come from the group's by one
more product, and each subgroup is evaluated against its own by BLAS.  A
query's result is certified when its ``R ≤ r``; the few queries whose
nearest candidate is too far are redone with twice the reach (at worst,
against every kernel).  The bound actually achieved is reported in
``last_bound_``.

Excluding a point's own pass (:meth:`log_pdf_excluding`): kernels of the
same clip within ``window`` frames of the query point are left out, so P′
measures how well *other* passes through the data support the pose.

Blocks of kernels and groups of queries are independent tasks, run by a
mapper (:mod:`mimic.ops.parallel`: threads here, or a Dask cluster); the
result does not depend on where they run.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import MimicError
from .ops.parallel import LocalMapper

__all__ = ["PoseDensity", "EXACT_NATS"]

#: With tolerance 0, far kernels are dropped only below N e^-37 of the result: under float64 rounding.
EXACT_NATS = 37.0
_BLOCK_BYTES = 64 << 20            # working memory of one block of products (the candidates' selection)
#: A tile of exponents (query rows × kernel columns), and of gathered kernels: small enough to stay in cache.
_TILE_BYTES = 4 << 20
#: Queries per task of the exact path (the tiles bound its memory, whatever the number of kernels).
EXACT_ROWS = 512
#: Exponents of the log-sum-exp, relative to the row's largest, are raised to this (see _lse_block): far
#: under float64 rounding, and above −512, where the C library's exp takes its slow path.
EXP_FLOOR = -500.0
#: Queries are evaluated in subgroups of at most this radius (a fraction of the reach): the tighter the
#: subgroup, the fewer kernels it needs, against one selection pass over its group's candidates each.
SUBGROUP = 0.4
#: Groups of queries are first split to this radius (a fraction of the reach) before their candidates are chosen.
LEVEL1 = 1.0
#: Query groups per task (at least; at most MAX_TASKS tasks a round): one product of the kernels with a
#: batch's centres chooses their candidates, so fewer, larger batches read the kernels fewer times.
GROUPS_PER_TASK = 8
MAX_TASKS = 64
#: Up to this many query × kernel pairs the pruned path sums every kernel (the exact path): choosing
#: candidates costs more than it saves (about 40 ms at 10k frames, 593 queries).
EXACT_BELOW = 1 << 24
#: A query is certified in the first round when its nearest kernel (left in) lies within NEAR (whitened
#: units: kernel widths); the few others are redone with twice the reach.
NEAR = 2.0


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
        The kernels' centres in whitened units (a view of ``aug_``).
    aug_ : ndarray of shape (n_kernels, d + 1), float64
        ``white_`` with a last column of ``-‖w‖²/2`` per kernel.
    margin_ : float
        Slack over float64 rounding in the candidates' distance test.
    n_kernels_ : int
    log_norm_ : float
        Log of one kernel's normalising constant.
    last_bound_ : float
        Largest certified |Δ log P| of the last evaluation (0: exact).
    """

    def __init__(self, alpha: float = 0.25, tolerance: float = 0.0):
        self.alpha = alpha
        self.tolerance = tolerance

    def fit(self, Y: np.ndarray) -> "PoseDensity":
        """Place a kernel on every row of ``Y`` (n_frames, d).

        ``Y`` is kept (not copied) and must not be changed afterwards: a cluster's workers build their
        kernels from it (:meth:`_kernels`)."""
        if not (self.alpha > 0 and math.isfinite(self.alpha)):
            raise MimicError(f"alpha must be positive, got {self.alpha}")
        if not (self.tolerance >= 0 and math.isfinite(self.tolerance)):
            raise MimicError(f"tolerance must be >= 0, got {self.tolerance}")
        source = Y
        Y = np.asarray(Y, dtype=np.float64)
        if Y.ndim != 2 or len(Y) == 0:
            raise MimicError(f"the density needs a non-empty (n, d) array, got shape {Y.shape}")
        sd = Y.std(axis=0)
        sd[sd <= 0] = 1.0
        self.bandwidth_ = self.alpha * sd
        self.n_kernels_, self.dim_ = Y.shape
        self.aug_, self.margin_ = _kernel_table(Y, self.bandwidth_)
        self.white_ = self.aug_[:, :self.dim_]
        # what the kernels are built from: a cluster's workers build their own copy from it (_kernels)
        self._source = source if isinstance(source, np.ndarray) and source.shape == Y.shape else Y
        self.log_norm_ = -float(np.log(self.bandwidth_).sum()) - 0.5 * self.dim_ * np.log(2 * np.pi)
        self.last_bound_ = 0.0
        return self

    def _kernels(self, mapper):
        """The kernel table as the tasks receive it: on a cluster each worker builds it from the pose
        space the fit has shared already (float32, half the size) instead of receiving it."""
        return mapper.share_built(_kernel_table, self._source, self.bandwidth_, local=(self.aug_, self.margin_))

    def _check(self) -> None:
        if not hasattr(self, "white_"):
            raise MimicError("PoseDensity is not fitted; call fit() first")

    def _finish(self, lse: np.ndarray) -> np.ndarray:
        return lse + self.log_norm_ - np.log(self.n_kernels_)

    def _tau(self) -> float:
        """Far kernels are dropped once they total at most ``N e^-τ`` of the nearest kernel's term."""
        n = self.n_kernels_
        if self.tolerance <= 0:
            return math.log(n) + EXACT_NATS
        return math.log(n) - math.log(math.expm1(self.tolerance))

    # -- exact ---------------------------------------------------------------------
    def _exact(self, Qw, mapper, index=None, group=None, window=-1) -> np.ndarray:
        mapper = mapper or LocalMapper()
        step = EXACT_ROWS
        kern = self._kernels(mapper)
        starts = range(0, len(Qw), step)
        items = [(Qw[a:a + step], None if index is None else index[a:a + step]) for a in starts]
        try:
            parts = mapper.map(_exact_task, items, kernels=kern, group=group, window=window)
        finally:
            mapper.release(kern)
        return np.concatenate(parts) if parts else np.zeros(0)

    def log_pdf_exact(self, Q: np.ndarray, mapper=None) -> np.ndarray:
        """Exact ``log P(q)`` for query rows ``Q`` (n, d): every kernel, blocked BLAS (eq. 2)."""
        self._check()
        return self._finish(self._exact(np.asarray(Q, dtype=np.float64) / self.bandwidth_, mapper))

    # -- pruned with a certified bound -------------------------------------------------
    def _pruned(self, Qw, groups, mapper, index=None, group=None, window=-1) -> np.ndarray:
        """Pruned log-sum-exp per query (see the module docstring); below EXACT_BELOW pairs, every kernel."""
        mapper = mapper or LocalMapper()
        if len(Qw) * self.n_kernels_ <= EXACT_BELOW:          # too small for pruning to pay: the exact sum
            self.last_bound_ = 0.0
            return self._exact(Qw, mapper, index, group, window)
        tau = self._tau()
        out = np.full(len(Qw), np.nan)
        kern = self._kernels(mapper)
        try:
            reach = math.sqrt(2.0 * tau + NEAR * NEAR)
            # wide groups are split first: their candidates are fewer, and the tasks more even
            level1 = _tight_groups(Qw, groups, LEVEL1 * reach, min_size=64)
            while level1:
                # a task takes a batch of groups: it chooses their candidates (one product of the kernels
                # with the batch's centres) and evaluates them, so only queries and values travel
                per = max(GROUPS_PER_TASK, -(-len(level1) // MAX_TASKS))     # from the data alone: deterministic
                batches = [level1[a:a + per] for a in range(0, len(level1), per)]
                # the batches with the most queries first, so that the last tasks to run are small ones
                batches.sort(key=lambda b: -sum(len(m) for m in b))          # stable: deterministic
                level1 = [m for b in batches for m in b]                       # the order the results come in
                items = [[(Qw[m], None if index is None else index[m]) for m in b] for b in batches]
                results = mapper.map(_batch_task, items, kernels=kern, n_kernels=self.n_kernels_, reach=reach,
                                     tau=tau, group=group, window=window)
                redo = []
                for m, (values, ok) in zip(level1, (r for rs in results for r in rs)):
                    out[m[ok]] = values[ok]
                    if not ok.all():
                        redo.append(m[~ok])
                # queries whose nearest candidate was too far: look twice as far, each on its own
                level1 = [np.array([q]) for r in redo for q in r]
                reach *= 2.0
        finally:
            mapper.release(kern)
        self.last_bound_ = float(self.tolerance) if self.tolerance > 0 else 0.0
        return out

    def log_pdf(self, Q: np.ndarray, groups: np.ndarray | None = None, mapper=None) -> np.ndarray:
        """``log P(q)`` for query rows ``Q`` (n, d), within ``tolerance`` nats (0: exact).

        ``groups`` (n,) puts nearby queries together (any labels; default:
        one group per block of queries in the given order), which is what
        lets far kernels be skipped.  ``mapper`` runs the tasks
        (:mod:`mimic.ops.parallel`; default: threads of this process).
        """
        self._check()
        Qw = np.asarray(Q, dtype=np.float64) / self.bandwidth_
        if groups is None:
            groups = np.arange(len(Qw)) // 256
        return self._finish(self._pruned(Qw, np.asarray(groups), mapper))

    def log_pdf_excluding(self, index: np.ndarray, group: np.ndarray, window: int,
                          query_groups: np.ndarray | None = None, mapper=None) -> np.ndarray:
        """``log P`` at data points, leaving out kernels of the point's own pass.

        For data point ``i`` the kernels ``j`` with ``group[j] == group[i]``
        and ``|j - i| <= window`` (the same clip, nearby in time) are skipped.
        With ``window < 0`` nothing is excluded.  ``query_groups`` and
        ``mapper`` as in :meth:`log_pdf` (the cut points' clusters are a good
        choice of groups).
        """
        self._check()
        index = np.asarray(index, dtype=np.int64)
        group = np.asarray(group)
        if len(index) and (index.min() < 0 or index.max() >= self.n_kernels_):
            raise MimicError("query indices out of range")
        if window >= 0 and self.n_kernels_ <= 2 * window + 1 and np.unique(group).size == 1:
            raise MimicError("every kernel belongs to the queried point's own pass: nothing to compare with")
        if query_groups is None:
            query_groups = np.arange(len(index)) // 256
        if window < 0:
            return self._finish(self._pruned(self.white_[index], np.asarray(query_groups), mapper))
        return self._finish(self._pruned(self.white_[index], np.asarray(query_groups), mapper, index, group, window))


# --------------------------------------------------------------------------- tasks

def _kernel_table(Y: np.ndarray, bandwidth: np.ndarray) -> tuple[np.ndarray, float]:
    """The whitened kernels, each row augmented with ``-‖w‖²/2`` (one product then gives ``q·w − ‖w‖²/2``),
    and a margin over float64 rounding for the candidates' comparison."""
    n, d = Y.shape
    aug = np.empty((n, d + 1))
    np.divide(np.asarray(Y, dtype=np.float64), bandwidth, out=aug[:, :d])
    aug[:, d] = -0.5 * np.einsum("ij,ij->i", aug[:, :d], aug[:, :d])
    return aug, 1e-9 * (1.0 - 2.0 * float(aug[:, d].min()))


def _rows(width: int) -> int:
    """Rows per block so that a block of products with ``width`` columns takes about _BLOCK_BYTES."""
    return max(1, min(4096, _BLOCK_BYTES // (8 * max(width, 1))))


def _lse_block(Qw: np.ndarray, K: np.ndarray, cols=None, index=None, group=None, window: int = -1,
               floor: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``(log Σ_j exp(-‖q - k_j‖²/2), min_j ‖q - k_j‖²)`` for a block of whitened queries.

    ``K`` holds the kernels augmented with ``-‖k‖²/2`` (:attr:`PoseDensity.aug_`);
    ``cols`` (sorted kernel indices) chooses some of them, gathered a tile at a
    time into one buffer so that the product reads them from cache (default:
    every row of ``K``).  The kernels are taken in tiles of columns (a tile of
    exponents is about ``_TILE_BYTES``, so it stays in cache through the
    passes over it), with an online log-sum-exp: per query the largest
    exponent so far ``m`` and the sum of ``exp(t − m)``, rescaled when ``m``
    grows.  The exponents come from one float64 product per tile,
    ``t = q·k − ‖k‖²/2 = −‖q − k‖²/2 + ‖q‖²/2`` (the augmented column folds
    the kernels' norms into the product; the row's ``‖q‖²/2`` is the same
    for every kernel, so it is taken off the result only).  With ``floor``,
    exponents below ``m + EXP_FLOOR`` are raised to it: such a term is below
    ``e^EXP_FLOOR`` of the largest (at most ``N e^-500`` together, far under
    float64 rounding), and ``exp`` of an argument below −512 costs about 1.5×
    (the C library's slow path), one that underflows to subnormals about
    40×.  Callers that know every exponent is above the floor (the pruned
    path's subgroups, by their geometry) skip that pass.  Kernels of a
    query's own pass (``index``, ``group``, ``window``) are left out: their
    exponents are −inf (raised to the floor where it applies, which adds at
    most ``e^-500`` of the largest term each).
    """
    nq, width = Qw.shape
    m = np.full(nq, -np.inf)
    s = np.zeros(nq)
    A = np.empty((nq, width + 1))
    A[:, :width] = Qw
    A[:, width] = 1.0
    n = len(K) if cols is None else len(cols)
    # a tile's exponents (nq × kt) and, when gathered, its kernels (kt × (d + 1)) each about _TILE_BYTES
    kt = max(64, _TILE_BYTES // (8 * max(nq, width + 1)))
    buf = None if cols is None else np.empty((min(kt, n), width + 1))
    for c0 in range(0, n, kt):
        if cols is None:
            tile, idx = K[c0:c0 + kt], None
        else:
            idx = cols[c0:c0 + kt]
            tile = np.take(K, idx, axis=0, out=buf[:len(idx)], mode="clip")    # (clip: unbuffered; idx is valid)
        t = A @ tile.T
        if index is not None:
            _exclude(t, index, np.arange(c0, c0 + len(tile)) if idx is None else idx, group, window)
        high = np.maximum(m, t.max(axis=1))
        ref = np.where(np.isfinite(high), high, 0.0)          # rows with every kernel left out so far
        s *= np.exp(m - ref)
        t -= ref[:, None]
        if floor:
            np.maximum(t, EXP_FLOOR, out=t)
        np.exp(t, out=t)
        s += t.sum(axis=1)
        m = high
    half = 0.5 * np.einsum("ij,ij->i", Qw, Qw)
    full = np.maximum(2.0 * (half - m), 0.0)                 # the smallest squared distance itself
    with np.errstate(divide="ignore"):
        lse = np.log(s) + m - half
    return lse, full


def _exact_task(item, kernels, group, window) -> np.ndarray:
    """Log-sum-exp over every kernel for one block of whitened queries."""
    Qw, index = item
    aug, _ = kernels
    return _lse_block(Qw, aug, None, index, group, window)[0]


def _candidates(kernels, centres: np.ndarray, lim2: np.ndarray) -> list[np.ndarray]:
    """The kernels within ``sqrt(lim2[g])`` of each centre ``g`` (sorted indices), block by block."""
    aug, margin = kernels
    step = _rows(len(centres))
    cc = np.einsum("ij,ij->i", centres, centres)
    # ‖k‖² − 2 c·k < lim² − ‖c‖² (+ a margin over float64 rounding), i.e. c·k − ‖k‖²/2 above half its
    # negative: one product with the augmented kernels and one comparison
    limit = (-0.5 * (lim2 + margin - cc))[:, None]
    B = np.empty((len(centres), centres.shape[1] + 1))
    B[:, :-1] = centres
    B[:, -1] = 1.0
    parts = [[] for _ in centres]
    for a in range(0, len(aug), step):
        t = B @ aug[a:a + step].T
        inside = t > limit
        for g in range(len(centres)):               # row by row: several times faster than a 2-D nonzero
            parts[g].append(np.flatnonzero(inside[g]) + a)
    return [np.concatenate(p) for p in parts]


def _batch_task(batch, kernels, n_kernels: int, reach: float, tau: float, group, window) -> list:
    """A batch of query groups ``[(Qw, index), ...]``: each group split into tight subgroups, the
    candidates of every subgroup of the batch chosen by one product of the kernels with their centres
    (the kernels within the subgroup's radius plus ``reach`` of its centre), then each subgroup
    evaluated against its own.

    Returns ``(values, ok)`` per group: the log-sum-exp of each query, and whether it is certified
    (every kernel within ``√(d₁² + 2τ)`` was a candidate).
    """
    subs = [_tight_groups(Qw, np.zeros(len(Qw)), SUBGROUP * reach) for Qw, _ in batch]
    centres, rad = [], []
    for (Qw, _), ss in zip(batch, subs):
        for rows in ss:
            P = Qw[rows]
            centres.append(P.mean(axis=0))
            rad.append(_radius(P, centres[-1]))
    lim = np.array(rad) + reach
    cands = iter(_candidates(kernels, np.stack(centres), lim ** 2))
    # no exponent of a subgroup can be below −(2ρ + reach)²/2 (a query within ρ of the centre, a
    # candidate within ρ + reach of it): where that is above EXP_FLOOR, the floor's pass is skipped
    floors = iter(0.5 * (np.array(rad) + lim) ** 2 >= -EXP_FLOOR)
    out = []
    for (Qw, index), ss in zip(batch, subs):
        values, ok = np.full(len(Qw), np.nan), np.zeros(len(Qw), dtype=bool)
        for rows_all in ss:
            _subgroup_values(Qw, index, rows_all, next(cands), kernels, n_kernels, reach, tau, group, window,
                             values, ok, next(floors))
        out.append((values, ok))
    return out


def _subgroup_values(Qw, index, rows_all, cols, kernels, n_kernels: int, reach: float, tau: float, group,
                     window, values, ok, floor: bool = True) -> None:
    """The queries ``rows_all`` of a group against their candidate kernels ``cols``: into ``values`` and
    ``ok`` (certified: the nearest candidate is near enough that every kernel within its ``√(d₁² + 2τ)``
    is a candidate)."""
    if cols.size == 0:
        return
    aug, _ = kernels
    every = cols.size == n_kernels               # nothing left out: the sum is exact as it is
    for a in range(0, rows_all.size, EXACT_ROWS):
        rows = rows_all[a:a + EXACT_ROWS]
        lse, d1 = _lse_block(Qw[rows], aug, cols, None if index is None else index[rows], group, window, floor)
        good = every | (np.sqrt(d1 + 2.0 * tau) <= reach)
        values[rows[good]] = lse[good]
        ok[rows] = good


def _radius(P: np.ndarray, c: np.ndarray) -> float:
    return float(np.sqrt(((P - c) ** 2).sum(axis=1).max()))


def _tight_groups(Qw: np.ndarray, groups: np.ndarray, max_radius: float, min_size: int = 4) -> list[np.ndarray]:
    """The given groups of queries, split at the median of their widest axis until each lies within
    ``max_radius`` of its mean (or has at most ``min_size`` queries): a tight group needs few kernels."""
    _, inv = np.unique(groups, return_inverse=True)
    todo = [np.flatnonzero(inv == g) for g in range(inv.max() + 1)] if len(inv) else []
    out = []
    while todo:
        m = todo.pop()
        P = Qw[m]
        if len(m) <= min_size or np.sqrt(((P - P.mean(axis=0)) ** 2).sum(axis=1).max()) <= max_radius:
            out.append(m)
            continue
        dim = int(np.argmax(P.max(axis=0) - P.min(axis=0)))
        order = np.argsort(P[:, dim], kind="stable")
        half = len(m) // 2
        todo += [m[order[half:]], m[order[:half]]]
    return out


def _exclude(t: np.ndarray, rows_index: np.ndarray, cols: np.ndarray, group: np.ndarray, window: int) -> None:
    """Set to -inf the exponents from data point ``rows_index[r]`` to kernels of its own pass.

    ``cols`` are the (sorted) kernel indices of the columns of ``t``.
    """
    if window < 0:
        return
    lo = np.searchsorted(cols, rows_index - window, side="left")
    hi = np.searchsorted(cols, rows_index + window, side="right")
    for r in range(len(rows_index)):
        a, b = lo[r], hi[r]
        if b > a:
            same = group[cols[a:b]] == group[rows_index[r]]
            t[r, a:b][same] = -np.inf
