"""
``demo --live``: the viewer next to the graph (DESIGN 19).

The demo starts the ``viewer`` with the recorder (before the plant and the controller), prints
the URL to open in Foxglove, and starts the trajectory (which closes the loop) only once the
viewer too has matched the publishers of its topics, so it gets the run from the first step.
``--live-wait S`` also waits, up to S seconds of wall time, for a Foxglove client to subscribe
first: the lockstep run is over in seconds, and a client that connects late sees only the rest
(the server keeps no history).
"""
from __future__ import annotations

import argparse
import re
from typing import List, Optional, Sequence

from wmr_adp_control.live.channels import ROS_TOPICS

__all__ = ['add_arguments', 'viewer_args', 'served_url', 'viewer_matched', 'client_subscribed',
           'LAYOUT']

# The Foxglove layout of the live view (installed in share/wmr_adp_control/).
LAYOUT = 'config/foxglove/wmr_layout.json'

_SERVING = re.compile(r'serving (ws://\S+)')


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """Add ``--live``, ``--live-port`` and ``--live-wait`` to the demo's parser."""
    ap.add_argument('--live', action='store_true',
                    help='also start the viewer: a Foxglove WebSocket server on 127.0.0.1')
    ap.add_argument('--live-port', type=int, default=8765, metavar='PORT',
                    help='port of the viewer (default 8765; 0 = any free port)')
    ap.add_argument('--live-wait', type=float, default=0.0, metavar='S',
                    help='with --live, wait up to S s for a Foxglove client before the run '
                    'starts (default 0: do not wait)')


def viewer_args(a: argparse.Namespace, lockstep: bool) -> List[str]:
    """Return the viewer's extra ``--ros-args`` for the demo's arguments."""
    return ['-p', f'port:={a.live_port}',
            '-p', f"use_sim_time:={'true' if lockstep else 'false'}"]


def served_url(output: str) -> Optional[str]:
    """Return the URL the viewer logged it serves (None before it did)."""
    m = _SERVING.search(output)
    return m.group(1) if m else None


def viewer_matched(output: str, published: Sequence[str]) -> bool:
    """Tell whether the viewer matched a publisher on each of its topics in ``published``."""
    wanted = {'/' + t for t in ROS_TOPICS} & set(published)
    return all(f'matched a publisher on {t}\n' in output for t in wanted)


def client_subscribed(output: str) -> bool:
    """Tell whether a Foxglove client subscribed to a channel of the viewer."""
    return re.search(r'client \d+ subscribed to ', output) is not None
