"""Two-bone inverse kinematics (hip → knee → ankle), vectorised over frames.

Given the world positions of the hip ``a``, knee ``b`` and ankle ``c`` and a
target ``t`` for the ankle, :func:`two_bone_ik` returns two world-space
rotations:

* ``K`` turns the shank about the knee, in the leg's own bend plane, so
  that the ankle's distance from the hip becomes ``|t − a|`` (law of
  cosines; the bone lengths never change);
* ``H`` then turns the whole leg about the hip by the smallest rotation that
  points the hip→ankle line at the target.

New positions: ``b' = a + H (b − a)`` and ``c' = b' + H K (c − b)``; new world
rotations of the thigh and the shank: ``H G_thigh`` and ``H K G_shank``.  A
target out of reach is approached as far as the leg goes: the leg is
stretched (to ``l1 + l2`` less a hair, so it never locks straight) along the
line from the hip to the target; one too close is reached with the knee as
bent as ``|l1 − l2|`` allows.  The knee keeps bending to the side it bends
to in the input; for a straight input leg ``pole`` (a direction the knee
should point to) chooses the side.  About a hinge ``axis`` the knee turns
about that axis alone, and ``side`` says which side of straight it ends on
(bent forwards, or hyperextended as an input can be by a hair).
"""
from __future__ import annotations

import numpy as np

__all__ = ["two_bone_ik", "axis_angle_R", "rotation_between", "hinge_flexion"]

_EPS = 1e-9


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0), n[..., 0]


