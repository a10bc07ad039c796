"""Tests of mimic.ops.rotations (Euler / matrix / quaternion conversions, slerp, heading)."""
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mimic.ops import rotations as rot

ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]
angle = st.floats(-180.0, 180.0, allow_nan=False)
# middle angles that hit gimbal lock exactly or nearly, as well as ordinary ones
middle = st.one_of(angle, st.sampled_from([90.0, -90.0, 90.0 - 1e-7, -90.0 + 1e-9, 89.9999, 0.0, 180.0]))
unit_vec4 = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 1e-3).map(lambda v: np.array(v) / np.linalg.norm(v))


from oracles import Rx, Ry, Rz  # noqa: E402


HAND = {"X": Rx, "Y": Ry, "Z": Rz}


def angle_between(Ra, Rb):
    c = (np.trace(Ra.T @ Rb) - 1) / 2
    return math.acos(max(-1.0, min(1.0, c)))


@pytest.mark.parametrize("order", ORDERS)
@settings(max_examples=80, deadline=None)
@given(a=angle, b=middle, c=angle)
def test_euler_round_trip_reproduces_matrix(order, a, b, c):
    R = rot.E2R([a, b, c], order)
    E = rot.R2E(R, order)
    assert np.allclose(rot.E2R(E, order), R, atol=1e-9, rtol=0)
    assert -90 - 1e-9 <= E[1] <= 90 + 1e-9


