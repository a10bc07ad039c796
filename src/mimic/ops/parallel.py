"""Where a stage's independent tasks run: this process (threads) or a cluster (see mimic.distributed).

A *mapper* has these methods (and one attribute):

``share(x)``
    Make ``x`` available to every task (here: ``x`` itself; on a cluster:
    one copy per worker, sent once).
``map(fn, items, **shared) -> list``
    ``[fn(item, **shared) for item in items]``, in order.  ``fn`` is a
    module-level function (a cluster ships it to its workers by name).
``submit(fn, items, **shared) -> Pending``
    The same tasks, started now; ``.result()`` is :meth:`map`'s list (here
    the tasks run when it is asked for; a cluster runs them meanwhile, so
    the caller's own work overlaps its workers').
``share_built(build, source, *args, local=None)``
    ``build(source, *args)`` made available to every task, built where the
    tasks run from a ``source`` already shared (here: ``local`` if given,
    the value already at hand; on a cluster each worker builds its own copy
    instead of receiving one).  ``release(value)`` lets it go.
``forget()``
    Let go of everything ``share`` has sent (a cluster keeps it until then,
    so that sharing the same object again sends nothing; the fit calls this
    when it ends).
``gather(x)``
    A shared or returned value, fetched (here: ``x`` itself).
``blocks_of(X, starts) -> RowBlocks``
    Frames as row blocks of at most :data:`BLOCK_ROWS` rows that never
    cross a clip start (here: views; on a cluster: blocks on the workers).
``on_task``
    None, or ``callable(done, total)`` told as each task of a :meth:`map`
    completes (the model sets it per stage to report progress; it never
    changes what is computed).

Stages take a mapper instead of a thread pool or a Dask client, so the
same code runs on one machine and on many, and gives the same result: each
task computes the same thing on the same block, and results are combined
in the order of ``items``.

:class:`LocalMapper` runs tasks on a thread pool with BLAS limited to one
thread per task: the tasks' products are thin (tens of columns), and on a
few shared cores threaded BLAS made such products several times slower
than one thread each (docs/benchmarks.md).
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

__all__ = ["LocalMapper", "Pending", "RowBlocks", "default_jobs", "map_blocks", "map_runs", "run_bounds", "BLOCK_ROWS", "RUN_ROWS"]

#: Frames per row block: a float64 copy of a block of 4096 features is 268 MB.
BLOCK_ROWS = 8192
#: Rows per task of :func:`map_blocks`: consecutive blocks are taken together until they hold this many
#: (blocks never cross a clip, so short clips make many small blocks, and a task costs a cluster about 1 ms).
RUN_ROWS = 1 << 16


def default_jobs() -> int:
    """The CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


class LocalMapper:
    """Tasks on ``n_jobs`` threads of this process, each with single-threaded BLAS."""

    def __init__(self, n_jobs: int | None = None, on_task=None):
        self.n_jobs = max(1, int(n_jobs or default_jobs()))
        #: None or ``callable(done, total)``, told as each task of :meth:`map` completes
        self.on_task = on_task

    def share(self, x):
        """A value every task of the next :meth:`map` will read (here, as it is: threads share memory)."""
        return x

    def blocks_of(self, X: np.ndarray, starts=None) -> "RowBlocks":
        """Frames as row blocks that never cross ``starts`` (clip starts); here, views of ``X``."""
        return X if isinstance(X, RowBlocks) else RowBlocks.of(np.asarray(X), starts=starts)

    def gather(self, x):
        """A shared or returned value, here (the identity; on a cluster it fetches it)."""
        return x

    def share_built(self, build, source, *args, local=None):
        """``build(source, *args)`` for every task of the next maps (here ``local`` when given: the caller
        has it already)."""
        return local if local is not None else build(source, *args)

    def release(self, value) -> None:
        """A value of :meth:`share_built` no longer needed (nothing to do here)."""

    def forget(self) -> None:
        """Let go of what :meth:`share` has shared (nothing to do here)."""

    def submit(self, fn, items, **shared) -> "Pending":
        """:meth:`map`, run when its result is asked for (threads have no spare cores to overlap with)."""
        items = list(items)
        return Pending(lambda: self.map(fn, items, **shared))

    def map(self, fn, items, **shared) -> list:
        """``[fn(item, **shared) for item in items]``, run on threads (single-threaded BLAS in each task)."""
        from threadpoolctl import threadpool_limits

        items = list(items)
        tick, n = self.on_task, len(items)
        out = []
        if tick is not None:
            tick(0, n)
        if self.n_jobs == 1 or n <= 1:
            with threadpool_limits(1):
                for it in items:
                    out.append(fn(it, **shared))
                    if tick is not None:
                        tick(len(out), n)
            return out
        pool = ThreadPoolExecutor(self.n_jobs)
        try:
            with threadpool_limits(1):
                for r in pool.map(lambda it: fn(it, **shared), items):     # in order, as each is ready
                    out.append(r)
                    if tick is not None:
                        tick(len(out), n)
            return out
        finally:          # on Ctrl-C: drop the tasks not started yet instead of waiting for them
            pool.shutdown(wait=False, cancel_futures=True)


