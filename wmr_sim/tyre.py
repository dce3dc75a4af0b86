"""
Friction-limited wheel-floor contact: slip curve, friction circle and floor friction (DESIGN 2.6).

The contact force of a wheel follows from its slip velocity: the wheel surface against the
ground along the wheel (``vs = r w - v``, positive when the wheel turns faster than it rolls)
and the lateral ground speed of the contact (``eta_dot``). Normalised by a regularised speed
``V = max(|r w|, |v|, v0)`` they form the slip vector ``(kappa, alpha) = (vs, -eta_dot) / V``,
and the force is ``mu N MF(rho) (kappa, alpha) / rho`` with ``rho = |(kappa, alpha)|``: a magic
formula (Pacejka) on an isotropic friction circle, so ``|F| <= mu N`` always. Plain floats only:
this is on the plant's hot path.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Tuple

from wmr_sim.slip import logistic

__all__ = ['ContactParams', 'magic_formula', 'tyre_force', 'floor_mu', 'peak_slip', 'GRAVITY']

GRAVITY = 9.80665   # standard gravity [m/s^2]

# The parameter names (plant.traction.*) of the fields that must be positive.
_KEYS = {'mu': 'mu', 'regularisation_speed': 'regularisation_speed', 'shape_B': 'curve.B',
         'patch_edge_width': 'patch.edge_width', 'patch_mu': 'patch.mu'}


@dataclass(frozen=True)
class ContactParams:
    """
    Wheel-floor contact of the traction model (DESIGN 2.6).

    Parameters
    ----------
    mu : float
        Friction coefficient of the floor outside the patch (> 0).
    drive_load_fraction : float
        Share of the robot's weight carried by the two driven wheels, in (0, 1]; the caster
        carries the rest and transmits no horizontal force.
    regularisation_speed : float
        ``v0`` [m/s] (> 0): the slip ratio's denominator never falls below it, so the tyre
        acts as a viscous contact of stiffness ``mu N B C / v0`` [N/(m/s)] near standstill.
    shape_B, shape_C, shape_E : float
        Magic-formula stiffness factor (> 0), shape factor (in [1, 2)) and curvature factor (in
        [0, 1]): ``MF(rho) = sin(C atan(B rho - E (B rho - atan(B rho))))``.
    patch_enabled : bool
        Whether the rectangular low-friction patch exists.
    patch_x, patch_y : tuple of float
        Patch extent ``(min, max)`` in the odom frame [m].
    patch_edge_width : float
        Width of its logistic edge [m] (> 0).
    patch_mu : float
        Friction coefficient inside the patch (> 0).

    """

    mu: float = 0.8
    drive_load_fraction: float = 0.8
    regularisation_speed: float = 0.4
    shape_B: float = 10.0
    shape_C: float = 1.9
    shape_E: float = 0.97
    patch_enabled: bool = False
    patch_x: Tuple[float, float] = (-1.0, 1.0)
    patch_y: Tuple[float, float] = (-1.0, 1.0)
    patch_edge_width: float = 0.05
    patch_mu: float = 0.03

    def __post_init__(self) -> None:
        for name in ('mu', 'regularisation_speed', 'shape_B', 'patch_edge_width', 'patch_mu'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'traction.{_KEYS[name]} must be > 0, '
                                 f'got {getattr(self, name)!r}')
        if not 0.0 < self.drive_load_fraction <= 1.0:
            raise ValueError('traction.drive_load_fraction must lie in (0, 1]')
        if not 1.0 <= self.shape_C < 2.0:
            raise ValueError('traction.curve.C must lie in [1, 2) (a peak, then a falling side)')
        if not 0.0 <= self.shape_E <= 1.0:
            raise ValueError('traction.curve.E must lie in [0, 1] (the slope is largest at 0)')
        if self.patch_enabled and not (self.patch_x[0] < self.patch_x[1]
                                       and self.patch_y[0] < self.patch_y[1]):
            raise ValueError('traction.patch.x and traction.patch.y must be [min, max] with '
                             'min < max')

    @property
    def mu_max(self) -> float:
        """Largest friction coefficient anywhere on the floor."""
        return max(self.mu, self.patch_mu) if self.patch_enabled else self.mu


def magic_formula(rho: float, B: float, C: float, E: float) -> float:
    """Normalised slip curve ``MF(rho)`` in [-1, 1] of the slip magnitude ``rho`` (DESIGN 2.6)."""
    u = B * rho
    return math.sin(C * math.atan(u - E * (u - math.atan(u))))


def peak_slip(B: float, C: float, E: float) -> float:
    """
    Return the slip magnitude at which ``MF`` peaks (``MF = 1``): the stable side lies below.

    ``C atan(phi) = pi/2`` at ``phi = tan(pi / 2C)``; ``phi(rho)`` increases, so bisect it.
    """
    target = math.tan(0.5 * math.pi / C)
    lo, hi = 0.0, 1.0
    while hi * B - E * (hi * B - math.atan(hi * B)) < target:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        u = B * mid
        if u - E * (u - math.atan(u)) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def tyre_force(slip_long: float, slip_lat: float, speed: float, mu_n: float,
               p: ContactParams) -> Tuple[float, float]:
    """
    Contact force of the ground on one wheel [N], along and across the wheel.

    Parameters
    ----------
    slip_long : float
        ``r w - v`` [m/s]: wheel surface speed minus the contact point's forward speed.
    slip_lat : float
        ``-eta_dot`` [m/s]: minus the contact point's lateral speed (the force opposes it).
    speed : float
        Regularised reference speed ``V >= v0`` [m/s].
    mu_n : float
        Friction limit ``mu N`` at the contact [N].
    p : ContactParams
        The curve's shape factors.

    Returns
    -------
    (F_x, F_y) : tuple of float
        Along the slip vector, ``|F| = mu_n |MF(rho)| <= mu_n``.

    """
    kx = slip_long / speed
    ky = slip_lat / speed
    rho = math.hypot(kx, ky)
    if rho < 1e-12:
        gain = p.shape_B * p.shape_C     # MF(rho) / rho at rho -> 0
    else:
        gain = magic_formula(rho, p.shape_B, p.shape_C, p.shape_E) / rho
    k = mu_n * gain
    return k * kx, k * ky


def floor_mu(px: float, py: float, p: ContactParams) -> float:
    """
    Friction coefficient of the floor at ``(px, py)`` [m] in the odom frame.

    ``mu + (patch_mu - mu) P(px, py)`` with the smooth patch indicator ``P`` of DESIGN 2.4
    (four logistic edges of width ``patch_edge_width``).
    """
    if not p.patch_enabled:
        return p.mu
    w = p.patch_edge_width
    inside = (logistic((px - p.patch_x[0]) / w) * logistic((p.patch_x[1] - px) / w)
              * logistic((py - p.patch_y[0]) / w) * logistic((p.patch_y[1] - py) / w))
    return p.mu + (p.patch_mu - p.mu) * inside
