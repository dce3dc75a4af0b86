"""
Wheel-spin guard: detect a wheel that breaks traction, limit the torque that spins it (DESIGN 13).

The guard compares each wheel's surface speed with the ground speed of its contact point that
the odometry twist gives, ``s_i = r w_i - (chi +- b omega)`` [m/s] (right wheel +, DESIGN
2.2). A wheel spins when ``|s_i|`` exceeds ``s0 + k_ratio |v_i|`` (``v_i = chi +- b omega``):
the speed-proportional part admits the kinematic slip models' ratios (``s = S/(1 - S) |v|``,
0.43 |v| at ``S = 0.3``), the constant part encoder and odometry noise at standstill. The
torque that drives the spin then gets a ceiling: the torque the floor transmits, estimated
from the wheel's own dynamics over the last period (``r F + tau_d = tau' - I_W w_dot``, plus
the wheel's share of the ground's acceleration), minus ``k_s`` times the slip above a target
on the curve's stable side: a slip regulator that keeps the wheel gripping instead of cutting
it loose. The limit ends once the slip has stayed below the release threshold for ``hold_s``
and the command fits under the ceiling. Before the threshold trips, :meth:`spinning` already
reports a spin setting in (a slip growing faster than ``onset_accel``), so that the caller
stops learning from the first periods of lost traction. The guard only ever reduces the
magnitude of a torque in the spin's direction (it never adds torque nor reverses one). Plain
floats, no numpy: it runs every step.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Optional, Tuple

__all__ = ['TractionParams', 'TractionGuard']

_OFF = math.inf    # the ceiling of a wheel the guard does not limit
_TIME_EPS = 1e-9   # [s]: a hold-off of n steps of dt ends at the n-th step despite rounding
_TORQUE_EPS = 1e-9   # [N m]: a ramp that reached the command releases despite rounding
_SQRT2 = math.sqrt(2.0)   # the rise of the onset test differences two noisy slips


@dataclass(frozen=True)
class TractionParams:
    """
    Parameters of the wheel-spin guard (DESIGN 13).

    Parameters
    ----------
    enabled : bool
        Whether the guard limits anything (off: torques pass, ``active`` stays False).
    slip_threshold : float
        ``s0`` [m/s] (> 0): slip speed that counts as a spin at standstill.
    slip_ratio : float
        ``k_ratio`` (>= 0): slip speed per unit contact speed added to ``s0``.
    release_fraction : float
        In (0, 1): the slip must fall below this fraction of the spin threshold to release.
    hold_s : float
        Time [s] (>= 0) the slip must stay below the release threshold before a release.
    target_slip : float
        ``s_t`` [m/s] (> 0): the slip the regulator holds at standstill; below
        ``release_fraction slip_threshold``.
    target_ratio : float
        ``k_t`` (>= 0): target slip added per unit contact speed; below
        ``release_fraction slip_ratio``. ``s_t + k_t |v|`` lies on the curve's stable side
        (DESIGN 13).
    slip_gain : float
        ``k_s`` [N m/(m/s)] (> 0): torque taken off the transmissible estimate per unit slip
        above the target.
    onset_accel : float
        ``a_on`` [m/s^2] (> 0): a slip growing faster than this (above ``onset_slip``) is a
        spin setting in; :meth:`TractionGuard.spinning` reports it before the threshold trips.
    onset_slip : float
        ``s_a`` [m/s] (>= 0): the slip below which no onset is reported.
    noise_sigmas : float
        ``n`` (>= 0): the spin threshold and the onset's rise are raised by ``n`` standard
        deviations of the slip's measurement noise (:meth:`TractionGuard.set_noise`).
    slip_damping : float
        ``k_d`` [N m s/m] (>= 0): ``dob_adp_traction`` subtracts ``k_d s_i`` from each wheel's
        torque while a slip rises (:meth:`TractionGuard.slip_rising`), DESIGN 13.1; 0: off.
    damping_hold_s : float
        Time [s] (>= 0) the damping stays on after the last rising slip.
    damping_onset_accel : float
        ``a_d`` [m/s^2] (> 0): a slip growing faster than this (above ``damping_onset_slip``)
        switches the damping on; far below ``onset_accel``, since the damping only takes
        torque out of a wheel that slips.
    damping_onset_slip : float
        ``s_d`` [m/s] (>= 0): the slip below which the damping does not switch on.

    """

    enabled: bool = True
    slip_threshold: float = 0.1
    slip_ratio: float = 0.6
    release_fraction: float = 0.5
    hold_s: float = 0.1
    target_slip: float = 0.04
    target_ratio: float = 0.0
    slip_gain: float = 8.0
    onset_accel: float = 2.5
    onset_slip: float = 0.05
    noise_sigmas: float = 4.5
    slip_damping: float = 10.0
    damping_hold_s: float = 1.0
    damping_onset_accel: float = 0.3
    damping_onset_slip: float = 0.02

    def __post_init__(self) -> None:
        if not self.slip_threshold > 0.0:
            raise ValueError('controller.traction.slip_threshold must be > 0')
        if not self.slip_ratio >= 0.0:
            raise ValueError('controller.traction.slip_ratio must be >= 0')
        if not 0.0 < self.release_fraction < 1.0:
            raise ValueError('controller.traction.release_fraction must lie in (0, 1)')
        if not self.hold_s >= 0.0:
            raise ValueError('controller.traction.hold_s must be >= 0')
        if not 0.0 < self.target_slip < self.release_fraction * self.slip_threshold:
            raise ValueError('controller.traction.target_slip must lie in '
                             '(0, release_fraction slip_threshold)')
        if not (0.0 <= self.target_ratio < self.release_fraction * self.slip_ratio
                or self.target_ratio == self.slip_ratio == 0.0):
            raise ValueError('controller.traction.target_ratio must lie in '
                             '[0, release_fraction slip_ratio)')
        if not self.slip_gain > 0.0:
            raise ValueError('controller.traction.slip_gain must be > 0')
        if not self.onset_accel > 0.0:
            raise ValueError('controller.traction.onset_accel must be > 0')
        if not self.onset_slip >= 0.0:
            raise ValueError('controller.traction.onset_slip must be >= 0')
        if not (math.isfinite(self.noise_sigmas) and self.noise_sigmas >= 0.0):
            raise ValueError('controller.traction.noise_sigmas must be >= 0')
        if not (math.isfinite(self.slip_damping) and self.slip_damping >= 0.0):
            raise ValueError('controller.traction.slip_damping must be >= 0')
        if not self.damping_hold_s >= 0.0:
            raise ValueError('controller.traction.damping_hold_s must be >= 0')
        if not self.damping_onset_accel > 0.0:
            raise ValueError('controller.traction.damping_onset_accel must be > 0')
        if not self.damping_onset_slip >= 0.0:
            raise ValueError('controller.traction.damping_onset_slip must be >= 0')


class TractionGuard:
    """
    Stateful wheel-spin guard of the two wheels (DESIGN 13).

    Parameters
    ----------
    params : TractionParams
    r, b : float
        Nominal wheel radius and half axle [m] (> 0).
    I_W : float
        Nominal wheel inertia about its spin axis [kg m^2] (> 0).

    Attributes
    ----------
    active : bool
        True while a wheel's torque is limited or its release is pending (hold-off).
    slip : tuple of float
        The last slip speeds ``(s_R, s_L)`` [m/s].

    """

    def __init__(self, params: TractionParams, r: float, b: float, I_W: float) -> None:
        self.params = params
        self.noise_std = 0.0      # std of the slip's measurement noise [m/s]
        self.set_robot(r, b, I_W)
        self.reset()

    def set_noise(self, chi_var: float, omega_var: float, wheel_speed_var: float) -> None:
        """
        Take the white noise of the measurements the slip is computed from (DESIGN 13).

        ``chi_var`` [m^2/s^2], ``omega_var`` [rad^2/s^2] of the odometry twist,
        ``wheel_speed_var`` [rad^2/s^2] of each encoder: the slip ``r w - (chi +- b omega)``
        then has the standard deviation ``sqrt(r^2 var_w + var_chi + b^2 var_omega)``.
        """
        v = self.r * self.r * wheel_speed_var + chi_var + self.b * self.b * omega_var
        self.noise_std = math.sqrt(v) if v > 0.0 and math.isfinite(v) else 0.0

    def set_robot(self, r: float, b: float, I_W: float) -> None:
        """Take new nominal wheel radius, half axle [m] and wheel inertia [kg m^2] (all > 0)."""
        if not (r > 0.0 and b > 0.0 and I_W > 0.0):
            raise ValueError('TractionGuard: r, b and I_W must be > 0')
        self.r = float(r)
        self.b = float(b)
        self.I_W = float(I_W)

    def reset(self) -> None:
        """Forget every spin: no limit, no hold-off."""
        self._ceiling: List[float] = [_OFF, _OFF]   # largest torque in the spin direction
        self._dir: List[float] = [0.0, 0.0]         # +1 / -1: the direction of the spin
        self._hold: List[float] = [0.0, 0.0]        # hold-off time left [s]
        self._s_prev: List[Optional[float]] = [None, None]   # slip at the last call [m/s]
        self._tau_prev: List[float] = [0.0, 0.0]    # torque let through at the last call [N m]
        self._inertia_rate = 0.0                    # I_W / (r dt) [N m s/m]
        self._dt = 0.0                              # the last call's dt; 0: no slip before
        self.active = False
        self.slip: Tuple[float, float] = (0.0, 0.0)

    def spinning(self, w_R: float, w_L: float, chi: float, omega: float) -> bool:
        """
        Whether a wheel spins, a spin sets in, or a limit is still in force (DESIGN 13).

        A spin sets in when the slip grows, away from zero, faster than ``onset_accel`` since
        the last :meth:`limit` (and exceeds ``onset_slip``): the caller holds what it learns
        from then on, before the spin threshold trips. It changes no torque.
        """
        p = self.params
        return self._slip_test(w_R, w_L, chi, omega, p.onset_accel, p.onset_slip)

    def slip_rising(self, w_R: float, w_L: float, chi: float, omega: float) -> bool:
        """
        Whether a wheel's slip rises the way a spin begins, for the slip damping (DESIGN 13.1).

        The test of :meth:`spinning` with the damping's thresholds ``damping_onset_accel`` and
        ``damping_onset_slip``: a slip above ``damping_onset_slip`` growing away from zero
        faster than ``damping_onset_accel`` since the last :meth:`limit`, or a spin, or a limit
        in force. It changes no torque.
        """
        p = self.params
        return self._slip_test(w_R, w_L, chi, omega, p.damping_onset_accel,
                               p.damping_onset_slip)

    def _slip_test(self, w_R: float, w_L: float, chi: float, omega: float, accel: float,
                   slip_min: float) -> bool:
        if not self.params.enabled:
            return False
        if self.active:
            return True
        p = self.params
        bo = self.b * omega
        margin = p.noise_sigmas * self.noise_std
        rise = accel * self._dt + _SQRT2 * margin
        for w, v, last in ((w_R, chi + bo, self.slip[0]), (w_L, chi - bo, self.slip[1])):
            s = self.r * w - v
            size = abs(s)
            if size > p.slip_threshold + margin + p.slip_ratio * abs(v):
                return True
            if (self._dt > 0.0 and size > slip_min
                    and (s - last if s > 0.0 else last - s) > rise):
                return True
        return False

    def limit(self, w_R: float, w_L: float, chi: float, omega: float, tau_R: float,
              tau_L: float, dt: float) -> Tuple[float, float]:
        """
        Return the torques [N m] the guard lets through this step.

        Parameters
        ----------
        w_R, w_L : float
            Wheel speeds [rad/s] (encoders).
        chi, omega : float
            Forward speed [m/s] and yaw rate [rad/s] of M (odometry twist).
        tau_R, tau_L : float
            The control law's torques [N m].
        dt : float
            Time since the last call [s] (>= 0): it runs the hold-off and differentiates the
            slip for the transmissible-torque estimate (0: the last ceiling is kept).

        Returns
        -------
        (tau_R, tau_L) : tuple of float
            Each equal to the input, or of the same sign and smaller magnitude, or zero.

        """
        bo = self.b * omega
        v_R = chi + bo
        v_L = chi - bo
        s_R = self.r * w_R - v_R
        s_L = self.r * w_L - v_L
        self.slip = (s_R, s_L)
        if not self.params.enabled:
            return tau_R, tau_L
        self._inertia_rate = self.I_W / (self.r * dt) if dt > 0.0 else 0.0
        self._dt = dt
        out = (self._wheel(0, s_R, v_R, tau_R, dt), self._wheel(1, s_L, v_L, tau_L, dt))
        self.active = self._ceiling[0] != _OFF or self._ceiling[1] != _OFF
        return out

    def _wheel(self, i: int, s: float, v: float, tau: float, dt: float) -> float:
        p = self.params
        spin = p.slip_threshold + p.noise_sigmas * self.noise_std + p.slip_ratio * abs(v)
        size = abs(s)
        s_prev, tau_prev = self._s_prev[i], self._tau_prev[i]
        self._s_prev[i] = s
        if size > spin:                               # spinning: regulate this wheel's slip
            self._dir[i] = 1.0 if s > 0.0 else -1.0
            self._hold[i] = p.hold_s
        elif self._ceiling[i] == _OFF:
            self._tau_prev[i] = tau
            return tau
        elif size > p.release_fraction * spin:        # hysteresis band: the hold-off restarts
            self._hold[i] = p.hold_s
        else:
            self._hold[i] = max(0.0, self._hold[i] - dt)
        d = self._dir[i]
        if dt > 0.0 and s_prev is not None:
            # Transmissible torque r F + tau_d from the wheel's own dynamics over the last
            # period, plus the wheel's share of the ground's acceleration, then the slip term
            # (DESIGN 13).
            ceiling = (d * tau_prev - self._inertia_rate * d * (s - s_prev)
                       + p.slip_gain * (p.target_slip + p.target_ratio * abs(v) - d * s))
            ceiling = max(0.0, ceiling)
        else:
            ceiling = 0.0 if self._ceiling[i] == _OFF else self._ceiling[i]
        self._ceiling[i] = ceiling
        drive = tau * d                               # torque component along the spin
        if self._hold[i] <= _TIME_EPS and drive <= ceiling + _TORQUE_EPS:
            self._ceiling[i] = _OFF                   # released: the command fits again
            out = tau
        else:
            out = d * ceiling if drive > ceiling else tau
        self._tau_prev[i] = out
        return out