class Pending:
    """Tasks started by a mapper's ``submit``: :meth:`result` is their results in order (computed once)."""

    def __init__(self, get):
        self._get, self._done, self._value = get, False, None

    def result(self) -> list:
        """The tasks' results, in order (waited for, or computed, the first time)."""
        if not self._done:
            self._value, self._done, self._get = self._get(), True, None
        return self._value


class RowBlocks:
    """Frames as consecutive row blocks: ``blocks`` (arrays here, or handles a mapper resolves),
    ``rows`` (frames per block) and ``n_features``."""

    def __init__(self, blocks: list, rows: list[int], n_features: int):
        if len(blocks) != len(rows):
            raise ValueError("one row count per block is needed")
        self.blocks, self.rows, self.n_features = list(blocks), [int(r) for r in rows], int(n_features)

    @property
    def n_rows(self) -> int:
        """Rows of all blocks together."""
        return int(sum(self.rows))

    @classmethod
    def of(cls, X: np.ndarray, block_rows: int = BLOCK_ROWS, starts=None) -> "RowBlocks":
        """``X`` cut into blocks of at most ``block_rows`` rows, never across the given ``starts``."""
        if X.ndim != 2:
            raise ValueError(f"frames must be 2-D (n_frames, n_features), got shape {X.shape}")
        n = len(X)
        bounds = sorted({0, n, *(int(a) for a in (starts if starts is not None else []) if 0 < a < n)})
        cuts = [c for a, b in zip(bounds[:-1], bounds[1:]) for c in range(a, b, block_rows)] + [n]
        return cls([X[a:b] for a, b in zip(cuts[:-1], cuts[1:])], [b - a for a, b in zip(cuts[:-1], cuts[1:])],
                   X.shape[1])


def map_blocks(mapper, fn, blocks: "RowBlocks", combine: str, **shared) -> list:
    """``fn(block, **shared)`` for every row block, in tasks of consecutive blocks of about RUN_ROWS rows.

    Each task combines its blocks' results in block order: ``combine="sum"`` adds them, ``"concat"``
    concatenates them (rows).  Returns one result per task, in order.  The runs depend only on the
    blocks' row counts, so every mapper computes the same sums in the same order.
    """
    runs = run_bounds(blocks.rows)
    return map_runs(mapper, fn, [blocks.blocks[a:b] for a, b in runs], combine, **shared)


def run_bounds(rows) -> list[tuple[int, int]]:
    """The runs of :func:`map_blocks` over blocks of ``rows`` rows: ``(first, stop)`` block indices of
    consecutive blocks holding at least :data:`RUN_ROWS` rows together (the last run may hold fewer)."""
    bounds, total = [0], 0
    for k, r in enumerate(rows):
        total += r
        if total >= RUN_ROWS:
            bounds.append(k + 1)
            total = 0
    if bounds[-1] != len(rows):
        bounds.append(len(rows))
    return list(zip(bounds[:-1], bounds[1:]))


def map_runs(mapper, fn, runs: list, combine: str, **shared) -> list:
    """``fn(item, **shared)`` for every item of every run, one task per run, combined in item order.

    ``combine="sum"`` adds a run's results one at a time (a task holds one partial sum, whatever the
    run's length); ``"concat"`` concatenates them (rows).  Returns one result per run, in order.
    """
    return mapper.map(_run_task, runs, per_item=fn, combine=combine, **shared)


def _run_task(run, per_item, combine: str, **shared):
    """One task of :func:`map_runs`: ``per_item`` over a run, combined in order."""
    if combine == "concat":
        return np.concatenate([per_item(item, **shared) for item in run])
    out = None
    for item in run:
        r = per_item(item, **shared)
        if out is None:
            out = r
        else:
            out += r
    return out
