"""A fit on a Dask LocalCluster gives the same model as the serial fit (same seed)."""
import numpy as np
import pytest

distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed")

from mimic import MotionModel  # noqa: E402
from mimic.demo import demo_frames, demo_paths  # noqa: E402
from mimic.modelfile import ARRAYS  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def client():
    from mimic.distributed import connect

    c = connect("local:2")
    yield c
    cluster = c.cluster
    c.close()
    cluster.close()


def same_model(a: MotionModel, b: MotionModel) -> None:
    for spec in ARRAYS:
        x, y = a, b
        for part in spec.attr.split("."):
            x, y = getattr(x, part), getattr(y, part)
        if x is None or y is None:
            assert x is None and y is None, spec.key
            continue
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=spec.key)
    assert a.segmentation_.theta == b.segmentation_.theta
    assert a.segmentation_.report["tries"] == b.segmentation_.report["tries"]


def test_bundled_walks_on_a_local_cluster_equal_the_serial_fit(client):
    fs = demo_frames()
    serial = MotionModel(seed=3).fit(fs)
    on_dask = MotionModel(seed=3).fit(fs, client=client)
    same_model(serial, on_dask)
    t1 = serial.synthesize(20, [(5.0, "joy")], seed=1)
    t2 = on_dask.synthesize(20, [(5.0, "joy")], seed=1)
    np.testing.assert_array_equal(t1.pos, t2.pos)
    # the fit leaves nothing it built on the workers
    assert all(t == [] for t in client.run(_built_tokens).values())


def test_workers_read_their_own_files(client):
    from mimic.distributed import read_inputs

    paths, labels = demo_paths()
    fs = read_inputs(paths, client, labels_csv=labels)
    local = demo_frames()
    assert fs.n_frames == local.n_frames and fs.label_names == local.label_names
    np.testing.assert_array_equal(fs.labels, local.labels)
    same_model(MotionModel(seed=2).fit(local), MotionModel(seed=2).fit(fs, client=client))


def _trim_threshold():
    import os

    return os.environ.get("MALLOC_TRIM_THRESHOLD_")


def test_local_workers_keep_glibc_default_malloc_trim(client):
    # Dask would set MALLOC_TRIM_THRESHOLD_ in every worker, which fixes glibc's mmap threshold and makes
    # each large temporary a fresh mapping (the PDF stage ran 1.35x as long)
    assert set(client.run(_trim_threshold).values()) == {None}


def test_a_million_tiled_frames_on_a_local_cluster_equal_the_serial_fit(client):
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "bench_scale", Path(__file__).resolve().parents[1] / "benchmarks" / "bench_scale.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    fs, _ = bench.build_frameset(1_000_000, 0.02)        # the benchmark's synthetic-from-real frames
    serial = MotionModel().fit(fs)
    same_model(serial, MotionModel().fit(fs, client=client))


def _layout(value):
    """Where a task's arrays live: numpy-owned, and their addresses' remainders mod 64."""
    arrays = [value] if isinstance(value, np.ndarray) else [v for v in value if isinstance(v, np.ndarray)]
    return [(bool(a.flags.owndata), a.ctypes.data % 64) for a in arrays]


def test_every_worker_holds_shared_values_and_moved_blocks_in_numpy_memory(client):
    """A broadcast reaches one worker from the client and the others from a worker; a task may fetch a
    row block from another worker.  Wherever a task runs, what it reads is numpy's own aligned memory
    (a view into a received buffer sat at any offset, e.g. 20 bytes past a cache line, and gathers from
    it were many times slower), and it sees the bare value, not the wrapper."""
    from mimic.distributed import DaskMapper

    mapper = DaskMapper(client)
    workers = sorted(client.scheduler_info()["workers"])
    value = (np.arange(3_000_000, dtype=np.float64).reshape(-1, 25), 0.5)
    shared = mapper.share(value)
    blocks = mapper.blocks_of(np.ones((40_000, 30)))
    for w in workers:
        seen = client.submit(_call_layout, shared, pure=False, workers=[w], allow_other_workers=False).result()
        assert seen and all(own and off % 16 == 0 for own, off in seen), (w, seen)
        for fut in blocks.blocks:                  # each block, fetched from wherever it was scattered
            got = client.submit(_call_layout, fut, pure=False, workers=[w], allow_other_workers=False).result()
            assert all(own and off % 16 == 0 for own, off in got), (w, got)
    out = mapper.map(_sum_task, [0, 1], kernels=shared)
    assert out == [float(value[0].sum()) + 0.5] * 2                # tasks of map see the bare tuple
    assert np.array_equal(mapper.gather(blocks.blocks[0]), np.ones((blocks.rows[0], 30)))


