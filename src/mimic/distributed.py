"""Scale-out on a Dask cluster (``pip install "mimic-motion[dask]"``).

``MotionModel.fit(frames, client=...)`` and ``mimic fit ... --dask ADDRESS|local[:N]``
run the fit's independent tasks on the cluster's workers: the PCA's partial
sums and projections per row block, FasterPAM per candidate Nc, the
assignment of row blocks to medoids, the waypoints per cluster and the pose
PDF per group of cut points.  The cut-point graph, the Markov matrix and the
planner tables are global and small, so they are built on the client.

:class:`DaskMapper` is the cluster's mapper (the interface of
:mod:`mimic.ops.parallel`): large shared arrays are sent to each worker once
(``scatter(..., broadcast=True)``), tasks are module-level functions mapped
over lists, and results come back in order.  Every task computes exactly
what it computes in a serial fit, on the same blocks, and the client
combines the results in the same order, so a fit on a cluster gives the same
model as a serial fit with the same seed (tests/test_distributed.py).

:func:`read_inputs` lets the workers read their own files (shared storage):
the frames' features stay on the workers as row blocks; the client receives
only what the model keeps (labels, clip layout, the source payload).  See
docs/scale.md.
"""
from __future__ import annotations

import functools
import logging
import re
import threading
import uuid

import numpy as np

from .errors import MimicError
from .ops.parallel import BLOCK_ROWS, Pending, RowBlocks, run_bounds

__all__ = ["DaskMapper", "connect", "close", "read_inputs"]


def _distributed():
    try:
        import distributed
    except ImportError:
        raise MimicError("scale-out needs dask.distributed: pip install \"mimic-motion[dask]\"") from None
    return distributed


