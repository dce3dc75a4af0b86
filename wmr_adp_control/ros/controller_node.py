"""
``controller``: the tracking controller as a ROS node (DESIGN 6, 8.3, 8.4).

Subscribes ``odom``, ``joint_states`` and ``reference``; publishes the wheel effort command,
``~/critic_weights``, ``~/disturbance_estimate``, ``~/tracking_error`` and ``/diagnostics``.
The callbacks convert the messages (input rules of :mod:`wmr_sim.ros.messages` and
:mod:`wmr_adp_control.ros.adapters`: rejected messages are counted and warned about at most
once a second), hand them to the input matching of :mod:`wmr_adp_control.inputs`, and step
the controller of :func:`wmr_adp_control.controllers.factory.make_controller` on what it
returns:

- lockstep: one step per state stamp, as soon as odom, joint_states and a reference with that
  stamp are in; the command carries the stamp it answers. A state stamped before the last
  step starts a new run (``controller.restart()``: the weights learned so far are kept). If
  the plant disappears (no odom publisher) for ``state_timeout_s`` of wall time, one zero
  command is published.
- real time: a timer at ``rate_hz`` steps once per new odom stamp; ticks without one re-send
  the last command; zero torque while an input is missing or stale, and the observer
  restarts (``controller.reset()``) when data returns.
- before its first step the node publishes no command at all, not even zero torque: the
  first command arms the plant (its exogenous disturbances), and only a controller that has
  its inputs may do that (DESIGN 8.4).

Critic weights persist to ``weights_file`` (atomic JSON) every ``weights_save_period_s`` of
wall time and on shutdown, and load at start-up when the file exists. Gains change at run
time (set_parameters): the whole new set is validated with ``controller_config`` and applied
with ``set_params`` (learned weights kept), or refused with the reason.
"""
from __future__ import annotations

# Before the slow imports: a SIGINT/SIGTERM during start-up ends the node cleanly.
from wmr_sim.ros import signals  # noqa: E402

signals.install()

import datetime  # noqa: E402, I100 - after the signal handlers
import math  # noqa: E402
import os  # noqa: E402
import time  # noqa: E402
from typing import Optional  # noqa: E402

from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.msg import SetParametersResult  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa: E402

from wmr_adp_control.config import controller_config, CONTROLLER_SPECS  # noqa: E402
from wmr_adp_control.controllers.factory import make_controller  # noqa: E402
from wmr_adp_control.controllers.params import OFFLINE_ONLY_METHODS  # noqa: E402
from wmr_adp_control.inputs import (Hold, LockstepInputs, RealtimeInputs, Restart,  # noqa: E402
                                    Step, Wait, Zero)
from wmr_adp_control.interfaces import (CONTROLLER_NODE, CRITIC_WEIGHTS_TOPIC,  # noqa: E402
                                        DISTURBANCE_TOPIC, REFERENCE_TOPIC, TRACKING_ERROR_TOPIC)
from wmr_adp_control.ros import adapters as ad  # noqa: E402
from wmr_adp_control.weights_io import load_weights, save_weights, WeightsFileError  # noqa: E402
from wmr_sim.interfaces import (COMMAND_TOPIC, JOINT_STATES_TOPIC, ODOM_TOPIC,  # noqa: E402
                                WHEEL_JOINTS)
from wmr_sim.paramspec import ConfigError  # noqa: E402
from wmr_sim.ros import messages as rm  # noqa: E402
from wmr_sim.ros.clock_guard import guard_time_source  # noqa: E402
from wmr_sim.ros.diagnostics import Diagnostics, ERROR, OK, WARN  # noqa: E402
from wmr_sim.ros.node_runner import run_node  # noqa: E402
from wmr_sim.ros.params import declare_and_build, values_with  # noqa: E402
from wmr_sim.ros.qos import (BEST_EFFORT, EVALUATION, quiet_publisher, RECORDED,  # noqa: E402
                             RELIABLE, subscription_events)
