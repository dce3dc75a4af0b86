"""
A stand-in for the plant/trajectory/controller graph, for recorder and report tests.

It runs the offline closed loop (the same algorithm objects as wmr_adp_control.closed_loop) and
publishes every control step what the real nodes publish (DESIGN 8, interfaces.py), on the
default topic names under an optional namespace: /clock, odom, joint_states,
plant/ground_truth, reference, reference_path (transient local, once), the command, and
controller/{critic_weights, disturbance_estimate, tracking_error}, /diagnostics (1 Hz).

    python test/support/fake_graph.py --config config/wmr.yaml --duration 5 --rate 0 --log out.npz

All messages are built first (the closed loop runs before anything is published), so the
publishing rate does not depend on the simulation: keep ``--duration`` short (memory).
``--rate`` is the step rate in steps per wall second (0: as fast as possible). ``--log`` saves
the closed-loop log (t, control-point, position and heading error, tau, weights, d_true) for the
test to compare against the report. Prints 'STARTED' when it begins publishing and
'DONE <steps>' at the end.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from geometry_msgs.msg import PoseStamped, Transform, Twist  # noqa: E402
from nav_msgs.msg import Odometry, Path  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint  # noqa: E402

from wmr_adp_control import interfaces as itf  # noqa: E402
from wmr_adp_control.closed_loop import closed_loop_steps  # noqa: E402
from wmr_adp_control.config import load_scenario  # noqa: E402
from wmr_adp_control.controllers.factory import make_controller  # noqa: E402
from wmr_adp_control.trajectories import reference  # noqa: E402
from wmr_sim import interfaces as robot_itf  # noqa: E402
from wmr_sim.geometry import wrap_angle  # noqa: E402


def stamp(t: float) -> Time:
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def labelled(fields, values) -> Float64MultiArray:
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label=robot_itf.layout_label(fields), size=len(fields),
                                        stride=len(fields))]
    m.data = [float(v) for v in values]
    return m


def quat(yaw: float):
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


# Publisher key -> (topic name relative to the namespace, message class).
TOPICS = {
    'clock': ('/clock', Clock),
    'odom': ('odom', Odometry),
    'joint_states': ('joint_states', JointState),
    'reference': ('reference', MultiDOFJointTrajectory),
    'reference_path': ('reference_path', Path),
    'commands': ('wheel_effort_controller/commands', Float64MultiArray),
    'weights': ('controller/critic_weights', Float64MultiArray),
    'dhat': ('controller/disturbance_estimate', Float64MultiArray),
    'err': ('controller/tracking_error', Float64MultiArray),
    'diag': ('/diagnostics', DiagnosticArray),
    'gt': ('plant/ground_truth', Float64MultiArray),
}


def build_frames(sc, duration: float, ground_truth: bool = True):
    """
    Run the closed loop; return ``(path, frames, log)``.

    ``path`` is the reference_path message; ``frames[k]`` the ``[(key, message), ...]`` of
    control step k (keys of TOPICS); ``log`` the closed-loop series (numpy arrays) with 't',
    'cpe', 'pe', 'he', 'tau_R', 'tau_L', 'd1', 'd2' (true d), 'dh1', 'dh2' and 'W'.
    """
    cp = sc.controller.params
    ctrl = make_controller(cp)
    dt = 1.0 / cp.rate_hz
    steps = int(round(duration / dt))
    tp = sc.trajectory.params

    path = Path()
    path.header.frame_id = 'odom'
    for i in range(200):
        r = reference(i * 0.3, tp)
        ps = PoseStamped()
        ps.header.frame_id = 'odom'
        ps.header.stamp = stamp(i * 0.3)
        ps.pose.position.x, ps.pose.position.y = r.x, r.y
        (ps.pose.orientation.x, ps.pose.orientation.y, ps.pose.orientation.z,
         ps.pose.orientation.w) = quat(r.theta)
        path.poses.append(ps)

    frames = []  # per step: [(publisher key, message), ...], published after the computation
    log = {k: np.empty(steps) for k in ('t', 'cpe', 'pe', 'he', 'tau_R', 'tau_L', 'd1', 'd2',
                                        'dh1', 'dh2')}
    W = np.empty((steps, 10))
    for step in closed_loop_steps(sc, ctrl, duration):
        k, t, state, ref, tau, ev = step.k, step.t, step.state, step.ref, step.tau, step.ev
        st_ = stamp(t)
        out = [('clock', Clock(clock=st_))]
        frames.append(out)

        od = Odometry()
        od.header.stamp, od.header.frame_id, od.child_frame_id = st_, 'odom', 'base_link'
        od.pose.pose.position.x, od.pose.pose.position.y = state[0], state[1]
        (od.pose.pose.orientation.x, od.pose.pose.orientation.y, od.pose.pose.orientation.z,
         od.pose.pose.orientation.w) = quat(state[2])
        meas = step.meas      # the twist the plant reports at t (under the torque then held)
        od.twist.twist.linear.x, od.twist.twist.linear.y = meas.chi, meas.eta_dot
        od.twist.twist.angular.z = meas.omega
        out.append(('odom', od))
        js = JointState()
        js.header.stamp = st_
        js.name = ['right_wheel_joint', 'left_wheel_joint']
        js.position, js.velocity, js.effort = ([state[3], state[4]], [state[5], state[6]],
                                               list(step.tau_prev))
        out.append(('joint_states', js))

        tr = MultiDOFJointTrajectory()
        tr.header.stamp, tr.header.frame_id, tr.joint_names = st_, 'odom', ['base_link']
        pt = MultiDOFJointTrajectoryPoint()
        tf = Transform()
        tf.translation.x, tf.translation.y = ref.x, ref.y
        tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = quat(ref.theta)
        vel, acc = Twist(), Twist()
        vel.linear.x, vel.linear.y, vel.angular.z = ref.vx, ref.vy, ref.omega
        acc.linear.x, acc.linear.y, acc.angular.z = ref.ax, ref.ay, ref.alpha
        pt.transforms, pt.velocities, pt.accelerations = [tf], [vel], [acc]
        tr.points = [pt]
        out.append(('reference', tr))

        s = ctrl.status
        x = s.x
        pe = math.hypot(ref.x - state[0], ref.y - state[1])
        he = wrap_angle(ref.theta - state[2])
        out.append(('commands', labelled(robot_itf.COMMAND_FIELDS, tau)))
        out.append(('weights', labelled(itf.CRITIC_WEIGHT_FIELDS, ctrl.critic.W)))
        out.append(('dhat', labelled(itf.DISTURBANCE_FIELDS, (t, s.d_hat[0], s.d_hat[1]))))
        out.append(('err', labelled(itf.TRACKING_ERROR_FIELDS,
                                    (t, x[0], x[1], x[2], x[3], s.e1, s.e2, pe, he))))
        if ground_truth:
            out.append(('gt', labelled(robot_itf.GROUND_TRUTH_FIELDS, (
                t, state[0], state[1], state[2], state[5], state[6], ev.delta_dot_R,
                ev.delta_dot_L, ev.eta_dot, ev.tau_d_R, ev.tau_d_L, tau[0], tau[1], ev.chi,
                ev.omega, ev.chi_dot, ev.eta_ddot, ev.omega_dot))))
        if k % int(round(1.0 / dt)) == 0:
            da = DiagnosticArray()
            da.header.stamp = st_
            da.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name='controller',
                                          message='ok', values=[KeyValue(key='steps',
                                                                         value=str(k))])]
            out.append(('diag', da))

        log['t'][k], log['cpe'][k], log['pe'][k], log['he'][k] = t, math.hypot(x[0], x[1]), pe, he
        log['tau_R'][k], log['tau_L'][k] = tau
        log['d1'][k], log['d2'][k] = step.d_true
        log['dh1'][k], log['dh2'][k] = s.d_hat
        W[k] = ctrl.critic.W

    log['W'] = W
    return path, frames, log


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--config', default='config/wmr.yaml')
    ap.add_argument('--duration', type=float, default=5.0)
    ap.add_argument('--rate', type=float, default=0.0, help='steps per wall second (0: max)')
    ap.add_argument('--namespace', default='')
    ap.add_argument('--log', default='')
    ap.add_argument('--wait-subscribers', type=float, default=10.0,
                    help='wait this long for a subscriber on every topic before starting')
    ap.add_argument('--no-ground-truth', action='store_true')
    ap.add_argument('--go-file', default='',
                    help='wait for this file to exist before publishing (the test creates it '
                    'when the recorder has matched every publisher: a reader ignores a writer '
                    'it has not matched yet)')
    a = ap.parse_args()

    sc = load_scenario(a.config)
    path, frames, log = build_frames(sc, a.duration, not a.no_ground_truth)
    rclpy.init()
    node = rclpy.create_node('fake_graph', namespace=a.namespace or None)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = {key: node.create_publisher(cls, name, latched if key == 'reference_path' else 100)
           for key, (name, cls) in TOPICS.items() if key != 'gt' or not a.no_ground_truth}
    pub['reference_path'].publish(path)
    deadline = time.monotonic() + a.wait_subscribers
    while time.monotonic() < deadline and not all(p.get_subscription_count()
                                                  for p in pub.values()):
        time.sleep(0.05)
    print('READY', flush=True)
    while a.go_file and not os.path.exists(a.go_file):
        time.sleep(0.02)
    print('STARTED', flush=True)
    wall0 = time.perf_counter()
    for k, out in enumerate(frames):
        for key, msg in out:
            pub[key].publish(msg)
        if a.rate > 0:
            ahead = (k + 1) / a.rate - (time.perf_counter() - wall0)
            if ahead > 0:
                time.sleep(ahead)
    wall = time.perf_counter() - wall0
    if a.log:
        np.savez(a.log, **log)
    print(f'DONE {len(frames)} {wall:.3f}', flush=True)
    time.sleep(0.5)  # let reliable delivery finish before the publishers go away
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
