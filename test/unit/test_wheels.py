"""
Wheel configuration (DESIGN 17.1): names, order and signs between the model and a driver.

The oracle is the round trip through the real messages: whatever the driver's convention,
what the plant publishes and the controller reads back is the model's ``(right, left)``, and
the command the controller sends is applied to the right wheel as the model's ``tau_R``.
"""
from __future__ import annotations

import itertools

from builtin_interfaces.msg import Time
from hypothesis import given, strategies as st
import pytest
from sensor_msgs.msg import JointState

from wmr_sim.paramspec import validate
from wmr_sim.ros import messages as rm
from wmr_sim.wheels import wheel_map, WHEEL_SPECS, WheelMap

TURTLEBOT = ('wheel_left_joint', 'wheel_right_joint')
MAPS = [WheelMap('wheel_right_joint', 'wheel_left_joint', sr, sl, rf)
        for sr, sl, rf in itertools.product((1.0, -1.0), (1.0, -1.0), (True, False))]
finite = st.floats(-1e3, 1e3, allow_nan=False)


def test_default_is_the_model_convention():
    w = WheelMap()
    assert w.to_driver(1.5, -2.0) == (1.5, -2.0) == w.from_driver(1.5, -2.0)
    assert w.command_fields == ('tau_R', 'tau_L')
    assert rm.command_msg(w.to_driver(1.0, 2.0), fields=w.command_fields) == rm.command_msg(
        (1.0, 2.0))    # the default command is the same message as before


@pytest.mark.parametrize('w', MAPS)
@given(right=finite, left=finite)
def test_the_plant_and_the_controller_agree_through_the_messages(w, right, left):
    # plant: joint_states in the driver's order and signs ...
    js = rm.joint_state_msg(Time(), w.command_joints, (0.0, 0.0), w.to_driver(right, left),
                            (0.0, 0.0))
    # ... listed in any order by the driver, with another joint in between.
    js.name = [js.name[1], 'caster_joint', js.name[0]]
    js.velocity = [js.velocity[1], 7.0, js.velocity[0]]
    js.position = js.effort = [0.0, 0.0, 0.0]
    assert w.from_joints(*rm.wheels_from_joint_state(js, w.by_name)) == (right, left)
    # controller -> plant: the efforts in the command's order come back as (tau_R, tau_L).
    msg = rm.command_msg(w.to_driver(right, left), fields=w.command_fields)
    efforts, _ = rm.command_from_msg(msg)
    assert w.from_driver(*efforts) == (right, left)


def test_a_mirrored_left_motor_reads_negative_when_driving_forward():
    """TurtleBot-style: left listed first, its motor mirrored; the robot drives forward."""
    values = validate({'wheels.right_joint': 'wheel_right_joint',
                       'wheels.left_joint': 'wheel_left_joint', 'wheels.left_sign': -1.0,
                       'wheels.command_joints': list(TURTLEBOT)}, WHEEL_SPECS, 'controller')
    w = wheel_map(values, 'controller')
    assert w.command_joints == TURTLEBOT and w.command_fields == ('tau_L', 'tau_R')
    # Both wheels forward at 4 rad/s: the mirrored joint turns the other way.
    msg = JointState(name=list(TURTLEBOT), velocity=[-4.0, 4.0], position=[0.0, 0.0])
    assert w.from_joints(*rm.wheels_from_joint_state(msg, w.by_name)) == (4.0, 4.0)
    # Forward torques (right 2, left 3): the left motor is driven negative, listed first.
    assert w.to_driver(2.0, 3.0) == (-3.0, 2.0)
