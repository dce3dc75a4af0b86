"""
External disturbance torque tau_d(t) on the wheels (DESIGN 2.4).

The profile is a pure function of time (the seeded noise is a fixed sum of
sinusoids drawn once from the seed), so a run is reproducible and smooth enough
for RK4 wherever the profile itself is smooth.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
import random
from typing import Tuple

__all__ = ['DisturbanceParams', 'disturbance_torque']

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class DisturbanceParams:
    """
    Sum of constant, step, sinusoid and band-limited noise torques [N m].

    Parameters
    ----------
    constant : tuple of float
        Constant torque ``[right, left]`` [N m].
    step_time_s : float
        Time at which ``step_value`` switches on [s].
    step_value : tuple of float
        Step torque ``[right, left]`` [N m].
    sine_amplitude : tuple of float
        Sinusoid amplitude ``[right, left]`` [N m].
    sine_frequency_hz : float
    sine_phase : tuple of float
        Phase per wheel [rad].
    noise_rms : float
        RMS of the band-limited noise on each wheel [N m].
    noise_bandwidth_hz : float
        Highest frequency of the noise components [Hz].
    noise_components : int
        Number of sinusoids per wheel that make up the noise.
    noise_seed : int

    """

    constant: Tuple[float, float] = (0.0, 0.0)
    step_time_s: float = 0.0
    step_value: Tuple[float, float] = (0.0, 0.0)
    sine_amplitude: Tuple[float, float] = (0.0, 0.0)
    sine_frequency_hz: float = 0.0
    sine_phase: Tuple[float, float] = (0.0, 0.0)
    noise_rms: float = 0.0
    noise_bandwidth_hz: float = 1.0
    noise_components: int = 16
    noise_seed: int = 0
    # (amplitude, angular frequency, phase) per component and wheel, drawn from the seed.
    _noise: Tuple[Tuple[Tuple[float, float, float], ...], ...] = field(
        init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.noise_rms < 0.0:
            raise ValueError('disturbance.noise.rms must be >= 0')
        if self.noise_rms > 0.0 and not (self.noise_bandwidth_hz > 0.0
                                         and self.noise_components >= 1):
            raise ValueError('disturbance.noise needs bandwidth_hz > 0 and components >= 1')
        wheels = ()
        if self.noise_rms > 0.0:
            rng = random.Random(self.noise_seed)
            amp = self.noise_rms * math.sqrt(2.0 / self.noise_components)
            wheels = tuple(
                tuple((amp, _TWO_PI * rng.uniform(0.05, 1.0) * self.noise_bandwidth_hz,
                       rng.uniform(0.0, _TWO_PI)) for _ in range(self.noise_components))
                for _ in range(2))
        object.__setattr__(self, '_noise', wheels)


def disturbance_torque(t: float, p: DisturbanceParams) -> Tuple[float, float]:
    """Disturbance torque ``(tau_d_R, tau_d_L)`` [N m] at time ``t`` [s]."""
    d_R, d_L = p.constant
    if t >= p.step_time_s:
        d_R += p.step_value[0]
        d_L += p.step_value[1]
    if p.sine_frequency_hz > 0.0:
        om = _TWO_PI * p.sine_frequency_hz * t
        d_R += p.sine_amplitude[0] * math.sin(om + p.sine_phase[0])
        d_L += p.sine_amplitude[1] * math.sin(om + p.sine_phase[1])
    if p._noise:
        for amp, om, ph in p._noise[0]:
            d_R += amp * math.sin(om * t + ph)
        for amp, om, ph in p._noise[1]:
            d_L += amp * math.sin(om * t + ph)
    return d_R, d_L