def _call_layout(x):
    from mimic.distributed import _bare

    return _layout(_bare(x))


def _sum_task(item, kernels):
    arr, extra = kernels
    return float(arr.sum()) + extra


def test_a_shared_value_arrives_as_arrays_numpy_allocated():
    """What a worker unpickles from DaskMapper.share is a copy in numpy's own memory, not a view of the
    buffers it arrived in (large gathers from those were 3-50x slower: no transparent huge pages)."""
    import pickle

    from mimic.distributed import _bare, _OwnCopy

    x = (np.arange(200_000, dtype=np.float64).reshape(-1, 4), {"b": np.ones(3)}, [np.zeros(2, np.int32)], "s")
    bufs = []
    data = pickle.dumps(_OwnCopy(x), protocol=5, buffer_callback=bufs.append)
    assert bufs                                            # the arrays travel out of band, as Dask sends them
    raw = [np.frombuffer(b.raw(), dtype=np.uint8) for b in bufs]
    held = pickle.loads(data, buffers=bufs)
    assert type(held) is _OwnCopy                          # the worker keeps the wrapper: passed on, it copies again
    y = _bare(held)
    assert type(y) is tuple and y[3] == "s" and type(y[1]) is dict and type(y[2]) is list
    for a, b in ((x[0], y[0]), (x[1]["b"], y[1]["b"]), (x[2][0], y[2][0])):
        assert np.array_equal(a, b) and a.dtype == b.dtype and b.flags.owndata
        assert not any(np.shares_memory(b, r) for r in raw)


_BUILDS = []        # on each worker: one entry per build of _shape_plus there


def _shape_plus(source, extra):
    _BUILDS.append(1)
    return (np.asarray(source, dtype=np.float64) * 2.0, extra)


def _builds_here():
    return len(_BUILDS)


def _built_view(item, kernels):
    arr, extra = kernels
    return float(arr.sum()) + extra


def _built_tokens():
    from mimic.distributed import _BUILT

    return sorted(_BUILT)


def _ran_here(item, kernels):
    from distributed import get_worker

    return get_worker().address


def test_a_built_value_is_made_by_each_worker_from_the_shared_source_once_and_released(client):
    """share_built sends the source once (a second share of the same object is free) and each worker
    builds the value itself, once for all its tasks; release() drops it from every worker."""
    from mimic.distributed import DaskMapper

    mapper = DaskMapper(client)
    src = np.arange(60_000, dtype=np.float32).reshape(-1, 6)
    first = mapper.share(src)
    sent = mapper.traffic["sent"]
    assert mapper.share(src) is first and mapper.traffic["sent"] == sent          # not sent again
    ref = mapper.share_built(_shape_plus, src, 0.25)
    assert mapper.traffic["sent"] == sent                                         # the source was there
    before = client.run(_builds_here)
    out = mapper.map(_built_view, range(40), kernels=ref)
    assert set(out) == {float(src.astype(np.float64).sum()) * 2.0 + 0.25}
    ran = set(mapper.map(_ran_here, range(40), kernels=ref))
    after = client.run(_builds_here)
    # one build on every worker that ran tasks, none elsewhere, however many tasks it ran
    assert {w: after[w] - before[w] for w in after} == {w: int(w in ran) for w in after}
    tokens = client.run(_built_tokens)
    assert all(t == [ref.token] for w, t in tokens.items() if w in ran)
    mapper.release(ref)
    assert all(t == [] for t in client.run(_built_tokens).values())
    mapper.forget()
    assert mapper.share(src) is not first                                         # sent anew after forget()


def _mark(item, path):
    import pathlib

    pathlib.Path(f"{path}.{item}").write_text("done")
    return item


