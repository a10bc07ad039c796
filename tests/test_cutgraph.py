"""mimic.cutgraph: subsequences, the live component and shortest routes, against hand cases and oracles."""
import itertools

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mimic.cutgraph import clip_index, label_hold, live_clusters, route_times, subsequences


def test_subsequences_never_cross_a_clip():
    # clips start at 0, 100, 250; cut points 10 40 90 | 120 | 260 300
    cf = np.array([10, 40, 90, 120, 260, 300])
    starts = np.array([0, 100, 250])
    assert clip_index(cf, starts).tolist() == [0, 0, 0, 1, 2, 2]
    assert subsequences(cf, starts).tolist() == [0, 1, 4]          # (10,40) (40,90) (260,300)
    assert subsequences(cf[:1], starts).size == 0


def test_live_component_is_the_strong_component_with_most_edges():
    # 0 ⇄ 1 (2 edges), 2 → 3 → 4 → 2 (3 edges), 4 → 5 (a dead end), 1 → 2
    src = [0, 1, 2, 3, 4, 4, 1]
    dst = [1, 0, 3, 4, 2, 5, 2]
    live, cyc = live_clusters(6, src, dst)
    assert cyc and live.tolist() == [False, False, True, True, True, False]
    live, cyc = live_clusters(3, [0, 1], [1, 2])                   # a chain: no cycle anywhere
    assert not cyc


def floyd_warshall(n, src, dst, w, goals):
    D = np.full((n, n), np.inf)
    np.fill_diagonal(D, 0.0)
    for a, b, x in zip(src, dst, w):
        D[a, b] = min(D[a, b], x)
    for k, i, j in itertools.product(range(n), repeat=3):
        D[i, j] = min(D[i, j], D[i, k] + D[k, j])
    return D[:, goals].min(axis=1)


@settings(max_examples=60, deadline=None)
@given(edges=st.lists(st.tuples(st.integers(0, 5), st.integers(0, 5), st.integers(1, 50)), max_size=25),
       goals=st.lists(st.integers(0, 5), min_size=1, max_size=3, unique=True))
def test_route_times_match_floyd_warshall(edges, goals):
    src = [e[0] for e in edges]
    dst = [e[1] for e in edges]
    w = [float(e[2]) for e in edges]
    np.testing.assert_allclose(route_times(6, src, dst, w, goals), floyd_warshall(6, src, dst, w, goals))


def test_label_hold_textbook():
    # label 0: 0 → 1 → 2 → 0 (a loop) and 2 → 3 (leaves it); label 1: 3 → 4 → 5 (a chain) and a self-loop 5 → 5
    src = [0, 1, 2, 2, 3, 4, 5]
    dst = [1, 2, 0, 3, 4, 5, 5]
    lab = [0, 0, 0, 0, 1, 1, 1]
    assert label_hold(6, src, dst, [0, 0, 0, 0, -1, -1, -1]) == 0.75           # 3 of label 0's 4 edges
    assert label_hold(6, src, dst, lab) == pytest.approx(1 / 3)                # label 1: only the self-loop
    assert label_hold(6, src, dst, [-1] * 7) == 1.0                             # no labels: nothing to hold


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 7).flatmap(lambda n: st.tuples(
    st.just(n), st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1), st.integers(-1, 2)),
                         min_size=1, max_size=25))))
def test_label_hold_matches_a_reachability_oracle(case):
    """An edge u → v of label r lies on a loop of label r exactly when u can be reached from v along label-r edges."""
    n, edges = case
    src, dst, lab = (np.array(x) for x in zip(*edges))
    shares = []
    for r in sorted(set(lab[lab >= 0].tolist())):
        e = [(u, v) for u, v, x in edges if x == r]
        on = 0
        for u, v in e:
            seen, todo = {v}, [v]
            while todo:
                a = todo.pop()
                for p, q in e:
                    if p == a and q not in seen:
                        seen.add(q)
                        todo.append(q)
            on += u in seen
        shares.append(on / len(e))
    assert label_hold(n, src, dst, lab) == pytest.approx(min(shares) if shares else 1.0)
