"""
Property-based tests (DESIGN 6, 8.5): no non-finite or out-of-limit value gets through.

The message adapters and a controller step never let a non-finite or out-of-limit value
through, whatever arrives. 13 000 generated inputs in all, derandomised so CI sees the same
cases every run.
"""
import math

from geometry_msgs.msg import Transform, Twist
from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from wmr_adp_control.controllers.factory import make_controller
from wmr_adp_control.controllers.interface import Measurement
from wmr_adp_control.controllers.params import ControllerParams, METHODS
from wmr_adp_control.ros import adapters as ad
from wmr_adp_control.trajectories import Reference
from wmr_sim.ros import messages as rm

ANY = st.floats(allow_nan=True, allow_infinity=True, width=64)
HUGE = st.one_of(ANY, st.floats(-1e300, 1e300), st.floats(-10.0, 10.0))


def _settings(n):
    return settings(max_examples=n, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


def _finite(values):
    return all(math.isfinite(v) for v in values)


@_settings(3000)
@given(st.lists(HUGE, min_size=0, max_size=4), st.floats(0.001, 1e4))
def test_command_adapter(data, max_effort):
    msg = Float64MultiArray(data=list(data))
    try:
        (tr, tl), clamped = rm.command_from_msg(msg, max_effort)
    except rm.Rejected:
        assert len(data) != 2 or not _finite(data)
        return
    assert len(data) == 2 and _finite(data)
    assert _finite((tr, tl)) and abs(tr) <= max_effort and abs(tl) <= max_effort
    assert clamped == (abs(data[0]) > max_effort or abs(data[1]) > max_effort)


@_settings(2000)
@given(st.lists(HUGE, min_size=9, max_size=9))
def test_odometry_adapter(v):
    msg = Odometry()
    p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    p.x, p.y, q.x, q.y, q.z, q.w, tw.linear.x, tw.linear.y, tw.angular.z = v
    try:
        out = rm.pose_twist_from_odometry(msg)
    except rm.Rejected:
        return
    assert _finite(out) and -math.pi - 1e-12 <= out[2] <= math.pi + 1e-12


NAMES = st.sampled_from(['right_wheel_joint', 'left_wheel_joint', 'caster', ''])


@_settings(2000)
@given(st.lists(NAMES, max_size=4), st.lists(HUGE, max_size=4))
def test_joint_state_adapter(names, velocities):
    msg = JointState(name=list(names), velocity=list(velocities))
    try:
        w = rm.wheels_from_joint_state(msg, ('right_wheel_joint', 'left_wheel_joint'))
    except rm.Rejected:
        return
    assert names.count('right_wheel_joint') == 1 and names.count('left_wheel_joint') == 1
    assert _finite(w)


@_settings(2000)
@given(st.lists(HUGE, min_size=12, max_size=12), st.sampled_from([['base_link'], ['x'], []]),
       st.booleans())
def test_reference_adapter(v, joints, with_point):
    msg = MultiDOFJointTrajectory(joint_names=joints)
    if with_point:
        tf, vel, acc = Transform(), Twist(), Twist()
        (tf.translation.x, tf.translation.y, tf.rotation.x, tf.rotation.y, tf.rotation.z,
         tf.rotation.w, vel.linear.x, vel.linear.y, vel.angular.z, acc.linear.x, acc.linear.y,
         acc.angular.z) = v
        msg.points = [MultiDOFJointTrajectoryPoint(transforms=[tf], velocities=[vel],
                                                   accelerations=[acc])]
    try:
        ref = ad.reference_from_msg(msg)
    except rm.Rejected:
        return
    assert joints == ['base_link'] and with_point and _finite(ref)


CONTROLLERS = {m: make_controller(ControllerParams(method=m, torque_limit=15.0)) for m in METHODS}


@_settings(4000)
@given(st.sampled_from(METHODS), st.lists(HUGE, min_size=8, max_size=8),
       st.lists(HUGE, min_size=9, max_size=9), st.floats(0.0, 1e6))
def test_controller_step_is_always_finite_and_within_limits(method, m, r, t):
    """The same controller objects see all inputs in sequence, as a node would."""
    ctrl = CONTROLLERS[method]
    tau = ctrl.step(t, Measurement(*m), Reference(*r))
    assert _finite(tau) and abs(tau[0]) <= 15.0 and abs(tau[1]) <= 15.0
    if not (_finite(m) and _finite(r)):
        assert tau == (0.0, 0.0)
