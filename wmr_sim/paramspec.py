"""
Declarative parameter tables shared by the nodes and the offline tools.

A ``ParamSpec`` names one dotted parameter (``robot.m_G``) with its default,
description and admissible range. The same table declares ROS parameters (with
descriptors and ranges) in the nodes and validates the YAML in ``simulate``, so
both refuse the same configurations with the same messages.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import re
from typing import Any, Dict, Iterable, Mapping, Optional, Sequence, Tuple

import yaml

__all__ = ['ParamSpec', 'ConfigError', 'flatten', 'validate', 'load_ros_yaml', 'ROS_BUILTIN_KEYS',
           'AUTOSTART', 'read_yaml',
           'YamlLoader', 'parse_yaml_value', 'prefixed']


class YamlLoader(yaml.SafeLoader):
    """SafeLoader that reads ``1e9`` and ``-1.0e9`` as floats, as the rcl parser does."""


YamlLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X),
    list('-+0123456789.'))


def parse_yaml_value(text: str) -> Any:
    """One YAML scalar or list, parsed like a parameter file value."""
    return yaml.load(text, Loader=YamlLoader)


# Parameters every rclpy node owns; allowed in any section and passed through.
ROS_BUILTIN_KEYS = ('use_sim_time', 'start_type_description_service')


class ConfigError(ValueError):
    """Invalid configuration; the message names the parameter."""


@dataclass(frozen=True)
class ParamSpec:
    """
    One parameter: dotted name, default (which fixes the type), description, range.

    ``lo``/``hi`` bound numbers (and every element of a number list); ``length``
    fixes a list's length; ``choices`` restricts strings.
    """

    name: str
    default: Any
    description: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    choices: Optional[Tuple[str, ...]] = None
    length: Optional[int] = None

    @property
    def kind(self) -> str:
        d = self.default
        if isinstance(d, bool):
            return 'bool'
        if isinstance(d, int):
            return 'int'
        if isinstance(d, float):
            return 'float'
        if isinstance(d, str):
            return 'str'
        if isinstance(d, (list, tuple)) and d and all(isinstance(v, str) for v in d):
            return 'str_list'
        if isinstance(d, (list, tuple)):
            return 'float_list'
        raise TypeError(f'unsupported default for {self.name}: {d!r}')

    def range_text(self) -> str:
        parts = []
        if self.lo is not None or self.hi is not None:
            parts.append(f"in [{self.lo if self.lo is not None else '-inf'}, "
                         f"{self.hi if self.hi is not None else 'inf'}]")
        if self.choices:
            parts.append('one of ' + ', '.join(self.choices))
        if self.length is not None:
            parts.append(f'{self.length} numbers')
        return '; '.join(parts)

    def check(self, value: Any, section: str = '') -> Any:
        """Return ``value`` converted to the spec's type or raise :class:`ConfigError`."""
        where = f'{section}.{self.name}' if section else self.name
        kind = self.kind
        if kind == 'bool':
            if not isinstance(value, bool):
                raise ConfigError(f'{where}: expected true or false, got {value!r}')
            return value
        if kind in ('int', 'float'):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f'{where}: expected a number, got {value!r}')
            if kind == 'int' and not isinstance(value, int):
                raise ConfigError(f'{where}: expected an integer, got {value!r}')
            self._check_range(float(value), where)
            return int(value) if kind == 'int' else float(value)
        if kind == 'str':
            if not isinstance(value, str):
                raise ConfigError(f'{where}: expected a string, got {value!r}')
            if self.choices and value not in self.choices:
                raise ConfigError(f"{where}: must be one of {', '.join(self.choices)}, "
                                  f'got {value!r}')
            return value
        if kind == 'str_list':
            if not isinstance(value, (list, tuple)) or not value or not all(
                    isinstance(v, str) and v for v in value):
                raise ConfigError(f'{where}: expected a non-empty list of non-empty strings, '
                                  f'got {value!r}')
            return tuple(value)
        if not isinstance(value, (list, tuple)) or any(
                isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
            raise ConfigError(f'{where}: expected a list of numbers, got {value!r}')
        if self.length is not None and len(value) != self.length:
            raise ConfigError(f'{where}: expected {self.length} numbers, got {len(value)}')
        for v in value:
            self._check_range(float(v), where)
        return tuple(float(v) for v in value)

    def _check_range(self, v: float, where: str) -> None:
        if not math.isfinite(v):
            raise ConfigError(f'{where}: must be finite, got {v!r}')
        if (self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi):
            raise ConfigError(f'{where}: {v!r} is out of range ({self.range_text()})')


# The managed nodes' own parameter (DESIGN 17.2), in their tables; the offline tools ignore it.
AUTOSTART = ParamSpec('autostart', True,
                      'configure and activate at start-up (as the autostart of the Nav2 '
                      'lifecycle manager); false: wait in unconfigured for change_state')


def flatten(tree: Mapping[str, Any], prefix: str = '') -> Dict[str, Any]:
    """Nested mapping -> dotted keys (``{'robot': {'m_G': 1}}`` -> ``{'robot.m_G': 1}``)."""
    flat: Dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def validate(values: Mapping[str, Any], specs: Sequence[ParamSpec], section: str) -> Dict[str,
                                                                                          Any]:
    """
    Defaults overlaid with ``values``, every key checked against ``specs``.

    Raises
    ------
    ConfigError
        On an unknown key, a wrong type or an out-of-range value (naming the key).

    """
    table = {s.name: s for s in specs}
    out = {s.name: s.check(s.default,
                           section) if s.kind == 'float_list' else s.default for s in specs}
    for key, value in values.items():
        if key in ROS_BUILTIN_KEYS:
            continue
        spec = table.get(key)
        if spec is None:
            raise ConfigError(f'{section}.{key}: unknown parameter')
        out[key] = spec.check(value, section)
    return out


def read_yaml(path: str) -> Any:
    """
    Return the document of the YAML file ``path``, read as the rcl parser reads numbers.

    Raises
    ------
    ConfigError
        The file cannot be read, or is not YAML (the message names the file).

    """
    try:
        with open(path, 'r', encoding='utf-8') as fh:
            return yaml.load(fh, Loader=YamlLoader)
    except OSError as exc:
        raise ConfigError(f'cannot read {path}: {exc.strerror}') from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: malformed YAML: {exc}') from exc


def load_ros_yaml(path: str) -> Dict[str, Dict[str, Any]]:
    """
    Read a ROS 2 parameter file into ``{section: {dotted.key: value}}``.

    Accepts ``section: {ros__parameters: {...}}`` and the namespaced form
    ``/**: {section: ...}`` is not used here. Raises :class:`ConfigError` on
    malformed YAML or layout.
    """
    doc = read_yaml(path)
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: expected sections 'plant:', 'trajectory:', 'controller:'")
    sections: Dict[str, Dict[str, Any]] = {}
    for name, body in doc.items():
        if not isinstance(body, dict) or not isinstance(body.get('ros__parameters'), dict):
            raise ConfigError(f"{path}: section '{name}' must contain 'ros__parameters:'")
        extra = set(body) - {'ros__parameters'}
        if extra:
            raise ConfigError(f"{path}: section '{name}' has keys besides ros__parameters: "
                              f'{sorted(extra)}')
        sections[str(name)] = flatten(body['ros__parameters'])
    return sections


def prefixed(prefix: str, specs: Iterable[ParamSpec]) -> Tuple[ParamSpec, ...]:
    """
    Return ``specs`` with their names under ``prefix.``.

    The robot table serves as ``robot.*`` (the plant) and ``nominal.*`` (the controller).
    """
    return tuple(ParamSpec(f'{prefix}.{s.name}', s.default, s.description, s.lo, s.hi,
                           s.choices, s.length) for s in specs)
