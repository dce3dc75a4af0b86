"""
wmr_sim.ros.clock_guard: an invalid /clock message no longer kills a sim-time node.

rclpy's TimeSource raises ValueError on a negative /clock time inside the executor, which
ended the node (found by the live garbage test, test_faults_integration). In-process, no
graph: the subscription callbacks are called directly.
"""
from __future__ import annotations

import pytest

pytest.importorskip('rclpy', reason='rclpy not importable')

from builtin_interfaces.msg import Time  # noqa: E402, I100 - after the importorskip
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from wmr_sim.ros.clock_guard import guard_time_source  # noqa: E402


@pytest.fixture
def node():
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    n = rclpy.create_node('clock_guard_test', context=ctx, parameter_overrides=[
        Parameter('use_sim_time', Parameter.Type.BOOL, True)])
    yield n
    n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _clock_subs(node):
    return [s for s in node.subscriptions if s.topic_name == '/clock']


def test_rclpy_time_source_raises_on_a_negative_clock(node):
    """The failure the guard exists for (if rclpy stops raising, the guard is moot)."""
    (sub,) = _clock_subs(node)
    with pytest.raises(ValueError):
        sub.callback(Clock(clock=Time(sec=-3, nanosec=0)))


def test_guard_drops_invalid_clock_and_counts_it(node):
    guard = guard_time_source(node)
    assert guard.guarded == 1
    (sub,) = _clock_subs(node)
    sub.callback(Clock(clock=Time(sec=7, nanosec=5)))
    assert node.get_clock().now().nanoseconds == 7_000_000_005
    sub.callback(Clock(clock=Time(sec=-3, nanosec=0)))            # would raise unguarded
    sub.callback(Clock(clock=Time(sec=1, nanosec=1_000_000_000)))  # unnormalised
    assert guard.rejected == 2
    assert node.get_clock().now().nanoseconds == 7_000_000_005    # time unchanged
    sub.callback(Clock(clock=Time(sec=2, nanosec=0)))              # back in time: allowed
    assert node.get_clock().now().nanoseconds == 2_000_000_000
    # Idempotent: a second guard does not wrap again.
    assert guard_time_source(node).guarded == 0


def test_quiet_guard_does_not_count(node):
    guard = guard_time_source(node, quiet=True)
    (sub,) = _clock_subs(node)
    sub.callback(Clock(clock=Time(sec=-1, nanosec=0)))
    assert guard.rejected == 0


def test_no_sim_time_nothing_to_guard():
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        n = rclpy.create_node('clock_guard_wall', context=ctx)
        assert guard_time_source(n).guarded == 0 and not _clock_subs(n)
        n.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
