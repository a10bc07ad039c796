"""Foot contacts from joint heights and speeds: thresholds with hysteresis.

A contact switches **on** where a joint is both low and slow — height at
most ``floor + HEIGHT_ON × H`` and speed at most ``SPEED_ON × H`` per
second — and **off** where it is high or fast (``HEIGHT_OFF``,
``SPEED_OFF``); in between it keeps its state.  ``H`` is the body's height
and ``floor`` the joint's own low height in the clip (its 2nd percentile),
so the thresholds follow each file's floor, scale and units.  The two
thresholds per quantity (hysteresis) keep a contact from flickering when a
planted foot jitters around one threshold.
"""
from __future__ import annotations

import numpy as np

__all__ = ["hysteresis", "foot_contacts", "HEIGHT_ON", "HEIGHT_OFF", "SPEED_ON", "SPEED_OFF", "FLOOR_PERCENTILE"]

HEIGHT_ON, HEIGHT_OFF = 0.03, 0.05     # × body height above the joint's floor
SPEED_ON, SPEED_OFF = 0.15, 0.3        # × body height per second
FLOOR_PERCENTILE = 2.0


def hysteresis(on: np.ndarray, off: np.ndarray) -> np.ndarray:
    """State along axis 0: True from an ``on`` frame until the next ``off`` frame (``off`` wins ties).

    Starts False.  ``on`` and ``off`` are boolean arrays of the same shape ``(n, …)``.
    """
    on = np.asarray(on, dtype=bool)
    off = np.asarray(off, dtype=bool)
    n = on.shape[0]
    t = np.arange(n).reshape((n,) + (1,) * (on.ndim - 1))
    last_on = np.maximum.accumulate(np.where(on & ~off, t, -1), axis=0)
    last_off = np.maximum.accumulate(np.where(off, t, -1), axis=0)
    return last_on > last_off


def foot_contacts(heights: np.ndarray, speeds: np.ndarray, body_height: float) -> tuple[np.ndarray, dict]:
    """Contacts ``(n, K)`` of K joints in one clip, and the thresholds used (per joint, file units).

    Parameters
    ----------
    heights : (n, K) heights above any fixed level (up axis)
    speeds : (n, K) speeds (units per second)
    body_height : the body's height H (units)
    """
    h = np.asarray(heights, dtype=np.float64)
    v = np.asarray(speeds, dtype=np.float64)
    floor = np.percentile(h, FLOOR_PERCENTILE, axis=0) if len(h) else np.zeros(h.shape[1])
    th = {"floor": floor, "height_on": floor + HEIGHT_ON * body_height, "height_off": floor + HEIGHT_OFF * body_height,
          "speed_on": np.full(h.shape[1], SPEED_ON * body_height), "speed_off": np.full(h.shape[1], SPEED_OFF * body_height)}
    on = (h <= th["height_on"]) & (v <= th["speed_on"])
    off = (h > th["height_off"]) | (v > th["speed_off"])
    return hysteresis(on, off), th
