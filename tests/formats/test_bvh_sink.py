"""The body's sinking under held feet (mimic.formats.bvh.feet.sink_follower): a critically damped follower of
what the comfortable stretch needs, never below what the reach needs, continued exactly across render calls."""
import math

import numpy as np
from hypothesis import given, settings, strategies as st

from mimic.formats.bvh.feet import sink_follower


def test_a_step_is_followed_as_the_critically_damped_spring_in_closed_form():
    """From rest at 0 towards 1: x(n) = 1 - (1 + w n) e^{-w n}, w = 2 ln 2 / half-life (textbook), frame by frame."""
    hl = 7.2
    want = np.r_[np.zeros(5), np.ones(200)]
    x, states = sink_follower(want, np.zeros_like(want), None, hl, eps=0.0)
    w = 2 * math.log(2) / hl
    n = np.arange(1, 201)
    np.testing.assert_allclose(x[5:], 1 - (1 + w * n) * np.exp(-w * n), rtol=0, atol=1e-12)
    assert np.all(x[:5] == 0) and np.all(np.diff(x) >= 0) and x.max() <= 1.0      # no overshoot
    assert x[5] < 0.1                                   # a step in the need is not a step of the body
    assert states[-1][0] == x[-1]


def test_never_below_what_the_reach_needs_and_never_negative():
    rng = np.random.default_rng(0)
    want = np.clip(np.cumsum(rng.normal(size=600)) * 0.01, 0, None)
    floor = np.clip(rng.normal(size=600) * 0.05, 0, None) * (rng.random(600) < 0.2)
    x, _ = sink_follower(want, floor, None, 5.0, eps=1e-6)
    assert np.all(x >= floor) and np.all(x >= 0)
    assert np.any(x == floor) and np.any(x > floor)


def test_it_ends_exactly_at_zero_once_nothing_is_wanted():
    want = np.r_[np.zeros(3), np.full(20, 0.5), np.zeros(400)]
    x, states = sink_follower(want, np.zeros_like(want), None, 4.0, eps=1e-4)
    ended = np.flatnonzero(x[23:] == 0)
    assert ended.size and np.all(x[23 + ended[0]:] == 0)         # once ended, it stays ended
    assert np.all(x[23:23 + ended[0]] > 0)                      # released gradually before that
    assert x[23 + ended[0] - 1] < 2e-4 and states[-1] == (0.0, 0.0)       # the last step down: about eps
    assert np.all(x[:3] == 0)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2 ** 31 - 1), st.lists(st.integers(1, 299), min_size=1, max_size=4, unique=True))
def test_in_pieces_it_equals_one_call(seed, cuts):
    """Rendering in chunks (the viewer) continues the follower from the state the previous chunk ended in."""
    rng = np.random.default_rng(seed)
    on = rng.random(300) < 0.3
    want = np.where(on, rng.random(300), 0.0)
    floor = np.where(on & (rng.random(300) < 0.3), want * rng.random(300), 0.0)
    whole, _ = sink_follower(want, floor, None, 6.0, eps=1e-5)
    parts, state = [], None
    for a, b in zip([0] + sorted(cuts), sorted(cuts) + [300]):
        x, states = sink_follower(want[a:b], floor[a:b], state, 6.0, eps=1e-5, keep_states=False)
        parts.append(x)
        state = states[-1]
    np.testing.assert_array_equal(np.concatenate(parts), whole)
