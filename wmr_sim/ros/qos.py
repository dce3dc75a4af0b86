"""QoS profiles and endpoint options of the package's topics (DESIGN 8.2)."""
from __future__ import annotations

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['RELIABLE', 'BEST_EFFORT', 'LATEST', 'RECORDED', 'EVALUATION', 'LATCHED',
           'quiet_publisher', 'subscription_events']

RELIABLE = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)
# Sensor input: a best-effort subscription takes reliable and best-effort publishers alike.
BEST_EFFORT = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.BEST_EFFORT)
# Real-time control input (DESIGN 22): best effort, the newest sample only, so a controller
# that fell behind steps on the newest state instead of working off a backlog of old ones.
LATEST = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                    reliability=ReliabilityPolicy.BEST_EFFORT)
# Lockstep loop topics: a deep history so that a recorder that falls behind for a while still
# gets every sample (a reliable KEEP_LAST writer drops what a slow reader has not
# acknowledged beyond the depth).
RECORDED = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)
# Evaluation and status streams (ground truth, critic weights, tracking error, d_hat): deep
# and transient local, so a recorder that matches late and asks for transient local can get
# the samples since the start, up to the depth (Fast DDS does not always deliver them to a
# late reader, eProsima/Fast-DDS#3822: start-up is ordered instead of relying on it).
# Volatile subscribers are compatible and get the live stream.
EVALUATION = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def quiet_publisher() -> dict:
    """
    ``create_publisher`` kwargs without rclpy's default QoS-event handler.

    Every event handler is one more waitable that the executor rebuilds into its wait set
    for every message; the subscribing side reports incompatible QoS.
    """
    return {'event_callbacks': PublisherEventCallbacks(use_default_callbacks=False)}


def subscription_events(lockstep: bool) -> dict:
    """
    Return ``create_subscription`` kwargs for the mode.

    Real time keeps rclpy's incompatible-QoS warning (useful with a real robot); lockstep has
    none, since per-message executor cost is the speed there.
    """
    if lockstep:
        return {'event_callbacks': SubscriptionEventCallbacks(use_default_callbacks=False)}
    return {}
