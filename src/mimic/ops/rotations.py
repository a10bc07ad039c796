"""Vectorised rotation conversions (rotation matrices, quaternions, Euler angles).

Glossary
--------
R : rotation matrix, shape ``(..., 3, 3)``; acts on column vectors, ``v' = R @ v``.
Q : unit quaternion, scalar first ``(w, x, y, z)``, shape ``(..., 4)``.
E : Euler angles in **degrees**, shape ``(..., 3)``, with an ``order`` string
    of three distinct axes such as ``"ZYX"``.  ``E[..., i]`` is the angle about
    axis ``order[i]`` and ``R = R_order[0](E0) @ R_order[1](E1) @ R_order[2](E2)``.
    This is the BVH convention: ``CHANNELS ... Zrotation Yrotation Xrotation``
    means ``R = Rz @ Ry @ Rx`` (intrinsic rotations applied in channel order).
    All six orders of three distinct axes are supported.
yaw : rotation angle in radians about the vertical ``+Y`` axis.
heading : yaw of a rotation's forward axis (local ``+Z``) projected onto the
    XZ ground plane, ``atan2(f.x, f.z)``.

Every function broadcasts over leading dimensions and returns float64.
"""
from __future__ import annotations

import numpy as np

__all__ = [
    "E2R", "R2E", "R2Q", "Q2R", "E2Q", "Q2E", "Q2E_parts", "euler_from_components",
    "qmul", "qinv", "qnormalize", "qrot", "quat_angle", "slerp", "slerp_components",
    "yaw_R", "heading_angle", "wrap_angle", "axis_R", "euler_alternative", "qlog", "qexp",
]

_AXES = {"X": 0, "Y": 1, "Z": 2}


def _parse_order(order: str) -> tuple[int, int, int]:
    o = str(order).upper()
    if len(o) != 3 or set(o) - set(_AXES) or len(set(o)) != 3:
        raise ValueError(f"Euler order must be three distinct axes out of X, Y, Z, got {order!r}")
    return _AXES[o[0]], _AXES[o[1]], _AXES[o[2]]


def _parity(a: int, b: int, c: int) -> float:
    """+1 for the cyclic orders (XYZ, YZX, ZXY), -1 for the others."""
    return 1.0 if (b - a) % 3 == 1 else -1.0


