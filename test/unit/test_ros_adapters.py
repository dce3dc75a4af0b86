"""Message conversions and the rules that reject bad input (ros.messages, ros.adapters)."""
from __future__ import annotations

import math

import pytest

msgs = pytest.importorskip('nav_msgs.msg', reason='ROS message packages not importable')

from wmr_adp_control.controllers.interface import ControllerStatus, Measurement  # noqa: E402
from wmr_adp_control.interfaces import (CRITIC_WEIGHT_FIELDS, DISTURBANCE_FIELDS,  # noqa: E402
                                        TRACKING_ERROR_FIELDS)
from wmr_adp_control.ros import adapters as ad  # noqa: E402
from wmr_adp_control.trajectories import Reference, reference, TrajectoryParams  # noqa: E402
from wmr_sim import interfaces as robot_itf  # noqa: E402
from wmr_sim import timebase  # noqa: E402
from wmr_sim.interfaces import COMMAND_FIELDS, fields_from_label, GROUND_TRUTH_FIELDS  # noqa: E402
from wmr_sim.ros import messages as rm  # noqa: E402
from wmr_sim.ros import stamps  # noqa: E402

JOINTS = ('right_wheel_joint', 'left_wheel_joint')


def test_stamps_are_exact_nanoseconds():
    for ns in (0, 1, 999_999_999, 1_000_000_000, 12_340_000_000, 2**40 + 7):
        assert stamps.stamp_to_ns(stamps.ns_to_stamp(ns)) == ns
    assert timebase.seconds_to_ns(0.07) == 70_000_000
    # k * period as the plant computes it: every step has a distinct, exact stamp
    grid = [timebase.seconds_to_ns(k * 0.01) for k in range(100000)]
    assert grid == [k * 10_000_000 for k in range(100000)]
    assert stamps.stamp_to_seconds(stamps.ns_to_stamp(1_500_000_000)) == 1.5


@pytest.mark.parametrize('yaw', [0.0, 0.3, -2.5, math.pi - 1e-9, 7.0, -13.0])
def test_yaw_quaternion_round_trip(yaw):
    q = rm.yaw_to_quaternion(yaw)
    back = rm.quaternion_to_yaw(q)
    assert math.isclose(math.cos(back), math.cos(yaw), abs_tol=1e-15)
    assert math.isclose(math.sin(back), math.sin(yaw), abs_tol=1e-15)
    assert -math.pi <= back <= math.pi


def test_quaternion_not_normalised_and_rejections():
    from geometry_msgs.msg import Quaternion

    q = rm.yaw_to_quaternion(1.0)
    q2 = Quaternion(x=0.0, y=0.0, z=3.0 * q.z, w=3.0 * q.w)
    assert math.isclose(rm.quaternion_to_yaw(q2), 1.0, abs_tol=1e-15)
    with pytest.raises(rm.Rejected, match='zero norm'):
        rm.quaternion_to_yaw(Quaternion(x=0.0, y=0.0, z=0.0, w=0.0))
    with pytest.raises(rm.Rejected, match='not finite'):
        rm.quaternion_to_yaw(Quaternion(x=0.0, y=0.0, z=float('nan'), w=1.0))


def test_labelled_arrays_carry_the_interface_fields():
    for fields in (GROUND_TRUTH_FIELDS, TRACKING_ERROR_FIELDS, DISTURBANCE_FIELDS,
                   CRITIC_WEIGHT_FIELDS, COMMAND_FIELDS):
        values = [float(i) for i in range(len(fields))]
        msg = rm.labelled_array(fields, values)
        assert rm.array_fields(msg) == fields
        assert fields_from_label(msg.layout.dim[0].label) == fields
        assert msg.layout.dim[0].size == len(fields) and msg.layout.dim[0].stride == len(fields)
        assert rm.array_as_dict(msg) == dict(zip(fields, values))
        again = rm.labelled_array(fields, [v + 1 for v in values], out=msg)
        assert again is msg and list(msg.data) == [v + 1 for v in values]
        assert rm.array_fields(msg) == fields
    with pytest.raises(ValueError):
        rm.labelled_array(COMMAND_FIELDS, [1.0])


