"""Inertialization: the offset between two motion streams, decayed to zero over a blend.

At a jump from an old stream to a new one, the output goes on showing the
new stream plus an *offset* that starts as the difference between the two
(the old stream's pose, and its velocity) and decays to exactly zero at the
end of the blend (Bollo, GDC 2016; Holden, "Inertialization", 2018).  The
decay here is the quintic polynomial with

    x(0) = x0,  x'(0) = v0,  x''(0) = 0,      x(D) = x'(D) = x''(D) = 0,

that is ``x(k) = x0·h0(k/D) + v0·D·h1(k/D)`` with the Hermite quintics
``h0(t) = 1 − 10t³ + 15t⁴ − 6t⁵`` and ``h1(t) = t − 6t³ + 8t⁴ − 3t⁵``.
A critically damped spring never reaches zero, so it would have to be cut
off (a jump at the cut) or run past the blend; the polynomial ends exactly
at the blend's last frame with zero velocity and acceleration (C² where the
new stream takes over alone) and continues the old stream's pose and
velocity where the blend starts (C¹).  Frames are the time unit.
"""
from __future__ import annotations

import numpy as np

__all__ = ["quintic_decay", "h0", "h1"]


def h0(t):
    """Position basis: 1 at t=0, 0 at t=1, zero slope and curvature at both ends."""
    t = np.asarray(t, dtype=np.float64)
    t3 = t * t * t
    return 1.0 - 10.0 * t3 + 15.0 * t3 * t - 6.0 * t3 * t * t


def h1(t):
    """Velocity basis: slope 1 at t=0; value, slope and curvature 0 at t=1 (curvature 0 at t=0 too)."""
    t = np.asarray(t, dtype=np.float64)
    t3 = t * t * t
    return t - 6.0 * t3 + 8.0 * t3 * t - 3.0 * t3 * t * t


def quintic_decay(x0, v0, k, D):
    """The offset ``k`` frames into a blend of ``D`` frames (``k`` clipped to [0, D]).

    Parameters
    ----------
    x0, v0 : array_like (..., m)
        Offset and its velocity (per frame) at k = 0.
    k : array_like
        Frames since the jump; broadcast against the leading axes of ``x0``
        (give it shape ``(n, 1)`` for ``n`` frames of one offset vector).
    D : float > 0
        Frames until the offset is zero.
    """
    t = np.clip(np.asarray(k, dtype=np.float64) / float(D), 0.0, 1.0)
    return np.asarray(x0, dtype=np.float64) * h0(t) + np.asarray(v0, dtype=np.float64) * (float(D) * h1(t))
