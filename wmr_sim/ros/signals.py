"""
Record SIGINT / SIGTERM before rclpy is up, instead of dying with a traceback.

The node modules call :func:`install` before their slow imports (rclpy, messages, numpy). A
signal that arrives then, or before ``rclpy.init`` installs its own handlers, is recorded in
:data:`SIGNALLED`; :func:`wmr_sim.ros.node_runner.run_node` sees it and ends the node with exit
code 0. ``run_node`` initialises rclpy without its own handlers, so these stay: a signal ends
the spin loop within ``SPIN_TIMEOUT_S``, the node's ``close()`` runs with the middleware still
up, and Python's default SIGINT handler never raises KeyboardInterrupt in the middle of a
callback or a message conversion. Standard library only.
"""
from __future__ import annotations

import signal
from typing import List

__all__ = ['SIGNALLED', 'install']

SIGNALLED: List[int] = []


def _record(signum, frame) -> None:
    SIGNALLED.append(signum)


def install() -> None:
    """Record SIGINT and SIGTERM in :data:`SIGNALLED` (idempotent)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(sig) is not _record:
            signal.signal(sig, _record)