def test_array_as_dict_rejects_unlabelled_or_mismatched():
    from std_msgs.msg import Float64MultiArray

    with pytest.raises(rm.Rejected, match='no layout label'):
        rm.array_as_dict(Float64MultiArray(data=[1.0]))
    msg = rm.labelled_array(COMMAND_FIELDS, [1.0, 2.0])
    msg.data = [1.0, 2.0, 3.0]
    with pytest.raises(rm.Rejected, match='2 fields'):
        rm.array_as_dict(msg)


def test_command_round_trip_and_clamp():
    from std_msgs.msg import Float64MultiArray

    tau, clamped = rm.command_from_msg(rm.command_msg((1.5, -2.25)), max_effort=40.0)
    assert tau == (1.5, -2.25) and not clamped
    tau, clamped = rm.command_from_msg(Float64MultiArray(data=[55.0, -41.0]), max_effort=40.0)
    assert tau == (40.0, -40.0) and clamped
    # bare data (no layout), as ros2_control commanders send it
    assert rm.command_from_msg(Float64MultiArray(data=[0.0, 0.0]))[0] == (0.0, 0.0)


@pytest.mark.parametrize('data, reason', [
    ([], 'expected 2 efforts'), ([1.0], 'expected 2 efforts'), ([1.0, 2.0, 3.0], 'got 3'),
    ([float('nan'), 0.0], 'non-finite'), ([0.0, float('inf')], 'non-finite'),
])
def test_command_rejections(data, reason):
    from std_msgs.msg import Float64MultiArray

    with pytest.raises(rm.Rejected, match=reason):
        rm.command_from_msg(Float64MultiArray(data=data), max_effort=40.0)


def test_odometry_round_trip_and_frames():
    stamp = stamps.ns_to_stamp(1_230_000_000)
    msg = rm.odometry_msg(stamp, 1.25, -2.5, 7.0, 0.4, -0.03, 0.25, 'odom', 'base_link')
    assert msg.header.frame_id == 'odom' and msg.child_frame_id == 'base_link'
    assert stamps.stamp_to_ns(msg.header.stamp) == 1_230_000_000
    x, y, psi, chi, eta, om = rm.pose_twist_from_odometry(msg)
    assert (x, y, chi, eta, om) == (1.25, -2.5, 0.4, -0.03, 0.25)
    assert math.isclose(math.cos(psi), math.cos(7.0), abs_tol=1e-15)
    assert msg.twist.twist.linear.x == 0.4 and msg.twist.twist.linear.y == -0.03
    again = rm.odometry_msg(stamps.ns_to_stamp(5), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, out=msg)
    assert again is msg and msg.header.frame_id == 'odom' and msg.pose.pose.orientation.w == 1.0