def axis_angle_R(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about unit ``axis`` (..., 3) by ``angle`` (...) radians (Rodrigues)."""
    axis = np.asarray(axis, dtype=np.float64)
    ang = np.asarray(angle, dtype=np.float64)
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    c, s = np.cos(ang), np.sin(ang)
    C = 1.0 - c
    R = np.empty(ang.shape + (3, 3))
    R[..., 0, 0] = c + x * x * C
    R[..., 0, 1] = x * y * C - z * s
    R[..., 0, 2] = x * z * C + y * s
    R[..., 1, 0] = y * x * C + z * s
    R[..., 1, 1] = c + y * y * C
    R[..., 1, 2] = y * z * C - x * s
    R[..., 2, 0] = z * x * C - y * s
    R[..., 2, 1] = z * y * C + x * s
    R[..., 2, 2] = c + z * z * C
    return R


def _perpendicular(v: np.ndarray) -> np.ndarray:
    """Some unit vector perpendicular to each ``v``."""
    other = np.where(np.abs(v[..., :1]) < 0.9, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    return _unit(np.cross(v, other))[0]


def rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotations taking directions ``u`` to ``v`` (..., 3); opposite vectors turn by π."""
    u, _ = _unit(np.asarray(u, dtype=np.float64))
    v, _ = _unit(np.asarray(v, dtype=np.float64))
    axis, s = _unit(np.cross(u, v))
    c = np.clip(np.sum(u * v, axis=-1), -1.0, 1.0)
    flat = s < _EPS
    if np.any(flat):
        axis = np.where(flat[..., None], _perpendicular(u), axis)
    return axis_angle_R(axis, np.arctan2(s, c))          # 0 or π where u and v are parallel


def hinge_flexion(a, b, c, m) -> np.ndarray:
    """The knee's flexion about the hinge ``m``: the signed angle from the thigh's direction (``b - a``) to
    the shank's (``c - b``), both seen across ``m`` (positive: bent forwards, negative: hyperextended)."""
    a, b, c, m = (np.asarray(x, dtype=np.float64) for x in (a, b, c, m))
    m = _unit(m)[0]
    u, w = c - b, b - a
    uq = u - np.sum(u * m, axis=-1, keepdims=True) * m
    wq = w - np.sum(w * m, axis=-1, keepdims=True) * m
    return np.arctan2(np.sum(m * np.cross(w, u), axis=-1), np.sum(wq * uq, axis=-1))


def _hinge_angle(a, b, c, m, d, guess, side=None):
    """The turn θ of the shank about the hinge ``m`` (through the knee ``b``) that puts the ankle at distance
    ``d`` from the hip ``a``, exactly (the shank need not be perpendicular to the hinge): of the two
    solutions of ``A cos θ + B sin θ = C`` the one that leaves the knee on ``side`` (+1: bent forwards, its
    :func:`hinge_flexion` in [0, π); -1: hyperextended; default +1), and where both or neither do, the one
    nearest ``guess``; where ``d`` is not reachable on the hinge's circle, the nearest distance it has.

    Near a straight leg the two solutions are a bend forwards and the same bend backwards, about equally
    near any guess: chosen by nearness alone, the knee would flip between them from frame to frame."""
    u = c - b
    w = b - a
    up = np.sum(u * m, axis=-1, keepdims=True) * m
    uq = u - up
    A = np.sum(w * uq, axis=-1)
    B = np.sum(w * np.cross(m, uq), axis=-1)
    Cc = 0.5 * (d * d - np.sum(w * w, axis=-1) - np.sum(u * u, axis=-1)) - np.sum(w * up, axis=-1)
    r = np.hypot(A, B)
    phi = np.arctan2(B, A)
    delta = np.arccos(np.clip(Cc / np.maximum(r, 1e-300), -1.0, 1.0))
    th1, th2 = phi + delta, phi - delta
    wrap = lambda x: (x + np.pi) % (2 * np.pi) - np.pi   # noqa: E731
    flex0 = hinge_flexion(a, b, c, m)                # the flexion before the turn
    fwd = True if side is None else np.asarray(side) >= 0
    ok1, ok2 = (wrap(flex0 + th1) >= 0) == fwd, (wrap(flex0 + th2) >= 0) == fwd
    near1 = np.abs(wrap(th1 - guess)) <= np.abs(wrap(th2 - guess))
    return np.where(ok1 == ok2, np.where(near1, th1, th2), np.where(ok1, th1, th2))


def two_bone_ik(a, b, c, t, pole=None, axis=None, side=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World rotations ``(H, K)`` at hip and knee and the ankle position reached (see the module docstring).

    Parameters
    ----------
    a, b, c : (..., 3) hip, knee and ankle positions
    t : (..., 3) ankle target
    pole : (..., 3) or None
        Direction the knee points to, used where the input leg is straight.
    axis : (..., 3) or None
        The knee's hinge axis in world space, oriented so that turning the shank about it by a positive
        angle bends the knee (closes it).  Given, the knee turns about it alone — stable where the leg is
        nearly straight and its bend plane is ill-defined; the input should bend about it.
    side : (...) of +1 / -1, or None
        With ``axis``: the side of straight the knee ends on (+1 bent forwards, -1 hyperextended; default
        +1); see :func:`hinge_flexion`.  A caller that holds a leg over many frames keeps one side for the
        whole hold, the side its input had where the hold began, so the knee neither flips while held nor
        jumps where the hold begins on a slightly hyperextended input.
    """
    a, b, c, t = (np.asarray(x, dtype=np.float64) for x in (a, b, c, t))
    l1 = np.linalg.norm(b - a, axis=-1)
    l2 = np.linalg.norm(c - b, axis=-1)
    lo = np.abs(l1 - l2) + 1e-6 * (l1 + l2)
    hi = (l1 + l2) * (1.0 - 1e-6)
    d = np.clip(np.linalg.norm(t - a, axis=-1), lo, hi)
    # knee: interior angle from its present value to the one giving |c' - a| = d
    u_ab, _ = _unit(a - b)
    u_cb, _ = _unit(c - b)
    beta0 = np.arccos(np.clip(np.sum(u_ab * u_cb, axis=-1), -1.0, 1.0))
    beta1 = np.arccos(np.clip((l1 * l1 + l2 * l2 - d * d) / np.maximum(2 * l1 * l2, 1e-300), -1.0, 1.0))
    m, s = _unit(np.cross(c - b, a - b))          # turning c - b about m moves it towards a - b (closes the knee)
    straight = s < 1e-9 * np.maximum(l1 * l2, 1e-300)
    if axis is not None:
        m = _unit(np.broadcast_to(np.asarray(axis, dtype=np.float64), m.shape))[0]
        straight = np.zeros_like(straight)
    if np.any(straight):
        if pole is None:
            alt = _perpendicular(u_ab)
        else:
            # bend so the knee moves towards the pole: the ankle goes the other way
            alt = _unit(np.cross(np.asarray(pole, dtype=np.float64) * -1.0, u_ab))[0]
            alt = np.where((np.linalg.norm(alt, axis=-1) > 0.5)[..., None], alt, _perpendicular(u_ab))
        m = np.where(straight[..., None], alt, m)
    ang = beta0 - beta1
    if axis is not None:
        ang = _hinge_angle(a, b, c, m, d, ang, side)
    K = axis_angle_R(m, ang)
    c1 = b + (K @ (c - b)[..., None])[..., 0]
    H = rotation_between(c1 - a, t - a)
    reached = a + (H @ (c1 - a)[..., None])[..., 0]
    return H, K, reached
