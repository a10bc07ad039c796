"""mimic.transitions: the Markov transition matrix (§VII-B)."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mimic.errors import MimicError
from mimic.transitions import transition_matrix


def test_counts_smoothing_and_normalisation_by_hand():
    # clip 0: clusters 0 1 0 1 2 ; clip 1: 2 0   (the 2→2 pair across clips is not a transition)
    cc = np.array([0, 1, 0, 1, 2, 2, 0])
    cut_frames = np.array([3, 10, 17, 25, 40, 52, 60])           # clip 1 starts at frame 50
    P = transition_matrix(cc, cut_frames, np.array([0, 50]), 3, nominal=0.5)
    counts = np.array([[0, 2, 0], [1, 0, 1], [1, 0, 0]], float) + 0.5
    np.testing.assert_allclose(P, counts / counts.sum(1, keepdims=True))
    assert np.all(P > 0)  # smoothed: unseen transitions are possible


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 5), st.integers(0, 2)), min_size=0, max_size=60),
       st.floats(1e-6, 2.0))
def test_property_rows_are_stochastic(pairs, nominal):
    cc = np.array([p[0] for p in pairs], dtype=int)
    clip = np.sort(np.array([p[1] for p in pairs], dtype=int))
    # cut point k at frame 10 k; clip c starts at 1000 c
    P = transition_matrix(cc, 10 * np.arange(len(cc)) + 1000 * clip, 1000 * np.arange(3), 6, nominal=nominal)
    np.testing.assert_allclose(P.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(P > 0)


def test_nominal_must_be_positive():
    with pytest.raises(MimicError):
        transition_matrix(np.array([0, 1]), np.array([0, 5]), np.array([0]), 2, nominal=0)
