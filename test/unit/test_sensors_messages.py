"""Sensor readings <-> messages (ros.sensor_messages): round trips and the rejection rules."""
from __future__ import annotations

import math

import pytest

pytest.importorskip('sensor_msgs.msg', reason='ROS message packages not importable')

from rclpy.serialization import serialize_message  # noqa: E402

from wmr_sim.ros import messages as rm  # noqa: E402
from wmr_sim.ros import sensor_messages as sm  # noqa: E402
from wmr_sim.ros.stamps import ns_to_stamp  # noqa: E402
from wmr_sim.sensors.readings import (FixReading, ImuReading, OdomReading,  # noqa: E402
                                      WheelOdomReading, WheelReading)
from wmr_sim.tyre import GRAVITY  # noqa: E402

STAMP_NS = 12_340_000_000
STAMP = ns_to_stamp(STAMP_NS)
T = 12.34
JOINTS = ('right_wheel_joint', 'left_wheel_joint')


def _close(a, b):
    assert type(a) is type(b)
    for u, v in zip(a, b):
        assert u == pytest.approx(v, abs=1e-12), (a, b)


def test_round_trips():
    odom = OdomReading(T, 1.5, -2.0, 2.5, 0.4, -0.02, 0.3, (1e-4, 2e-4, 3e-4), (4e-4, 5e-4, 6e-4))
    msg = sm.odom_reading_msg(STAMP, odom)
    _close(sm.odom_reading_from_msg(msg, 'odom', 'base_link'), odom)
    assert msg.pose.covariance[14] == 0.0 and msg.twist.covariance[35] == 6e-4
    # refilled in place: the same message object, the new values
    again = OdomReading(T, 0.0, 0.0, -3.0, 0.0, 0.0, 0.0)
    assert sm.odom_reading_msg(STAMP, again, out=msg) is msg
    _close(sm.odom_reading_from_msg(msg), again)

    wodom = WheelOdomReading(T, 0.3, 0.2, -1.0, 0.5, -0.1, (0.01, 0.01, 0.02), (0.04, 0.04, 0.1))
    msg = sm.wheel_odom_msg(STAMP, wodom)
    assert msg.twist.twist.linear.y == 0.0
    _close(sm.wheel_odom_reading_from_msg(msg, 'odom', 'base_link'), wodom)

    imu = ImuReading(T, 0.25, 1.2, -0.7, 2.5e-5, 2.5e-3)
    msg = sm.imu_msg(STAMP, imu)
    assert msg.orientation_covariance[0] == -1.0
    assert msg.linear_acceleration.z == GRAVITY and msg.header.frame_id == 'base_link'
    assert list(msg.angular_velocity_covariance) == [2.5e-5, 0, 0, 0, 2.5e-5, 0, 0, 0, 2.5e-5]
    _close(sm.imu_reading_from_msg(msg, 'base_link'), imu)

    fix = FixReading(T, -4.0, 3.0, 3.1, (1e-4, 1e-4, 4e-4))
    msg = sm.fix_msg(STAMP, fix)
    _close(sm.fix_reading_from_msg(msg, 'odom'), fix)

    wheels = WheelReading(T, 10.0, -3.0, 4.0, 2.0, 0.0025)
    msg = rm.joint_state_msg(STAMP, JOINTS, (10.0, -3.0), (4.0, 2.0), (0.0, 0.0))
    _close(sm.wheel_reading_from_joint_state(msg, JOINTS, 0.0025), wheels)


def test_a_perfect_odom_reading_is_the_message_the_plant_always_sent():
    """Zero variances: the same bytes as the plain odometry message of the true state."""
    r = OdomReading(T, 1.5, -2.0, 2.5, 0.4, -0.02, 0.3)
    plain = rm.odometry_msg(STAMP, 1.5, -2.0, 2.5, 0.4, -0.02, 0.3)
    assert serialize_message(sm.odom_reading_msg(STAMP, r)) == serialize_message(plain)


def test_bad_messages_are_rejected():
    msg = sm.odom_reading_msg(STAMP, OdomReading(T, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    with pytest.raises(rm.Rejected, match='frame_id'):
        sm.odom_reading_from_msg(msg, 'map')
    msg.pose.covariance[7] = -1.0
    with pytest.raises(rm.Rejected, match='variance'):
        sm.odom_reading_from_msg(msg)
    msg.pose.covariance[7] = math.nan
    with pytest.raises(rm.Rejected, match='variance'):
        sm.wheel_odom_reading_from_msg(msg)

    imu = sm.imu_msg(STAMP, ImuReading(T, 0.1, 0.2, 0.3))
    with pytest.raises(rm.Rejected, match='frame_id'):
        sm.imu_reading_from_msg(imu, 'imu_link')
    imu.linear_acceleration.x = math.inf
    with pytest.raises(rm.Rejected, match='not finite'):
        sm.imu_reading_from_msg(imu)
    imu.linear_acceleration.x = 0.0
    imu.angular_velocity_covariance[0] = -1.0
    with pytest.raises(rm.Rejected, match='no angular velocity'):
        sm.imu_reading_from_msg(imu)

    fix = sm.fix_msg(STAMP, FixReading(T, 0.0, 0.0, 0.0))
    fix.pose.pose.position.y = 1e7
    with pytest.raises(rm.Rejected, match='magnitude'):
        sm.fix_reading_from_msg(fix)
    fix.pose.pose.position.y = 0.0
    fix.pose.pose.orientation.z = fix.pose.pose.orientation.w = 0.0
    with pytest.raises(rm.Rejected, match='zero norm'):
        sm.fix_reading_from_msg(fix)

    js = rm.joint_state_msg(STAMP, JOINTS, (0.0,), (1.0, 1.0), (0.0, 0.0))
    with pytest.raises(rm.Rejected, match='positions'):
        sm.wheel_reading_from_joint_state(js, JOINTS)
    js = rm.joint_state_msg(STAMP, JOINTS, (0.0, math.nan), (1.0, 1.0), (0.0, 0.0))
    with pytest.raises(rm.Rejected, match='wheel position'):
        sm.wheel_reading_from_joint_state(js, JOINTS)
