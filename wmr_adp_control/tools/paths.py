"""Where the tools find the package's configuration files (DESIGN 9)."""
from __future__ import annotations

import fnmatch
import glob
import os
from typing import List

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError

__all__ = ['PACKAGE', 'config_dir', 'default_config', 'scenario_dir', 'scenario_files']

PACKAGE = 'wmr_adp_control'

_SOURCE_CONFIG = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                               '..', '..', 'config'))


def config_dir() -> str:
    """
    Return the configuration folder.

    ``config/`` of the source tree when running from it, else the install's
    ``share/wmr_adp_control/config`` (the source layout if neither is found).
    """
    if os.path.isdir(_SOURCE_CONFIG):
        return _SOURCE_CONFIG
    try:
        return os.path.join(get_package_share_directory(PACKAGE), 'config')
    except (PackageNotFoundError, ValueError, OSError):
        return _SOURCE_CONFIG


def default_config() -> str:
    """Return the default scenario, ``config/wmr.yaml``."""
    return os.path.join(config_dir(), 'wmr.yaml')


def scenario_dir() -> str:
    """Return ``config/scenarios``."""
    return os.path.join(config_dir(), 'scenarios')


def scenario_files(pattern: str) -> List[str]:
    """
    Return the scenario files matching ``pattern``, sorted.

    ``pattern`` is a path glob, or a glob on the names in ``scenarios/`` (with or without
    ``.yaml``).
    """
    if os.sep in pattern or pattern.startswith('.'):
        files = glob.glob(pattern)
    else:
        files = [f for f in glob.glob(os.path.join(scenario_dir(), '*.yaml'))
                 if fnmatch.fnmatch(os.path.basename(f), pattern)
                 or fnmatch.fnmatch(os.path.splitext(os.path.basename(f))[0], pattern)]
    return sorted(files)
