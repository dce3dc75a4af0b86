"""``plant``: the simulated WMR as a ROS node (DESIGN 2, 8).

Integrates ``wmr_sim.model`` with fixed-step RK4 (zero-order-hold torque) and
publishes what a robot driver publishes: ``odom``, ``joint_states``, plus
``~/ground_truth`` for evaluation, ``/clock`` in lockstep and ``/diagnostics``
(about 1 Hz of wall time: rejected, clamped and unsolicited commands, lockstep
timeouts). Subscribes the JointGroupEffortController command
``wheel_effort_controller/commands``: a command that is not 2 finite values is
rejected, one above ``max_effort`` is clamped (ros_adapters.command_from_msg).

Lockstep (``lockstep: true``) is event driven, nothing ever blocks: publishing
the state of step k arms a wall-clock timeout; the command callback (or the
timeout) integrates one ``control_period_s`` with the torque held and
publishes step k+1. This reproduces ``closed_loop.run_closed_loop`` step by
step. Step 0 is re-published every 0.1 s until its command arrives, so the
start does not depend on discovery order. A command marked with the stamp of
another step (``ros_adapters.command_stamp``: the answer to a step that already
timed out) is ignored and counted; unmarked commands are taken as they come. Real-time mode integrates the elapsed
wall time at ``publish_rate_hz``.
"""
from __future__ import annotations

# Before the slow imports: a SIGINT/SIGTERM during start-up ends the node cleanly.
from wmr_sim import ros_signals  # noqa: E402

ros_signals.install()

import math
import time
from typing import Optional, Tuple

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from wmr_adp_control import ros_adapters as ra
from wmr_sim.integrator import rk4_step
from wmr_sim.model import evaluate
from wmr_sim.plant_config import PLANT_SPECS, plant_config
from wmr_sim.ros_common import (BEST_EFFORT, EVALUATION, RECORDED, RELIABLE, guard_time_source,
                                quiet_publisher, run_node, subscription_events)
from wmr_sim.ros_params import declare_and_build

__all__ = ["PlantNode", "main", "COMMAND_TOPIC"]

COMMAND_TOPIC = "wheel_effort_controller/commands"
HANDSHAKE_PERIOD_S = 0.1     # lockstep: re-send step 0 until the loop is closed
MAX_REALTIME_STEP_PERIODS = 10  # real-time mode: longest catch-up per tick, in periods
DIAGNOSTICS_PERIOD_S = 1.0      # wall time between /diagnostics messages (from the callbacks)


