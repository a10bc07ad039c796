"""mimic.ops.ik: two-bone IK on hand-computed legs, out of reach, and as a property over random legs."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mimic.ops.ik import axis_angle_R, hinge_flexion, rotation_between, two_bone_ik

A = np.zeros(3)
B = np.array([0.0, -1.0, 0.0])        # thigh straight down, length 1
C = np.array([0.0, -1.0, 1.0])        # shank forward, length 1: knee bent 90 degrees


def _pose(H, K, a=A, b=B, c=C):
    b2 = a + H @ (b - a)
    return b2, b2 + H @ K @ (c - b)


def test_rotation_helpers_by_hand():
    np.testing.assert_allclose(axis_angle_R(np.array([0, 0, 1.0]), np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(rotation_between(np.array([1.0, 0, 0]), np.array([0, 0, 2.0])) @ [1, 0, 0], [0, 0, 1],
                               atol=1e-15)
    R = rotation_between(np.array([1.0, 0, 0]), np.array([-1.0, 0, 0]))     # opposite: half a turn
    np.testing.assert_allclose(R @ [1, 0, 0], [-1, 0, 0], atol=1e-15)


def test_same_distance_only_aims_the_leg():
    """Target (0, -√2, 0) is as far from the hip as the ankle: the knee stays at 90° and the leg turns
    -45° about X: the knee goes to (0, -√½, -√½)."""
    t = np.array([0.0, -np.sqrt(2), 0.0])
    H, K, reached = two_bone_ik(A, B, C, t)
    np.testing.assert_allclose(K, np.eye(3), atol=1e-12)
    b2, c2 = _pose(H, K)
    np.testing.assert_allclose(b2, [0, -np.sqrt(0.5), -np.sqrt(0.5)], atol=1e-12)
    np.testing.assert_allclose(c2, t, atol=1e-12)
    np.testing.assert_allclose(reached, t, atol=1e-12)


def test_closer_target_bends_the_knee_to_its_own_side():
    """Target (0, -1, 0) at distance 1 of two unit bones: an equilateral triangle (knee angle 60°); the knee
    stays on the side of the hip-ankle line it was on (-Z): (0, -½, -√¾)."""
    t = np.array([0.0, -1.0, 0.0])
    H, K, reached = two_bone_ik(A, B, C, t)
    b2, c2 = _pose(H, K)
    np.testing.assert_allclose(c2, t, atol=1e-12)
    np.testing.assert_allclose(b2, [0, -0.5, -np.sqrt(0.75)], atol=1e-12)


def test_target_out_of_reach_stretches_the_leg_towards_it():
    """Target (0, -3, 0) is beyond the leg's 2 units: the leg points straight at it, ankle at (0, -2, 0)."""
    t = np.array([0.0, -3.0, 0.0])
    H, K, reached = two_bone_ik(A, B, C, t)
    b2, c2 = _pose(H, K)
    np.testing.assert_allclose(c2, [0, -2, 0], atol=1e-5)
    np.testing.assert_allclose(b2, [0, -1, 0], atol=2e-3)        # knee a hair off the line (never locks straight)
    np.testing.assert_allclose(reached, c2, atol=1e-12)
    assert np.linalg.norm(c2 - A) < 2.0


def test_straight_input_leg_bends_away_from_the_pole():
    a, b, c = np.zeros(3), np.array([0, -1.0, 0]), np.array([0, -2.0, 0])
    t = np.array([0.0, -1.0, 0.0])
    H, K, _ = two_bone_ik(a, b, c, t, pole=np.array([0, 0, 1.0]))
    b2, c2 = _pose(H, K, a, b, c)
    np.testing.assert_allclose(c2, t, atol=1e-9)
    assert b2[2] > 0.8                        # the knee went forward, towards the pole


vec = st.lists(st.floats(-2, 2), min_size=3, max_size=3).map(np.array)


@settings(max_examples=200, deadline=None)
@given(vec, vec, vec, vec)
def test_reaches_any_reachable_target_and_keeps_the_bones(a, db, dc, dt):
    b, c = a + db, a + db + dc
    l1, l2 = np.linalg.norm(db), np.linalg.norm(dc)
    if min(l1, l2) < 0.05 or np.linalg.norm(np.cross(db, dc)) < 1e-3 * l1 * l2:
        return
    t = a + dt
    H, K, reached = two_bone_ik(a, b, c, t)
    b2, c2 = _pose(H, K, a, b, c)
    np.testing.assert_allclose([np.linalg.norm(b2 - a), np.linalg.norm(c2 - b2)], [l1, l2], rtol=1e-9)
    np.testing.assert_allclose(c2, reached, atol=1e-9)
    d = np.linalg.norm(dt)
    lo, hi = abs(l1 - l2), l1 + l2
    if lo + 1e-3 < d < hi - 1e-3:
        np.testing.assert_allclose(c2, t, atol=1e-8)
    else:   # as close as the leg goes, on the line from the hip towards the target
        assert np.linalg.norm(c2 - t) <= abs(d - np.clip(d, lo, hi)) + 1e-5 * (l1 + l2)
        if d > 1e-6:
            np.testing.assert_allclose(np.cross(c2 - a, dt) / max(d, 1e-12), 0.0, atol=1e-6 * (l1 + l2))


