"""
What every part of the bag package shares (DESIGN 9).

The storages, the metadata version, the Jazzy typestore, and where a bag directory keeps its
file.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Tuple, Union

from rosbags.typesys import get_typestore, Stores

__all__ = ['STORAGES', 'METADATA_VERSION', 'PathLike', 'jazzy_typestore', 'storage_file',
           'bag_is_complete', 'bag_dir']

STORAGES = ('sqlite3', 'mcap')
METADATA_VERSION = 9

PathLike = Union[str, os.PathLike]

_TYPESTORE = None


def jazzy_typestore():
    """Return the shared ROS 2 Jazzy typestore (the Jazzy message definitions and hashes)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def storage_file(path: PathLike) -> Tuple[str, Path]:
    """Return ``(storage_id, file)`` of the bag directory ``path`` (its first .db3 or .mcap)."""
    path = Path(path)
    for ext, sid in (('.db3', 'sqlite3'), ('.mcap', 'mcap')):
        files = sorted(path.glob(f'*{ext}'))
        if files:
            return sid, files[0]
    raise FileNotFoundError(f'{path}: no .db3 or .mcap file in the bag directory')


def bag_is_complete(path: PathLike) -> bool:
    """Tell whether the bag directory has its metadata.yaml."""
    return (Path(path) / 'metadata.yaml').is_file()


def bag_dir(path: PathLike) -> Path:
    """Return the bag directory of ``path`` (a bag directory or a file in it)."""
    path = Path(path)
    if path.is_file():
        path = path.parent
    if not path.is_dir():
        raise FileNotFoundError(f'{path}: no such bag directory')
    return path
