"""Reading a rosbag2 (sqlite3 or mcap, any writer) into deserialized messages."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Tuple

from rosbags.highlevel import AnyReader

from wmr_adp_control.bag.recovery import recover_bag
from wmr_adp_control.bag.storage import bag_dir, bag_is_complete, jazzy_typestore, PathLike

__all__ = ['Bag', 'read_bag']


@dataclass
class Bag:
    """Messages of a bag, deserialized: ``messages[topic] = [(t_ns, msg), ...]`` in time order."""

    path: Path
    topics: Dict[str, str]
    messages: Dict[str, List[Tuple[int, Any]]] = field(default_factory=dict)
    recovered: bool = False
    counts: Dict[str, int] = field(default_factory=dict)

    def find(self, suffix: str) -> Optional[str]:
        """
        Return the recorded topic whose name ends with ``suffix`` (after any namespace).

        ``suffix`` is matched on whole name components; the shortest match wins.
        """
        suffix = suffix.strip('/')
        hits = [t for t in self.topics if t.strip('/') == suffix or t.endswith('/' + suffix)]
        return min(hits, key=len) if hits else None


def read_bag(path: PathLike, topics: Optional[Iterable[str]] = None,
             recover: bool = True) -> Bag:
    """
    Read and deserialize a rosbag2 (sqlite3 or mcap, any writer).

    Parameters
    ----------
    path : path
        The bag directory (or a file in it).
    topics : iterable of str, optional
        Only these topic names (default all).
    recover : bool
        When metadata.yaml is missing (a recorder that was killed), rebuild the bag with
        :func:`~wmr_adp_control.bag.recovery.recover_bag` first instead of failing.

    """
    path = bag_dir(path)
    recovered = False
    if not bag_is_complete(path):
        if not recover:
            raise FileNotFoundError(f'{path}: metadata.yaml missing (incomplete bag); '
                                    'read it with recover=True')
        recover_bag(path)
        recovered = True
    wanted = None if topics is None else set(topics)
    bag = Bag(path=path, topics={}, recovered=recovered)
    with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for c in conns:
            bag.topics[c.topic] = c.msgtype
            bag.messages.setdefault(c.topic, [])
        for c, t, raw in reader.messages(connections=conns):
            bag.messages[c.topic].append((t, reader.deserialize(raw, c.msgtype)))
    bag.counts = {k: len(v) for k, v in bag.messages.items()}
    return bag
