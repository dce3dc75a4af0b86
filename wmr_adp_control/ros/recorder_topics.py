"""
The recorder's topics: QoS matched to the publishers, message types, drop accounting.

Used by :mod:`wmr_adp_control.ros.recorder_node`.
"""
from __future__ import annotations

import importlib
from typing import Optional

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos

from wmr_adp_control.bag.writer import qos_from_fields

__all__ = ['message_class', 'subscription_qos', 'offered_qos',
           'RecordedTopic']


def message_class(msgtype: str):
    """Import the message class of ``pkg/msg/Name``."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def subscription_qos(infos, depth: int) -> QoSProfile:
    """Return a QoS that every offered QoS in ``infos`` (TopicEndpointInfo) matches."""
    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def offered_qos(info) -> Qos:
    """Return the QoS a publisher (TopicEndpointInfo) offers, as the bag stores it."""
    q = info.qos_profile
    return qos_from_fields(int(q.history), int(q.depth), int(q.reliability), int(q.durability),
                           q.deadline.nanoseconds, q.lifespan.nanoseconds, int(q.liveliness),
                           q.liveliness_lease_duration.nanoseconds,
                           q.avoid_ros_namespace_conventions)


class RecordedTopic:
    """One topic: subscription, registration in the bag, drop accounting."""

    __slots__ = ('name', 'msgtype', 'record', 'sub', 'qos', 'publishers', 'matched', 'last_seq',
                 'gaps', 'is_clock')

    def __init__(self, name: str, msgtype: Optional[str], record: bool, is_clock: bool) -> None:
        self.name = name
        self.msgtype = msgtype
        self.record = record
        self.is_clock = is_clock
        self.sub = None
        self.qos: Optional[QoSProfile] = None
        self.publishers = 0
        self.matched = False
        self.last_seq = 0
        self.gaps = 0
