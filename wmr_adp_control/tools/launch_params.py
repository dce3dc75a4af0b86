"""
What the launch files hand to the nodes (DESIGN 18): parameter files and the URDF.

Pure Python (yaml), no ``launch`` import, so the tests run it where ``launch`` is missing.

- A ROS 2 parameter file names each node by its fully qualified name: ``controller:`` matches
  ``/controller`` and not ``/robot1/controller`` (ros2/ros2#1092). :func:`any_namespace_params`
  writes a copy whose top-level keys are ``/**/<name>``, which rcl matches in any namespace;
  the values are those of the original file (read as rcl reads them).
- The URDF names the controllers file with ``$(find wmr_adp_control)``, the one substitution
  xacro would make: :func:`resolve_description` makes it with the package's share directory.
"""
from __future__ import annotations

import os
import tempfile
from typing import Any, Dict, Optional

from wmr_sim.paramspec import ConfigError, read_yaml
import yaml

__all__ = ['PACKAGE_TOKEN', 'any_namespace', 'any_namespace_params', 'resolve_description']

PACKAGE_TOKEN = '$(find wmr_adp_control)'


def any_namespace(doc: Any) -> Dict[str, Any]:
    """Return a parameter document whose relative node keys match in any namespace."""
    if not isinstance(doc, dict):
        raise ConfigError('a parameter file must map node names to ros__parameters')
    return {(key if str(key).startswith('/') else f'/**/{key}'): body
            for key, body in doc.items()}


def any_namespace_params(path: str, out_dir: Optional[str] = None) -> str:
    """Write :func:`any_namespace` of the file ``path`` to a new file; return its path."""
    doc = read_yaml(path)
    base = os.path.splitext(os.path.basename(path))[0]
    fd, out = tempfile.mkstemp(prefix=f'{base}_any_ns_', suffix='.yaml', dir=out_dir)
    with os.fdopen(fd, 'w', encoding='utf-8') as fh:
        fh.write(f'# {path} with its node keys matching in any namespace (DESIGN 18)\n')
        yaml.safe_dump(any_namespace(doc), fh, default_flow_style=False, sort_keys=False)
    return out


def resolve_description(text: str, share_dir: str) -> str:
    """Return the URDF ``text`` with ``$(find wmr_adp_control)`` replaced by ``share_dir``."""
    return text.replace(PACKAGE_TOKEN, share_dir.rstrip('/'))
