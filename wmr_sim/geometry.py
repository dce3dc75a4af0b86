"""Planar geometry shared by the model, the controllers and the tools (DESIGN 1)."""
from __future__ import annotations

import math

__all__ = ['wrap_angle']

_TWO_PI = 2.0 * math.pi


def wrap_angle(a):
    """Angle(s) wrapped to [-pi, pi) [rad]; a float or a numpy array alike."""
    return (a + math.pi) % _TWO_PI - math.pi
