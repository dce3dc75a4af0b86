"""
ROS 2 helpers shared by every node of both packages (DESIGN 1, 8).

QoS profiles, message conversions of the robot interface, stamps, parameter declaration from
the ParamSpec tables, the ``/clock`` guard, diagnostics and the node runner. These modules
import rclpy and message packages; they import nothing of ``wmr_adp_control``.
"""
