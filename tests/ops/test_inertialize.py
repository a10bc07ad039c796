"""mimic.ops.inertialize: the quintic offset decay; mimic.ops.rotations qlog / qexp."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mimic.ops import rotations as rot
from mimic.ops.inertialize import h0, h1, quintic_decay


def _d(f, t, k=1, e=1e-4):
    """k-th derivative by central differences."""
    if k == 0:
        return f(t)
    return (_d(f, t + e, k - 1, e) - _d(f, t - e, k - 1, e)) / (2 * e)


def test_hermite_quintics_by_hand():
    # h0: 1 → 0 with zero slope and curvature at both ends; h1: slope 1 at 0, flat zero at 1
    assert h0(0.0) == 1.0 and h0(1.0) == 0.0 and h0(0.5) == 0.5
    assert h1(0.0) == 0.0 and h1(1.0) == 0.0 and np.isclose(h1(0.5), 0.5 - 6 / 8 + 8 / 16 - 3 / 32)
    for t in (0.0, 1.0):
        assert abs(_d(h0, t, 1)) < 1e-6 and abs(_d(h1, t, 1) - (1.0 if t == 0 else 0.0)) < 1e-6
        assert abs(_d(h0, t, 2, 1e-3)) < 1e-3 and abs(_d(h1, t, 2, 1e-3)) < 1e-3


def test_quintic_decay_starts_at_the_offset_with_its_velocity_and_ends_at_zero():
    x0 = np.array([2.0, -1.0, 0.5])
    v0 = np.array([0.3, 0.0, -0.2])       # per frame
    D = 8
    k = np.arange(D + 3)[:, None]
    x = quintic_decay(x0, v0, k, D)
    np.testing.assert_allclose(x[0], x0)
    np.testing.assert_allclose(x[D:], 0.0, atol=1e-15)        # zero from the end of the blend on
    f = lambda kk: quintic_decay(x0, v0, kk, D)             # noqa: E731
    np.testing.assert_allclose((f(1e-6) - f(0.0)) / 1e-6, v0, atol=1e-5)     # the old stream's velocity carries on
    np.testing.assert_allclose(_d(f, float(D) - 1e-3, 1, 1e-4), 0.0, atol=1e-5)


def test_qlog_qexp_by_hand_and_round_trip():
    q = rot.qexp(np.array([np.pi / 2, 0.0, 0.0]))
    np.testing.assert_allclose(q, [np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0], atol=1e-15)
    np.testing.assert_allclose(rot.qlog(-q), [np.pi / 2, 0, 0], atol=1e-12)     # -q is the same rotation
    np.testing.assert_allclose(rot.qlog(np.array([1.0, 0, 0, 0])), 0.0)
    np.testing.assert_allclose(rot.qexp(np.zeros(3)), [1, 0, 0, 0])


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3))
def test_qexp_then_qlog_is_the_identity_inside_pi(v):
    v = np.array(v)
    if np.linalg.norm(v) >= np.pi - 1e-6:
        v = v / np.linalg.norm(v) * 3.0
    np.testing.assert_allclose(rot.qlog(rot.qexp(v)), v, atol=1e-9)
    R = rot.Q2R(rot.qexp(v))
    ang = np.linalg.norm(v)
    np.testing.assert_allclose(np.trace(R), 1 + 2 * np.cos(ang), atol=1e-9)
