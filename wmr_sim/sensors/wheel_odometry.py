"""
Odometry from the wheel positions, as ros2_controllers' diff_drive_controller computes it.

Pure Python on plain floats, no rclpy (DESIGN 15). The same steps as that controller's
``Odometry`` class (``diff_drive_controller/src/odometry.cpp``):

- ``update(left_pos, right_pos, time)``: refuse an interval under 0.1 ms; the wheel travels
  ``r (phi - phi_old)``; ``linear`` = their mean, ``angular`` = their difference over the
  wheel separation (both per interval, not per second);
- ``integrateExact``: the arc of constant curvature through the interval, or the midpoint
  (second-order Runge-Kutta) step when ``|angular| < 1e-6``;
- the twist is the rolling mean over the last ``window`` intervals of ``linear / dt`` and
  ``angular / dt``.

It assumes rolling without slip: it has no lateral velocity, and a wheel that slips moves the
estimate by what the wheel turned, not by what the robot moved, so the pose drifts. Unlike the
controller, which starts at the origin of its own frame with the old positions at 0, it starts
wherever it is told (the plant starts it at the robot's true initial pose and wheel angles).
"""
from __future__ import annotations

from collections import deque
import math
from typing import Deque

__all__ = ['WheelOdometry']

MIN_INTERVAL_S = 0.0001     # diff_drive_controller: "cannot estimate the speed" below this
STRAIGHT_ANGULAR = 1e-6     # below this heading change per interval: the RK2 step


class WheelOdometry:
    """
    Pose and twist of the axle midpoint from the two wheel angles.

    Parameters
    ----------
    wheel_separation : float
        Distance between the wheels' contact points [m] (``2 b``).
    left_radius, right_radius : float
        Wheel radii [m].
    window : int
        Intervals in the rolling mean of the twist (the controller's
        ``velocity_rolling_window_size``).
    t0 : float
        Time [s] of the initial positions.
    left_pos0, right_pos0 : float
        Wheel angles [rad] at ``t0``.
    x0, y0, heading0 : float
        Initial pose [m, m, rad].

    Attributes
    ----------
    x, y, heading : float
        Pose [m, m, rad]; the heading is not wrapped (as in the controller).
    linear, angular : float
        Rolling-mean forward speed [m/s] and yaw rate [rad/s].
    timestamp : float
        Time [s] of the last accepted update.

    """

    def __init__(self, wheel_separation: float, left_radius: float, right_radius: float,
                 window: int = 10, t0: float = 0.0, left_pos0: float = 0.0,
                 right_pos0: float = 0.0, x0: float = 0.0, y0: float = 0.0,
                 heading0: float = 0.0) -> None:
        if not wheel_separation > 0.0 or not left_radius > 0.0 or not right_radius > 0.0:
            raise ValueError('wheel separation and radii must be positive')
        if window < 1:
            raise ValueError('window must be at least 1')
        self.wheel_separation = float(wheel_separation)
        self.left_radius = float(left_radius)
        self.right_radius = float(right_radius)
        self.x = float(x0)
        self.y = float(y0)
        self.heading = float(heading0)
        self.linear = 0.0
        self.angular = 0.0
        self.timestamp = float(t0)
        self._left_old = left_pos0 * self.left_radius
        self._right_old = right_pos0 * self.right_radius
        self._linear_window: Deque[float] = deque(maxlen=window)
        self._angular_window: Deque[float] = deque(maxlen=window)

    def update(self, left_pos: float, right_pos: float, time: float) -> bool:
        """
        Integrate the wheels' travel since the last update; False if the interval is too short.

        Parameters
        ----------
        left_pos, right_pos : float
            Wheel angles [rad].
        time : float
            Their time [s].

        Returns
        -------
        bool
            False (and nothing changes) when ``time`` is less than 0.1 ms after the last
            accepted update.

        """
        dt = time - self.timestamp
        if dt < MIN_INTERVAL_S:
            return False
        left = left_pos * self.left_radius
        right = right_pos * self.right_radius
        left_travel = left - self._left_old
        right_travel = right - self._right_old
        self._left_old = left
        self._right_old = right
        linear = (left_travel + right_travel) * 0.5
        angular = (right_travel - left_travel) / self.wheel_separation
        self._integrate_exact(linear, angular)
        self.timestamp = time
        self._linear_window.append(linear / dt)
        self._angular_window.append(angular / dt)
        self.linear = sum(self._linear_window) / len(self._linear_window)
        self.angular = sum(self._angular_window) / len(self._angular_window)
        return True

    def _integrate_exact(self, linear: float, angular: float) -> None:
        """Move along the arc of ``linear`` [m] turning ``angular`` [rad]."""
        if abs(angular) < STRAIGHT_ANGULAR:
            direction = self.heading + angular * 0.5
            self.x += linear * math.cos(direction)
            self.y += linear * math.sin(direction)
            self.heading += angular
            return
        old = self.heading
        radius = linear / angular
        self.heading += angular
        self.x += radius * (math.sin(self.heading) - math.sin(old))
        self.y += -radius * (math.cos(self.heading) - math.cos(old))
