"""mimic.cutgraph: subsequences, the live component and shortest routes, against hand cases and oracles."""
import itertools

import numpy as np
from hypothesis import given, settings, strategies as st

from mimic.cutgraph import clip_index, live_clusters, route_times, subsequences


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
