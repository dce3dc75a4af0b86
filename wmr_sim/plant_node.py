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

``plant_mujoco`` runs the same node on the MuJoCo robot (DESIGN 24,
:class:`wmr_sim.mujoco_plant.MujocoPlant`): slip then comes from the wheels' contact
friction on the ``mujoco.*`` floor instead of the ``slip.*`` models, which it does not use.

A managed node (DESIGN 17.2, :class:`wmr_sim.ros.managed.ManagedNode`): ``configure`` builds the
robot from the parameters (refused with the key named), ``activate`` starts integrating
(lockstep: the handshake re-sends the current step until its command comes), ``deactivate``
stops integrating and drops the held command (zero torque when it resumes), ``cleanup``
drops the robot; ``autostart`` (default true) configures and activates at start-up. The
parameters can change while unconfigured only. The wheel joints' names, order and signs in
``joint_states`` and in the command are ``wheels.*`` (DESIGN 17.1).
"""
from __future__ import annotations

# Before the slow imports: a SIGINT/SIGTERM during start-up ends the node cleanly.
from wmr_sim.ros import signals  # noqa: E402

signals.install()

import math  # noqa: E402, I100 - after the signal handlers
import time  # noqa: E402
from typing import List, Optional, Tuple  # noqa: E402

from rcl_interfaces.msg import SetParametersResult  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rosgraph_msgs.msg import Clock as ClockMsg  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from wmr_sim.interfaces import (CLOCK_TOPIC, COMMAND_TOPIC, GROUND_TRUTH_TOPIC,  # noqa: E402
                                PLANT_NODE)
from wmr_sim.loop_stats import LoopStats  # noqa: E402
from wmr_sim.plant_config import plant_config, PLANT_SPECS  # noqa: E402
from wmr_sim.plants import make_plant, SimulatedPlant  # noqa: E402
from wmr_sim.ros import messages as rm  # noqa: E402
from wmr_sim.ros.clock_guard import guard_time_source  # noqa: E402
from wmr_sim.ros.diagnostics import Diagnostics, ERROR, OK, PERIOD_S, WARN  # noqa: E402
from wmr_sim.ros.managed import ManagedNode  # noqa: E402
from wmr_sim.ros.node_runner import run_node  # noqa: E402
from wmr_sim.ros.params import values_with  # noqa: E402
from wmr_sim.ros.qos import (BEST_EFFORT, EVALUATION, quiet_publisher, RECORDED,  # noqa: E402
                             RELIABLE, subscription_events)
from wmr_sim.ros.sensor_publishers import SensorPublishers  # noqa: E402
from wmr_sim.ros.stamps import ns_to_stamp, stamp_to_seconds  # noqa: E402
from wmr_sim.timebase import seconds_to_ns  # noqa: E402

__all__ = ['PlantNode', 'MujocoPlantNode', 'main', 'main_mujoco']

HANDSHAKE_PERIOD_S = 0.1     # lockstep: re-send the current step until the loop is closed
MAX_REALTIME_STEP_PERIODS = 10  # real-time mode: longest catch-up per tick, in periods


class PlantNode(ManagedNode):
    """
    Simulated robot; see the module docstring.

    Parameters
    ----------
    engine : str
        The plant it integrates (:data:`wmr_sim.plants.PLANT_ENGINES`): the analytic slip
        model or the MuJoCo physics engine (DESIGN 24). Topics, QoS, lockstep, sensors and
        diagnostics are the same for both.

    """

    def __init__(self, engine: str = 'analytic') -> None:
        super().__init__(PLANT_NODE, PLANT_SPECS, 'plant')
        self.engine = engine
        self.cfg = None
        self.plant: Optional[SimulatedPlant] = None
        self.rejected = 0
        self.clamped = 0
        self.timeouts = 0
        self.unsolicited = 0
        self.late = 0
        self.inactive_commands = 0
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._entities: List = []       # what configure made, destroyed by cleanup
        self._timers: List = []         # what activate made, destroyed by deactivate
        self._idle_timer = None
        self._timeout_timer = self._startup_timer = None
        self._handshake = False
        self.loop_stats = LoopStats()
        self._diag = Diagnostics(self, 'simulated robot', 'wmr_sim')
        self._idle()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._clock_guard = guard_time_source(self)     # only with use_sim_time

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        if values_with(self.values, parameters, PLANT_SPECS) is None:
            return SetParametersResult(successful=True)     # not ours (use_sim_time, ...)
        if self.configured:
            return SetParametersResult(successful=False, reason=(
                'plant parameters apply at configure: deactivate, cleanup, set them, '
                'configure again'))
        self.values = values_with(self.values, parameters, PLANT_SPECS)
        return SetParametersResult(successful=True)

    # -- lifecycle (DESIGN 17.2) ----------------------------------------------------------------
    def _configure(self, values) -> None:
        cfg = self.cfg = plant_config(values)
        self._period = cfg.control_period_s if cfg.lockstep else 1.0 / cfg.publish_rate_hz
        self.plant = make_plant(self.engine, cfg, cfg.control_period_s)
        self._cmd: Optional[Tuple[float, float]] = None
        self._cmd_time = -math.inf      # lockstep: sim time; real time: steady seconds
        self._awaiting = False
        self._published_at = 0.0
        self._fresh = False             # real time: the applied command is a fresh one
        self._gt_msg = None
        self._clock_msg = ClockMsg()
        quiet = quiet_publisher()
        # Lockstep: every sample is part of the run; a deep history lets a recorder that
        # falls behind catch up (the loop itself never has more than one step in flight).
        self.sensors = SensorPublishers(self, cfg, self.plant,
                                        RECORDED if cfg.lockstep else RELIABLE)
        self._entities = list(self.sensors.publishers)    # each one as soon as it exists
        self._gt_pub = self.create_lifecycle_publisher(Float64MultiArray, GROUND_TRUTH_TOPIC,
                                                       EVALUATION, **quiet)
        self._entities.append(self._gt_pub)
        # A lockstep command must never be lost: reliable. Real time: best effort accepts
        # reliable and best-effort commanders alike.
        self._cmd_sub = self.create_subscription(
            Float64MultiArray, COMMAND_TOPIC, self._on_command,
            RELIABLE if cfg.lockstep else BEST_EFFORT, **subscription_events(cfg.lockstep))
        self._entities.append(self._cmd_sub)
        if cfg.lockstep:
            self._clock_pub = self.create_lifecycle_publisher(ClockMsg, CLOCK_TOPIC, RECORDED,
                                                              **quiet)
            self._entities.append(self._clock_pub)
            self.get_logger().info(
                f'configured ({self.engine} plant): lockstep, {self._period} s per step, '
                f"{self.plant.substeps} substeps; commands on '{self._cmd_sub.topic_name}'")
        else:
            self.get_logger().info(f'configured ({self.engine} plant): real time, publishing '
                                   f'at {cfg.publish_rate_hz} Hz')
        self.loop_stats = LoopStats(None if cfg.lockstep else self._period)

    def _activate(self) -> None:
        self._destroy(self._idle_timer)
        self._idle_timer = None
        self.loop_stats.restart()
        if self.cfg.lockstep:
            self._timeout_timer = self.create_timer(self.cfg.lockstep_timeout_s,
                                                    self._on_timeout, clock=self._steady,
                                                    autostart=False)
            self._timers = [self._timeout_timer]
            self._awaiting = False
            self._waiting_since = time.monotonic()
            if self.plant.k == 0:       # the loop closes with step 0's command (DESIGN 8.4)
                self._startup_timer = self.create_timer(HANDSHAKE_PERIOD_S, self._on_startup,
                                                        clock=self._steady)
                self._timers.append(self._startup_timer)
                self._handshake = True
            else:
                # Resumed mid-run: the current step once; unanswered (the controller took it
                # already), it times out into a zero-torque step and the loop goes on.
                self._publish_step()
                self._timeout_timer.reset()
        else:
            self._last_tick: Optional[float] = None
            self._timers = [self.create_timer(self._period, self._on_tick, clock=self._steady)]

    def _deactivate(self) -> None:
        """Stop integrating; the held command is dropped (zero torque when resumed)."""
        self._make_safe()

    def _make_safe(self) -> None:
        for t in self._timers:
            self._destroy(t)
        self._timers = []
        self._timeout_timer = self._startup_timer = None
        self._handshake = self._awaiting = False
        self._cmd, self._fresh = None, False
        if self._idle_timer is None and self.context.ok():
            self._idle()

    def _cleanup(self) -> None:
        for e in self._entities:
            if hasattr(e, 'publish'):
                self.destroy_lifecycle_publisher(e)
            else:
                self.destroy_subscription(e)
        self._entities = []
        self.plant = None

    def _destroy(self, timer) -> None:
        if timer is not None:
            self.destroy_timer(timer)     # not cancel: one entity less to wait on

    def _idle(self) -> None:
        """While not active: a timer for the diagnostics only."""
        self._idle_timer = self.create_timer(PERIOD_S, self._maybe_diagnostics,
                                             clock=self._steady)

    # -- diagnostics ----------------------------------------------------------------------------
    def _maybe_diagnostics(self) -> None:
        if not self._diag.due():
            return
        state = self.lifecycle_state
        if self.plant is None:
            self._diag.publish(WARN, f'{state}: not integrating' + (
                f' (configure refused: {self.config_error})' if self.config_error else ''),
                {'lifecycle': state, 'error_transitions': self.errors,
                 'configure_error': self.config_error or ''},
                self.get_clock().now().to_msg())
            return
        cfg, plant = self.cfg, self.plant
        level, message = OK, 'running'
        if plant.halted:
            level, message = ERROR, f'{plant.halt_reason}: halted'
        elif not self.active:
            level, message = WARN, f'{state}: not integrating'
        elif cfg.lockstep and self._handshake:
            level, message = WARN, 'lockstep: waiting for the controller'
        elif not plant.armed:
            level, message = WARN, 'not armed: waiting for the first command (zero torque)'
        elif not cfg.lockstep and not self._fresh:
            level, message = WARN, 'no fresh command: zero torque'
        self._diag.publish(level, message, {
            'lifecycle': state, 'error_transitions': self.errors, 'engine': self.engine,
            'mode': 'lockstep' if cfg.lockstep else 'real time', 't': f'{plant.t:.3f}',
            'steps': plant.k, 'rejected_commands': self.rejected,
            'clamped_commands': self.clamped, 'lockstep_timeouts': self.timeouts,
            'unsolicited_commands': self.unsolicited, 'late_commands': self.late,
            'inactive_commands': self.inactive_commands,
            'halted': plant.halted, 'armed': plant.armed,
            'armed_at': 'no' if plant.armed_at is None else f'{plant.armed_at:.3f}',
            'tau': f'{plant.tau[0]:.4g}, {plant.tau[1]:.4g}', **self.loop_stats.report(),
        }, self._stamp())

    # -- publishing ---------------------------------------------------------------------------
    def _stamp(self):
        if self.cfg.lockstep:
            return ns_to_stamp(seconds_to_ns(self.plant.t))
        return self.get_clock().now().to_msg()

    def _publish_ground_truth(self, t: float, state, ev, tau,
                              label_t: Optional[float] = None) -> None:
        """Publish the truth ``ev`` at plant time ``t``, its 't' labelled ``label_t`` if given."""
        self._gt_msg = rm.ground_truth_msg(t if label_t is None else label_t, state, ev, tau,
                                           self._gt_msg)
        self._gt_pub.publish(self._gt_msg)

    # -- commands -------------------------------------------------------------------------------
    def _on_command(self, msg: Float64MultiArray) -> None:
        if not self.active:
            self.inactive_commands += 1
            self.get_logger().warn(f'{self.lifecycle_state}: ignored a command '
                                   f'({self.inactive_commands} so far)',
                                   throttle_duration_sec=5.0)
            return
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
        self.sensors.publish(stamp, True)   # what the controller waits for, first
        self._clock_msg.clock = stamp
        self._clock_pub.publish(self._clock_msg)
        self._awaiting = True
        self._published_at = time.monotonic()

    def _on_startup(self) -> None:
        """Wait for the controller, then (re-)send the current step until its command arrives."""
        self._maybe_diagnostics()
        if self._cmd_sub.get_publisher_count() < 1 or not self.sensors.subscribed():
            self.get_logger().info(
                'lockstep: waiting for a controller (commands publisher and '
                + ('odom subscriber)' if self.sensors.odom_pub is not None else
                   'a subscriber of a state topic)'), throttle_duration_sec=5.0)
            return
        if self._awaiting and time.monotonic() - self._waiting_since > 5.0:
            self.get_logger().info(f'lockstep: still no command for t = {self.plant.t:.3f} s '
                                   '(trajectory running?)', throttle_duration_sec=5.0)
        self._publish_step()

    def _on_timeout(self) -> None:
        self._maybe_diagnostics()
        if not self._awaiting or self._handshake:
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
        if self._handshake:
            self._handshake = False
            self._timers.remove(self._startup_timer)
            self._destroy(self._startup_timer)
            self._startup_timer = None
            self.get_logger().info(f'lockstep: loop closed at t = {plant.t:.3f} s, running')
        t0, s0 = plant.t, plant.state
        ev0 = plant.evaluate(tau)       # step k's truth under its torque, before stepping
        if not plant.step(tau):
            self._halted(t0)
            return
        self._publish_step()
        self._timeout_timer.reset()
        self.loop_stats.tick(time.monotonic())
        self._publish_ground_truth(t0, s0, ev0, tau)     # step k's truth, after the state
        self._maybe_diagnostics()

    # -- real time ------------------------------------------------------------------------------
    def _on_tick(self) -> None:
        self._maybe_diagnostics()
        now = time.monotonic()
        if self._last_tick is None:
            self._last_tick = now
            self.sensors.publish(self._stamp(), False)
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
            self._halted(t0)
            return
        stamp = self._stamp()
        self.sensors.publish(stamp, False)
        self.loop_stats.tick(now)
        self._publish_ground_truth(plant.t, plant.state, plant.evaluate(tau), tau,
                                   stamp_to_seconds(stamp))

    def _halted(self, t0: float) -> None:
        self.get_logger().error(f'{self.plant.halt_reason} at t = {t0:.3f} s; halted')


class MujocoPlantNode(PlantNode):
    """The plant node integrating the MuJoCo robot (``plant_mujoco``, DESIGN 24)."""

    def __init__(self) -> None:
        super().__init__('mujoco')


def main(args=None) -> int:
    """Entry point of ``plant``."""
    return run_node(PlantNode, 'plant', args)


def main_mujoco(args=None) -> int:
    """Entry point of ``plant_mujoco``: the node ``plant`` on the MuJoCo robot."""
    return run_node(MujocoPlantNode, 'plant_mujoco', args)


if __name__ == '__main__':
    raise SystemExit(main())
