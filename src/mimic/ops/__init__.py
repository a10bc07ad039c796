"""Numerical building blocks shared by the format adapters (rotations ...)."""
from . import rotations

__all__ = ["rotations"]