class PlantNode(Node):
    """Simulated robot; see the module docstring."""

    def __init__(self) -> None:
        super().__init__("plant")
        self.cfg, _ = declare_and_build(self, PLANT_SPECS, "plant", plant_config,
                                        read_only=lambda s: True)
        cfg = self.cfg
        self._p = cfg.params
        self._state = cfg.initial_state()
        self._t = 0.0                   # plant time [s] (sim time in lockstep)
        self._k = 0                     # lockstep step index
        self._tau = (0.0, 0.0)          # torque applied over the last interval
        self._cmd: Optional[Tuple[float, float]] = None
        self._cmd_time = -math.inf      # lockstep: sim time; real time: steady seconds
        self._awaiting = False
        self._published_at = 0.0
        self._halted = False
        self.rejected = 0
        self.clamped = 0
        self.timeouts = 0
        self.unsolicited = 0
        self.late = 0
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._odom_msg = self._js_msg = self._gt_msg = None
        self._clock_msg = ClockMsg()

        quiet = quiet_publisher()
        # Lockstep: every sample is part of the run; a deep history lets a recorder that
        # falls behind catch up (the loop itself never has more than one step in flight).
        state_qos = RECORDED if cfg.lockstep else RELIABLE
        self._odom_pub = self.create_publisher(Odometry, "odom", state_qos, **quiet)
        self._js_pub = self.create_publisher(JointState, "joint_states", state_qos, **quiet)
        self._gt_pub = self.create_publisher(Float64MultiArray, "~/ground_truth", EVALUATION,
                                             **quiet)
        # Published from the callbacks that run anyway (no timer of its own: in lockstep
        # every entity in the wait set costs time per message).
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", RELIABLE, **quiet)
        self._next_diag = time.monotonic() + DIAGNOSTICS_PERIOD_S
        self._fresh = False             # real time: the applied command is a fresh one
        # A lockstep command must never be lost (commands carry no stamp): reliable.
        # Real time: best effort accepts reliable and best-effort commanders alike.
        self._cmd_sub = self.create_subscription(
            Float64MultiArray, COMMAND_TOPIC, self._on_command,
            RELIABLE if cfg.lockstep else BEST_EFFORT, **subscription_events(cfg.lockstep))

        if cfg.lockstep:
            self._period = cfg.control_period_s
            self._sub = cfg.substeps(self._period)
            self._clock_pub = self.create_publisher(ClockMsg, "/clock", RECORDED, **quiet)
            self._timeout_timer = self.create_timer(
                cfg.lockstep_timeout_s, self._on_timeout, clock=self._steady, autostart=False)
            self._startup_timer = self.create_timer(
                HANDSHAKE_PERIOD_S, self._on_startup, clock=self._steady)
            self._waiting_since = time.monotonic()
            self.get_logger().info(
                f"lockstep: {self._period} s per step, {self._sub} RK4 substeps; "
                f"waiting for the controller on '{self._cmd_sub.topic_name}'")
        else:
            self._period = 1.0 / cfg.publish_rate_hz
            self._last_tick: Optional[float] = None
            self._timer = self.create_timer(self._period, self._on_tick, clock=self._steady)
            self.get_logger().info(f"real time: publishing at {cfg.publish_rate_hz} Hz")
        self._clock_guard = guard_time_source(self)     # only with use_sim_time

    # -- diagnostics ----------------------------------------------------------------------------
    def _maybe_diagnostics(self) -> None:
        now = time.monotonic()
        if now < self._next_diag:
            return
        self._next_diag = now + DIAGNOSTICS_PERIOD_S
        cfg = self.cfg
        level, message = DiagnosticStatus.OK, "running"
        if self._halted:
            level, message = DiagnosticStatus.ERROR, "state went non-finite: halted"
        elif cfg.lockstep and self._k == 0:
            level, message = DiagnosticStatus.WARN, "lockstep: waiting for the controller"
        elif not cfg.lockstep and not self._fresh:
            level, message = DiagnosticStatus.WARN, "no fresh command: zero torque"
        values = {
            "mode": "lockstep" if cfg.lockstep else "real time", "t": f"{self._t:.3f}",
            "steps": self._k, "rejected_commands": self.rejected,
            "clamped_commands": self.clamped, "lockstep_timeouts": self.timeouts,
            "unsolicited_commands": self.unsolicited, "late_commands": self.late,
            "halted": self._halted,
            "tau": f"{self._tau[0]:.4g}, {self._tau[1]:.4g}",
        }
        status = DiagnosticStatus(level=level, name=f"{self.get_name()}: simulated robot",
                                  message=message, hardware_id="wmr_sim")
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self._stamp()
        self._diag_pub.publish(arr)

    # -- publishing ---------------------------------------------------------------------------
    def _stamp(self):
        if self.cfg.lockstep:
            return ra.ns_to_stamp(ra.seconds_to_ns(self._t))
        return self.get_clock().now().to_msg()

    def _publish_state(self, stamp) -> None:
        """odom and joint_states of the current state (twist does not depend on torque)."""
        cfg = self.cfg
        s = self._state
        ev = evaluate(self._t, s, self._tau, self._p)
        # Messages are refilled in place (publish serialises at once): cheaper per step.
        self._js_msg = ra.joint_state_msg(stamp, cfg.wheel_joints, (s[3], s[4]), (s[5], s[6]),
                                          self._tau, self._js_msg)
        self._js_pub.publish(self._js_msg)
        self._odom_msg = ra.odometry_msg(stamp, s[0], s[1], s[2], ev.chi, ev.eta_dot, ev.omega,
                                         cfg.odom_frame, cfg.base_frame, self._odom_msg)
        self._odom_pub.publish(self._odom_msg)

    def _publish_ground_truth(self, t: float, state, tau, label_t: Optional[float] = None) -> None:
        """Truth at plant time ``t``; its 't' field is ``label_t`` (the odom stamp) if given."""
        ev = evaluate(t, state, tau, self._p)
        self._gt_msg = ra.ground_truth_msg(t if label_t is None else label_t, state, ev, tau,
                                           self._gt_msg)
        self._gt_pub.publish(self._gt_msg)

    # -- commands -------------------------------------------------------------------------------
    def _on_command(self, msg: Float64MultiArray) -> None:
        try:
            tau, clamped = ra.command_from_msg(msg, self.cfg.max_effort)
        except ra.Rejected as exc:
            self.rejected += 1
            self.get_logger().warn(f"rejected command ({self.rejected} so far): {exc}",
                                   throttle_duration_sec=1.0)
            return
        if clamped:
            self.clamped += 1
            self.get_logger().warn(f"command clamped to +-{self.cfg.max_effort} N m "
                                   f"({self.clamped} so far)", throttle_duration_sec=1.0)
        if not self.cfg.lockstep:
            self._cmd = tau
            self._cmd_time = time.monotonic()
            return
        if not self._awaiting:
            # Arrived while no step was waiting (a duplicate or a late one): not this step's.
            self.unsolicited += 1
            self.get_logger().warn(f"lockstep: ignored a command that arrived between steps "
                                   f"({self.unsolicited} so far)", throttle_duration_sec=1.0)
            return
        answers = ra.command_stamp(msg)
        if answers is not None and answers != ra.seconds_to_ns(self._t):
            # The answer to an earlier step that came after that step timed out: taking it
            # would apply every command from here on one step late.
            self.late += 1
            self.get_logger().warn(f"lockstep: ignored a late command for t = {answers / 1e9:.3f}"
                                   f" s while waiting on t = {self._t:.3f} s ({self.late} so far)",
                                   throttle_duration_sec=1.0)
            return
        self._cmd = tau
        self._cmd_time = self._t
        self._advance(tau)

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
        if self._cmd_sub.get_publisher_count() < 1 or self._odom_pub.get_subscription_count() < 1:
            self.get_logger().info("lockstep: waiting for a controller (commands publisher and "
                                   "odom subscriber)", throttle_duration_sec=5.0)
            return
        if self._awaiting and time.monotonic() - self._waiting_since > 5.0:
            self.get_logger().info("lockstep: still no command for t = 0 (trajectory running?)",
                                   throttle_duration_sec=5.0)
        self._publish_step()

    def _on_timeout(self) -> None:
        self._maybe_diagnostics()
        if not self._awaiting or self._k == 0:
            return
        if time.monotonic() - self._published_at < 0.999 * self.cfg.lockstep_timeout_s:
            return
        self.timeouts += 1
        age = self._t - self._cmd_time
        tau = self._cmd if (self._cmd is not None and age <= self.cfg.command_timeout_s
                            + 1e-9) else (0.0, 0.0)
        self.get_logger().warn(
            f"lockstep: no command for t = {self._t:.3f} s within {self.cfg.lockstep_timeout_s} s;"
            f" stepping with {'the held command' if tau is self._cmd else 'zero torque'} "
            f"({self.timeouts} timeouts)", throttle_duration_sec=1.0)
        self._advance(tau)

    def _advance(self, tau) -> None:
        """Integrate one control period from step k with ``tau`` held, publish step k+1."""
        if self._halted:
            return
        self._awaiting = False
        if self._k == 0 and self._startup_timer is not None:
            self.destroy_timer(self._startup_timer)   # not cancel: one entity less to wait on
            self._startup_timer = None
            self.get_logger().info("lockstep: loop closed, running")
        t0, s0 = self._t, self._state
        sub = self._sub
        h = self._period / sub
        state = s0
        p = self._p
        for i in range(sub):
            state = rk4_step(t0 + i * h, state, tau, h, p)
        self._k += 1
        self._t = self._k * self._period
        self._tau = tau
        if not all(math.isfinite(v) for v in state):
            self._halted = True
            self.get_logger().error(f"plant state went non-finite at t = {t0:.3f} s; halted")
            return
        self._state = state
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
            self.get_logger().warn(f"real time: {dt:.3f} s since the last tick; integrating "
                                   f"{cap:.3f} s only (the simulation falls behind)",
                                   throttle_duration_sec=5.0)
            dt = cap
        fresh = self._cmd is not None and now - self._cmd_time <= self.cfg.command_timeout_s
        self._fresh = fresh
        tau = self._cmd if fresh else (0.0, 0.0)
        if self._cmd is not None and not fresh:
            self.get_logger().warn(f"no command for {now - self._cmd_time:.2f} s: zero torque",
                                   throttle_duration_sec=5.0)
        if self._halted or dt <= 0.0:
            return
        sub = self.cfg.substeps(dt)
        h = dt / sub
        state = self._state
        for i in range(sub):
            state = rk4_step(self._t + i * h, state, tau, h, self._p)
        if not all(math.isfinite(v) for v in state):
            self._halted = True
            self.get_logger().error(f"plant state went non-finite at t = {self._t:.3f} s; halted")
            return
        self._t += dt
        self._state = state
        self._tau = tau
        stamp = self._stamp()
        self._publish_state(stamp)
        self._publish_ground_truth(self._t, state, tau, ra.stamp_to_seconds(stamp))


def main(args=None) -> int:
    return run_node(PlantNode, "plant", args)


if __name__ == "__main__":
    raise SystemExit(main())
