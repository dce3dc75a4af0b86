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
- real time, event driven (DESIGN 22): one step per new state, in the callback of the message
  that completes it (the later of odom and its joint_states), marked with the odom stamp. A
  watchdog timer at ``rate_hz`` sends zero torque (unmarked) at each tick while an input is
  missing or stale, the observer restarting (``controller.reset()``) when data returns.
- before its first step the node publishes no command at all, not even zero torque: the
  first command arms the plant (its exogenous disturbances), and only a controller that has
  its inputs may do that (DESIGN 8.4).

A managed node (DESIGN 17.2, :class:`wmr_sim.ros.managed.ManagedNode`): ``configure``
validates the parameters, creates the topics and loads the critic weights from
``weights_file`` when it exists; ``activate`` starts commanding; ``deactivate`` publishes one
zero command (if this activation commanded; in lockstep it answers the pending or the next
state, as the plant takes no other) and nothing after, and saves the weights; ``cleanup``
drops the controller; an error goes through ErrorProcessing (zero torque) to
``unconfigured``. ``autostart`` (default true) configures and activates at start-up. The
weights are also saved every ``weights_save_period_s`` of wall time. Gains change at run time
(set_parameters): the whole new set is validated with ``controller_config`` and applied with
``set_params`` (learned weights kept), or refused with the reason. The wheel joints, their
order in the command and their signs are ``wheels.*`` (DESIGN 17.1).
"""
from __future__ import annotations

# Before the slow imports: a SIGINT/SIGTERM during start-up ends the node cleanly.
from wmr_sim.ros import signals  # noqa: E402

signals.install()

import time  # noqa: E402, I100 - after the signal handlers
from typing import List, Optional  # noqa: E402

from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.msg import SetParametersResult  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rclpy.publisher import Publisher  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa: E402

from wmr_adp_control.config import controller_config, CONTROLLER_SPECS  # noqa: E402
from wmr_adp_control.controllers.factory import make_controller  # noqa: E402
from wmr_adp_control.controllers.params import OFFLINE_ONLY_METHODS  # noqa: E402
from wmr_adp_control.inputs import (LockstepInputs, RealtimeInputs, Restart, Step,  # noqa: E402
                                    Wait, Zero)
from wmr_adp_control.interfaces import (CONTROLLER_NODE, CRITIC_WEIGHTS_TOPIC,  # noqa: E402
                                        DISTURBANCE_TOPIC, REFERENCE_TOPIC, TRACKING_ERROR_TOPIC)
from wmr_adp_control.ros import adapters as ad  # noqa: E402
from wmr_adp_control.ros.controller_parameters import apply_parameters  # noqa: E402
from wmr_adp_control.ros.controller_status import controller_status  # noqa: E402
from wmr_adp_control.ros.weights_checkpoint import SAVE_ERRORS, WeightsCheckpoint  # noqa: E402
from wmr_sim.interfaces import COMMAND_TOPIC, JOINT_STATES_TOPIC, ODOM_TOPIC  # noqa: E402
from wmr_sim.loop_stats import LoopStats  # noqa: E402
from wmr_sim.paramspec import ConfigError  # noqa: E402
from wmr_sim.ros import messages as rm  # noqa: E402
from wmr_sim.ros.clock_guard import guard_time_source  # noqa: E402
from wmr_sim.ros.diagnostics import Diagnostics  # noqa: E402
from wmr_sim.ros.managed import ManagedNode  # noqa: E402
from wmr_sim.ros.node_runner import run_node  # noqa: E402
from wmr_sim.ros.qos import (EVALUATION, LATEST, quiet_publisher, RECORDED,  # noqa: E402
                             RELIABLE, subscription_events)
from wmr_sim.ros.stamps import stamp_to_ns  # noqa: E402

__all__ = ['ControllerNode', 'main']

HOUSEKEEPING_S = 0.05       # wall period of the watchdog / diagnostics / checkpoint timer


class ControllerNode(ManagedNode):
    """Tracking controller; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(CONTROLLER_NODE, CONTROLLER_SPECS, 'controller')
        # counters (diagnostics), over the node's life
        self.steps = 0
        self.rejected = {'odom': 0, 'joint_states': 0, 'reference': 0}
        self.saturated = 0
        self.e1_clamped = 0
        self.stale_events = 0
        self.stale_steps = 0
        self.cfg = None
        self.ctrl = None
        self.weights: Optional[WeightsCheckpoint] = None
        self._reset_run_state()
        self._subs: List = []
        self._pubs: List = []
        self._timer = None
        self.loop_stats = LoopStats()
        self._diag = Diagnostics(self, 'tracking controller', 'wmr_adp_control')
        # One wall-clock timer in every state for the lockstep watchdog, diagnostics and
        # checkpoints (few entities keep the executor's per-message cost low).
        self._created = time.monotonic()
        self.create_timer(HOUSEKEEPING_S, self._housekeeping,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.clock_guard = guard_time_source(self)     # sim time: a negative /clock is dropped

    @property
    def restarts(self) -> int:
        """Count the new runs begun (lockstep: the state time went back)."""
        return self.lockstep.restarts if self.ctrl is not None else 0

    @property
    def rate_limited_states(self) -> int:
        """Real time: states skipped, stamped within half a period of the last step (22)."""
        return self.realtime.rate_limited if self.ctrl is not None else 0

    @property
    def unpaired_steps(self) -> int:
        """Real time: steps the watchdog took on an odom whose joint_states did not come (22)."""
        return self.realtime.unpaired_steps if self.ctrl is not None else 0

    # -- lifecycle (DESIGN 17.2) ----------------------------------------------------------------
    def _configure(self, values) -> None:
        cfg = controller_config(values)
        if cfg.params.method in OFFLINE_ONLY_METHODS:
            raise ConfigError(f"controller.method: '{cfg.params.method}' needs the true "
                              'disturbance, which only the offline simulator knows (simulate)')
        self.cfg, self.values = cfg, values
        self.ctrl = make_controller(cfg.params)
        self.weights = WeightsCheckpoint(cfg.weights_file, cfg.weights_save_period_s)
        self.weights.load_into(self.ctrl, cfg.params.method)
        self.lockstep = LockstepInputs(cfg.state_timeout_s)
        self.realtime = RealtimeInputs(cfg.state_timeout_s, 1.0 / cfg.params.rate_hz)
        self._reset_run_state()
        self._cmd_msg = self._e_msg = self._d_msg = self._w_msg = None   # refilled in place
        quiet = quiet_publisher()
        pub = self.create_lifecycle_publisher
        # Lockstep: a deep history for recorders (as the plant's state topics).
        self._cmd_pub = pub(Float64MultiArray, COMMAND_TOPIC,
                            RECORDED if cfg.lockstep else RELIABLE, **quiet)
        self._w_pub = pub(Float64MultiArray, CRITIC_WEIGHTS_TOPIC, EVALUATION, **quiet)
        self._d_pub = pub(Float64MultiArray, DISTURBANCE_TOPIC, EVALUATION, **quiet)
        self._e_pub = pub(Float64MultiArray, TRACKING_ERROR_TOPIC, EVALUATION, **quiet)
        self._pubs = [self._cmd_pub, self._w_pub, self._d_pub, self._e_pub]
        # Real time: best effort takes reliable and best-effort drivers alike, the newest
        # sample only (DESIGN 22). Lockstep: reliable, lossless input is part of determinism.
        qos = RELIABLE if cfg.lockstep else LATEST
        ev = subscription_events(cfg.lockstep)
        sub = self.create_subscription
        self._odom_sub = sub(Odometry, ODOM_TOPIC, self._on_odom, qos, **ev)
        self._subs = [self._odom_sub,
                      sub(JointState, JOINT_STATES_TOPIC, self._on_joint_states, qos, **ev),
                      sub(MultiDOFJointTrajectory, REFERENCE_TOPIC, self._on_reference, qos,
                          **ev)]
        if not cfg.lockstep:
            # The watchdog (DESIGN 22): the steps come with the state, not with this timer.
            self._timer = self.create_timer(1.0 / cfg.params.rate_hz, self._on_watchdog)
        self.loop_stats = LoopStats(None if cfg.lockstep else 1.0 / cfg.params.rate_hz)
        self.get_logger().info(
            f'configured: {cfg.params.method} at {cfg.params.rate_hz} Hz, '
            f"{'lockstep' if cfg.lockstep else 'real time'}"
            + (f', weights from {self.weights.loaded_from}' if self.weights.loaded_from else ''))

    def _reset_run_state(self) -> None:
        self._plant_gone = False
        self.stale = False
        self.stale_reason = ''
        self._last_t = 0.0
        self._last_odom_wall: Optional[float] = None
        self._commanded = False         # a command went out since activation
        self._owe_zero = False          # lockstep: answer the next state with zero, once

    def _activate(self) -> None:
        if self.steps > 0:
            self.ctrl.reset()           # the observer restarts from the new data: no spike
        # The inputs' run (last step, time origin) carries over; what came meanwhile does not.
        for buf in self.lockstep.buffers.values():
            buf.clear()
        self._reset_run_state()
        self.loop_stats.restart()

    def _deactivate(self) -> None:
        """One zero command if this activation commanded, then nothing; save the weights."""
        if self._commanded and self.context.ok():     # not after a signal: no middleware
            if not self.cfg.lockstep:
                self._publish_zero(None)
            else:
                # Lockstep: the zero must answer a state, or the plant would not take it.
                pending = max(self.lockstep.buffers['odom'], default=-1)
                if pending > self.lockstep.last_step_ns:
                    self._publish_zero(pending)
                else:
                    self._owe_zero = True   # the next state, already on its way
        if not self.faulted:            # a faulting controller's weights are not kept
            self._final_save()

    def _publish_zero(self, stamp_ns: Optional[int], force: bool = False) -> None:
        self._cmd_msg = rm.command_msg((0.0, 0.0), self._cmd_msg, stamp_ns,
                                       self.cfg.wheels.command_fields)
        if force:       # ErrorProcessing: whatever the publisher's lifecycle state
            Publisher.publish(self._cmd_pub, self._cmd_msg)
        else:
            self._cmd_pub.publish(self._cmd_msg)
        self._commanded = False         # nothing but zero since
        self.get_logger().info('zero torque sent')

    def _cleanup(self) -> None:
        if self._owe_zero and self._pubs and self.context.ok():
            # The next state will not be heard: answer it ahead, by its stamp (the lockstep
            # plant's steps are 1 / rate_hz apart, 8.3); a restarted plant ignores it.
            self._publish_zero(self.lockstep.last_step_ns + round(1e9 / self.cfg.params.rate_hz),
                               force=True)
        self._owe_zero = False
        for s in self._subs:
            self.destroy_subscription(s)
        for p in self._pubs:
            self.destroy_lifecycle_publisher(p)
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._subs, self._pubs, self._timer = [], [], None
        self.ctrl = None

    def _make_safe(self) -> None:
        """ErrorProcessing: zero torque if this activation commanded (weights not saved)."""
        if self.ctrl is not None and self._pubs and self._commanded:
            self._publish_zero(-1 if self.cfg.lockstep else None, force=True)

    # -- weights file ---------------------------------------------------------------------------
    def save_weights(self) -> bool:
        """Write the weights file now (if configured); True when written."""
        return self.weights.save(self.ctrl, {
            'method': self.cfg.params.method, 'node': self.get_fully_qualified_name(),
            'controller_steps': self.steps, 'time_s': self._last_t})

    def _final_save(self) -> None:
        if self.weights.worth_saving(self.steps):
            try:
                if self.save_weights():
                    self.get_logger().info(f'saved critic weights to {self.weights.path}')
            except SAVE_ERRORS as exc:
                self.get_logger().error(f'cannot save weights to {self.weights.path}: {exc}')

    def _housekeeping(self) -> None:
        if self.active:
            if (self.steps == 0 and time.monotonic() - self._created > 5.0
                    and not self.cfg.lockstep and self.get_clock().now().nanoseconds == 0):
                self.get_logger().warn('real-time mode, but the node clock stands at 0 (sim '
                                       'time without a running /clock): run with use_sim_time:='
                                       'false, or with lockstep:=true next to a lockstep plant',
                                       throttle_duration_sec=10.0)
            if self.cfg.lockstep:
                self._lockstep_watchdog()
            if self.weights.due(self.steps):
                try:
                    self.save_weights()
                except SAVE_ERRORS as exc:
                    self.get_logger().error(f'cannot save weights to {self.weights.path}: {exc}',
                                            throttle_duration_sec=10.0)
        if self._diag.due():
            self._publish_diagnostics()

    # -- runtime parameters ---------------------------------------------------------------------
    def _on_set_parameters(self, parameters) -> SetParametersResult:
        return apply_parameters(self, parameters)

    # -- input ----------------------------------------------------------------------------------
    def _reject(self, topic: str, reason) -> None:
        self.rejected[topic] += 1
        self.get_logger().warn(f'rejected {topic} message ({self.rejected[topic]} so far): '
                               f'{reason}', throttle_duration_sec=1.0)

    def _on_odom(self, msg: Odometry) -> None:
        if not self.active:
            if self._owe_zero:          # lockstep, just deactivated: this state's answer
                ns = stamp_to_ns(msg.header.stamp)
                if ns > self.lockstep.last_step_ns:
                    self._owe_zero = False
                    self._publish_zero(ns, force=True)
            return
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
        self._on_input('joint_states', msg, self._wheel_speeds)

    def _wheel_speeds(self, msg: JointState):
        """Return the model's ``(w_R, w_L)``: joints matched by name, signs applied."""
        w = self.cfg.wheels
        return w.from_joints(*rm.wheels_from_joint_state(msg, w.by_name))

    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        self._on_input('reference', msg, ad.reference_from_msg, self.cfg.odom_frame)

    def _on_input(self, topic: str, msg, convert, *args) -> None:
        """Parse (or reject and count) one input, then hand it to the input matching."""
        if not self.active:
            return
        try:
            value = convert(msg, *args)
        except rm.Rejected as exc:
            self._reject(topic, exc)
            return
        ns = stamp_to_ns(msg.header.stamp)
        if not self.cfg.lockstep:
            now = self.get_clock().now().nanoseconds
            reason = self.realtime.offer(topic, ns, value, now)
            if reason is not None:
                self._reject(topic, reason)
            elif topic != 'reference':      # the state steps as it arrives (DESIGN 22)
                step = self.realtime.on_state(now)
                if step is not None:
                    self._step(step)
            return
        if topic == 'odom':
            self._last_odom_wall = time.monotonic()
            self._plant_gone = False
            if (ns == self.lockstep.last_step_ns and self._cmd_msg is not None
                    and rm.command_stamp(self._cmd_msg) == ns):
                # A state answered already, sent again (a plant re-activated, DESIGN 17.2):
                # the same answer again; the plant takes one.
                self._cmd_pub.publish(self._cmd_msg)
                return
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
            self._commanded = False     # nothing commanded in the new run yet (8.4)
        elif isinstance(event, Wait):
            self.get_logger().info(f'waiting for the inputs, no command yet: {event.reason}',
                                   throttle_duration_sec=5.0)

    def _lockstep_watchdog(self) -> None:
        """
        Plant gone: no odom publisher and no odom for state_timeout_s of wall time.

        Only after a step (a controller that never controlled sends nothing). One zero command
        per loss: repeating it could answer a restarted plant's first step.
        """
        if (self._last_odom_wall is None or self._plant_gone or self.steps == 0
                or self._odom_sub.get_publisher_count() > 0):
            return
        if time.monotonic() - self._last_odom_wall > self.cfg.state_timeout_s:
            self._plant_gone = True
            self._zero('no odom publisher (plant gone)')

    def _on_watchdog(self) -> None:
        """Real time: zero torque while an input is stale; an unpaired odom stepped (22)."""
        if self.active:
            event = self.realtime.tick(self.get_clock().now().nanoseconds)
            if event is not None:
                self._apply(event)

    # -- output ---------------------------------------------------------------------------------
    def _answers(self, stamp_ns: int) -> Optional[int]:
        """
        Return the stamp a command carries: the state's it answers (8.3, 22).

        Lockstep: always (-1 answers no step). Real time: a step's odom stamp; the watchdog's
        zero (-1) answers no state and is unmarked.
        """
        return stamp_ns if self.cfg.lockstep or stamp_ns >= 0 else None

    def _zero(self, reason: str, stamp_ns: int = -1) -> None:
        """
        Publish zero torque; in lockstep ``stamp_ns`` is the step answered.

        The default, -1, answers no step: the plant-gone command must not be taken by a restarted
        plant for its step 0.
        """
        if not self.stale:
            self.stale = True
            self.stale_events += 1
        self.stale_reason = reason
        self.stale_steps += 1
        self._cmd_msg = rm.command_msg((0.0, 0.0), self._cmd_msg, self._answers(stamp_ns),
                                       self.cfg.wheels.command_fields)
        self._cmd_pub.publish(self._cmd_msg)
        self._commanded = True
        self.get_logger().warn(f'zero torque: {reason}', throttle_duration_sec=1.0)

    def _step(self, step: Step) -> None:
        if self.stale:
            self.stale = False
            self.ctrl.reset()     # observer restarts from the new data: no spike
            self.get_logger().info('state and reference back: control resumed')
        meas = ad.measurement_from(step.odom, step.wheels)
        ref = step.ref
        try:
            tau = self.ctrl.step(step.t, meas, ref)
        except Exception as exc:  # noqa: B902 - a bug must leave zero torque, not a dead node
            self._publish_zero(self._answers(step.stamp_ns))    # this step's answer
            self.fail(f'controller step raised {type(exc).__name__}: {exc}')
            return
        w = self.cfg.wheels
        self._cmd_msg = rm.command_msg(w.to_driver(*tau), self._cmd_msg,
                                       self._answers(step.stamp_ns), w.command_fields)
        self._cmd_pub.publish(self._cmd_msg)
        self._commanded = True
        self.loop_stats.tick(time.monotonic())      # the loop is the steps (17.3, 22)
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
        level, message, values = controller_status(self)
        self._diag.publish(level, message, values, self.get_clock().now().to_msg())


def main(args=None) -> int:
    """Entry point of ``controller``."""
    return run_node(ControllerNode, 'controller', args)


if __name__ == '__main__':
    raise SystemExit(main())
