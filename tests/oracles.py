"""Textbook references used by several test modules (independent of mimic's own code)."""
import math

import numpy as np


def Rx(d):
    """Rotation by ``d`` degrees about +X."""
    c, s = math.cos(math.radians(d)), math.sin(math.radians(d))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Ry(d):
    """Rotation by ``d`` degrees about +Y."""
    c, s = math.cos(math.radians(d)), math.sin(math.radians(d))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def Rz(d):
    """Rotation by ``d`` degrees about +Z."""
    c, s = math.cos(math.radians(d)), math.sin(math.radians(d))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
