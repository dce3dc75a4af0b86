"""
ROS parameters from the ParamSpec tables (DESIGN 8), shared by the nodes.

Every spec is declared with a ParameterDescriptor (description, FloatingPointRange
or IntegerRange where the spec has bounds, the range text as
``additional_constraints``). Floats and float lists are dynamically typed so that
``radius: 2`` (an integer in YAML) is accepted and converted by the spec, exactly
as ``simulate`` reads the same file. The values are then run through the same
builder as the offline tools (``plant_config``, ``trajectory_config``,
``controller_config``), so nodes and ``simulate`` refuse the same files with the
same messages. Any failure raises :class:`ConfigError` naming the parameter; the
node's ``main`` turns it into a fatal log line and exit code 2
(:func:`wmr_sim.ros.node_runner.run_node`).
"""
from __future__ import annotations

import array
import sys
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)

from wmr_sim.paramspec import ConfigError, ParamSpec, ROS_BUILTIN_KEYS

__all__ = ['descriptor', 'ros_default', 'plain_value', 'parameter_overrides', 'unknown_keys',
           'declare_specs', 'declare_and_build', 'values_with']

# Parameter name prefixes rclpy / rcl own besides ROS_BUILTIN_KEYS.
ROS_BUILTIN_PREFIXES = ('qos_overrides.',)

_BIG = sys.float_info.max


def descriptor(spec: ParamSpec, read_only: bool = False) -> ParameterDescriptor:
    """Build the ParameterDescriptor of ``spec``: description, range, constraints, typing."""
    d = ParameterDescriptor(description=spec.description, read_only=read_only)
    kind = spec.kind
    constraints = spec.range_text()
    if kind in ('float', 'float_list'):
        # Dynamic typing: an integer in the YAML is a valid float; the spec checks the type.
        d.dynamic_typing = True
        if spec.lo is not None or spec.hi is not None:
            d.floating_point_range = [FloatingPointRange(
                from_value=float(spec.lo) if spec.lo is not None else -_BIG,
                to_value=float(spec.hi) if spec.hi is not None else _BIG, step=0.0)]
        if kind == 'float_list':
            constraints = ('each element ' + constraints) if constraints else ''
    elif kind == 'int' and (spec.lo is not None or spec.hi is not None):
        d.integer_range = [IntegerRange(
            from_value=int(spec.lo) if spec.lo is not None else -2**63,
            to_value=int(spec.hi) if spec.hi is not None else 2**63 - 1, step=0)]
    d.additional_constraints = constraints
    return d


def ros_default(spec: ParamSpec) -> Any:
    """Return the default as a ROS parameter value (float lists as lists of floats)."""
    if spec.kind == 'float_list':
        return [float(v) for v in spec.default]
    if spec.kind == 'float':
        return float(spec.default)
    return spec.default


def plain_value(value: Any) -> Any:
    """Return a parameter value as plain Python (arrays -> lists)."""
    if isinstance(value, (array.array, tuple)):
        return list(value)
    if hasattr(value, 'tolist'):  # numpy arrays from some rclpy paths
        return value.tolist()
    return value


def parameter_overrides(node) -> Dict[str, Any]:
    """
    ``{name: value}`` given to this node by params files and ``-p`` arguments.

    rclpy keeps them in ``Node._parameter_overrides`` (there is no public accessor);
    without it the unknown-key check is skipped.
    """
    overrides = getattr(node, '_parameter_overrides', None) or {}
    return {name: plain_value(p.value) for name, p in overrides.items()}


def _builtin(name: str) -> bool:
    return name in ROS_BUILTIN_KEYS or name.startswith(ROS_BUILTIN_PREFIXES)


def unknown_keys(names: Sequence[str], specs: Sequence[ParamSpec]) -> List[str]:
    known = {s.name for s in specs}
    return sorted(n for n in names if n not in known and not _builtin(n))


def declare_specs(node, specs: Sequence[ParamSpec], section: str,
                  read_only: Callable[[ParamSpec], bool] = lambda s: False) -> Dict[str, Any]:
    """
    Declare every spec on ``node`` and return ``{name: value}`` (overrides applied).

    Raises
    ------
    ConfigError
        An unknown key in the node's parameters, or an override of the wrong type or
        out of range (the message names ``section.name``).

    """
    overrides = parameter_overrides(node)
    unknown = unknown_keys(list(overrides), specs)
    if unknown:
        raise ConfigError('; '.join(f'{section}.{k}: unknown parameter' for k in unknown))
    for spec in specs:
        if spec.name in overrides:
            spec.check(overrides[spec.name], section)   # our message before rclpy's
        try:
            node.declare_parameter(spec.name, ros_default(spec), descriptor(spec, read_only(spec)))
        except (InvalidParameterTypeException, InvalidParameterValueException,
                ParameterException, TypeError, ValueError) as exc:
            raise ConfigError(f'{section}.{spec.name}: {exc}') from exc
    return {spec.name: plain_value(node.get_parameter(spec.name).value) for spec in specs}


def declare_and_build(node, specs: Sequence[ParamSpec], section: str,
                      builder: Callable[[Mapping[str, Any]], Any],
                      read_only: Callable[[ParamSpec], bool] = lambda s: False):
    """
    Declare the specs, read the values and run ``builder`` on them.

    Returns ``(config, values)``. Raises :class:`ConfigError` (parameter named).
    """
    values = declare_specs(node, specs, section, read_only)
    try:
        return builder(values), values
    except ConfigError:
        raise
    except ValueError as exc:   # builders wrap theirs; keep the contract regardless
        raise ConfigError(f'{section}: {exc}') from exc


def values_with(current: Mapping[str, Any], parameters, specs: Sequence[ParamSpec]
                ) -> Optional[Dict[str, Any]]:
    """Overlay ``current`` with the rclpy Parameters that belong to ``specs`` (None if none do)."""
    known = {s.name for s in specs}
    new = dict(current)
    touched = False
    for p in parameters:
        if p.name in known:
            new[p.name] = plain_value(p.value)
            touched = True
    return new if touched else None
