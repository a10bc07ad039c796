"""mimic.control: the controller's P(cluster | symbol), eq. 9."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mimic.control import symbol_cluster_probs


def test_eq9_hand_made_case():
    # 3 clusters; symbol 0 has cut points in clusters 0,0,1 ; symbol 1 in 2 ; one unlabelled point
    cut_cluster = np.array([0, 0, 1, 2, 2])
    cut_label = np.array([0, 0, 0, 1, -1])
    W = symbol_cluster_probs(cut_label, cut_cluster, n_symbols=3, n_clusters=3)
    np.testing.assert_allclose(W, [[2 / 3, 1 / 3, 0], [0, 0, 1], [0, 0, 0]])


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.integers(-1, 3), st.integers(0, 4)), min_size=1, max_size=50))
def test_property_eq9_rows(pairs):
    lab = np.array([p[0] for p in pairs])
    cl = np.array([p[1] for p in pairs])
    W = symbol_cluster_probs(lab, cl, 4, 5)
    for r in range(4):
        n_r = np.sum(lab == r)
        if n_r:
            assert W[r].sum() == pytest.approx(1.0)
            for q in range(5):
                assert W[r, q] == pytest.approx(np.sum((lab == r) & (cl == q)) / n_r)
        else:
            assert np.all(W[r] == 0)