from wmr_sim.ros.stamps import stamp_to_ns  # noqa: E402

__all__ = ['ControllerNode', 'main', 'FIXED_AT_START']

# Parameters that cannot change while the node runs.
FIXED_AT_START = ('method', 'rate_hz', 'lockstep', 'weights_file')
HOUSEKEEPING_S = 0.05       # wall period of the watchdog / diagnostics / checkpoint timer


class ControllerNode(Node):
    """Tracking controller; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(CONTROLLER_NODE)
        self.cfg, self._values = declare_and_build(self, CONTROLLER_SPECS, 'controller',
                                                   controller_config)
        cfg = self.cfg
        if cfg.params.method in OFFLINE_ONLY_METHODS:
            raise ConfigError(f"controller.method: '{cfg.params.method}' needs the true "
                              'disturbance, which only the offline simulator knows (simulate)')
        self.ctrl = make_controller(cfg.params)
        self._loaded_from: Optional[str] = None
        self._load_weights()
        self.lockstep = LockstepInputs(cfg.state_timeout_s)
        self.realtime = RealtimeInputs(cfg.state_timeout_s)

        # counters (diagnostics)
        self.steps = 0
        self.rejected = {'odom': 0, 'joint_states': 0, 'reference': 0}
        self.saturated = 0
        self.e1_clamped = 0
        self.stale_events = 0
        self.stale_steps = 0
        self._plant_gone = False
        self._stale = False
        self._stale_reason = ''
        self._steps_at_save = 0
        self._last_t = 0.0
        self._last_odom_wall: Optional[float] = None

        self._cmd_msg = self._e_msg = self._d_msg = self._w_msg = None   # refilled in place
        quiet = quiet_publisher()
        # Lockstep: a deep history for recorders (as the plant's state topics).
        self._cmd_pub = self.create_publisher(Float64MultiArray, COMMAND_TOPIC,
                                              RECORDED if cfg.lockstep else RELIABLE, **quiet)
        self._w_pub = self.create_publisher(Float64MultiArray, CRITIC_WEIGHTS_TOPIC, EVALUATION,
                                            **quiet)
        self._d_pub = self.create_publisher(Float64MultiArray, DISTURBANCE_TOPIC, EVALUATION,
                                            **quiet)
        self._e_pub = self.create_publisher(Float64MultiArray, TRACKING_ERROR_TOPIC, EVALUATION,
                                            **quiet)
        self._diag = Diagnostics(self, 'tracking controller', 'wmr_adp_control')
        # Real time: best effort takes reliable and best-effort drivers alike. Lockstep:
        # reliable, lossless input is part of determinism (the plant is ours and reliable).
        qos = RELIABLE if cfg.lockstep else BEST_EFFORT
        ev = subscription_events(cfg.lockstep)
        self._odom_sub = self.create_subscription(Odometry, ODOM_TOPIC, self._on_odom, qos, **ev)
        self.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_joint_states, qos,
                                 **ev)
        self.create_subscription(MultiDOFJointTrajectory, REFERENCE_TOPIC, self._on_reference,
                                 qos, **ev)

        if not cfg.lockstep:
            self.create_timer(1.0 / cfg.params.rate_hz, self._on_control_timer)
        # One wall-clock timer for the lockstep watchdog, diagnostics and checkpoints
        # (few entities keep the executor's per-message cost low).
        now = time.monotonic()
        self._created = now
        self._next_save = now + cfg.weights_save_period_s
        self.create_timer(HOUSEKEEPING_S, self._housekeeping,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._clock_guard = guard_time_source(self)     # sim time: a negative /clock is dropped
        self.get_logger().info(
            f'{cfg.params.method} at {cfg.params.rate_hz} Hz, '
            f"{'lockstep' if cfg.lockstep else 'real time'}"
            + (f', weights from {self._loaded_from}' if self._loaded_from else ''))

    @property
    def restarts(self) -> int:
        """Count the new runs begun (lockstep: the state time went back)."""
        return self.lockstep.restarts

    @property
    def held_ticks(self) -> int:
        """Real time: control ticks that re-sent the last command (no new state)."""
        return self.realtime.held_ticks

    # -- weights file ---------------------------------------------------------------------------
    def _load_weights(self) -> None:
        path = self.cfg.weights_file
        if not path:
            return
        directory = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(directory):
            raise ConfigError(f'controller.weights_file: directory {directory} does not exist')
        if not os.path.exists(path):
            return
        try:
            weights, _ = load_weights(path)
        except WeightsFileError as exc:
            raise ConfigError(f'controller.weights_file: {exc}') from exc
        if self.ctrl.critic is None:
            raise ConfigError(f'controller.weights_file: method {self.cfg.params.method} '
                              'has no critic to load weights into')
        self.ctrl.restart(weights)     # as if configured with these initial weights
        self._loaded_from = path

    def save_weights(self) -> bool:
        """Write the weights file now (if configured); True when written."""
        path = self.cfg.weights_file
        critic = self.ctrl.critic
        if not path or critic is None:
            return False
        save_weights(path, critic.W, {
            'method': self.cfg.params.method, 'node': self.get_fully_qualified_name(),
            'controller_steps': self.steps, 'critic_updates': critic.updates,
            'time_s': self._last_t,
            'saved_at': datetime.datetime.now(datetime.timezone.utc).isoformat(),
            'loaded_from': self._loaded_from})
        self._steps_at_save = self.steps
        return True

    def _housekeeping(self) -> None:
        now = time.monotonic()
        if (self.steps == 0 and now - self._created > 5.0 and not self.cfg.lockstep
                and self.get_clock().now().nanoseconds == 0):
            self.get_logger().warn('real-time mode, but the node clock stands at 0 (sim time '
                                   'without a running /clock): run with use_sim_time:=false, or '
                                   'with lockstep:=true next to a lockstep plant',
                                   throttle_duration_sec=10.0)
        if self.cfg.lockstep:
            self._lockstep_watchdog()
        if self._diag.due():
            self._publish_diagnostics()
        if now >= self._next_save:
            self._next_save = now + self.cfg.weights_save_period_s
            self._periodic_save()

    def _periodic_save(self) -> None:
        if not self.cfg.weights_file or self.steps == self._steps_at_save:
            return
        try:
            self.save_weights()
        except (OSError, WeightsFileError) as exc:
            self.get_logger().error(f'cannot save weights to {self.cfg.weights_file}: {exc}',
                                    throttle_duration_sec=10.0)

    def close(self) -> None:
        """Shutdown hook (run_node): final weights checkpoint."""
        if self.cfg.weights_file and (self.steps > 0 or self._loaded_from):
            if self.save_weights():
                self.get_logger().info(f'saved critic weights to {self.cfg.weights_file}')

    # -- runtime parameters ---------------------------------------------------------------------
    def _on_set_parameters(self, parameters) -> SetParametersResult:
        new = values_with(self._values, parameters, CONTROLLER_SPECS)
        if new is None:          # not ours (use_sim_time, qos overrides)
            return SetParametersResult(successful=True)
        for name in FIXED_AT_START:
            if new[name] != self._values[name]:
                return SetParametersResult(
                    successful=False,
                    reason=f'controller.{name} cannot change at run time (restart the node)')
        try:
            cfg = controller_config(new)
            self.ctrl.set_params(cfg.params)
        except (ConfigError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        old = self.cfg
        self.cfg, self._values = cfg, new
        self.lockstep.set_timeout(cfg.state_timeout_s)
        self.realtime.set_timeout(cfg.state_timeout_s)
        if cfg.weights_save_period_s != old.weights_save_period_s:
            self._next_save = time.monotonic() + cfg.weights_save_period_s
        self.get_logger().info('parameters updated: ' + ', '.join(
            f'{p.name}={p.value}' for p in parameters))
        return SetParametersResult(successful=True)

    # -- input ----------------------------------------------------------------------------------
    def _reject(self, topic: str, reason) -> None:
        self.rejected[topic] += 1
        self.get_logger().warn(f'rejected {topic} message ({self.rejected[topic]} so far): '
                               f'{reason}', throttle_duration_sec=1.0)

    def _on_odom(self, msg: Odometry) -> None:
        try:
            noise = ad.noise_from_odometry(msg)
        except rm.Rejected as exc:
            # An unusable covariance is no reason to drop the pose: the noise last known holds.
            self.get_logger().warn(f'odom covariance ignored ({exc}); keeping the measurement '
                                   'noise last known', throttle_duration_sec=5.0)
            noise = self.ctrl.measurement_noise
        if noise != self.ctrl.measurement_noise:     # the filter follows the covariance
            self.ctrl.measurement_noise = noise
        self._on_input('odom', msg, rm.pose_twist_from_odometry, self.cfg.odom_frame,
                       self.cfg.base_frame)

    def _on_joint_states(self, msg: JointState) -> None:
        self._on_input('joint_states', msg, rm.wheels_from_joint_state, WHEEL_JOINTS)

    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        self._on_input('reference', msg, ad.reference_from_msg, self.cfg.odom_frame)

    def _on_input(self, topic: str, msg, convert, *args) -> None:
        """Parse (or reject and count) one input, then hand it to the input matching."""
        try:
            value = convert(msg, *args)
        except rm.Rejected as exc:
            self._reject(topic, exc)
            return
        ns = stamp_to_ns(msg.header.stamp)
        if not self.cfg.lockstep:
            reason = self.realtime.offer(topic, ns, value, self.get_clock().now().nanoseconds)
            if reason is not None:
                self._reject(topic, reason)
            return
        if topic == 'odom':
            self._last_odom_wall = time.monotonic()
            self._plant_gone = False
        for event in self.lockstep.add(topic, ns, value):
            self._apply(event)

    def _apply(self, event) -> None:
        if isinstance(event, Step):
            self._step(event)
        elif isinstance(event, Zero):
            self._zero(event.reason, event.stamp_ns)
        elif isinstance(event, Restart):
            self.get_logger().info(f'state time went back to {event.stamp_ns * 1e-9:.3f} s: '
                                   f'restarting ({self.restarts} restarts)',
                                   throttle_duration_sec=1.0)
            self.ctrl.restart()
        elif isinstance(event, Hold):
            self._cmd_pub.publish(self._cmd_msg)
        elif isinstance(event, Wait):
            self.get_logger().info(f'waiting for the inputs, no command yet: {event.reason}',
                                   throttle_duration_sec=5.0)

    def _lockstep_watchdog(self) -> None:
        """
        Plant gone: no odom publisher and no odom for state_timeout_s of wall time.

        Only after a step (a controller that never controlled sends nothing). One zero command
        per loss: a lockstep plant takes the first command after each state as
        that step's, so repeating it could answer a restarted plant's first step.
        """
        if (self._last_odom_wall is None or self._plant_gone or self.steps == 0
                or self._odom_sub.get_publisher_count() > 0):
            return
        if time.monotonic() - self._last_odom_wall > self.cfg.state_timeout_s:
            self._plant_gone = True
            self._zero('no odom publisher (plant gone)')

    def _on_control_timer(self) -> None:
        self._apply(self.realtime.tick(self.get_clock().now().nanoseconds))

    # -- output ---------------------------------------------------------------------------------
    def _answers(self, stamp_ns: int) -> Optional[int]:
        """
        Return the stamp a command carries: the state's in lockstep, none in real time.

        The lockstep plant refuses late answers by it; in real time commands are not tied to
        a state.
        """
        return stamp_ns if self.cfg.lockstep else None

    def _zero(self, reason: str, stamp_ns: int = -1) -> None:
        """
        Publish zero torque; in lockstep ``stamp_ns`` is the step answered.

        The default, -1, answers no step: the plant-gone command must not be taken by a restarted
        plant for its step 0.
        """
        if not self._stale:
            self._stale = True
            self.stale_events += 1
        self._stale_reason = reason
        self.stale_steps += 1
        self._cmd_msg = rm.command_msg((0.0, 0.0), self._cmd_msg, self._answers(stamp_ns))
        self._cmd_pub.publish(self._cmd_msg)
        self.get_logger().warn(f'zero torque: {reason}', throttle_duration_sec=1.0)

    def _step(self, step: Step) -> None:
        if self._stale:
            self._stale = False
            self.ctrl.reset()     # observer restarts from the new data: no spike
            self.get_logger().info('state and reference back: control resumed')
        meas = ad.measurement_from(step.odom, step.wheels)
        ref = step.ref
        tau = self.ctrl.step(step.t, meas, ref)
        self._cmd_msg = rm.command_msg(tau, self._cmd_msg, self._answers(step.stamp_ns))
        self._cmd_pub.publish(self._cmd_msg)
        st = self.ctrl.status
        self.steps += 1
        self._last_t = step.t
        self.saturated += bool(st.saturated)
        self.e1_clamped += bool(st.e1_clamped)
        ts = step.stamp_ns * 1e-9
        self._e_msg = ad.tracking_error_msg(ts, st, meas, ref, self._e_msg)
        self._e_pub.publish(self._e_msg)
        self._d_msg = ad.disturbance_msg(ts, st, self._d_msg)
        self._d_pub.publish(self._d_msg)
        critic = self.ctrl.critic
        if critic is not None:
            self._w_msg = ad.critic_weights_msg(critic.W, self._w_msg)
            self._w_pub.publish(self._w_msg)

    def _publish_diagnostics(self) -> None:
        st = self.ctrl.status
        critic = self.ctrl.critic
        wnorm = math.sqrt(sum(w * w for w in critic.W)) if critic else 0.0
        level, message = OK, 'tracking'
        if st.nonfinite:
            level, message = ERROR, 'non-finite values in the controller'
        elif self._stale:
            level, message = WARN, f'zero torque: {self._stale_reason}'
        elif self.steps == 0:
            level, message = WARN, 'waiting for state and reference'
        elif st.traction_limited:
            level, message = WARN, 'wheel spin: torque limited (DESIGN 13)'
        elif st.mode == 'recover':
            level, message = WARN, 'far from the path: recovery law (DESIGN 14)'
        self._diag.publish(level, message, {
            'mode': 'lockstep' if self.cfg.lockstep else 'real time',
            'method': self.cfg.params.method, 'steps': self.steps,
            'rejected_odom': self.rejected['odom'],
            'rejected_joint_states': self.rejected['joint_states'],
            'rejected_reference': self.rejected['reference'],
            'rejected_nonfinite_input': st.rejected, 'nonfinite_internal': st.nonfinite,
            'saturated_steps': self.saturated, 'e1_clamped_steps': self.e1_clamped,
            'stale_events': self.stale_events, 'zero_torque_steps': self.stale_steps,
            'rejected_clock': self._clock_guard.rejected, 'restarts': self.restarts,
            'held_ticks': self.held_ticks,
            'waiting_for': 'n/a' if self.cfg.lockstep else ', '.join(
                self.realtime.missing(self.get_clock().now().nanoseconds)),
            'critic_unsafe_events': st.unsafe_events,
            'weight_norm': f'{wnorm:.6g}',
            'hjb_residual': f'{critic.last_residual:.6g}' if critic else 'n/a',
            'tau': f'{st.tau[0]:.4g}, {st.tau[1]:.4g}',
            'd_hat': f'{st.d_hat[0]:.4g}, {st.d_hat[1]:.4g}',
            'supervisor_mode': st.mode or 'none',
            'handovers': st.handovers, 'fallbacks': st.fallbacks,
            'traction_limited': st.traction_limited,
        }, self.get_clock().now().to_msg())


def main(args=None) -> int:
    """Entry point of ``controller``."""
    return run_node(ControllerNode, 'controller', args)


if __name__ == '__main__':
    raise SystemExit(main())
