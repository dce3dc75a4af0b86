"""Names and layouts of the ROS interface (DESIGN 8), shared by nodes, recorder and report.

Pure data: no rclpy import. Topic names are relative so namespaces and remapping
work; ``~/`` topics are private to their node. The Float64MultiArray topics of
this package carry one labelled dimension whose ``label`` is the comma-separated
list of field names below, so a bag is self-describing.
"""
from __future__ import annotations

from typing import Dict, Tuple

__all__ = ["TOPICS", "GROUND_TRUTH_FIELDS", "TRACKING_ERROR_FIELDS", "DISTURBANCE_FIELDS",
           "CRITIC_WEIGHT_FIELDS", "COMMAND_FIELDS", "layout_label", "fields_from_label",
           "DEFAULT_RECORD_TOPICS"]

# Topic name (as seen from the root namespace with default node names) -> message type.
TOPICS: Dict[str, str] = {
    "wheel_effort_controller/commands": "std_msgs/msg/Float64MultiArray",
    "odom": "nav_msgs/msg/Odometry",
    "joint_states": "sensor_msgs/msg/JointState",
    "plant/ground_truth": "std_msgs/msg/Float64MultiArray",
    "reference": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "reference_path": "nav_msgs/msg/Path",
    "controller/critic_weights": "std_msgs/msg/Float64MultiArray",
    "controller/disturbance_estimate": "std_msgs/msg/Float64MultiArray",
    "controller/tracking_error": "std_msgs/msg/Float64MultiArray",
    "diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "clock": "rosgraph_msgs/msg/Clock",
}

DEFAULT_RECORD_TOPICS: Tuple[str, ...] = tuple("/" + t for t in TOPICS)

COMMAND_FIELDS = ("tau_R", "tau_L")

# plant/ground_truth: the truth a simulator knows, for evaluation only (never for control).
GROUND_TRUTH_FIELDS = ("t", "x", "y", "psi", "w_R", "w_L", "delta_dot_R", "delta_dot_L", "eta_dot",
                       "tau_d_R", "tau_d_L", "tau_R", "tau_L", "chi", "omega", "chi_dot",
                       "eta_ddot", "omega_dot")

# controller/tracking_error: error coordinates of DESIGN 3 at the state stamp t.
TRACKING_ERROR_FIELDS = ("t", "x1_1", "x1_2", "x2_1", "x2_2", "e1", "e2", "position_error",
                         "heading_error")

# controller/disturbance_estimate: d_hat of DESIGN 4 at the state stamp t.
DISTURBANCE_FIELDS = ("t", "d_hat_1", "d_hat_2")

# controller/critic_weights: W in the basis order of DESIGN 5 (data holds exactly these 10).
CRITIC_WEIGHT_FIELDS = ("X0X0", "X0X1", "X0X2", "X0X3", "X1X1", "X1X2", "X1X3", "X2X2", "X2X3",
                        "X3X3")


def layout_label(fields: Tuple[str, ...]) -> str:
    """The ``layout.dim[0].label`` text for a field list."""
    return ",".join(fields)


def fields_from_label(label: str) -> Tuple[str, ...]:
    """Inverse of :func:`layout_label`."""
    return tuple(f for f in label.split(",") if f)
