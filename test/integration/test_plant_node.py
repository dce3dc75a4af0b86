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
