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