def axis_R(axis: int | str, angle_rad) -> np.ndarray:
    """Rotation matrices about one coordinate axis (0/1/2 or "X"/"Y"/"Z"), angle in radians."""
    if isinstance(axis, str):
        axis = _AXES[axis.upper()]
    ang = np.asarray(angle_rad, dtype=np.float64)
    c, s = np.cos(ang), np.sin(ang)
    R = np.zeros(ang.shape + (3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def E2R(E, order: str) -> np.ndarray:
    """Euler angles (degrees) -> rotation matrices, ``R = Ra(E0) @ Rb(E1) @ Rc(E2)``."""
    a, b, c = _parse_order(order)
    E = np.radians(np.asarray(E, dtype=np.float64))
    return axis_R(a, E[..., 0]) @ axis_R(b, E[..., 1]) @ axis_R(c, E[..., 2])


def _euler_from_entries(get, order: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Euler angles in radians from a rotation given entry by entry (``get(r, c)``)."""
    a, b, c = _parse_order(order)
    s = _parity(a, b, c)
    y, x = -s * get(b, c), get(c, c)
    alpha = np.arctan2(y, x)
    # cos/sin of alpha straight from its arguments (alpha = 0 where both vanish)
    h = np.sqrt(x * x + y * y)
    z = h == 0
    ca, sa = (x + z) / (h + z), y / (h + z)
    # M = Ra(alpha)^T @ R.  With axis_R's layout (Ra[i,i]=c, Ra[i,j]=-s,
    # Ra[j,i]=s, Ra[j,j]=c for i, j the axes after a), Ra^T mixes rows i, j.
    i, j = (a + 1) % 3, (a + 2) % 3

    def M_entry(r: int, col: int) -> np.ndarray:
        if r == a:
            return get(a, col)
        if r == i:
            return ca * get(i, col) + sa * get(j, col)
        return -sa * get(i, col) + ca * get(j, col)

    beta = np.arctan2(s * M_entry(a, c), M_entry(c, c))
    gamma = np.arctan2(s * M_entry(b, a), M_entry(b, b))
    return alpha, beta, gamma


def R2E(R, order: str) -> np.ndarray:
    """Rotation matrices -> Euler angles (degrees) in ``order``.

    The middle angle is in [-90, 90], the others in (-180, 180].  Robust near
    gimbal lock: the first angle is taken from the matrix, then removed
    (``M = Ra(E0)^T R = Rb(E1) Rc(E2)``) and the other two are read from
    entries of ``M`` that stay well conditioned, so that ``E2R(R2E(R))``
    reproduces ``R`` to rounding error even where the angles are not unique.
    """
    R = np.asarray(R, dtype=np.float64)
    parts = _euler_from_entries(lambda r, c: R[..., r, c], order)
    return np.degrees(np.stack(parts, axis=-1))


def euler_alternative(E) -> np.ndarray:
    """The other Euler triple of the same rotation: ``(E0+180, 180-E1, E2+180)``.

    Valid for every order of three distinct axes.  Angles are not wrapped.
    """
    E = np.asarray(E, dtype=np.float64)
    return np.stack([E[..., 0] + 180.0, 180.0 - E[..., 1], E[..., 2] + 180.0], axis=-1)


def qnormalize(Q) -> np.ndarray:
    """Quaternions scaled to unit length (last axis)."""
    Q = np.asarray(Q, dtype=np.float64)
    n = np.linalg.norm(Q, axis=-1, keepdims=True)
    return Q / np.where(n > 0, n, 1.0)


def Q2R(Q) -> np.ndarray:
    """Quaternions (wxyz, normalised here) -> rotation matrices."""
    Q = qnormalize(Q)
    w, x, y, z = Q[..., 0], Q[..., 1], Q[..., 2], Q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    R = np.empty(Q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (yy + zz)
    R[..., 0, 1] = 2 * (xy - wz)
    R[..., 0, 2] = 2 * (xz + wy)
    R[..., 1, 0] = 2 * (xy + wz)
    R[..., 1, 1] = 1 - 2 * (xx + zz)
    R[..., 1, 2] = 2 * (yz - wx)
    R[..., 2, 0] = 2 * (xz - wy)
    R[..., 2, 1] = 2 * (yz + wx)
    R[..., 2, 2] = 1 - 2 * (xx + yy)
    return R


def R2Q(R) -> np.ndarray:
    """Rotation matrices -> unit quaternions with ``w >= 0`` (Shepperd's method)."""
    R = np.asarray(R, dtype=np.float64)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    # Four candidate formulas, each accurate where its pivot is largest.
    piv = np.stack([tr, m00, m11, m22], axis=-1)
    k = np.argmax(piv, axis=-1)
    d21, d02, d10 = R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]
    s01, s02, s12 = R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0], R[..., 1, 2] + R[..., 2, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        t0 = np.sqrt(np.maximum(1 + tr, 0)) * 2
        t1 = np.sqrt(np.maximum(1 + m00 - m11 - m22, 0)) * 2
        t2 = np.sqrt(np.maximum(1 - m00 + m11 - m22, 0)) * 2
        t3 = np.sqrt(np.maximum(1 - m00 - m11 + m22, 0)) * 2
        c0 = np.stack([t0 / 4, d21 / t0, d02 / t0, d10 / t0], axis=-1)
        c1 = np.stack([d21 / t1, t1 / 4, s01 / t1, s02 / t1], axis=-1)
        c2 = np.stack([d02 / t2, s01 / t2, t2 / 4, s12 / t2], axis=-1)
        c3 = np.stack([d10 / t3, s02 / t3, s12 / t3, t3 / 4], axis=-1)
    cand = np.stack([c0, c1, c2, c3], axis=-2)
    Q = np.take_along_axis(cand, k[..., None, None], axis=-2)[..., 0, :]
    Q = np.where(Q[..., :1] < 0, -Q, Q)
    return qnormalize(Q)


def qmul(q1, q2) -> np.ndarray:
    """Hamilton product ``q1 * q2`` (apply ``q2`` first, then ``q1``)."""
    q1 = np.asarray(q1, dtype=np.float64)
    q2 = np.asarray(q2, dtype=np.float64)
    w1, x1, y1, z1 = q1[..., 0], q1[..., 1], q1[..., 2], q1[..., 3]
    w2, x2, y2, z2 = q2[..., 0], q2[..., 1], q2[..., 2], q2[..., 3]
    return np.stack([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ], axis=-1)


def qinv(Q) -> np.ndarray:
    """Quaternion inverse (conjugate divided by the squared norm)."""
    Q = np.asarray(Q, dtype=np.float64)
    conj = Q * np.array([1.0, -1.0, -1.0, -1.0])
    return conj / np.sum(Q * Q, axis=-1, keepdims=True)


def qlog(Q) -> np.ndarray:
    """Rotation vectors (axis × angle in radians, ``(..., 3)``) of quaternions, the shorter way round
    (angle in [0, π]): ``q`` and ``-q`` give the same vector."""
    Q = qnormalize(Q)
    Q = np.where(Q[..., :1] < 0, -Q, Q)
    v = Q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    ang = 2.0 * np.arctan2(s, Q[..., 0])
    small = s < 1e-12
    k = np.where(small, 2.0, ang / np.where(small, 1.0, s))     # angle / sin(angle/2) -> 2 at 0
    return v * k[..., None]


def qexp(V) -> np.ndarray:
    """Unit quaternions of rotation vectors ``(..., 3)`` (inverse of :func:`qlog`)."""
    V = np.asarray(V, dtype=np.float64)
    ang = np.linalg.norm(V, axis=-1)
    half = 0.5 * ang
    small = ang < 1e-12
    k = np.where(small, 0.5, np.sin(half) / np.where(small, 1.0, ang))
    return np.concatenate([np.cos(half)[..., None], V * k[..., None]], axis=-1)


def qrot(Q, v) -> np.ndarray:
    """Rotate vectors ``v (..., 3)`` by quaternions ``Q (..., 4)``."""
    Q = qnormalize(Q)
    v = np.asarray(v, dtype=np.float64)
    u = Q[..., 1:]
    w = Q[..., :1]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def E2Q(E, order: str) -> np.ndarray:
    """Euler angles (degrees) -> unit quaternions (product of the three axis quaternions)."""
    axes = _parse_order(order)
    half = np.radians(np.asarray(E, dtype=np.float64)) / 2
    Q = None
    for k, ax in enumerate(axes):
        q = np.zeros(half.shape[:-1] + (4,))
        q[..., 0] = np.cos(half[..., k])
        q[..., 1 + ax] = np.sin(half[..., k])
        Q = q if Q is None else qmul(Q, q)
    return Q


def _quat_entry_getter(w, x, y, z):
    """Entries of ``|q|^2 R(q)`` (homogeneous: no normalisation needed for Euler angles)."""
    v = (x, y, z)
    sq = (x * x, y * y, z * z)
    ww = w * w
    cache: dict = {}

    def get(r: int, c: int) -> np.ndarray:
        if (r, c) in cache:
            return cache[r, c]
        if r == c:
            j, k = (r + 1) % 3, (r + 2) % 3
            e = (ww + sq[r]) - (sq[j] + sq[k])
        else:
            k = 3 - r - c
            vv, wv = v[r] * v[c], w * v[k]
            # R[i, i+1] = 2 (v_i v_{i+1} - w v_k); R[i+1, i] = 2 (v_i v_{i+1} + w v_k)
            e = 2.0 * (vv - wv) if (c - r) % 3 == 1 else 2.0 * (vv + wv)
        cache[r, c] = e
        return e

    return get


def Q2E_parts(Q, order: str, axis: int = -1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quaternions (components along ``axis``) -> the three Euler angles in degrees.

    Same angles as ``R2E(Q2R(Q))`` without forming the matrices; the
    quaternions need not be normalised (Euler angles are ratios of entries).
    """
    q = np.moveaxis(np.asarray(Q, dtype=np.float64), axis, 0)
    return euler_from_components(q[0], q[1], q[2], q[3], order)


def euler_from_components(w, x, y, z, order: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Euler angles (degrees) of quaternions given as separate component arrays (any norm)."""
    get = _quat_entry_getter(w, x, y, z)
    return tuple(np.degrees(p) for p in _euler_from_entries(get, order))  # type: ignore[return-value]


def Q2E(Q, order: str) -> np.ndarray:
    """Unit quaternions -> Euler angles (degrees) in ``order``."""
    return np.stack(Q2E_parts(Q, order), axis=-1)


def quat_angle(Q) -> np.ndarray:
    """Rotation angle in radians, in [0, pi], of each quaternion."""
    Q = np.asarray(Q, dtype=np.float64)
    return 2.0 * np.arctan2(np.linalg.norm(Q[..., 1:], axis=-1), np.abs(Q[..., 0]))


def slerp(q0, q1, t, axis: int = -1, normalize: bool = True) -> np.ndarray:
    """Spherical linear interpolation from ``q0`` (t=0) to ``q1`` (t=1).

    Takes the shortest path (``q1`` is negated where ``dot(q0, q1) < 0``),
    falls back to normalised linear interpolation for tiny angles, and
    returns unit quaternions.  The quaternion components lie along ``axis``
    (default last); ``t`` broadcasts against the other dimensions.  With
    ``normalize=False`` the final renormalisation is skipped (the result is
    then unit to rounding error if the inputs are unit quaternions).
    """
    a = np.moveaxis(np.asarray(q0, dtype=np.float64), axis, 0)
    b = np.moveaxis(np.asarray(q1, dtype=np.float64), axis, 0)
    t = np.asarray(t, dtype=np.float64)
    shape = np.broadcast_shapes(a.shape[1:], b.shape[1:], t.shape)
    flat = lambda x: np.broadcast_to(x, shape).ravel()  # noqa: E731
    q = slerp_components([flat(c) for c in a], [flat(c) for c in b], flat(t), normalize=normalize)
    return np.stack([c.reshape(shape) for c in q], axis=axis)


def slerp_components(a, b, t, normalize: bool = False) -> list[np.ndarray]:
    """:func:`slerp` on quaternions given as 4 separate component arrays ``(w, x, y, z)``.

    Keeping components apart keeps every temporary small (fast for large
    batches processed in chunks).  Not normalised unless asked.
    """
    d = a[0] * b[0]
    d += a[1] * b[1]
    d += a[2] * b[2]
    d += a[3] * b[3]
    sgn = np.copysign(1.0, d)
    np.abs(d, out=d)
    np.minimum(d, 1.0, out=d)
    omega = np.arccos(d)
    so = np.sqrt((1.0 - d) * (1.0 + d))  # sin(omega), accurate for small angles too
    small = so < 1e-6
    # sin((1-t)w)/sin(w) = cos(tw) - cos(w) sin(tw)/sin(w): one sin and one cos
    tw = t * omega
    w1 = np.sin(tw)
    w1 /= np.where(small, 1.0, so)
    w0 = np.cos(tw)
    w0 -= d * w1
    if np.any(small):  # tiny angle: normalised linear interpolation
        tt = np.broadcast_to(t, small.shape)[small]
        w1[small] = tt
        w0[small] = 1.0 - tt
    w1 *= sgn
    q = []
    for k in range(4):
        c = a[k] * w0
        c += b[k] * w1
        q.append(c)
    if normalize:
        n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        q = [c / n for c in q]
    return q


def yaw_R(angle_rad) -> np.ndarray:
    """Rotation matrices about ``+Y`` by ``angle_rad`` (maps +Z to (sin a, 0, cos a))."""
    return axis_R(1, angle_rad)


def heading_angle(R) -> np.ndarray:
    """Yaw (radians) of the local +Z axis projected on the XZ plane: ``atan2(f.x, f.z)``.

    Where the forward axis is (nearly) vertical the heading is read from the
    local +X axis instead (``atan2(-x.z, x.x)``), which agrees for pure yaws.
    """
    R = np.asarray(R, dtype=np.float64)
    fx, fz = R[..., 0, 2], R[..., 2, 2]
    h = np.arctan2(fx, fz)
    degenerate = np.hypot(fx, fz) < 1e-6
    if np.any(degenerate):
        h = np.where(degenerate, np.arctan2(-R[..., 2, 0], R[..., 0, 0]), h)
    return h


def wrap_angle(a, period: float = 2 * np.pi) -> np.ndarray:
    """Wrap angles into ``[-period/2, period/2)``."""
    a = np.asarray(a, dtype=np.float64)
    half = period / 2
    return (a + half) % period - half
