"""
Which joint is which wheel, which way it turns, and the order of the effort command (DESIGN 17.1).

The model's wheel quantities are right then left, positive when the wheel drives the robot
forward. A driver names its joints as it likes (TurtleBot: ``wheel_left_joint``,
``wheel_right_joint``), lists them in any order in ``joint_states``, takes its
JointGroupEffortController command in the order of that controller's ``joints`` list, and may
mount one motor mirrored, so that a positive joint velocity drives that side backwards.
:class:`WheelMap` converts between the two conventions on plain numbers; the plant and the
controller share it, so a simulated robot can stand in for any such driver. No rclpy.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Tuple

from wmr_sim.interfaces import COMMAND_FIELDS, WHEEL_JOINTS
from wmr_sim.paramspec import ConfigError, ParamSpec

__all__ = ['WHEEL_SPECS', 'WheelMap', 'wheel_map']

WHEEL_SPECS = (
    ParamSpec('wheels.right_joint', WHEEL_JOINTS[0],
              'joint of the right wheel in joint_states (matched by name, in any order)'),
    ParamSpec('wheels.left_joint', WHEEL_JOINTS[1],
              'joint of the left wheel in joint_states (matched by name, in any order)'),
    ParamSpec('wheels.right_sign', 1.0,
              'right wheel direction: 1.0 if a positive joint velocity and effort drive the '
              'robot forward, -1.0 for a mirrored motor', -1.0, 1.0),
    ParamSpec('wheels.left_sign', 1.0,
              'left wheel direction: 1.0 if a positive joint velocity and effort drive the '
              'robot forward, -1.0 for a mirrored motor', -1.0, 1.0),
    ParamSpec('wheels.command_joints', list(WHEEL_JOINTS),
              "the effort command's order: the JointGroupEffortController 'joints' list "
              '(the two wheel joints)', length=2),
)


@dataclass(frozen=True)
class WheelMap:
    """
    The driver's wheel convention; the default is the model's own (no conversion).

    Attributes
    ----------
    right_joint, left_joint : str
        Joint names of the right and the left wheel.
    right_sign, left_sign : float
        +1 or -1: driver value = sign * model value, for angles [rad], speeds [rad/s] and
        efforts [N m] alike.
    right_first : bool
        The effort command (and the plant's ``joint_states``) lists the right wheel first.

    """

    right_joint: str = WHEEL_JOINTS[0]
    left_joint: str = WHEEL_JOINTS[1]
    right_sign: float = 1.0
    left_sign: float = 1.0
    right_first: bool = True

    @property
    def by_name(self) -> Tuple[str, str]:
        """Return the joint names right then left (the model's order)."""
        return self.right_joint, self.left_joint

    @property
    def command_joints(self) -> Tuple[str, str]:
        """Return the joint names in the command's order."""
        return self.by_name if self.right_first else (self.left_joint, self.right_joint)

    @property
    def command_fields(self) -> Tuple[str, str]:
        """Return the command's field labels in its order (COMMAND_FIELDS reordered)."""
        return COMMAND_FIELDS if self.right_first else (COMMAND_FIELDS[1], COMMAND_FIELDS[0])

    def from_joints(self, right: float, left: float) -> Tuple[float, float]:
        """Return the model's ``(right, left)`` from the driver's values of the two joints."""
        return self.right_sign * right, self.left_sign * left

    def to_driver(self, right: float, left: float) -> Tuple[float, float]:
        """Return the driver's values in the command's order from the model's right, left."""
        r, lf = self.right_sign * right, self.left_sign * left
        return (r, lf) if self.right_first else (lf, r)

    def from_driver(self, first: float, second: float) -> Tuple[float, float]:
        """Inverse of :meth:`to_driver`: the model's ``(right, left)``."""
        r, lf = (first, second) if self.right_first else (second, first)
        return self.right_sign * r, self.left_sign * lf


def wheel_map(values: Mapping[str, Any], section: str) -> WheelMap:
    """
    Build the WheelMap of validated ``wheels.*`` entries (WHEEL_SPECS) of ``section``.

    Raises
    ------
    ConfigError
        Naming the key: an empty or repeated joint name, a sign other than +-1, or a command
        order that is not the two wheel joints.

    """
    right, left = values['wheels.right_joint'].strip(), values['wheels.left_joint'].strip()
    if not right or not left:
        raise ConfigError(f'{section}.wheels.right_joint / left_joint: a joint name is empty')
    if right == left:
        raise ConfigError(f"{section}.wheels.left_joint: '{left}' is also the right wheel")
    for side in ('right', 'left'):
        if values[f'wheels.{side}_sign'] not in (1.0, -1.0):
            raise ConfigError(f'{section}.wheels.{side}_sign: must be 1.0 or -1.0, got '
                              f"{values[f'wheels.{side}_sign']}")
    order = tuple(j.strip() for j in values['wheels.command_joints'])
    if sorted(order) != sorted((right, left)):
        raise ConfigError(f'{section}.wheels.command_joints: must list {right!r} and {left!r} '
                          f'(the wheel joints) once each, got {list(order)}')
    return WheelMap(right, left, values['wheels.right_sign'], values['wheels.left_sign'],
                    order[0] == right)
