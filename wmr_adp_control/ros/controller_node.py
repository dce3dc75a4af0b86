"""``controller``: DOB + ADP tracking controller as a ROS node (DESIGN 3-6, 8).

Subscribes ``odom``, ``joint_states``, ``reference``; publishes the wheel effort
command ``wheel_effort_controller/commands``, ``~/critic_weights``,
``~/disturbance_estimate``, ``~/tracking_error`` and ``/diagnostics``.

Lockstep (``lockstep: true``): one step per state stamp, as soon as odom,
joint_states and a reference with that exact stamp are all in; the command is
published at once and no stamp is ever answered twice (the plant takes the
first command after each state as that step's). A missing input is waited for,
unless the newest one of its topic is older than ``state_timeout_s`` in sim time
(the stamps), in which case that step is answered with zero torque; one that
never came in this run is waited for (the plant's lockstep timeout paces it). Staleness never depends on wall
time while the plant runs, so lockstep runs stay deterministic. If the plant
disappears (no odom publisher) for ``state_timeout_s`` of wall time, one zero
torque command is published. A state stamped before the last step is a new run
(the plant restarted): the old run's buffered inputs are dropped and the
controller restarts with the weights learned so far (``controller.restart()``).

Real time (``lockstep: false``): a timer at ``rate_hz`` on the node clock steps
once per new odom stamp with the latest joint_states and reference, the step's
time being that stamp (so the observer differences over the real interval); a
tick without a new state re-sends the last command (zero-order hold). A tick at
which state or reference is older than ``state_timeout_s`` (or missing) gives
zero torque and a throttled warning; when data returns the observer restarts
(``controller.reset()``). A message does not replace the latest one when its
stamp is ahead of the node clock by more than ``state_timeout_s`` or older than
the latest while that is current (``ros_adapters.stamp_problem``): rejected and
counted.

Input rules (ros_adapters): odom must name ``odom_frame`` / ``base_frame``, the
reference ``odom_frame``; values finite and at most 1e6; otherwise rejected,
counted in ``/diagnostics`` and warned about (at most once a second).

Critic weights persist to ``weights_file`` (weights_io: atomic JSON) every
``weights_save_period_s`` of wall time and on shutdown; they are loaded at
start-up when the file exists. Gains can change at run time (set_parameters):
the whole new parameter set is validated with ``controller_config`` and applied
with ``set_params`` (learned weights kept), or refused with the reason.
"""
from __future__ import annotations

# Before the slow imports: a SIGINT/SIGTERM during start-up ends the node cleanly.
from wmr_sim import ros_signals  # noqa: E402

ros_signals.install()

import datetime
import math
import os
import time
from typing import Dict, Optional, Tuple

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from wmr_adp_control import ros_adapters as ra
from wmr_adp_control.config import CONTROLLER_SPECS, controller_config
from wmr_adp_control.controllers import make_controller
from wmr_adp_control.trajectories import Reference
from wmr_adp_control.weights_io import WeightsFileError, load_weights, save_weights
from wmr_sim.paramspec import ConfigError
from wmr_sim.ros_common import (BEST_EFFORT, EVALUATION, RECORDED, RELIABLE, guard_time_source,
                                quiet_publisher, run_node, subscription_events)
from wmr_sim.ros_params import declare_and_build, values_with

__all__ = ["ControllerNode", "main", "WHEEL_JOINTS", "FIXED_AT_START"]

COMMAND_TOPIC = "wheel_effort_controller/commands"
# joint_states names the controller reads (right, left): DESIGN 8.
WHEEL_JOINTS = ("right_wheel_joint", "left_wheel_joint")
# Parameters that cannot change while the node runs.
FIXED_AT_START = ("method", "rate_hz", "lockstep", "weights_file")
# Methods that need what only a simulator knows (controllers.make_controller docstring).
OFFLINE_ONLY = ("oracle",)
BUFFER = 50                 # lockstep: messages kept per input while waiting for a match
HOUSEKEEPING_S = 0.05       # wall period of the watchdog / diagnostics / checkpoint timer
DIAGNOSTICS_PERIOD_S = 1.0



