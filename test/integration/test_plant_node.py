"""
The plant node's lockstep command handling, tested in-process.

There is no graph: the callbacks are called directly, so the order of arrival is the test's.

A command marked with the stamp of the state it answers is taken only for that state: the
answer to a step that already timed out must not be applied to the next step (it would shift
every later command by one step). Unmarked commands (ros2_control commanders) are taken.
"""
from __future__ import annotations

import time

import pytest

pytest.importorskip('rclpy', reason='rclpy not importable')

pytestmark = pytest.mark.integration   # rclpy nodes (in-process)

NS = 1_000_000_000


@pytest.fixture
def plant():
    import rclpy

    rclpy.init(args=['plant', '--ros-args', '-p', 'lockstep_timeout_s:=0.001'])
    from wmr_sim.plant_node import PlantNode

    node = PlantNode()
    node.start_up()         # autostart, as run_node does: configured and active
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def _command(tau, stamp_ns=None):
    from wmr_sim.ros import messages as rm
    return rm.command_msg(tau, stamp_ns=stamp_ns)


def test_a_late_answer_is_not_taken_for_the_next_step(plant):
    period_ns = int(round(plant.cfg.control_period_s * NS))
    plant._publish_step()                               # step 0 waits for its command
    plant._on_command(_command((1.0, 1.0), 0))
    assert plant.plant.k == 1 and plant.plant.tau == (1.0, 1.0)
    time.sleep(0.01)                                    # past lockstep_timeout_s (1 ms)
    plant._on_timeout()                                 # step 1 times out: the held command
    assert plant.plant.k == 2 and plant.timeouts == 1 and plant.plant.tau == (1.0, 1.0)
    plant._on_command(_command((2.0, 2.0), period_ns))  # step 1's answer, too late
    assert plant.plant.k == 2 and plant.late == 1            # not taken for step 2
    plant._on_command(_command((3.0, 3.0), 2 * period_ns))
    assert plant.plant.k == 3 and plant.plant.tau == (3.0, 3.0)
    plant._on_command(_command((4.0, 4.0)))             # unmarked: taken as it comes
    assert plant.plant.k == 4 and plant.plant.tau == (4.0, 4.0) and plant.late == 1
    plant._on_command(_command((5.0, 5.0), -1))         # answers no step (plant gone zero)
    assert plant.plant.k == 4 and plant.late == 2
    huge = _command((6.0, 6.0))
    from std_msgs.msg import MultiArrayDimension
    huge.layout.dim.append(MultiArrayDimension(label='for_stamp_ns=' + '9' * 400, size=1))
    plant._on_command(huge)                             # unreadable mark: as unmarked
    assert plant.plant.k == 5 and plant.plant.tau == (6.0, 6.0)


SENSOR_ARGS = ('sensors.imu.enabled:=true', 'sensors.wheel_odometry.enabled:=true',
               'sensors.fix.enabled:=true', 'sensors.odom.publish:=false',
               'sensors.noise_scale:=1.0', 'sensors.fix.latency_s:=0.05')


def test_enabled_sensors_publish_their_topics_stamped_at_measurement():
    """
    imu/data, wheel/odometry, localization/pose appear with their types; odom does not.

    Every message is stamped with its measurement step: the 10 Hz fix, 50 ms late, carries
    the stamp of the step 5 before the one that published it; the others that of their own
    step. Without odom the lockstep start waits for a reader of any state topic.
    """
    import rclpy
    from sensor_msgs.msg import JointState

    args = ['plant', '--ros-args', '-p', 'lockstep_timeout_s:=0.001']
    for a in SENSOR_ARGS:
        args += ['-p', a]
    rclpy.init(args=args)
    from wmr_sim.plant_node import PlantNode
    from wmr_sim.ros.stamps import stamp_to_ns

    node = PlantNode()
    node.start_up()
    probe = rclpy.create_node('probe')
    try:
        # The node's own publishers (the DDS graph may still list an earlier test's 'plant').
        from geometry_msgs.msg import PoseWithCovarianceStamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import Imu

        topics = {p.topic_name: p.msg_type for p in node.publishers}
        assert topics['/imu/data'] is Imu
        assert topics['/wheel/odometry'] is Odometry
        assert topics['/localization/pose'] is PoseWithCovarianceStamped
        assert '/odom' not in topics and topics['/joint_states'] is JointState
        assert not node.sensors.subscribed()
        probe.create_subscription(JointState, 'joint_states', lambda m: None, 10)
        deadline = time.monotonic() + 10.0
        while not node.sensors.subscribed() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert node.sensors.subscribed()

        seen = []
        for pub in (node.sensors.js_pub, node.sensors.imu_pub, node.sensors.wodom_pub,
                    node.sensors.fix_pub):
            pub.publish = (lambda msg, name=pub.topic_name: seen.append(
                (name, round(node.plant.t * NS), stamp_to_ns(msg.header.stamp))))
        node._publish_step()
        for _ in range(30):
            node._on_command(_command((1.0, 1.0)))
        by_topic = {}
        for name, now_ns, stamp_ns in seen:
            by_topic.setdefault(name, []).append((now_ns, stamp_ns))
        for name in ('/joint_states', '/imu/data', '/wheel/odometry'):
            assert [s for _, s in by_topic[name]] == [k * 10_000_000 for k in range(31)]
        fixes = by_topic['/localization/pose']
        assert [s for _, s in fixes] == [0, 100_000_000, 200_000_000]
        assert all(now - s == 50_000_000 for now, s in fixes)
    finally:
        probe.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown()
