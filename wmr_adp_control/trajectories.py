"""
Reference trajectories of the axle midpoint M with analytic derivatives.

Every trajectory is a path ``P(phi)`` traversed with a time law ``phi(t)`` that
starts from rest with a smooth speed ramp. The reference is the desired motion
of M; the controller forms its target point from it (DESIGN 3 and 12).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import NamedTuple, Tuple

__all__ = ['Reference', 'CircleParams', 'FigureEightParams', 'LineTurnParams',
           'TrajectoryParams', 'reference', 'time_law']


class Reference(NamedTuple):
    """Desired motion of M at one time, odom frame, SI units."""

    x: float
    y: float
    theta: float        # heading [rad]
    vx: float
    vy: float
    omega: float        # heading rate [rad/s]
    ax: float
    ay: float
    alpha: float        # heading acceleration [rad/s^2]


@dataclass(frozen=True)
class CircleParams:
    """Counter-clockwise circle starting at angle ``start_angle`` on it."""

    center: Tuple[float, float] = (0.0, 0.0)
    radius: float = 2.0
    start_angle: float = -math.pi / 2.0


@dataclass(frozen=True)
class FigureEightParams:
    """Lemniscate of Gerono ``(A sin phi, B sin phi cos phi)`` about ``center``."""

    center: Tuple[float, float] = (0.0, 0.0)
    half_length: float = 2.0
    half_width: float = 1.5


@dataclass(frozen=True)
class LineTurnParams:
    """A straight, an arc of ``turn_angle`` and radius ``turn_radius``, a straight."""

    start: Tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    first_length: float = 3.0
    turn_radius: float = 1.0
    turn_angle: float = math.pi / 2.0


@dataclass(frozen=True)
class TrajectoryParams:
    """
    Which path, how fast, how it starts.

    Parameters
    ----------
    kind : str
        ``circle``, ``figure_eight`` or ``line_turn``.
    speed : float
        Path speed after the ramp [m/s] (circle, line_turn); for ``figure_eight``
        the speed at the crossing point.
    ramp_time_s : float
        Duration of the smooth start from rest [s] (0: start at full speed).

    """

    kind: str = 'circle'
    speed: float = 0.5
    ramp_time_s: float = 2.0
    circle: CircleParams = CircleParams()
    figure_eight: FigureEightParams = FigureEightParams()
    line_turn: LineTurnParams = LineTurnParams()

    def __post_init__(self) -> None:
        if self.kind not in ('circle', 'figure_eight', 'line_turn'):
            raise ValueError('trajectory.type must be circle, figure_eight or line_turn, '
                             f'got {self.kind!r}')
        if not self.speed > 0.0:
            raise ValueError('trajectory.speed must be > 0')
        if self.ramp_time_s < 0.0:
            raise ValueError('trajectory.ramp_time_s must be >= 0')
        if not self.circle.radius > 0.0:
            raise ValueError('trajectory.circle.radius must be > 0')
        if not (self.figure_eight.half_length > 0.0 and self.figure_eight.half_width > 0.0):
            raise ValueError('trajectory.figure_eight sizes must be > 0')
        if not (self.line_turn.turn_radius > 0.0 and self.line_turn.first_length >= 0.0):
            raise ValueError('trajectory.line_turn.turn_radius must be > 0, first_length >= 0')


def time_law(t: float, ramp: float) -> Tuple[float, float, float]:
    """Warped time ``g(t)`` with ``g' = smoothstep(t/ramp)``; returns (g, g', g'')."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if ramp <= 0.0 or t >= ramp:
        return t - 0.5 * ramp, 1.0, 0.0
    u = t / ramp
    return ramp * (u**3 - 0.5 * u**4), u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / ramp


def _circle(phi: float, c: CircleParams):
    R = c.radius
    a = c.start_angle + phi / R          # phi is arc length
    ca, sa = math.cos(a), math.sin(a)
    pos = (c.center[0] + R * ca, c.center[1] + R * sa)
    d1 = (-sa, ca)
    d2 = (-ca / R, -sa / R)
    d3 = (sa / R**2, -ca / R**2)
    return pos, d1, d2, d3, a + math.pi / 2.0


def _figure_eight(phi: float, f: FigureEightParams):
    A, B = f.half_length, f.half_width
    s, c = math.sin(phi), math.cos(phi)
    s2, c2 = math.sin(2 * phi), math.cos(2 * phi)
    pos = (f.center[0] + A * s, f.center[1] + 0.5 * B * s2)
    d1 = (A * c, B * c2)
    d2 = (-A * s, -2.0 * B * s2)
    d3 = (-A * c, -4.0 * B * c2)
    return pos, d1, d2, d3, None


def _line_turn(sarc: float, p: LineTurnParams):
    h0 = p.heading
    l1, R = p.first_length, p.turn_radius
    la = R * abs(p.turn_angle)
    sign = 1.0 if p.turn_angle >= 0.0 else -1.0
    c0, s0 = math.cos(h0), math.sin(h0)
    if sarc <= l1:
        pos = (p.start[0] + sarc * c0, p.start[1] + sarc * s0)
        return pos, (c0, s0), (0.0, 0.0), (0.0, 0.0), h0
    # Centre of the arc, to the left (sign > 0) or right of the first segment's end.
    ex, ey = p.start[0] + l1 * c0, p.start[1] + l1 * s0
    cx, cy = ex - sign * R * s0, ey + sign * R * c0
    a = min(sarc - l1, la)
    h = h0 + sign * a / R
    ch, sh = math.cos(h), math.sin(h)
    end = (cx + sign * R * sh, cy - sign * R * ch)
    if sarc - l1 <= la:
        k = sign / R
        return end, (ch, sh), (-k * sh, k * ch), (-k * k * ch, -k * k * sh), h
    rest = sarc - l1 - la
    return (end[0] + rest * ch, end[1] + rest * sh), (ch, sh), (0.0, 0.0), (0.0, 0.0), h


def reference(t: float, p: TrajectoryParams) -> Reference:
    """Desired pose, velocity and acceleration of M at time ``t`` [s]."""
    g, g1, g2 = time_law(t, p.ramp_time_s)
    if p.kind == 'circle':
        phi, phid, phidd = p.speed * g, p.speed * g1, p.speed * g2
        pos, d1, d2, d3, theta = _circle(phi, p.circle)
    elif p.kind == 'figure_eight':
        # |P'(0)| = sqrt(A^2 + B^2): scale so that the crossing speed is `speed`.
        k = p.speed / math.hypot(p.figure_eight.half_length, p.figure_eight.half_width)
        phi, phid, phidd = k * g, k * g1, k * g2
        pos, d1, d2, d3, theta = _figure_eight(phi, p.figure_eight)
    else:
        phi, phid, phidd = p.speed * g, p.speed * g1, p.speed * g2
        pos, d1, d2, d3, theta = _line_turn(phi, p.line_turn)
    if theta is None:
        theta = math.atan2(d1[1], d1[0])
    n2 = d1[0] ** 2 + d1[1] ** 2
    cross12 = d1[0] * d2[1] - d1[1] * d2[0]
    cross13 = d1[0] * d3[1] - d1[1] * d3[0]
    dtheta = cross12 / n2
    ddtheta = (cross13 * n2 - cross12 * 2.0 * (d1[0] * d2[0] + d1[1] * d2[1])) / (n2 * n2)
    return Reference(
        pos[0], pos[1], theta,
        d1[0] * phid, d1[1] * phid, dtheta * phid,
        d2[0] * phid**2 + d1[0] * phidd, d2[1] * phid**2 + d1[1] * phidd,
        ddtheta * phid**2 + dtheta * phidd)