def test_odometry_rejections():
    msg = rm.odometry_msg(stamps.ns_to_stamp(0), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    msg.twist.twist.angular.z = float('nan')
    with pytest.raises(rm.Rejected, match='not finite'):
        rm.pose_twist_from_odometry(msg)
    msg = rm.odometry_msg(stamps.ns_to_stamp(0), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    msg.pose.pose.orientation.w = 0.0
    with pytest.raises(rm.Rejected, match='quaternion'):
        rm.pose_twist_from_odometry(msg)


def test_joint_states_by_name_in_any_order():
    stamp = stamps.ns_to_stamp(0)
    msg = rm.joint_state_msg(stamp, JOINTS, (1.0, 2.0), (3.0, 4.0), (5.0, 6.0))
    assert list(msg.name) == list(JOINTS)
    assert list(msg.effort) == [5.0, 6.0] and list(msg.position) == [1.0, 2.0]
    assert rm.wheels_from_joint_state(msg, JOINTS) == (3.0, 4.0)
    swapped = rm.joint_state_msg(stamp, JOINTS[::-1] + ('caster',), (0, 0, 0), (4.0, 3.0, 9.0),
                                 (0, 0, 0))
    assert rm.wheels_from_joint_state(swapped, JOINTS) == (3.0, 4.0)
    meas = ad.measurement_from((1, 2, 3, 4, 5, 6), (7, 8))
    assert meas == Measurement(1, 2, 3, 4, 5, 6, 7, 8)


@pytest.mark.parametrize('names, vel, reason', [
    (('right_wheel_joint', 'left'), (1.0, 2.0), "'left_wheel_joint' missing"),
    (('right_wheel_joint', 'right_wheel_joint', 'left_wheel_joint'), (1.0, 2.0, 3.0),
     'repeated'),
    (JOINTS, (1.0,), '2 names but 1 velocities'),
    (JOINTS, (), '2 names but 0 velocities'),
    (JOINTS, (float('inf'), 0.0), 'not finite'),
])
def test_joint_state_rejections(names, vel, reason):
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.name = list(names)
    msg.velocity = list(vel)
    with pytest.raises(rm.Rejected, match=reason):
        rm.wheels_from_joint_state(msg, JOINTS)


def test_reference_round_trip():
    ref = reference(3.7, TrajectoryParams())
    msg = ad.reference_msg(stamps.ns_to_stamp(3_700_000_000), ref, 'odom')
    assert msg.header.frame_id == 'odom' and list(msg.joint_names) == ['base_link']
    pt = msg.points[0]
    assert pt.time_from_start.sec == 0 and pt.time_from_start.nanosec == 0
    assert (pt.transforms[0].translation.x, pt.transforms[0].translation.y) == (ref.x, ref.y)
    assert (pt.velocities[0].linear.x, pt.velocities[0].linear.y,
            pt.velocities[0].angular.z) == (ref.vx, ref.vy, ref.omega)
    assert (pt.accelerations[0].linear.x, pt.accelerations[0].linear.y,
            pt.accelerations[0].angular.z) == (ref.ax, ref.ay, ref.alpha)
    back = ad.reference_from_msg(msg)
    assert back._replace(theta=0.0) == ref._replace(theta=0.0)
    assert math.isclose(math.cos(back.theta), math.cos(ref.theta), abs_tol=1e-15)
    assert math.isclose(math.sin(back.theta), math.sin(ref.theta), abs_tol=1e-15)
    ref2 = reference(9.0, TrajectoryParams())
    assert ad.reference_msg(stamps.ns_to_stamp(9), ref2, out=msg) is msg
    assert ad.reference_from_msg(msg)._replace(theta=0.0) == ref2._replace(theta=0.0)


def test_reference_without_accelerations_defaults_to_zero():
    msg = ad.reference_msg(stamps.ns_to_stamp(0), Reference(1, 2, 0.5, 3, 4, 5, 6, 7, 8))
    msg.points[0].accelerations = []
    assert ad.reference_from_msg(msg)[6:] == (0.0, 0.0, 0.0)


def _ref_msg():
    return ad.reference_msg(stamps.ns_to_stamp(0), Reference(1, 2, 0.5, 3, 4, 5, 6, 7, 8))


@pytest.mark.parametrize('edit, reason', [
    (lambda m: setattr(m, 'joint_names', ['base_footprint']), 'joint_names must be'),
    (lambda m: setattr(m, 'joint_names', []), 'joint_names must be'),
    (lambda m: setattr(m, 'points', []), 'no point'),
    (lambda m: setattr(m.points[0], 'transforms', []), 'no transform'),
    (lambda m: setattr(m.points[0], 'velocities', []), 'no velocity'),
    (lambda m: setattr(m.points[0].velocities[0].linear, 'x', float('nan')), 'not finite'),
    (lambda m: setattr(m.points[0].transforms[0].rotation, 'w', float('inf')), 'not finite'),
])
def test_reference_rejections(edit, reason):
    msg = _ref_msg()
    edit(msg)
    with pytest.raises(rm.Rejected, match=reason):
        ad.reference_from_msg(msg)


def test_path_and_status_messages():
    refs = [reference(t, TrajectoryParams()) for t in (0.0, 1.0, 2.0)]
    path = ad.path_msg(stamps.ns_to_stamp(0), 'odom', refs)
    assert path.header.frame_id == 'odom' and len(path.poses) == 3
    assert path.poses[2].pose.position.x == refs[2].x

    st = ControllerStatus()
    st.x = (0.1, 0.2, 0.3, 0.4)
    st.e1, st.e2, st.heading_error = 0.3, 0.2, -0.1
    st.d_hat = (1.5, -2.5)
    meas = Measurement(0.0, 0.0, 0.0, 0, 0, 0, 0, 0)
    ref = Reference(3.0, 4.0, 0, 0, 0, 0, 0, 0, 0)
    te = rm.array_as_dict(ad.tracking_error_msg(2.5, st, meas, ref))
    assert te == {'t': 2.5, 'x1_1': 0.1, 'x1_2': 0.2, 'x2_1': 0.3, 'x2_2': 0.4, 'e1': 0.3,
                  'e2': 0.2, 'position_error': 5.0, 'heading_error': -0.1}
    assert rm.array_as_dict(ad.disturbance_msg(2.5, st)) == {'t': 2.5, 'd_hat_1': 1.5,
                                                             'd_hat_2': -2.5}
    w = ad.critic_weights_msg(range(10))
    assert list(w.data) == [float(i) for i in range(10)]


def test_ground_truth_from_model_evaluate():
    from wmr_sim.model import PlantParams, evaluate

    state = (0.5, -1.0, 0.3, 1.0, 2.0, 3.0, 2.5)
    tau = (1.0, -0.5)
    ev = evaluate(1.0, state, tau, PlantParams())
    gt = rm.array_as_dict(rm.ground_truth_msg(1.0, state, ev, tau))
    assert list(gt) == list(GROUND_TRUTH_FIELDS)
    assert (gt['x'], gt['y'], gt['psi'], gt['w_R'], gt['w_L']) == (0.5, -1.0, 0.3, 3.0, 2.5)
    assert (gt['tau_R'], gt['tau_L']) == tau
    assert (gt['chi'], gt['omega'], gt['eta_dot']) == (ev.chi, ev.omega, ev.eta_dot)
    assert ((gt['chi_dot'], gt['eta_ddot'], gt['omega_dot'])
            == (ev.chi_dot, ev.eta_ddot, ev.omega_dot))
    assert (gt['tau_d_R'], gt['tau_d_L']) == (ev.tau_d_R, ev.tau_d_L)


# -- the rules for garbage on the controller's inputs (README fault table) -------------------

def test_frames_must_be_the_configured_ones():
    msg = rm.odometry_msg(stamps.ns_to_stamp(0), 1.0, 2.0, 0.3, 0.4, 0.0, 0.1)
    assert rm.pose_twist_from_odometry(msg, 'odom', 'base_link')[0] == 1.0
    msg.header.frame_id = 'map'
    assert rm.pose_twist_from_odometry(msg)[0] == 1.0          # not checked without frames
    with pytest.raises(rm.Rejected, match="frame_id 'map', expected 'odom'"):
        rm.pose_twist_from_odometry(msg, 'odom', 'base_link')
    msg.header.frame_id = 'odom'
    msg.child_frame_id = 'base_footprint'
    with pytest.raises(rm.Rejected, match="child_frame_id 'base_footprint'"):
        rm.pose_twist_from_odometry(msg, 'odom', 'base_link')
    ref = _ref_msg()
    assert ad.reference_from_msg(ref, 'odom').x == 1
    ref.header.frame_id = 'map'
    with pytest.raises(rm.Rejected, match="reference frame_id 'map', expected 'odom'"):
        ad.reference_from_msg(ref, 'odom')


@pytest.mark.parametrize('field', ['position.x', 'position.y', 'linear.x', 'linear.y',
                                   'angular.z'])
def test_absurd_odometry_values_are_rejected(field):
    big = rm.MAX_MAGNITUDE
    for value, ok in ((big, True), (-big, True), (big * (1 + 1e-12), False), (-1e300, False)):
        msg = rm.odometry_msg(stamps.ns_to_stamp(0), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        part, attr = field.split('.')
        obj = msg.pose.pose.position if part == 'position' else getattr(msg.twist.twist, part)
        setattr(obj, attr, value)
        if ok:
            assert value in rm.pose_twist_from_odometry(msg)
        else:
            with pytest.raises(rm.Rejected, match='magnitude'):
                rm.pose_twist_from_odometry(msg)


def test_absurd_wheel_speeds_and_reference_values_are_rejected():
    from sensor_msgs.msg import JointState

    msg = JointState(name=list(JOINTS), velocity=[rm.MAX_MAGNITUDE, -rm.MAX_MAGNITUDE])
    assert rm.wheels_from_joint_state(msg, JOINTS) == (1e6, -1e6)
    msg.velocity = [0.0, -1e300]
    with pytest.raises(rm.Rejected, match="velocity of 'left_wheel_joint' has magnitude"):
        rm.wheels_from_joint_state(msg, JOINTS)
    msg.velocity, msg.position, msg.effort = [0.0, 0.0], [1e300, float('nan')], [float('inf')]
    assert rm.wheels_from_joint_state(msg, JOINTS) == (0.0, 0.0)   # not read, not checked
    for path in ('transforms.translation.x', 'velocities.angular.z', 'accelerations.linear.y'):
        ref = _ref_msg()
        group, part, attr = path.split('.')
        setattr(getattr(getattr(ref.points[0], group)[0], part), attr, 1e300)
        with pytest.raises(rm.Rejected, match='magnitude'):
            ad.reference_from_msg(ref)
    ref = _ref_msg()
    ref.points[0].transforms[0].rotation.z = 1e300     # an unnormalised quaternion is fine
    assert ad.reference_from_msg(ref).theta == pytest.approx(math.pi)


def test_clock_rule():
    from builtin_interfaces.msg import Time

    assert stamps.clock_problem(Time(sec=0, nanosec=0)) is None
    assert stamps.clock_problem(Time(sec=2 ** 31 - 1, nanosec=999_999_999)) is None
    assert 'negative' in stamps.clock_problem(Time(sec=-1, nanosec=999_999_999))
    assert 'nanosec' in stamps.clock_problem(Time(sec=1, nanosec=1_000_000_000))
    assert stamps.stamp_to_ns(Time(sec=2 ** 31 - 1, nanosec=999_999_999)) == timebase.MAX_STAMP_NS


@pytest.mark.parametrize('stamp_ns', [0, 10_000_000, timebase.MAX_STAMP_NS - 5])
def test_command_stamp_round_trip_and_refill(stamp_ns):
    from wmr_sim.interfaces import COMMAND_FIELDS

    msg = rm.command_msg((1.0, -2.0), stamp_ns=stamp_ns)
    assert rm.command_stamp(msg) == stamp_ns
    assert rm.array_fields(msg) == COMMAND_FIELDS                  # the fields still read
    assert rm.command_from_msg(msg, 40.0) == ((1.0, -2.0), False)
    again = rm.command_msg((0.0, 0.0), msg, stamp_ns + 5)          # refilled in place
    assert again is msg and rm.command_stamp(msg) == stamp_ns + 5
    assert rm.command_stamp(rm.command_msg((0.0, 0.0), msg)) is None   # mark removed


def test_unmarked_or_unreadable_command_stamp_is_none():
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    assert rm.command_stamp(Float64MultiArray(data=[1.0, 2.0])) is None
    for mark in ('x', '9' * 400, str(timebase.MAX_STAMP_NS + 1), '1.5', ''):
        msg = rm.command_msg((1.0, 2.0))
        msg.layout.dim.append(MultiArrayDimension(label=robot_itf.COMMAND_STAMP_LABEL + mark,
                                                  size=1))
        assert rm.command_stamp(msg) is None, mark
    assert rm.command_stamp(rm.command_msg((1.0, 2.0), stamp_ns=-1)) == -1   # answers no step
