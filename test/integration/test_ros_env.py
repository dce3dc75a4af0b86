"""Test runs keep DDS on this host, in their own domain, and the PyPI ROS 2 stack works."""

import os
import subprocess
import sys
import time

import pytest


def test_discovery_and_domain_set_for_the_run():
    assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    domain = int(os.environ['ROS_DOMAIN_ID'])
    assert 0 <= domain <= 232  # valid Fast DDS domain with default port mapping


def test_subprocesses_inherit_ros_environment():
    out = subprocess.run(
        [sys.executable, '-c',
         'import os; print(os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"], '
         'os.environ["ROS_DOMAIN_ID"])'],
        capture_output=True, text=True, timeout=60, check=True).stdout.split()
    assert out == [os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'], os.environ['ROS_DOMAIN_ID']]


@pytest.mark.integration
def test_rclpy_publish_subscribe_roundtrip(not_available):
    try:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Float64MultiArray
    except ImportError as exc:
        not_available(f'rclpy / std_msgs not importable ({exc}): pip install -r requirements.txt')

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('wmr_env_smoke', context=context)
        received = []
        node.create_subscription(
            Float64MultiArray, 'smoke', lambda m: received.append(list(m.data)), 10)
        pub = node.create_publisher(Float64MultiArray, 'smoke', 10)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 20.0
        while not received and time.monotonic() < deadline:
            pub.publish(Float64MultiArray(data=[1.5, -2.0]))
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert received and received[0] == [1.5, -2.0]
