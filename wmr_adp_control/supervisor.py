"""
Mode supervisor of the start-anywhere controller (DESIGN 14.1, 14.3).

Two nested regions of the tracking state ``x = [x1; x2]`` and the heading error ``e_th``:
the local law (DOB + ADP or an ablation) may take over inside ``R_in`` and keeps control
while the state stays inside ``R_out``; elsewhere the recovery law of
:mod:`wmr_adp_control.recovery` drives. The gap between the two is the hysteresis; a dwell in
``R_in`` and a blend of the two torques make the hand-over bumpless.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Sequence

from wmr_adp_control.recovery import RecoveryParams

__all__ = ['SupervisorParams', 'Region', 'in_region', 'ModeMachine', 'TRACK', 'RECOVER',
           'BLEND', 'MODES']

TRACK = 'track'        # the local law alone
RECOVER = 'recover'    # the recovery law alone
BLEND = 'blend'        # hand-over: recovery torque faded into the local law's
MODES = (TRACK, RECOVER, BLEND)


@dataclass(frozen=True)
class Region:
    """
    A box of the tracking state and the heading error.

    Parameters
    ----------
    radius : float
        Largest ``|x1|`` [m] (control-point error).
    speed : float
        Largest ``|x2|`` [m/s].
    heading : float
        Largest ``|e_th|`` [rad].
    lead : float
        Smallest ``e1 = L + x1[0]`` [m]: how far ahead of M, along its axis, the target must
        be.

    """

    radius: float
    speed: float
    heading: float
    lead: float


def in_region(x: Sequence[float], heading_error: float, e1: float, region: Region) -> bool:
    """
    Whether the state lies inside ``region`` (bounds included).

    ``x = [x1; x2]`` [m, m/s], the heading error [rad] and ``e1`` [m] of the same instant.
    """
    return (math.hypot(x[0], x[1]) <= region.radius and math.hypot(x[2], x[3]) <= region.speed
            and abs(heading_error) <= region.heading and e1 >= region.lead)


@dataclass(frozen=True)
class SupervisorParams:
    """
    The regions, the hand-over timing and the recovery gains.

    Parameters
    ----------
    enabled : bool
        False: the local law always drives (the paper's controller, no recovery).
    enter : Region
        ``R_in``: where the local law may take over.
    leave : Region
        ``R_out`` (contains ``R_in``): the local law keeps control inside it.
    dwell_s : float
        Time the state must stay in ``R_in`` before the hand-over [s].
    blend_s : float
        Duration of the torque blend at the hand-over [s] (0: switch at once).
    recovery : RecoveryParams

    """

    enabled: bool = True
    enter: Region = Region(0.2, 0.3, 0.5, 0.1)
    leave: Region = Region(0.3, 0.6, 1.0, 0.07)
    dwell_s: float = 0.2
    blend_s: float = 0.5
    recovery: RecoveryParams = field(default_factory=RecoveryParams)

    def __post_init__(self) -> None:
        for name in ('radius', 'speed', 'heading'):
            lo, hi = getattr(self.enter, name), getattr(self.leave, name)
            if not 0.0 < lo <= hi:
                raise ValueError(f'controller.supervisor: need 0 < enter.{name} <= '
                                 f'leave.{name}, got {lo!r}, {hi!r}')
        if not self.enter.lead >= self.leave.lead:
            raise ValueError('controller.supervisor: need enter.lead >= leave.lead')
        if not self.leave.heading < math.pi / 2.0:
            raise ValueError('controller.supervisor.leave.heading must be < pi/2 (DESIGN 14.1)')
        if self.dwell_s < 0.0 or self.blend_s < 0.0:
            raise ValueError('controller.supervisor.dwell_s and blend_s must be >= 0')


class ModeMachine:
    """
    The supervisor's mode: ``track``, ``recover`` or ``blend``, with hysteresis and dwell.

    Call :meth:`update` once per control step with the region tests of the step's state.
    ``weight`` is the share of the local law in the applied torque (0 in ``recover``, rising
    linearly to 1 over ``blend_s`` in ``blend``, 1 in ``track``).
    """

    def __init__(self, params: SupervisorParams) -> None:
        self.params = params
        self.mode = ''              # no step yet
        self.weight = 0.0
        self.handovers = 0          # recover -> local hand-overs
        self.fallbacks = 0          # local -> recover
        self._dwell = 0.0
        self._blend = 0.0

    def reset(self) -> None:
        """Forget the mode: the next update decides afresh (a new run)."""
        self.mode = ''
        self.weight = 0.0
        self._dwell = self._blend = 0.0

    def update(self, inside_enter: bool, inside_leave: bool, dt: float) -> str:
        """
        Advance by one step of ``dt`` [s] and return the mode for this step.

        On the first step the local law takes over at once if the state is in ``R_in``
        (nothing to blend from); otherwise the recovery law starts.
        """
        p = self.params
        mode = self.mode
        if not mode:
            mode = TRACK if inside_enter else RECOVER
        elif mode == RECOVER:
            self._dwell = self._dwell + dt if inside_enter else 0.0
            if inside_enter and self._dwell >= p.dwell_s:
                self.handovers += 1
                self._blend = 0.0
                mode = BLEND if p.blend_s > 0.0 else TRACK
        elif not inside_leave:
            self.fallbacks += 1
            self._dwell = 0.0
            mode = RECOVER
        elif mode == BLEND:
            self._blend += dt
            if self._blend >= p.blend_s:
                mode = TRACK
        self.mode = mode
        if mode == TRACK:
            self.weight = 1.0
        elif mode == RECOVER:
            self.weight = 0.0
        else:
            self.weight = min(1.0, self._blend / p.blend_s)
        return mode