def test_a_hinge_axis_bends_a_nearly_straight_leg_the_same_way_every_time():
    """Near full extension the bend plane of the input is noise; about the hinge the knee goes forward."""
    a = np.zeros(3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        wobble = rng.normal(scale=1e-7, size=3)
        b, c = np.array([0, -1.0, 0]) + wobble, np.array([0, -2.0, 1e-6]) - wobble
        t = np.array([0.0, -1.6, 0.0])
        H, K, reached = two_bone_ik(a, b, c, t, axis=np.array([1.0, 0, 0]))   # +X turn closes: ankle goes back
        b2, c2 = _pose(H, K, a, b, c)
        np.testing.assert_allclose(c2, t, atol=1e-9)
        assert b2[2] > 0.5                       # the knee forward, ankle behind: the same side each time


def test_near_full_stretch_the_knee_bends_forwards_whichever_way_the_input_is_bent():
    """A leg a little off straight about its hinge, either bent or hyperextended (as a held leg's source pose
    can be near full stretch), asked for a little more bend than that: the two exact solutions are a bend
    forwards and the same bend backwards, and the knee takes the forward one every time.  Chosen by nearness
    to the input's turn, a hyperextended input kept bending backwards, and a held knee flipped sides from
    one frame to the next (found on the CMU walks)."""
    a = np.zeros(3)
    ax = np.array([1.0, 0, 0])                           # +X turns the shank back: closes the knee
    sides = set()
    for e in (-0.1, -0.07, -0.05, 0.05, 0.07, 0.1):     # e > 0: the ankle ahead of the thigh's line
        b = np.array([0.0, -1.0, 0.0])
        c = b + np.array([0.0, -np.cos(e), np.sin(e)])
        bend = abs(e) + 0.02                              # interior angle pi - bend
        t = np.array([0.0, -2.0 * np.cos(bend / 2), 0.0])
        H, K, _ = two_bone_ik(a, b, c, t, axis=ax)
        b2, c2 = _pose(H, K, a, b, c)
        np.testing.assert_allclose(c2, t, atol=1e-9)
        np.testing.assert_allclose(b2[2], np.sin(bend / 2), atol=1e-9)   # the knee ahead, by its bend
        sides.add(np.sign(e))
    assert sides == {-1.0, 1.0}


@pytest.mark.slow
@settings(max_examples=100, deadline=None)
@given(vec, vec, vec, vec, vec)
def test_about_any_hinge_the_target_is_reached_where_the_hinge_circle_allows(a, db, dc, dt, ax):
    """The shank need not be perpendicular to the hinge: the turn about it is solved exactly."""
    b, c = a + db, a + db + dc
    l1, l2 = np.linalg.norm(db), np.linalg.norm(dc)
    if min(l1, l2) < 0.05 or np.linalg.norm(ax) < 0.1:
        return
    ax = ax / np.linalg.norm(ax)
    u_perp = dc - np.dot(dc, ax) * ax
    if np.linalg.norm(u_perp) < 0.2 * l2:
        return
    t = a + dt
    H, K, reached = two_bone_ik(a, b, c, t, axis=ax)
    b2, c2 = _pose(H, K, a, b, c)
    np.testing.assert_allclose(c2, reached, atol=1e-9)
    # the distances the hinge circle can give: the ankle's distance from the hip along the circle
    th = np.linspace(-np.pi, np.pi, 2001)
    circ = np.array([np.linalg.norm(b + axis_angle_R(ax, x) @ dc - a) for x in th])
    d = np.linalg.norm(dt)
    if circ.min() + 1e-3 < d < circ.max() - 1e-3 and abs(l1 - l2) + 1e-3 < d < l1 + l2 - 1e-3:
        np.testing.assert_allclose(c2, t, atol=1e-7)


def test_a_hold_begun_on_a_hyperextended_knee_keeps_it_on_that_side():
    """``side=-1``: a hold that begins where the input knee is a hair hyperextended starts exactly at the
    input (no jump) and stays on that side as the target comes closer; the forward side would have jumped."""
    a = np.zeros(3)
    ax = np.array([1.0, 0, 0])
    e = 0.05                                               # the ankle a hair ahead: hyperextended
    b = np.array([0.0, -1.0, 0.0])
    c = b + np.array([0.0, -np.cos(e), np.sin(e)])
    assert hinge_flexion(a, b, c, ax) < 0 < hinge_flexion(a, b, b + np.array([0.0, -np.cos(e), -np.sin(e)]), ax)
    H, K, _ = two_bone_ik(a, b, c, c, axis=ax, side=-1)    # the target where the ankle is: nothing moves
    b2, c2 = _pose(H, K, a, b, c)
    np.testing.assert_allclose(b2, b, atol=1e-9)
    np.testing.assert_allclose(c2, c, atol=1e-9)
    bend = e + 0.02
    t = np.array([0.0, -2.0 * np.cos(bend / 2), 0.0])
    H, K, _ = two_bone_ik(a, b, c, t, axis=ax, side=-1)
    b2, c2 = _pose(H, K, a, b, c)
    np.testing.assert_allclose(c2, t, atol=1e-9)
    np.testing.assert_allclose(b2[2], -np.sin(bend / 2), atol=1e-9)   # still behind the hip-ankle line
    H, K, _ = two_bone_ik(a, b, c, c, axis=ax)              # the forward side: a jump at the very start
    b2, _ = _pose(H, K, a, b, c)
    assert np.linalg.norm(b2 - b) > 0.04
