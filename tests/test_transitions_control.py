"""Markov transition matrix (§VII-B) and the controller mapping (eq. 9)."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mimic.control import symbol_cluster_probs
from mimic.errors import MimicError
from mimic.transitions import transition_matrix


def test_counts_smoothing_and_normalisation_by_hand():
    # clip 0: clusters 0 1 0 1 2 ; clip 1: 2 0   (the 2→2 pair across clips is not a transition)
    cc = np.array([0, 1, 0, 1, 2, 2, 0])
    clip = np.array([0, 0, 0, 0, 0, 1, 1])
    P = transition_matrix(cc, clip, 3, nominal=0.5)
    counts = np.array([[0, 2, 0], [1, 0, 1], [1, 0, 0]], float) + 0.5
    np.testing.assert_allclose(P, counts / counts.sum(1, keepdims=True))
    assert np.all(P > 0)  # smoothed: unseen transitions are possible


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 5), st.integers(0, 2)), min_size=0, max_size=60),
       st.floats(1e-6, 2.0))
def test_property_rows_are_stochastic(pairs, nominal):
    cc = np.array([p[0] for p in pairs], dtype=int)
    clip = np.sort(np.array([p[1] for p in pairs], dtype=int))
    P = transition_matrix(cc, clip, 6, nominal=nominal)
    np.testing.assert_allclose(P.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(P > 0)


def test_nominal_must_be_positive():
    with pytest.raises(MimicError):
        transition_matrix(np.array([0, 1]), np.array([0, 0]), 2, nominal=0)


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
