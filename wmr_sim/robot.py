"""
Robot parameters of the differential-drive WMR (DESIGN 2.1, paper Table 1).

The derived inertia terms of DESIGN 2.3 are computed once when the dataclass is
built, so the dynamics read plain float attributes in the hot path.
"""
from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ['RobotParams']


@dataclass(frozen=True)
class RobotParams:
    """
    Mass and geometry of the robot.

    Parameters
    ----------
    m_G : float
        Body mass [kg].
    m_W : float
        Mass of each driven wheel [kg].
    I_G : float
        Body inertia about the vertical axis through G [kg m^2].
    I_W : float
        Wheel inertia about its spin axis [kg m^2].
    I_D : float
        Wheel inertia about its vertical axis [kg m^2].
    a : float
        Distance from M (axle midpoint) forward to G [m].
    b : float
        Half the axle length [m].
    r : float
        Wheel radius [m].

    """

    m_G: float = 10.0
    m_W: float = 2.0
    I_G: float = 4.0
    I_W: float = 0.1
    I_D: float = 0.05
    a: float = 0.2
    b: float = 0.3
    r: float = 0.15

    # Derived (DESIGN 2.1 and 2.3); not constructor arguments.
    m: float = field(init=False, repr=False)
    I: float = field(init=False, repr=False)
    m11: float = field(init=False, repr=False)
    m12: float = field(init=False, repr=False)
    Q1: float = field(init=False, repr=False)
    Q2: float = field(init=False, repr=False)
    G: float = field(init=False, repr=False)
    beta: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ('m_G', 'I_G', 'I_W', 'b', 'r'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'robot.{name} must be > 0, got {getattr(self, name)!r}')
        for name in ('m_W', 'I_D', 'a'):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f'robot.{name} must be >= 0, got {getattr(self, name)!r}')
        m = self.m_G + 2.0 * self.m_W
        inertia = self.I_G + self.m_G * self.a**2 + 2.0 * self.m_W * self.b**2 + 2.0 * self.I_D
        k = self.r / (4.0 * self.b**2)
        q1 = k * (m * self.b**2 + inertia)
        q2 = k * (m * self.b**2 - inertia)
        values = {
            'm': m,
            'I': inertia,
            'Q1': q1,
            'Q2': q2,
            'm11': self.r * q1 + self.I_W,
            'm12': self.r * q2,
            # G = (a m_G r / 2b) [1, -1]: the magnitude.
            'G': self.a * self.m_G * self.r / (2.0 * self.b),
            # B = beta * omega * [[0, 1], [-1, 0]] (no-slip Coriolis term, with the factor a).
            'beta': self.a * self.m_G * self.r**2 / (2.0 * self.b),
        }
        for key, value in values.items():
            object.__setattr__(self, key, value)

    def with_payload(self, mass: float = 0.0, inertia: float = 0.0) -> 'RobotParams':
        """Return a copy whose body carries an extra mass [kg] and inertia [kg m^2] at G."""
        return RobotParams(
            m_G=self.m_G + mass, m_W=self.m_W, I_G=self.I_G + inertia, I_W=self.I_W,
            I_D=self.I_D, a=self.a, b=self.b, r=self.r,
        )