def test_submitted_tasks_run_before_their_result_is_asked_for(client, tmp_path):
    import time

    from mimic.distributed import DaskMapper
    from mimic.ops.parallel import LocalMapper

    base = str(tmp_path / "mark")
    pending = DaskMapper(client).submit(_mark, [0, 1, 2], path=base)
    deadline = time.monotonic() + 120                    # a liveness bound, not a speed test
    while not all((tmp_path / f"mark.{i}").exists() for i in range(3)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert all((tmp_path / f"mark.{i}").exists() for i in range(3))     # done before .result() was asked
    assert pending.result() == [0, 1, 2] and pending.result() is pending.result()
    assert LocalMapper().submit(_mark, [3], path=base).result() == [3]


def test_scattered_frames_keep_each_run_of_blocks_on_one_worker(client):
    """A task of map_blocks takes a run of consecutive blocks: they are placed together, so the PCA's
    passes read them where they lie instead of moving half of them between workers each pass."""
    from mimic.distributed import DaskMapper
    from mimic.ops.parallel import run_bounds

    X = np.ones((300_000, 4), dtype=np.float32)
    blocks = DaskMapper(client).blocks_of(X, starts=[0, 70_000, 150_001])
    where = client.who_has(blocks.blocks)
    runs = run_bounds(blocks.rows)
    assert len(runs) > 2
    holders = [{w for f in blocks.blocks[a:b] for w in where[f.key]} for a, b in runs]
    assert all(len(h) == 1 for h in holders)
    assert len(set.union(*holders)) == len(client.scheduler_info()["workers"])


def test_a_video_on_a_local_cluster_equals_the_serial_fit_of_the_video_read_lazily(client):
    """Wide frames on the workers get the randomized out-of-core PCA, as lazily read frames do in one
    process (frames in memory get the exact Gram PCA instead: docs/scale.md says so)."""
    from pathlib import Path

    from mimic.distributed import read_inputs
    from mimic.formats.video import read_video_lazily

    clip = Path(__file__).resolve().parents[1] / "src" / "mimic" / "data" / "video" / "water_stream_mdn_cc0.webm"
    lazy = MotionModel(seed=0, medoids=2).fit(read_video_lazily(clip, size=(24, 16)))
    on_dask = MotionModel(seed=0, medoids=2).fit(read_inputs([clip], client, size=(24, 16)), client=client)
    same_model(lazy, on_dask)


def _serve(reply: bytes):
    """A TCP server on a free port that answers every connection with ``reply`` (b"": says nothing)."""
    import socket
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    held = []

    def run():
        while True:
            try:
                conn, _ = srv.accept()
            except OSError:
                return
            held.append(conn)
            if reply:
                conn.sendall(reply)

    threading.Thread(target=run, daemon=True).start()
    return srv, f"tcp://127.0.0.1:{srv.getsockname()[1]}"


@pytest.mark.parametrize("reply", [b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" * 50, b""],
                         ids=["answers-other-bytes", "says-nothing"])
def test_an_address_that_is_not_a_dask_scheduler_is_one_clear_error(reply, monkeypatch):
    """A web server or the dashboard's port accepted the connection: the client waited forever, or read
    the reply as a length and tried to allocate exabytes (a traceback)."""
    import mimic.distributed as D
    from mimic.errors import MimicError

    monkeypatch.setattr(D, "CONNECT_S", 2)
    srv, address = _serve(reply)
    try:
        with pytest.raises(MimicError, match="Dask scheduler") as err:
            D.connect(address)
        assert "\n" not in str(err.value)
    finally:
        srv.close()


def test_local_workers_ignore_ctrl_c_once_started():
    """The terminal sends Ctrl-C to the whole process group: the workers leave it to the fitting process
    (which stops them) instead of each printing a traceback."""
    import signal

    from mimic._dask_worker import dask_setup

    old = signal.getsignal(signal.SIGINT)
    try:
        dask_setup(None)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, old)


def _sigint_ignored_here():
    import signal

    return signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def test_local_cluster_workers_are_started_ignoring_ctrl_c(client):
    assert set(client.run(_sigint_ignored_here).values()) == {True}