def connect(spec: str):
    """A Dask client for ``local``, ``local:N`` (a LocalCluster of N single-threaded workers) or a
    scheduler address (``tcp://host:8786``)."""
    distributed = _distributed()
    s = str(spec).strip()
    m = re.fullmatch(r"local(?::(\d+))?", s)
    if m:
        from .ops.parallel import default_jobs

        n = int(m.group(1)) if m.group(1) else default_jobs()
        if not 1 <= n <= 256:
            raise MimicError(f"--dask local:N needs 1 <= N <= 256, got {n}")
        # one thread per worker process: the tasks' BLAS is single-threaded too.  Dask sets the workers'
        # MALLOC_TRIM_THRESHOLD_ before they start, which fixes glibc's mmap threshold: every temporary
        # of more than 128 kB is then mapped and unmapped afresh, and the PDF at 1M frames took 1.35× as
        # long (docs/benchmarks.md).  The setting is dropped here, so the workers keep glibc's default.
        import dask

        # The scheduler's active memory manager is off too: every 2 s it drops the copies of a value no task
        # is waiting for down to one, so a broadcast (the pose space, which every stage's tasks read) was
        # left on one worker between stages, and the other worker fetched it again for each stage's tasks.
        # The worker processes ignore Ctrl-C once started (mimic._dask_worker, loaded as each starts): the
        # terminal sends it to every process of the group, and each worker printed its own traceback; this
        # process stops them when it handles the interrupt.  (Ignoring it from their first instruction on
        # would mean ignoring it here while they start, and a Ctrl-C then would be lost: a worker still
        # importing may print its traceback instead.)  Their logs are silenced below CRITICAL: a task's error
        # reaches this process as the exception, said in one line by the CLI.
        with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                              "distributed.scheduler.active-memory-manager.start": False}):
            cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                               dashboard_address=":0", silence_logs=logging.CRITICAL,
                                               preload=["mimic._dask_worker"],
                                               env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                                                    "MKL_NUM_THREADS": "1"})
        return distributed.Client(cluster)
    if not re.fullmatch(r"(tcp|tls|inproc|ucx)://\S+", s):
        raise MimicError(f"--dask must be local, local:N or a scheduler address like tcp://host:8786, got {spec!r}")
    # in a thread with a deadline of its own: something that accepts the connection but is not a Dask
    # scheduler (the dashboard's port, any web server) made the client wait forever, and one that sent
    # other bytes back made it try to allocate what they read as a length
    box: dict = {}

    def attempt() -> None:
        try:
            box["client"] = distributed.Client(s, timeout=f"{CONNECT_S}s")
        except BaseException as exc:            # handed over to the caller's thread, said there
            box["error"] = exc

    thread = threading.Thread(target=attempt, name="mimic-dask-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_S + 10)
    if thread.is_alive():
        raise MimicError(f"no Dask scheduler answered at {s} within {CONNECT_S + 10} s (is it the scheduler's "
                         "port, 8786 by default, and not the dashboard's?)")
    if "error" in box:
        exc = box["error"]
        if isinstance(exc, KeyboardInterrupt):
            raise exc
        if isinstance(exc, MemoryError):         # it read the other side's bytes as the length of a message
            what = "what answers there is not a Dask scheduler"
        else:
            what = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise MimicError(f"cannot reach a Dask scheduler at {s}: {what}") from None
    return box["client"]


#: Seconds a scheduler address has to answer (the Dask client's own timeout; the caller waits 10 s more).
CONNECT_S = 20


def close(client) -> None:
    """Close a client and, for a ``local`` cluster :func:`connect` started, the cluster too."""
    cluster = getattr(client, "cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()


class DaskMapper:
    """The mapper of :mod:`mimic.ops.parallel` on a Dask cluster.

    ``traffic`` counts the bytes the client sends (shared arrays once per
    worker, task arguments) and receives (task results), by
    ``dask.sizeof``: what moves over the network besides the workers' own
    reads of their files.  ``on_task``: as :class:`~mimic.ops.parallel.LocalMapper`'s.
    """

    def __init__(self, client, on_task=None):
        self.client = client
        self.traffic = {"sent": 0, "received": 0}
        self._shared = {}              # id(x) -> (x, future): what share() has sent
        #: None or ``callable(done, total)``, told as each task of :meth:`map` completes
        self.on_task = on_task

    def _size(self, x) -> int:
        from dask.sizeof import sizeof

        return 0 if type(x).__name__ == "Future" else int(sizeof(x))

    def share(self, x):
        """``x`` sent to every worker once (a future the tasks receive in its place).

        The same object shared again is not sent again, until :meth:`forget` (arrays are not changed
        once shared: the stages share their inputs, never a buffer they go on writing); values a
        :meth:`map` shares for its tasks are not kept so.  Each worker keeps its arrays in memory numpy
        allocated itself (:class:`_OwnCopy`), not in the buffers they arrived in.
        """
        if type(x).__name__ == "Future":
            return x
        held = self._shared.get(id(x))
        if held is not None and held[0] is x:
            return held[1]
        future = self._scatter(x)
        self._shared[id(x)] = (x, future)
        return future

    def _scatter(self, x):
        """``x`` sent to every worker (counted as sent once per worker)."""
        self.traffic["sent"] += self._size(x) * max(1, len(self._workers()))
        return self.client.scatter(_OwnCopy(x), broadcast=True, hash=False)

    def _workers(self) -> list[str]:
        # every worker's address (``scheduler_info()`` lists only the first few in some Dask versions)
        return sorted(self.client.nthreads())

    def forget(self) -> None:
        """Let go of everything :meth:`share` has sent (the fit calls this when it ends)."""
        self._shared.clear()

    def share_built(self, build, source, *args, local=None):
        """``build(source, *args)`` for the tasks of the next maps, built by each worker from ``source``
        (shared once, or already shared) instead of sent: the workers hold ``source`` already, and what
        is built from it may be larger (the PDF's float64 kernels from the float32 pose space).  Each
        worker builds it once, at its first task that needs it, and keeps it until :meth:`release`."""
        return _BuiltRef(uuid.uuid4().hex, build, self.share(source), args)

    def release(self, value) -> None:
        """Let the workers drop a value of :meth:`share_built`."""
        if isinstance(value, _BuiltRef):
            self.client.run(_forget_built, value.token)

    def gather(self, x):
        """The value of a future (or of a list of futures), fetched from the workers."""
        return _bare(self.client.gather(x))

    def blocks_of(self, X, starts=None) -> RowBlocks:
        """Frames as row blocks held by the workers (an array is split and scattered; RowBlocks pass as they are)."""
        if isinstance(X, RowBlocks):
            return X
        local = RowBlocks.of(np.asarray(X), starts=starts)
        self.traffic["sent"] += sum(b.nbytes for b in local.blocks)
        # the blocks of one task's run go to one worker (the runs in turn to each), so that a task finds
        # its blocks where it runs instead of fetching half of them from another worker in every pass
        workers = self._workers()
        futures = []
        for i, (a, b) in enumerate(run_bounds(local.rows)):
            futures += self.client.scatter([_OwnCopy(x) for x in local.blocks[a:b]], hash=False,
                                           workers=[workers[i % len(workers)]] if workers else None)
        return RowBlocks(futures, local.rows, local.n_features)

    def map(self, fn, items, **shared) -> list:
        """``[fn(item, **shared) for item in items]`` as tasks on the workers, results in order."""
        return self.submit(fn, items, **shared).result()

    def submit(self, fn, items, **shared) -> Pending:
        """The tasks of :meth:`map`, started now; ``.result()`` waits for them (in order)."""
        items = list(items)
        if not items:
            return Pending(list)
        self.traffic["sent"] += sum(self._size(it) for it in items)
        # values of more than 64 kB given to every task (arrays, or tuples holding them) go to each
        # worker once, not once per task
        shared = {k: (self._scatter(v) if not isinstance(v, _BuiltRef) and self._size(v) > 64 << 10 else v)
                  for k, v in shared.items()}
        # a value built on the workers travels as its recipe, with its source's future beside it
        for k, v in list(shared.items()):
            if isinstance(v, _BuiltRef):
                shared[k] = _Built(v.token, v.build, v.args)
                shared[_SOURCE + k] = v.source
        # (the key names the stage's function, not the unwrapping around it, on the dashboard)
        futures = self.client.map(functools.partial(_call, fn), items, pure=False,
                                  key=getattr(fn, "__name__", "task"), **shared)

        def result():
            try:
                if self.on_task is not None:
                    from distributed import as_completed

                    self.on_task(0, len(futures))
                    for done, _ in enumerate(as_completed(futures), 1):
                        self.on_task(done, len(futures))
                out = self.client.gather(futures)
            except BaseException:
                # a task failed (or Ctrl-C): the others are not left running, nor building values again
                self.client.cancel(futures)
                raise
            self.traffic["received"] += sum(self._size(r) for r in out)
            return out
        return Pending(result)


#: Prefix of the keyword that carries a built value's source to a task (see DaskMapper.submit).
_SOURCE = "_source_of_"


class _BuiltRef:
    """What :meth:`DaskMapper.share_built` returns: a recipe and the future of its source."""

    __slots__ = ("token", "build", "source", "args")

    def __init__(self, token, build, source, args):
        self.token, self.build, self.source, self.args = token, build, source, args


class _Built:
    """A recipe as a task receives it: the worker builds the value once (:func:`_built`)."""

    __slots__ = ("token", "build", "args")

    def __init__(self, token, build, args):
        self.token, self.build, self.args = token, build, args

    def __reduce__(self):
        return _Built, (self.token, self.build, self.args)


#: On a worker: values built from recipes, by token (at most _BUILT_KEPT, the oldest dropped first).
_BUILT: dict = {}
_BUILT_KEPT = 2
_BUILT_LOCK = threading.Lock()


def _built(recipe: _Built, source):
    with _BUILT_LOCK:
        value = _BUILT.get(recipe.token)
        if value is None:
            value = recipe.build(source, *recipe.args)
            while len(_BUILT) >= _BUILT_KEPT:
                _BUILT.pop(next(iter(_BUILT)))
            _BUILT[recipe.token] = value
        return value


def _forget_built(token: str) -> None:
    with _BUILT_LOCK:
        _BUILT.pop(token, None)


def _owned(value) -> "_OwnCopy":
    return _OwnCopy(_own(value))


def _leaves(x, leaf):
    """``x`` with ``leaf`` applied to it, or, where ``leaf`` leaves it as it is, to everything in it (in a
    plain tuple, list or dict, at any depth).  Other containers (named tuples, sets, objects) are leaves:
    tasks receive only these."""
    y = leaf(x)
    if y is not x:
        return y
    if isinstance(x, (tuple, list)):
        return type(x)(_leaves(v, leaf) for v in x)
    if isinstance(x, dict):
        return {k: _leaves(v, leaf) for k, v in x.items()}
    return x


def _bare(x):
    """``x`` with every :class:`_OwnCopy` in it replaced by its value."""
    return _leaves(x, lambda v: v.value if isinstance(v, _OwnCopy) else v)


def _call(fn, item, **shared):
    """One task of :meth:`DaskMapper.map`: ``fn`` on the bare values of what the worker holds (a built
    value from the worker's own copy, built from its source at the first task that needs it)."""
    sources = {k[len(_SOURCE):]: shared.pop(k) for k in [k for k in shared if k.startswith(_SOURCE)]}
    bare = {k: _built(v, _bare(sources[k])) if isinstance(v, _Built) else _bare(v) for k, v in shared.items()}
    return fn(_bare(item), **bare)


def _own(x):
    """``x`` with every numpy array in it copied by numpy."""
    return _leaves(x, lambda v: np.array(v, copy=True, order="K") if isinstance(v, np.ndarray) else v)


class _OwnCopy:
    """A value held on the workers that unpickles into a wrapper of :func:`_own` of itself.

    A worker receives arrays in the buffers its network layer allocated: in ordinary 4 kB pages, and
    at any offset in them (not even 8-byte aligned).  numpy's own allocator aligns its arrays and asks
    Linux for transparent huge pages (``madvise``), and the PDF's tasks gather rows all over the
    kernels: from the received buffer such gathers were 3–50× slower than from numpy's memory, and
    the PDF stage on ``local:2`` took 2.8× as long as in threads (docs/benchmarks.md).  The copy is
    made once per worker, when the value arrives.  The worker keeps the wrapper, not the bare value,
    so a value it passes on to another worker (a broadcast reaches one worker from the client and the
    others from it; a task may fetch a block from where it lives) is copied there too; tasks and
    :meth:`DaskMapper.gather` see the bare value (:func:`_bare`).
    """

    __slots__ = ("value",)

    def __init__(self, value):
        self.value = value

    def __reduce__(self):
        return _owned, (self.value,)

    def __sizeof__(self) -> int:
        from dask.sizeof import sizeof

        return int(sizeof(self.value))


# --------------------------------------------------------------------------- reading on the workers

def _read_task(path: str, options: dict):
    """Read one input on a worker: its frame set, with the features split off as row blocks."""
    from .formats.registry import adapter_for_path

    fs = adapter_for_path(path).read(path, **options)
    blocks = RowBlocks.of(fs.features, starts=fs.clip_starts)
    return fs, blocks.blocks


def _strip_features(part):
    fs, _ = part
    return fs.without_features()


def _nth_block(part, k: int):
    return _OwnCopy(part[1][k])


def read_inputs(paths, client, fps: float | None = None, labels_csv=None, **options):
    """:func:`mimic.formats.read_inputs` with every file read by a worker (the files must be on
    storage the workers share).  The features stay on the workers as row blocks of at most
    :data:`~mimic.ops.parallel.BLOCK_ROWS` rows; the returned FrameSet holds them as
    :class:`~mimic.ops.parallel.RowBlocks` of futures.
    """
    from pathlib import Path

    from .formats.labels import apply_label_ranges, read_label_ranges
    from .formats.registry import adapter_for_path
    from .frames import concat_clips

    paths = [Path(p) for p in paths]
    if not paths:
        raise MimicError("no input files given")
    names = [p.name for p in paths]
    if len(set(names)) != len(names):
        raise MimicError("two inputs share a file name; rename one so labels and clips stay unambiguous")
    kinds = {adapter_for_path(p).name for p in paths}
    if len(kinds) > 1:
        raise MimicError("all inputs must be of one format: " + ", ".join(sorted(kinds)))
    ad = adapter_for_path(paths[0])
    if options.get("reverse") or options.get("mirror") or (options.get("auto_labels") and hasattr(ad, "label_frames")):
        raise MimicError("--reverse, --mirror and --auto-labels of motion capture cannot be combined with --dask yet")
    opts = dict(options, fps=fps)
    parts = client.map(_read_task, [str(p) for p in paths], options=opts, pure=False)
    heads = client.gather(client.map(_strip_features, parts, pure=False))
    # one layout, and for BVH one rest skeleton and one rig reading: a part the adapter had to convert comes
    # back with features of its own (computed here, from the channels the head carries), sent to the cluster
    stripped = [h.features for h in heads]
    heads = ad.combine(heads)
    blocks, rows = [], []
    for part, head, old in zip(parts, heads, stripped):
        per = [min(BLOCK_ROWS, int(b) - x) for a, b in zip(head.clip_starts, head.clip_stops)
               for x in range(int(a), int(b), BLOCK_ROWS)]
        if head.features is old:
            blocks += [client.submit(_nth_block, part, k, pure=False) for k in range(len(per))]
        else:                             # placed as any frames the client holds are (DaskMapper.blocks_of)
            blocks += DaskMapper(client).blocks_of(head.features, head.clip_starts).blocks
        rows += per
    heads = [h.without_features() for h in heads]
    fs = concat_clips(heads)
    fs.features = RowBlocks(blocks, rows, heads[0].n_features)
    if labels_csv is not None:
        fs = apply_label_ranges(fs, read_label_ranges(labels_csv), names)
    return fs
