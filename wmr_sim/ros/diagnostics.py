"""A node's status on ``/diagnostics`` (DESIGN 8.6): one builder for every node."""
from __future__ import annotations

import time
from typing import Any, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from wmr_sim.interfaces import DIAGNOSTICS_TOPIC
from wmr_sim.ros.qos import quiet_publisher, RELIABLE

__all__ = ['OK', 'WARN', 'ERROR', 'PERIOD_S', 'Diagnostics']

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
# Wall time between two status messages of a node [s].
PERIOD_S = 1.0


class Diagnostics:
    """
    Publishes one DiagnosticStatus of ``node`` at most every ``period_s`` of wall time.

    The nodes call :meth:`due` from callbacks they run anyway (in lockstep every timer is one
    more entity in the executor's wait set, which costs time per message) and, when it is
    true, :meth:`publish` with the current values.
    """

    def __init__(self, node, name: str, hardware_id: str, period_s: float = PERIOD_S) -> None:
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, RELIABLE,
                                          **quiet_publisher())
        self.name = f'{node.get_name()}: {name}'
        self.hardware_id = hardware_id
        self.period_s = period_s
        self._next = time.monotonic() + period_s

    def due(self) -> bool:
        """Tell whether a period has passed (then the next one starts)."""
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + self.period_s
        return True

    def publish(self, level: int, message: str, values: Mapping[str, Any], stamp) -> None:
        """Publish the status; ``values`` become KeyValue pairs (``str`` of each value)."""
        status = DiagnosticStatus(level=level, name=self.name, message=message,
                                  hardware_id=self.hardware_id)
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = stamp
        self._pub.publish(arr)
