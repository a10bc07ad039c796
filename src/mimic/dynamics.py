"""Second-order information: pose-space velocity appended to every frame.

The paper's conclusion names its weakness: poses that look alike but move
in opposite directions (legs crossing forwards vs backwards) fall in the
same cut-point cluster, and a transition between them plays motion in
reverse.  Appending each frame's pose-space velocity separates them: two
frames are close only if both the pose *and* its motion agree.

Velocities are central differences within each clip (one-sided at clip
ends, never across a clip boundary), scaled so that the velocity block
carries ``weight²`` times the variance of the pose block.  ``weight = 0``
reproduces the paper's pose-only space.
"""
from __future__ import annotations

import numpy as np

from .errors import MimicError


def augment_with_velocity(Y: np.ndarray, clip_starts: np.ndarray, clip_stops: np.ndarray,
                          weight: float) -> tuple[np.ndarray, float]:
    """Return ``(Z, scale)`` with ``Z = [Y, scale * dY/dt]`` (float32).

    Parameters
    ----------
    Y : ndarray of shape (n_frames, d)
    clip_starts, clip_stops : ndarray of shape (n_clips,)
    weight : float >= 0
        Relative weight of the velocity block; 0 returns ``Y`` unchanged.
    """
    if weight < 0:
        raise MimicError(f"velocity weight must be >= 0, got {weight}")
    Y = np.asarray(Y, dtype=np.float32)
    if weight == 0:
        return Y, 0.0
    V = np.zeros_like(Y)
    for a, b in zip(clip_starts, clip_stops):
        a, b = int(a), int(b)
        if b - a >= 2:
            V[a:b] = np.gradient(Y[a:b], axis=0)
    var_y = float(Y.var(axis=0).sum())
    var_v = float(V.var(axis=0).sum())
    scale = weight * np.sqrt(var_y / var_v) if var_v > 0 else 0.0
    return np.ascontiguousarray(np.hstack([Y, V * np.float32(scale)]), dtype=np.float32), float(scale)
