"""
``plant``: the simulated WMR as a ROS node (DESIGN 2, 8.3).

Integrates the model (:class:`wmr_sim.plant.Plant`) and publishes what a robot driver
publishes: ``odom``, ``joint_states``, plus ``~/ground_truth`` for evaluation, ``/clock`` in
lockstep and ``/diagnostics``. Both state topics are readings of the simulated sensors
(:class:`wmr_sim.sensors.suite.SensorSuite`, sampled once per plant step), as are the optional
``imu/data``, ``wheel/odometry`` and ``localization/pose`` (DESIGN 15); every message is stamped
with its reading's measurement time, so a sensor's latency shows as an old stamp. With the
default ``plant.sensors.*`` (perfect sensors at the step rate, the optional ones off) the node
publishes the true state at every step, as it always did.

Subscribes the JointGroupEffortController command; a command that is not 2 finite values is
rejected, one above ``max_effort`` is clamped (:func:`wmr_sim.ros.messages.command_from_msg`).

Lockstep (``lockstep: true``) is event driven and never blocks: publishing the state of step
k arms a wall-clock timeout; the command (or the timeout) integrates one
``control_period_s`` with the torque held and publishes step k+1. Step 0 is re-sent every
0.1 s until its command arrives. A command marked with the stamp of another step is ignored
and counted; unmarked commands are taken as they come. Real time integrates the elapsed wall
time at ``publish_rate_hz``.

The first command taken arms the plant (:meth:`wmr_sim.plant.Plant.arm`): until then the robot
is integrated without its exogenous disturbances, under zero torque (DESIGN 8.4).
"""
from __future__ import annotations

# Before the slow imports: a SIGINT/SIGTERM during start-up ends the node cleanly.
from wmr_sim.ros import signals  # noqa: E402

signals.install()

import math  # noqa: E402, I100 - after the signal handlers
import time  # noqa: E402
from typing import Optional, Tuple  # noqa: E402

from geometry_msgs.msg import PoseWithCovarianceStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rosgraph_msgs.msg import Clock as ClockMsg  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from wmr_sim.interfaces import (CLOCK_TOPIC, COMMAND_TOPIC, FIX_TOPIC,  # noqa: E402
                                GROUND_TRUTH_TOPIC, IMU_TOPIC, JOINT_STATES_TOPIC, ODOM_TOPIC,
                                PLANT_NODE, WHEEL_ODOM_TOPIC)
from wmr_sim.model import evaluate  # noqa: E402
from wmr_sim.plant import Plant  # noqa: E402
from wmr_sim.plant_config import plant_config, PLANT_SPECS  # noqa: E402
from wmr_sim.ros import messages as rm  # noqa: E402
from wmr_sim.ros import sensor_messages as sm  # noqa: E402
from wmr_sim.ros.clock_guard import guard_time_source  # noqa: E402
from wmr_sim.ros.diagnostics import Diagnostics, ERROR, OK, WARN  # noqa: E402
from wmr_sim.ros.node_runner import run_node  # noqa: E402
from wmr_sim.ros.params import declare_and_build  # noqa: E402
from wmr_sim.ros.qos import (BEST_EFFORT, EVALUATION, quiet_publisher, RECORDED,  # noqa: E402
                             RELIABLE, subscription_events)
from wmr_sim.ros.stamps import ns_to_stamp, stamp_to_ns, stamp_to_seconds  # noqa: E402
from wmr_sim.sensors.readings import (FixReading, ImuReading, OdomReading,  # noqa: E402
                                      WheelOdomReading, WheelReading)
from wmr_sim.sensors.suite import SensorSuite  # noqa: E402
from wmr_sim.timebase import seconds_to_ns  # noqa: E402

__all__ = ['PlantNode', 'main']

HANDSHAKE_PERIOD_S = 0.1     # lockstep: re-send step 0 until the loop is closed
MAX_REALTIME_STEP_PERIODS = 10  # real-time mode: longest catch-up per tick, in periods


