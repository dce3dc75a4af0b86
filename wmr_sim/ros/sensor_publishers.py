"""
The plant node's sensor topics (DESIGN 15, 17.1): one publisher per sensor that is on.

:class:`SensorPublishers` samples the simulated sensors
(:class:`wmr_sim.sensors.suite.SensorSuite`) once per plant time and publishes each reading
stamped with its measurement time, in the driver's wheel convention
(:class:`wmr_sim.wheels.WheelMap`). The publishers are the node's lifecycle publishers: silent
while the node is inactive.
"""
from __future__ import annotations

from typing import List, Optional

from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState

from wmr_sim.interfaces import (FIX_TOPIC, IMU_TOPIC, JOINT_STATES_TOPIC, ODOM_TOPIC,
                                WHEEL_ODOM_TOPIC)
from wmr_sim.ros import messages as rm
from wmr_sim.ros import sensor_messages as sm
from wmr_sim.ros.qos import quiet_publisher
from wmr_sim.ros.stamps import ns_to_stamp, stamp_to_ns
from wmr_sim.sensors.readings import (FixReading, ImuReading, OdomReading, WheelOdomReading,
                                      WheelReading)
from wmr_sim.sensors.suite import SensorSuite
from wmr_sim.timebase import seconds_to_ns

__all__ = ['SensorPublishers']


class SensorPublishers:
    """
    The state topics of the sensors that are on (the defaults: ``odom``, ``joint_states``).

    Parameters
    ----------
    node
        The plant node (a LifecycleNode): the publishers are its lifecycle publishers.
    cfg
        The plant's :class:`wmr_sim.plant_config.PlantConfig`.
    plant
        The :class:`wmr_sim.plant.Plant` (its time, state and applied torque are read).
    qos
        QoS of the state topics.

    """

    def __init__(self, node, cfg, plant, qos) -> None:
        self.cfg, self.plant = cfg, plant
        self.suite = SensorSuite(cfg.sensors, cfg.params.robot, plant.state, plant.t)
        self._readings = ()             # released at plant time self._sampled_t
        self._sampled_t: Optional[float] = None
        self._odom_msg = self._js_msg = self._imu_msg = self._wodom_msg = self._fix_msg = None
        quiet = quiet_publisher()
        s = cfg.sensors

        def pub(msg_type, topic, on=True):
            return node.create_lifecycle_publisher(msg_type, topic, qos, **quiet) if on else None

        self.odom_pub = pub(Odometry, ODOM_TOPIC, s.odom.publish)
        self.js_pub = pub(JointState, JOINT_STATES_TOPIC)
        self.wodom_pub = pub(Odometry, WHEEL_ODOM_TOPIC, s.wheel_odometry.enabled)
        self.imu_pub = pub(Imu, IMU_TOPIC, s.imu.enabled)
        self.fix_pub = pub(PoseWithCovarianceStamped, FIX_TOPIC, s.fix.enabled)
        self._emit = {WheelReading: self._emit_wheels, OdomReading: self._emit_odom,
                      WheelOdomReading: self._emit_wheel_odom, ImuReading: self._emit_imu,
                      FixReading: self._emit_fix}

    @property
    def publishers(self) -> List:
        """Return the publishers that exist."""
        return [p for p in (self.odom_pub, self.js_pub, self.wodom_pub, self.imu_pub,
                            self.fix_pub) if p is not None]

    def subscribed(self) -> bool:
        """
        Tell whether the state has a reader: odom's if published, else any state topic's.

        With ``odom.publish`` false an estimator takes the sensors and publishes ``odom``;
        the loop closes through it.
        """
        if self.odom_pub is not None:
            return self.odom_pub.get_subscription_count() > 0
        return any(p.get_subscription_count() > 0 for p in self.publishers)

    def publish(self, stamp, lockstep: bool) -> None:
        """
        Publish the sensor readings released at the current plant time (DESIGN 15).

        The sensors are sampled once per plant time: lockstep's handshake, re-sent until its
        command comes, re-sends the same readings. ``stamp`` is the stamp of the current time;
        a reading measured earlier (latency) is stamped that much earlier.
        """
        plant = self.plant
        if self._sampled_t != plant.t:
            # The twist needs no torque; the accelerations (IMU) are those under the torque of
            # the interval that ended now (the new command is not there yet).
            self._readings = self.suite.sample(plant.t, plant.state, plant.evaluate())
            self._sampled_t = plant.t
        for r in self._readings:
            self._emit[type(r)](r, stamp if r.stamp == plant.t
                                else self._earlier(stamp, r, lockstep))

    def _earlier(self, stamp, reading, lockstep: bool):
        """
        Return the stamp of ``reading``, measured before the current time ``stamp``.

        Lockstep: the stamp of the step it was measured at (exactly). Real time: ``stamp``
        (the node clock) less the reading's age in plant time.
        """
        if lockstep:
            return ns_to_stamp(seconds_to_ns(reading.stamp))
        age_ns = seconds_to_ns(self.plant.t - reading.stamp)
        return ns_to_stamp(max(0, stamp_to_ns(stamp) - age_ns))

    # Messages are refilled in place (publish serialises at once): cheaper per step.
    def _emit_wheels(self, r: WheelReading, stamp) -> None:
        w = self.cfg.wheels         # the driver's names, order and signs (DESIGN 17.1)
        self._js_msg = rm.joint_state_msg(stamp, w.command_joints, w.to_driver(r.phi_R, r.phi_L),
                                          w.to_driver(r.w_R, r.w_L), w.to_driver(*self.plant.tau),
                                          self._js_msg)
        self.js_pub.publish(self._js_msg)

    def _emit_odom(self, r: OdomReading, stamp) -> None:
        self._odom_msg = sm.odom_reading_msg(stamp, r, self.cfg.odom_frame, self.cfg.base_frame,
                                             self._odom_msg)
        self.odom_pub.publish(self._odom_msg)

    def _emit_wheel_odom(self, r: WheelOdomReading, stamp) -> None:
        self._wodom_msg = sm.wheel_odom_msg(stamp, r, self.cfg.odom_frame, self.cfg.base_frame,
                                            self._wodom_msg)
        self.wodom_pub.publish(self._wodom_msg)

    def _emit_imu(self, r: ImuReading, stamp) -> None:
        self._imu_msg = sm.imu_msg(stamp, r, self.cfg.base_frame, self._imu_msg)
        self.imu_pub.publish(self._imu_msg)

    def _emit_fix(self, r: FixReading, stamp) -> None:
        self._fix_msg = sm.fix_msg(stamp, r, self.cfg.odom_frame, self._fix_msg)
        self.fix_pub.publish(self._fix_msg)
