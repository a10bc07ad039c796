"""LocalMapper: results in order whatever runs them, and ``on_task`` told of every completed task."""
import numpy as np
import pytest

from mimic.ops.parallel import LocalMapper


def _square(x, offset=0):
    return x * x + offset


@pytest.mark.parametrize("n_jobs", [1, 2, 4])
def test_on_task_counts_every_task_and_the_results_do_not_change(n_jobs):
    items = list(range(23))
    ticks = []
    m = LocalMapper(n_jobs, on_task=lambda done, total: ticks.append((done, total)))
    assert m.map(_square, items, offset=1) == [_square(i, 1) for i in items]
    assert ticks == [(k, 23) for k in range(24)]                  # (0, n) first, then one per completed task
    assert LocalMapper(n_jobs).map(_square, items, offset=1) == [_square(i, 1) for i in items]


def test_on_task_sees_an_empty_map_and_a_failing_task_stops_the_count():
    ticks = []
    m = LocalMapper(2, on_task=lambda done, total: ticks.append((done, total)))
    assert m.map(_square, []) == [] and ticks == [(0, 0)]

    def boom(x):
        if x == 3:
            raise ValueError("task 3")
        return x

    ticks.clear()
    with pytest.raises(ValueError, match="task 3"):
        m.map(boom, range(6))
    assert ticks[:4] == [(0, 6), (1, 6), (2, 6), (3, 6)] and all(d <= 3 for d, _ in ticks)


def test_ticks_come_in_order_of_the_items_on_threads():
    done = []
    m = LocalMapper(3, on_task=lambda d, t: done.append(d))
    out = m.map(np.sqrt, [np.float64(i) for i in range(50)])
    assert done == sorted(done) and done[-1] == 50 and len(out) == 50


def test_submit_is_the_map_run_once_when_asked():
    from mimic.ops.parallel import LocalMapper

    calls = []

    def task(item, k):
        calls.append(item)
        return item * k

    pending = LocalMapper(n_jobs=1).submit(task, [1, 2, 3], k=2)
    assert calls == []                                   # threads have no spare cores: run when asked
    assert pending.result() == [2, 4, 6] and pending.result() == [2, 4, 6]
    assert calls == [1, 2, 3]


def test_share_built_here_is_the_local_value_or_built():
    from mimic.ops.parallel import LocalMapper

    m = LocalMapper()
    have = object()
    assert m.share_built(lambda s, a: (s, a), 1, 2, local=have) is have
    assert m.share_built(lambda s, a: (s, a), 1, 2) == (1, 2)
    m.release(have)


def test_run_bounds_cover_the_blocks_in_runs_of_at_least_run_rows():
    from mimic.ops.parallel import RUN_ROWS, run_bounds

    rows = [8192] * 20 + [100, 5000]
    runs = run_bounds(rows)
    assert runs[0][0] == 0 and runs[-1][1] == len(rows)
    assert all(b == c for (_, b), (c, _) in zip(runs[:-1], runs[1:]))
    assert all(sum(rows[a:b]) >= RUN_ROWS for a, b in runs[:-1])
    assert run_bounds([]) == []