class PlantNode(Node):
    """Simulated robot; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(PLANT_NODE)
        self.cfg, _ = declare_and_build(self, PLANT_SPECS, 'plant', plant_config,
                                        read_only=lambda s: True)
        cfg = self.cfg
        self._period = cfg.control_period_s if cfg.lockstep else 1.0 / cfg.publish_rate_hz
        self.plant = Plant(cfg, cfg.control_period_s)
        self._cmd: Optional[Tuple[float, float]] = None
        self._cmd_time = -math.inf      # lockstep: sim time; real time: steady seconds
        self._awaiting = False
        self._published_at = 0.0
        self.rejected = 0
        self.clamped = 0
        self.timeouts = 0
        self.unsolicited = 0
        self.late = 0
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._odom_msg = self._js_msg = self._gt_msg = None
        self._imu_msg = self._wodom_msg = self._fix_msg = None
        self._clock_msg = ClockMsg()
        self.sensors = SensorSuite(cfg.sensors, cfg.params.robot, self.plant.state, self.plant.t)
        self._readings = ()             # released at plant time self._sampled_t
        self._sampled_t: Optional[float] = None
        self._emit = {WheelReading: self._emit_wheels, OdomReading: self._emit_odom,
                      WheelOdomReading: self._emit_wheel_odom, ImuReading: self._emit_imu,
                      FixReading: self._emit_fix}

        quiet = quiet_publisher()
        # Lockstep: every sample is part of the run; a deep history lets a recorder that
        # falls behind catch up (the loop itself never has more than one step in flight).
        state_qos = RECORDED if cfg.lockstep else RELIABLE
        sensors = cfg.sensors
        # Only the topics of the sensors that are on exist (the defaults: odom, joint_states).
        self._odom_pub = (self.create_publisher(Odometry, ODOM_TOPIC, state_qos, **quiet)
                          if sensors.odom.publish else None)
        self._js_pub = self.create_publisher(JointState, JOINT_STATES_TOPIC, state_qos, **quiet)
        self._wodom_pub = (self.create_publisher(Odometry, WHEEL_ODOM_TOPIC, state_qos, **quiet)
                           if sensors.wheel_odometry.enabled else None)
        self._imu_pub = (self.create_publisher(Imu, IMU_TOPIC, state_qos, **quiet)
                         if sensors.imu.enabled else None)
        self._fix_pub = (self.create_publisher(PoseWithCovarianceStamped, FIX_TOPIC, state_qos,
                                               **quiet) if sensors.fix.enabled else None)
        self._gt_pub = self.create_publisher(Float64MultiArray, GROUND_TRUTH_TOPIC, EVALUATION,
                                             **quiet)
        self._diag = Diagnostics(self, 'simulated robot', 'wmr_sim')
        self._fresh = False             # real time: the applied command is a fresh one
        # A lockstep command must never be lost: reliable. Real time: best effort accepts
        # reliable and best-effort commanders alike.
        self._cmd_sub = self.create_subscription(
            Float64MultiArray, COMMAND_TOPIC, self._on_command,
            RELIABLE if cfg.lockstep else BEST_EFFORT, **subscription_events(cfg.lockstep))

        if cfg.lockstep:
            self._clock_pub = self.create_publisher(ClockMsg, CLOCK_TOPIC, RECORDED, **quiet)
            self._timeout_timer = self.create_timer(
                cfg.lockstep_timeout_s, self._on_timeout, clock=self._steady, autostart=False)
            self._startup_timer = self.create_timer(
                HANDSHAKE_PERIOD_S, self._on_startup, clock=self._steady)
            self._waiting_since = time.monotonic()
            self.get_logger().info(
                f'lockstep: {self._period} s per step, {self.plant.substeps} RK4 substeps; '
                f"waiting for the controller on '{self._cmd_sub.topic_name}'")
        else:
            self._last_tick: Optional[float] = None
            self._timer = self.create_timer(self._period, self._on_tick, clock=self._steady)
            self.get_logger().info(f'real time: publishing at {cfg.publish_rate_hz} Hz')
        self._clock_guard = guard_time_source(self)     # only with use_sim_time

    # -- diagnostics ----------------------------------------------------------------------------
    def _maybe_diagnostics(self) -> None:
        if not self._diag.due():
            return
        cfg, plant = self.cfg, self.plant
        level, message = OK, 'running'
        if plant.halted:
            level, message = ERROR, 'state went non-finite: halted'
        elif cfg.lockstep and plant.k == 0:
            level, message = WARN, 'lockstep: waiting for the controller'
        elif not plant.armed:
            level, message = WARN, 'not armed: waiting for the first command (zero torque)'
        elif not cfg.lockstep and not self._fresh:
            level, message = WARN, 'no fresh command: zero torque'
        self._diag.publish(level, message, {
            'mode': 'lockstep' if cfg.lockstep else 'real time', 't': f'{plant.t:.3f}',
            'steps': plant.k, 'rejected_commands': self.rejected,
            'clamped_commands': self.clamped, 'lockstep_timeouts': self.timeouts,
            'unsolicited_commands': self.unsolicited, 'late_commands': self.late,
            'halted': plant.halted, 'armed': plant.armed,
            'armed_at': 'no' if plant.armed_at is None else f'{plant.armed_at:.3f}',
            'tau': f'{plant.tau[0]:.4g}, {plant.tau[1]:.4g}',
        }, self._stamp())

    # -- publishing ---------------------------------------------------------------------------
    def _stamp(self):
        if self.cfg.lockstep:
            return ns_to_stamp(seconds_to_ns(self.plant.t))
        return self.get_clock().now().to_msg()

    def _publish_state(self, stamp) -> None:
        """
        Publish the sensor readings released at the current plant time (DESIGN 15).

        The sensors are sampled once per plant time: lockstep's step 0, re-sent until its
        command comes, re-sends the same readings. ``stamp`` is the stamp of the current time;
        a reading measured earlier (latency) is stamped that much earlier.
        """
        plant = self.plant
        if self._sampled_t != plant.t:
            # The twist needs no torque; the accelerations (IMU) are those under the torque of
            # the interval that ended now (the new command is not there yet).
            self._readings = self.sensors.sample(plant.t, plant.state, plant.evaluate())
            self._sampled_t = plant.t
        for r in self._readings:
            self._emit[type(r)](r, stamp if r.stamp == plant.t else self._earlier(stamp, r))

    def _earlier(self, stamp, reading):
        """
        Return the stamp of ``reading``, measured before the current time ``stamp``.

        Lockstep: the stamp of the step it was measured at (exactly). Real time: ``stamp``
        (the node clock) less the reading's age in plant time.
        """
        if self.cfg.lockstep:
            return ns_to_stamp(seconds_to_ns(reading.stamp))
        age_ns = seconds_to_ns(self.plant.t - reading.stamp)
        return ns_to_stamp(max(0, stamp_to_ns(stamp) - age_ns))

    # Messages are refilled in place (publish serialises at once): cheaper per step.
    def _emit_wheels(self, r: WheelReading, stamp) -> None:
        w = self.cfg.wheels         # the driver's names, order and signs (DESIGN 17.1)
        self._js_msg = rm.joint_state_msg(stamp, w.command_joints, w.to_driver(r.phi_R, r.phi_L),
                                          w.to_driver(r.w_R, r.w_L), w.to_driver(*self.plant.tau),
                                          self._js_msg)
        self._js_pub.publish(self._js_msg)

    def _emit_odom(self, r: OdomReading, stamp) -> None:
        self._odom_msg = sm.odom_reading_msg(stamp, r, self.cfg.odom_frame, self.cfg.base_frame,
                                             self._odom_msg)
        self._odom_pub.publish(self._odom_msg)

    def _emit_wheel_odom(self, r: WheelOdomReading, stamp) -> None:
        self._wodom_msg = sm.wheel_odom_msg(stamp, r, self.cfg.odom_frame, self.cfg.base_frame,
                                            self._wodom_msg)
        self._wodom_pub.publish(self._wodom_msg)

    def _emit_imu(self, r: ImuReading, stamp) -> None:
        self._imu_msg = sm.imu_msg(stamp, r, self.cfg.base_frame, self._imu_msg)
        self._imu_pub.publish(self._imu_msg)

    def _emit_fix(self, r: FixReading, stamp) -> None:
        self._fix_msg = sm.fix_msg(stamp, r, self.cfg.odom_frame, self._fix_msg)
        self._fix_pub.publish(self._fix_msg)

    def _publish_ground_truth(self, t: float, state, tau, label_t: Optional[float] = None) -> None:
        """Truth at plant time ``t``; its 't' field is ``label_t`` (the odom stamp) if given."""
        ev = evaluate(t, state, tau, self.plant.dynamics)
        self._gt_msg = rm.ground_truth_msg(t if label_t is None else label_t, state, ev, tau,
                                           self._gt_msg)
        self._gt_pub.publish(self._gt_msg)

    # -- commands -------------------------------------------------------------------------------
    def _on_command(self, msg: Float64MultiArray) -> None:
        try:
            efforts, clamped = rm.command_from_msg(msg, self.cfg.max_effort)
        except rm.Rejected as exc:
            self.rejected += 1
            self.get_logger().warn(f'rejected command ({self.rejected} so far): {exc}',
                                   throttle_duration_sec=1.0)
            return
        if clamped:
            self.clamped += 1
            self.get_logger().warn(f'command clamped to +-{self.cfg.max_effort} N m '
                                   f'({self.clamped} so far)', throttle_duration_sec=1.0)
        tau = self.cfg.wheels.from_driver(*efforts)
        if not self.cfg.lockstep:
            self._cmd = tau
            self._cmd_time = time.monotonic()
            self._arm()
            return
        if not self._awaiting:
            # Arrived while no step was waiting (a duplicate or a late one): not this step's.
            self.unsolicited += 1
            self.get_logger().warn(f'lockstep: ignored a command that arrived between steps '
                                   f'({self.unsolicited} so far)', throttle_duration_sec=1.0)
            return
        answers = rm.command_stamp(msg)
        t = self.plant.t
        if answers is not None and answers != seconds_to_ns(t):
            # The answer to an earlier step that came after that step timed out: taking it
            # would apply every command from here on one step late.
            self.late += 1
            self.get_logger().warn(f'lockstep: ignored a late command for t = {answers / 1e9:.3f}'
                                   f' s while waiting on t = {t:.3f} s ({self.late} so far)',
                                   throttle_duration_sec=1.0)
            return
        self._cmd = tau
        self._cmd_time = t
        self._arm()
        self._advance(tau)

    def _arm(self) -> None:
        """Switch the exogenous disturbances on with the first command taken (DESIGN 8.4)."""
        if self.plant.arm():
            self.get_logger().info(f'armed at t = {self.plant.t:.3f} s by the first command: '
                                   'exogenous disturbances on')

    # -- lockstep -------------------------------------------------------------------------------
    def _publish_step(self) -> None:
        stamp = self._stamp()
        self._publish_state(stamp)          # what the controller waits for, first
        self._clock_msg.clock = stamp
        self._clock_pub.publish(self._clock_msg)
        self._awaiting = True
        self._published_at = time.monotonic()

    def _on_startup(self) -> None:
        """Wait for the controller, then (re-)send step 0 until its command arrives."""
        self._maybe_diagnostics()
        if self._cmd_sub.get_publisher_count() < 1 or not self._state_subscribed():
            self.get_logger().info(
                'lockstep: waiting for a controller (commands publisher and '
                + ('odom subscriber)' if self._odom_pub is not None else
                   'a subscriber of a state topic)'), throttle_duration_sec=5.0)
            return
        if self._awaiting and time.monotonic() - self._waiting_since > 5.0:
            self.get_logger().info('lockstep: still no command for t = 0 (trajectory running?)',
                                   throttle_duration_sec=5.0)
        self._publish_step()

    def _state_subscribed(self) -> bool:
        """
        Tell whether the state has a reader: odom's if published, else any state topic's.

        With ``odom.publish`` false an estimator takes the sensors and publishes ``odom``;
        the loop closes through it.
        """
        if self._odom_pub is not None:
            return self._odom_pub.get_subscription_count() > 0
        return any(p is not None and p.get_subscription_count() > 0
                   for p in (self._js_pub, self._wodom_pub, self._imu_pub, self._fix_pub))

    def _on_timeout(self) -> None:
        self._maybe_diagnostics()
        if not self._awaiting or self.plant.k == 0:
            return
        if time.monotonic() - self._published_at < 0.999 * self.cfg.lockstep_timeout_s:
            return
        self.timeouts += 1
        t = self.plant.t
        age = t - self._cmd_time
        tau = self._cmd if (self._cmd is not None and age <= self.cfg.command_timeout_s
                            + 1e-9) else (0.0, 0.0)
        self.get_logger().warn(
            f'lockstep: no command for t = {t:.3f} s within {self.cfg.lockstep_timeout_s} s;'
            f" stepping with {'the held command' if tau is self._cmd else 'zero torque'} "
            f'({self.timeouts} timeouts)', throttle_duration_sec=1.0)
        self._advance(tau)

    def _advance(self, tau) -> None:
        """Integrate one control period from step k with ``tau`` held, publish step k+1."""
        plant = self.plant
        if plant.halted:
            return
        self._awaiting = False
        if plant.k == 0 and self._startup_timer is not None:
            self.destroy_timer(self._startup_timer)   # not cancel: one entity less to wait on
            self._startup_timer = None
            self.get_logger().info('lockstep: loop closed, running')
        t0, s0 = plant.t, plant.state
        if not plant.step(tau):
            self.get_logger().error(f'plant state went non-finite at t = {t0:.3f} s; halted')
            return
        self._publish_step()
        self._timeout_timer.reset()
        self._publish_ground_truth(t0, s0, tau)     # step k's truth, off the critical path
        self._maybe_diagnostics()

    # -- real time ------------------------------------------------------------------------------
    def _on_tick(self) -> None:
        self._maybe_diagnostics()
        now = time.monotonic()
        if self._last_tick is None:
            self._last_tick = now
            self._publish_state(self._stamp())
            return
        dt = now - self._last_tick
        self._last_tick = now
        cap = MAX_REALTIME_STEP_PERIODS * self._period
        if dt > cap:
            self.get_logger().warn(f'real time: {dt:.3f} s since the last tick; integrating '
                                   f'{cap:.3f} s only (the simulation falls behind)',
                                   throttle_duration_sec=5.0)
            dt = cap
        fresh = self._cmd is not None and now - self._cmd_time <= self.cfg.command_timeout_s
        self._fresh = fresh
        tau = self._cmd if fresh else (0.0, 0.0)
        if self._cmd is not None and not fresh:
            self.get_logger().warn(f'no command for {now - self._cmd_time:.2f} s: zero torque',
                                   throttle_duration_sec=5.0)
        plant = self.plant
        if plant.halted or dt <= 0.0:
            return
        t0 = plant.t
        if not plant.advance(tau, dt):
            self.get_logger().error(f'plant state went non-finite at t = {t0:.3f} s; halted')
            return
        stamp = self._stamp()
        self._publish_state(stamp)
        self._publish_ground_truth(plant.t, plant.state, tau, stamp_to_seconds(stamp))


def main(args=None) -> int:
    """Entry point of ``plant``."""
    return run_node(PlantNode, 'plant', args)


if __name__ == '__main__':
    raise SystemExit(main())