@pytest.mark.parametrize("order", ORDERS)
@settings(max_examples=50, deadline=None)
@given(a=angle, b=angle, c=angle)
def test_euler_order_is_channel_order(order, a, b, c):
    """R = R_order[0] @ R_order[1] @ R_order[2] (BVH channel order), built by hand."""
    expect = HAND[order[0]](a) @ HAND[order[1]](b) @ HAND[order[2]](c)
    assert np.allclose(rot.E2R([a, b, c], order), expect, atol=1e-12)
    assert np.allclose(rot.Q2R(rot.E2Q([a, b, c], order)), expect, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_unique_angles_come_back(order):
    rng = np.random.default_rng(1)
    E = np.stack([rng.uniform(-179, 179, 500), rng.uniform(-89, 89, 500), rng.uniform(-179, 179, 500)], -1)
    assert np.allclose(rot.R2E(rot.E2R(E, order), order), E, atol=1e-9)
    assert np.allclose(rot.Q2E(rot.E2Q(E, order), order), E, atol=1e-9)
    assert np.allclose(rot.E2R(rot.euler_alternative(E), order), rot.E2R(E, order), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(q=unit_vec4)
def test_quaternion_matrix_round_trip(q):
    R = rot.Q2R(q)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)
    q2 = rot.R2Q(R)
    assert q2[0] >= 0
    assert np.allclose(q2, q, atol=1e-9) or np.allclose(q2, -q, atol=1e-9)
    assert np.allclose(rot.Q2R(q2), R, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(a=unit_vec4, b=unit_vec4)
def test_qmul_qinv_match_matrices(a, b):
    assert np.allclose(rot.Q2R(rot.qmul(a, b)), rot.Q2R(a) @ rot.Q2R(b), atol=1e-12)
    assert np.allclose(rot.qmul(a, rot.qinv(a)), [1, 0, 0, 0], atol=1e-12)
    v = np.array([0.3, -1.2, 2.0])
    assert np.allclose(rot.qrot(a, v), rot.Q2R(a) @ v, atol=1e-12)


def test_known_rotations_exact():
    s = math.sqrt(0.5)
    assert np.allclose(rot.E2R([90, 0, 0], "XYZ"), [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)
    assert np.allclose(rot.E2R([0, 90, 0], "XYZ"), [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-15)
    assert np.allclose(rot.E2R([0, 0, 90], "XYZ"), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    assert np.allclose(rot.E2Q([90, 0, 0], "XYZ"), [s, s, 0, 0], atol=1e-15)
    assert np.allclose(rot.E2Q([0, 90, 0], "ZYX"), [s, 0, s, 0], atol=1e-15)
    assert np.allclose(rot.E2Q([90, 0, 0], "ZYX"), [s, 0, 0, s], atol=1e-15)
    # 90 deg about Z maps x to y; about X maps y to z; about Y maps z to x
    assert np.allclose(rot.E2R([90, 0, 0], "ZXY") @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    assert np.allclose(rot.E2R([90, 0, 0], "XYZ") @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    assert np.allclose(rot.E2R([90, 0, 0], "YZX") @ [0, 0, 1], [1, 0, 0], atol=1e-15)
    assert np.allclose(rot.R2E(rot.E2R([90, 0, 0], "ZYX"), "ZYX"), [90, 0, 0], atol=1e-12)
    assert np.allclose(rot.R2Q(np.diag([1.0, -1.0, -1.0])), [0, 1, 0, 0], atol=1e-15)  # 180 deg about X
    assert np.isclose(rot.quat_angle(rot.E2Q([0, 0, 90], "XYZ")), math.pi / 2)


def test_vectorised_shapes():
    E = np.zeros((2, 5, 3))
    assert rot.E2R(E, "ZYX").shape == (2, 5, 3, 3)
    assert rot.R2E(rot.E2R(E, "ZYX"), "ZYX").shape == (2, 5, 3)
    assert rot.E2Q(E, "XZY").shape == (2, 5, 4)
    assert rot.R2Q(rot.E2R(E, "ZYX")).shape == (2, 5, 4)
    assert rot.slerp(rot.E2Q(E, "XYZ"), rot.E2Q(E + 10, "XYZ"), np.full((2, 5), 0.5)).shape == (2, 5, 4)
    with pytest.raises(ValueError):
        rot.E2R([0, 0, 0], "XXY")


@settings(max_examples=100, deadline=None)
@given(a=unit_vec4, b=unit_vec4, t=st.floats(0, 1))
def test_slerp_properties(a, b, t):
    q = rot.slerp(a, b, t)
    assert np.isclose(np.linalg.norm(q), 1.0, atol=1e-12)
    # endpoints (as rotations: q and -q are the same)
    assert np.allclose(rot.Q2R(rot.slerp(a, b, 0.0)), rot.Q2R(a), atol=1e-12)
    assert np.allclose(rot.Q2R(rot.slerp(a, b, 1.0)), rot.Q2R(b), atol=1e-12)
    Ra, Rb, Rq = rot.Q2R(a), rot.Q2R(b), rot.Q2R(q)
    total = angle_between(Ra, Rb)
    # on the shortest geodesic: the angles from the ends are t and (1-t) of the whole
    assert abs(angle_between(Ra, Rq) - t * total) < 1e-6
    assert abs(angle_between(Rq, Rb) - (1 - t) * total) < 1e-6
    # shortest path: the sign of either end does not matter (unless the rotations are
    # half a turn apart, where two shortest paths tie)
    if abs(np.dot(a, b)) > 1e-6:
        assert np.allclose(rot.Q2R(rot.slerp(a, -b, t)), Rq, atol=1e-7)


def test_slerp_midpoint_and_shortest_path():
    a = rot.E2Q([0, 0, 0], "XYZ")
    b = rot.E2Q([0, 0, 100], "XYZ")
    m = rot.slerp(a, b, 0.5)
    assert np.allclose(rot.Q2E(m, "XYZ"), [0, 0, 50], atol=1e-9)
    # b and -b: the long way round would give 50 + 180
    assert np.allclose(rot.Q2R(rot.slerp(a, -b, 0.5)), rot.E2R([0, 0, 50], "XYZ"), atol=1e-12)
    # 350 deg about Z is -10 deg: the midpoint is -5, not 175
    c = rot.E2Q([0, 0, 350], "XYZ")
    assert np.allclose(rot.Q2R(rot.slerp(a, c, 0.5)), rot.E2R([0, 0, -5], "XYZ"), atol=1e-12)


def test_slerp_tiny_angle_falls_back_to_nlerp():
    a = rot.E2Q([10, 20, 30], "ZYX")
    b = rot.qmul(a, rot.E2Q([1e-9, 0, 0], "XYZ"))
    q = rot.slerp(a, b, 0.3)
    assert np.all(np.isfinite(q)) and np.isclose(np.linalg.norm(q), 1.0)
    assert np.allclose(q, a, atol=1e-10)
    assert np.allclose(rot.slerp(a, a, 0.7), a, atol=1e-15)


def test_slerp_component_axis():
    rng = np.random.default_rng(0)
    a = rot.qnormalize(rng.normal(size=(6, 4)))
    b = rot.qnormalize(rng.normal(size=(6, 4)))
    t = rng.random(6)
    assert np.allclose(rot.slerp(a.T, b.T, t, axis=0).T, rot.slerp(a, b, t), atol=1e-15)


@settings(max_examples=100, deadline=None)
@given(a=st.floats(-3.1, 3.1), tilt=st.floats(-60, 60))
def test_yaw_and_heading(a, tilt):
    assert np.allclose(rot.yaw_R(a) @ [0, 0, 1], [math.sin(a), 0, math.cos(a)], atol=1e-12)
    assert np.isclose(rot.heading_angle(rot.yaw_R(a)), a, atol=1e-12)
    # a tilt about the local X axis (pitch) does not change the heading
    R = rot.yaw_R(a) @ Rx(tilt)
    assert np.isclose(rot.heading_angle(R), a, atol=1e-9)


def test_heading_of_vertical_forward_axis_uses_x_axis():
    R = rot.yaw_R(0.7) @ Rx(-90)  # local +Z points straight up
    assert np.isclose(rot.heading_angle(R), 0.7, atol=1e-9)


def test_wrap_angle():
    assert np.allclose(rot.wrap_angle([0.0, 3 * math.pi, -3.5 * math.pi]), [0.0, -math.pi, 0.5 * math.pi])
