"""Fixed-step RK4 with zero-order-hold input (DESIGN 2.4)."""
from __future__ import annotations

from typing import Callable, Sequence, Tuple

from wmr_sim.model import derivative, PlantParams

__all__ = ['rk4_step', 'integrate']


def rk4_step(t: float, state: Sequence[float], tau: Sequence[float], dt: float, p: PlantParams,
             f: Callable = derivative) -> Tuple[float, ...]:
    """
    Advance ``state`` from ``t`` to ``t + dt`` with ``tau`` held constant.

    Parameters
    ----------
    t, dt : float
        Start time and step [s].
    state : sequence of floats
        The plant state at ``t`` (``wmr_sim.model``).
    tau : sequence of 2 floats
        Wheel torques held over the step [N m].
    p : PlantParams
        The plant's parameters.
    f : callable
        ``f(t, state, tau, p)``; the plant derivative by default.

    """
    h = 0.5 * dt
    k1 = f(t, state, tau, p)
    s2 = tuple(xi + h * ki for xi, ki in zip(state, k1))
    k2 = f(t + h, s2, tau, p)
    s3 = tuple(xi + h * ki for xi, ki in zip(state, k2))
    k3 = f(t + h, s3, tau, p)
    s4 = tuple(xi + dt * ki for xi, ki in zip(state, k3))
    k4 = f(t + dt, s4, tau, p)
    w = dt / 6.0
    return tuple(xi + w * (a + 2.0 * (b_ + c) + d) for xi, a, b_, c, d in zip(state, k1, k2, k3,
                                                                              k4))


def integrate(t: float, state: Sequence[float], tau: Sequence[float], duration: float,
              substeps: int,
              p: PlantParams) -> Tuple[float, ...]:
    """Integrate over ``duration`` [s] in ``substeps`` equal RK4 steps with ZOH torque."""
    dt = duration / substeps
    for i in range(substeps):
        state = rk4_step(t + i * dt, state, tau, dt, p)
    return tuple(state)
