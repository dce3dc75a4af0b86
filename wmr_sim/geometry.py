"""Planar geometry shared by the model, the controllers and the tools (DESIGN 1)."""
from __future__ import annotations

import math

__all__ = ['wrap_angle', 'yaw_of_quaternion']

_TWO_PI = 2.0 * math.pi


def wrap_angle(a):
    """Angle(s) wrapped to [-pi, pi) [rad]; a float or a numpy array alike."""
    return (a + math.pi) % _TWO_PI - math.pi


def yaw_of_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad] in [-pi, pi] of the quaternion ``(x, y, z, w)``, of any nonzero norm."""
    n2 = x * x + y * y + z * z + w * w
    return math.atan2(2.0 * (w * z + x * y), n2 - 2.0 * (y * y + z * z))