def _prune(buf: Dict[int, object], upto: Optional[int] = None) -> None:
    if upto is not None:
        for k in [k for k in buf if k <= upto]:
            del buf[k]
    while len(buf) > BUFFER:
        del buf[min(buf)]


class ControllerNode(Node):
    """Tracking controller; see the module docstring."""

    def __init__(self) -> None:
        super().__init__("controller")
        self.cfg, self._values = declare_and_build(self, CONTROLLER_SPECS, "controller",
                                                   controller_config)
        cfg = self.cfg
        if cfg.params.method in OFFLINE_ONLY:
            raise ConfigError(f"controller.method: '{cfg.params.method}' needs the true "
                              "disturbance, which only the offline simulator knows (simulate)")
        self.ctrl = make_controller(cfg.params)
        self._loaded_from: Optional[str] = None
        self._load_weights()
        self._timeout_ns = ra.seconds_to_ns(cfg.state_timeout_s)

        # counters (diagnostics)
        self.steps = 0
        self.rejected = {"odom": 0, "joint_states": 0, "reference": 0}
        self.saturated = 0
        self.e1_clamped = 0
        self.stale_events = 0
        self.stale_steps = 0
        self.restarts = 0
        self._plant_gone = False
        self._stale = False
        self._stale_reason = ""
        self._steps_at_save = 0
        self._last_t = 0.0

        # lockstep buffers {stamp ns: value} and newest stamps
        self._odom: Dict[int, tuple] = {}
        self._js: Dict[int, Tuple[float, float]] = {}
        self._refs: Dict[int, Reference] = {}
        self._newest = {"joint_states": None, "reference": None}
        self._last_step_ns = -1
        self._last_odom_wall: Optional[float] = None
        # real-time latest values: (stamp ns, value)
        self._latest: Dict[str, Optional[Tuple[int, object]]] = {
            "odom": None, "joint_states": None, "reference": None}
        self._start_ns: Optional[int] = None     # real time: stamp of the first state stepped
        self._rt_stepped_ns: Optional[int] = None    # odom stamp of the last real-time step
        self._held_ticks = 0                      # real time: ticks since the last step
        self.held_ticks = 0                       # real time: all ticks that held a command

        self._cmd_msg = self._e_msg = self._d_msg = self._w_msg = None   # refilled in place
        quiet = quiet_publisher()
        # Lockstep: a deep history for recorders (as the plant's state topics).
        self._cmd_pub = self.create_publisher(Float64MultiArray, COMMAND_TOPIC,
                                              RECORDED if cfg.lockstep else RELIABLE, **quiet)
        self._w_pub = self.create_publisher(Float64MultiArray, "~/critic_weights", EVALUATION,
                                            **quiet)
        self._d_pub = self.create_publisher(Float64MultiArray, "~/disturbance_estimate",
                                            EVALUATION, **quiet)
        self._e_pub = self.create_publisher(Float64MultiArray, "~/tracking_error", EVALUATION,
                                            **quiet)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", RELIABLE, **quiet)
        # Real time: best effort takes reliable and best-effort drivers alike. Lockstep:
        # reliable, lossless input is part of determinism (the plant is ours and reliable).
        qos = RELIABLE if cfg.lockstep else BEST_EFFORT
        ev = subscription_events(cfg.lockstep)
        self._odom_sub = self.create_subscription(Odometry, "odom", self._on_odom, qos, **ev)
        self.create_subscription(JointState, "joint_states", self._on_joint_states, qos, **ev)
        self.create_subscription(MultiDOFJointTrajectory, "reference", self._on_reference, qos,
                                 **ev)

        if not cfg.lockstep:
            self.create_timer(1.0 / cfg.params.rate_hz, self._on_control_timer)
        # One wall-clock timer for the lockstep watchdog, diagnostics and checkpoints
        # (few entities keep the executor's per-message cost low).
        now = time.monotonic()
        self._created = now
        self._next_diag = now + DIAGNOSTICS_PERIOD_S
        self._next_save = now + cfg.weights_save_period_s
        self.create_timer(HOUSEKEEPING_S, self._housekeeping,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._clock_guard = guard_time_source(self)     # sim time: a negative /clock is dropped
        self.get_logger().info(
            f"{cfg.params.method} at {cfg.params.rate_hz} Hz, "
            f"{'lockstep' if cfg.lockstep else 'real time'}"
            + (f", weights from {self._loaded_from}" if self._loaded_from else ""))

    # -- weights file ---------------------------------------------------------------------------
    def _load_weights(self) -> None:
        path = self.cfg.weights_file
        if not path:
            return
        directory = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(directory):
            raise ConfigError(f"controller.weights_file: directory {directory} does not exist")
        if not os.path.exists(path):
            return
        try:
            weights, _ = load_weights(path)
        except WeightsFileError as exc:
            raise ConfigError(f"controller.weights_file: {exc}") from exc
        if not hasattr(self.ctrl, "critic"):
            raise ConfigError(f"controller.weights_file: method {self.cfg.params.method} "
                              "has no critic to load weights into")
        self.ctrl.restart(weights)     # as if configured with these initial weights
        self._loaded_from = path

    def save_weights(self) -> bool:
        """Write the weights file now (if configured); True when written."""
        path = self.cfg.weights_file
        if not path or not hasattr(self.ctrl, "critic"):
            return False
        save_weights(path, self.ctrl.critic.W, {
            "method": self.cfg.params.method, "node": self.get_fully_qualified_name(),
            "controller_steps": self.steps, "critic_updates": self.ctrl.critic.updates,
            "time_s": self._last_t,
            "saved_at": datetime.datetime.now(datetime.timezone.utc).isoformat(),
            "loaded_from": self._loaded_from})
        self._steps_at_save = self.steps
        return True

    def _housekeeping(self) -> None:
        now = time.monotonic()
        if (self.steps == 0 and now - self._created > 5.0 and not self.cfg.lockstep
                and self.get_clock().now().nanoseconds == 0):
            self.get_logger().warn("real-time mode, but the node clock stands at 0 (sim time "
                                   "without a running /clock): run with use_sim_time:=false, or "
                                   "with lockstep:=true next to a lockstep plant",
                                   throttle_duration_sec=10.0)
        if self.cfg.lockstep:
            self._lockstep_watchdog()
        if now >= self._next_diag:
            self._next_diag = now + DIAGNOSTICS_PERIOD_S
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
            self.get_logger().error(f"cannot save weights to {self.cfg.weights_file}: {exc}",
                                    throttle_duration_sec=10.0)

    def close(self) -> None:
        """Shutdown hook (run_node): final weights checkpoint."""
        if self.cfg.weights_file and (self.steps > 0 or self._loaded_from):
            if self.save_weights():
                self.get_logger().info(f"saved critic weights to {self.cfg.weights_file}")

    # -- runtime parameters ---------------------------------------------------------------------
    def _on_set_parameters(self, parameters) -> SetParametersResult:
        new = values_with(self._values, parameters, CONTROLLER_SPECS)
        if new is None:          # not ours (use_sim_time, qos overrides)
            return SetParametersResult(successful=True)
        for name in FIXED_AT_START:
            if new[name] != self._values[name]:
                return SetParametersResult(
                    successful=False,
                    reason=f"controller.{name} cannot change at run time (restart the node)")
        try:
            cfg = controller_config(new)
            self.ctrl.set_params(cfg.params)
        except (ConfigError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        old = self.cfg
        self.cfg, self._values = cfg, new
        self._timeout_ns = ra.seconds_to_ns(cfg.state_timeout_s)
        if cfg.weights_save_period_s != old.weights_save_period_s:
            self._next_save = time.monotonic() + cfg.weights_save_period_s
        self.get_logger().info("parameters updated: " + ", ".join(
            f"{p.name}={p.value}" for p in parameters))
        return SetParametersResult(successful=True)

    # -- input ----------------------------------------------------------------------------------
    def _reject(self, topic: str, exc: Exception) -> None:
        self.rejected[topic] += 1
        self.get_logger().warn(f"rejected {topic} message ({self.rejected[topic]} so far): {exc}",
                               throttle_duration_sec=1.0)

    def _in_order(self, topic: str, ns: int) -> bool:
        """Real time: the stamp rule of ros_adapters.stamp_problem (rejects and counts)."""
        latest = self._latest[topic]
        reason = ra.stamp_problem(ns, None if latest is None else latest[0],
                                  self.get_clock().now().nanoseconds, self._timeout_ns)
        if reason is None:
            return True
        self._reject(topic, ra.Rejected(reason))
        return False

    def _parse(self, topic: str, convert, msg, *args):
        """``convert(msg, *args)``, or None when the adapter rejects the message (counted)."""
        try:
            return convert(msg, *args)
        except ra.Rejected as exc:
            self._reject(topic, exc)
            return None

    def _kept_as_latest(self, topic: str, ns: int, value) -> bool:
        """Real time: ``value`` becomes the latest of ``topic`` if the stamp rule allows, and
        True (handled). Lockstep: False, the caller buffers it by stamp."""
        if self.cfg.lockstep:
            return False
        if self._in_order(topic, ns):
            self._latest[topic] = (ns, value)
        return True

    def _on_odom(self, msg: Odometry) -> None:
        pt = self._parse("odom", ra.pose_twist_from_odometry, msg, self.cfg.odom_frame,
                         self.cfg.base_frame)
        ns = ra.stamp_to_ns(msg.header.stamp)
        if pt is None or self._kept_as_latest("odom", ns, pt):
            return
        self._last_odom_wall = time.monotonic()
        self._plant_gone = False
        if ns < self._last_step_ns:
            self._restart(ns)
        self._odom[ns] = pt
        _prune(self._odom)
        self._try_step(ns)

    def _on_joint_states(self, msg: JointState) -> None:
        self._on_input("joint_states", msg, self._js, ra.wheels_from_joint_state, WHEEL_JOINTS)

    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        self._on_input("reference", msg, self._refs, ra.reference_from_msg, self.cfg.odom_frame)

    def _on_input(self, topic: str, msg, buf: Dict[int, object], convert, *args) -> None:
        """joint_states and reference: parsed, then the latest (real time) or buffered by
        stamp for the lockstep step of that stamp."""
        value = self._parse(topic, convert, msg, *args)
        ns = ra.stamp_to_ns(msg.header.stamp)
        if value is None or self._kept_as_latest(topic, ns, value):
            return
        buf[ns] = value
        self._newest_update(topic, ns)
        _prune(buf)
        self._try_step(ns)

    def _newest_update(self, key: str, ns: int) -> None:
        cur = self._newest[key]
        if cur is None or ns > cur:
            self._newest[key] = ns

    # -- lockstep -------------------------------------------------------------------------------
    def _restart(self, ns: int) -> None:
        """The state time went back (a restarted plant, a replayed bag): a new run begins.

        The old run's leftovers are dropped: everything stamped after its last step (what
        was stamped up to it was pruned when stepping). Inputs of the new run that came
        before this state (the new run's joint_states or references, stamped earlier) are
        kept, so the restart does not depend on the order of arrival. The controller starts
        over as a fresh one with the weights learned so far
        (controllers.DobAdpController.restart).
        """
        self.restarts += 1
        self.get_logger().info(f"state time went back to {ns * 1e-9:.3f} s: restarting "
                               f"({self.restarts} restarts)", throttle_duration_sec=1.0)
        last = self._last_step_ns
        for buf in (self._odom, self._js, self._refs):
            for k in [k for k in buf if k > last]:
                del buf[k]
        self._newest = {"joint_states": max(self._js, default=None),
                        "reference": max(self._refs, default=None)}
        self._last_step_ns = -1
        self.ctrl.restart()

    def _age_ns(self, key: str, ns: int) -> int:
        """Sim-time age at stamp ``ns`` of the newest ``key`` input; 0 while none came in
        this run. An input never received is waited for, not answered with zero torque:
        zero-torque answers would let the plant run ahead at full speed while, say, a
        restarted controller still discovers the trajectory (measured: 3.9 s of sim time
        without control, the robot 12 m off); waiting leaves the pace to the plant's
        lockstep timeout and its command timeout (held command, then zero torque)."""
        newest = self._newest[key]
        return max(0, ns - newest) if newest is not None else 0

    def _try_step(self, ns: int) -> None:
        if ns <= self._last_step_ns:
            return
        pt = self._odom.get(ns)
        if pt is None:
            return
        w = self._js.get(ns)
        ref = self._refs.get(ns)
        if w is not None and ref is not None:
            self._step(ns, ra.measurement_from(pt, w), ref, ns * 1e-9)
            self._last_step_ns = ns
            _prune(self._odom, ns), _prune(self._js, ns), _prune(self._refs, ns)
            return
        stale = [k for k, v in (("joint_states", w), ("reference", ref))
                 if v is None and self._age_ns(k, ns) > self._timeout_ns]
        if stale:   # answer this step with zero torque: deterministic (stamp based)
            self._zero(f"no {' or '.join(stale)} for more than {self.cfg.state_timeout_s} s "
                       f"at t = {ns * 1e-9:.3f} s", ns)
            self._last_step_ns = ns
            _prune(self._odom, ns), _prune(self._js, ns), _prune(self._refs, ns)

    def _lockstep_watchdog(self) -> None:
        """Plant gone: no odom publisher and no odom for state_timeout_s of wall time. One
        zero command per loss: a lockstep plant takes the first command after each state as
        that step's, so repeating it could answer a restarted plant's first step."""
        if (self._last_odom_wall is None or self._plant_gone
                or self._odom_sub.get_publisher_count() > 0):
            return
        if time.monotonic() - self._last_odom_wall > self.cfg.state_timeout_s:
            self._plant_gone = True
            self._zero("no odom publisher (plant gone)")

    # -- real time ------------------------------------------------------------------------------
    def _on_control_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        missing = [k for k, v in self._latest.items()
                   if v is None or now - v[0] > self._timeout_ns]
        if missing:
            self._zero(f"{' and '.join(missing)} missing or older than "
                       f"{self.cfg.state_timeout_s} s"
                       + (f" ({self._held_ticks} ticks held the last command)"
                          if not self._stale else ""))
            return
        o_ns, pt = self._latest["odom"]
        if o_ns == self._rt_stepped_ns and self._cmd_msg is not None:
            # No new state since the last step (the driver is late, or this node was
            # starved and ticks again at once): stepping on the same sample would feed the
            # observer a state that did not move under the torque, which it reads as a
            # disturbance cancelling the torque (measured: windup to the torque limit and a
            # lost path under CPU load). Hold the last command instead; the next state
            # steps with the real interval since this one.
            self._held_ticks += 1
            self.held_ticks += 1
            self._cmd_pub.publish(self._cmd_msg)
            return
        _, w = self._latest["joint_states"]
        _, ref = self._latest["reference"]
        if self._start_ns is None:
            self._start_ns = o_ns
        self._held_ticks = 0
        self._rt_stepped_ns = o_ns
        self._step(o_ns, ra.measurement_from(pt, w), ref, (o_ns - self._start_ns) * 1e-9)

    # -- output ---------------------------------------------------------------------------------
    def _answers(self, stamp_ns: Optional[int]) -> Optional[int]:
        """The stamp a lockstep command carries (the plant refuses late ones); none in real
        time, where commands are not tied to a state."""
        return stamp_ns if self.cfg.lockstep else None

    def _zero(self, reason: str, stamp_ns: int = -1) -> None:
        """Publish zero torque; in lockstep ``stamp_ns`` is the step answered. The default,
        -1, answers no step: the plant-gone command must not be taken by a restarted plant
        for its step 0."""
        if not self._stale:
            self._stale = True
            self.stale_events += 1
        self._stale_reason = reason
        self.stale_steps += 1
        self._cmd_msg = ra.command_msg((0.0, 0.0), self._cmd_msg, self._answers(stamp_ns))
        self._cmd_pub.publish(self._cmd_msg)
        self.get_logger().warn(f"zero torque: {reason}", throttle_duration_sec=1.0)

    def _step(self, stamp_ns: int, meas, ref: Reference, t: float) -> None:
        if self._stale:
            self._stale = False
            self.ctrl.reset()     # observer restarts from the new data: no spike
            self.get_logger().info("state and reference back: control resumed")
        tau = self.ctrl.step(t, meas, ref)
        self._cmd_msg = ra.command_msg(tau, self._cmd_msg, self._answers(stamp_ns))
        self._cmd_pub.publish(self._cmd_msg)
        st = self.ctrl.status
        self.steps += 1
        self._last_t = t
        self.saturated += bool(st.saturated)
        self.e1_clamped += bool(st.e1_clamped)
        ts = stamp_ns * 1e-9
        self._e_msg = ra.tracking_error_msg(ts, st, meas, ref, self._e_msg)
        self._e_pub.publish(self._e_msg)
        self._d_msg = ra.disturbance_msg(ts, st, self._d_msg)
        self._d_pub.publish(self._d_msg)
        if hasattr(self.ctrl, "critic"):
            self._w_msg = ra.critic_weights_msg(self.ctrl.critic.W, self._w_msg)
            self._w_pub.publish(self._w_msg)

    def _publish_diagnostics(self) -> None:
        st = self.ctrl.status
        critic = getattr(self.ctrl, "critic", None)
        wnorm = math.sqrt(sum(w * w for w in critic.W)) if critic else 0.0
        level = DiagnosticStatus.OK
        message = "tracking"
        if st.nonfinite:
            level, message = DiagnosticStatus.ERROR, "non-finite values in the controller"
        elif self._stale:
            level, message = DiagnosticStatus.WARN, f"zero torque: {self._stale_reason}"
        elif self.steps == 0:
            level, message = DiagnosticStatus.WARN, "waiting for state and reference"
        values = {
            "mode": "lockstep" if self.cfg.lockstep else "real time",
            "method": self.cfg.params.method, "steps": self.steps,
            "rejected_odom": self.rejected["odom"],
            "rejected_joint_states": self.rejected["joint_states"],
            "rejected_reference": self.rejected["reference"],
            "rejected_nonfinite_input": st.rejected, "nonfinite_internal": st.nonfinite,
            "saturated_steps": self.saturated, "e1_clamped_steps": self.e1_clamped,
            "stale_events": self.stale_events, "zero_torque_steps": self.stale_steps,
            "rejected_clock": self._clock_guard.rejected, "restarts": self.restarts,
            "held_ticks": self.held_ticks,
            "critic_unsafe_events": getattr(st, "unsafe_events", 0),
            "weight_norm": f"{wnorm:.6g}",
            "hjb_residual": f"{critic.last_residual:.6g}" if critic else "n/a",
            "tau": f"{st.tau[0]:.4g}, {st.tau[1]:.4g}",
            "d_hat": f"{st.d_hat[0]:.4g}, {st.d_hat[1]:.4g}",
        }
        status = DiagnosticStatus(level=level, name=f"{self.get_name()}: tracking controller",
                                  message=message, hardware_id="wmr_adp_control")
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(arr)


def main(args=None) -> int:
    return run_node(ControllerNode, "controller", args)


if __name__ == "__main__":
    raise SystemExit(main())
