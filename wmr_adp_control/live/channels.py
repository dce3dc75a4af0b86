"""
The live view's channels and named series (DESIGN 19): pure data, no rclpy, no foxglove.

A labelled std_msgs/Float64MultiArray reaches Foxglove and PlotJuggler as ``data.0``,
``data.1``, ...: its names are in ``layout.dim[0].label``, which no viewer reads. The viewer
re-publishes each such topic as a JSON channel whose JSON schema lists the fields by name
(with their units), so a plot shows ``/controller/tracking_error.x1_1``. The scene channels
(transform, poses, path) use Foxglove's own schemas (protobuf, :mod:`.scene`).

Every channel's topic is the ROS topic it comes from (root namespace, default node names),
except ``/tf`` (the robot pose as a frame transform) and ``/odom/twist`` (the odometry's
twist as a series).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Dict, Iterable, Mapping, Optional, Sequence, Tuple

from wmr_adp_control.interfaces import (CONTROLLER_NODE, CRITIC_WEIGHT_FIELDS,
                                        CRITIC_WEIGHTS_TOPIC, DISTURBANCE_FIELDS,
                                        DISTURBANCE_TOPIC, REFERENCE_PATH_TOPIC,
                                        REFERENCE_TOPIC, TRACKING_ERROR_FIELDS,
                                        TRACKING_ERROR_TOPIC)
from wmr_sim.interfaces import COMMAND_FIELDS, COMMAND_TOPIC, ODOM_TOPIC, private_topic
from wmr_sim.timebase import seconds_to_ns

__all__ = ['TWIST_FIELDS', 'Series', 'SERIES', 'SCENE_CHANNELS', 'CHANNELS', 'ROS_TOPICS',
           'foxglove_topic', 'series_schema', 'series_message', 'series_log_time_ns',
           'clamp_log_time', 'labelled_values']

# The odometry's twist of M in base_link (DESIGN 8.1): linear.x, linear.y, angular.z.
TWIST_FIELDS = ('chi', 'eta_dot', 'omega')


@dataclass(frozen=True)
class Series:
    """
    One JSON channel of named numbers.

    Attributes
    ----------
    key : str
        The channel's name in the viewer's ``channels`` parameter.
    ros_topic : str
        The ROS topic it is fed from (relative, default node names).
    topic : str
        The Foxglove topic (``ros_topic`` from the root, or a sub-topic of it).
    title : str
        The JSON schema's title (the schema name Foxglove shows).
    fields : tuple of str
        The field names, in the order of the ROS message's values.
    units : tuple of str
        The unit of each field ('' = none).
    description : str
        What the series is.

    """

    key: str
    ros_topic: str
    topic: str
    title: str
    fields: Tuple[str, ...]
    units: Tuple[str, ...]
    description: str


def foxglove_topic(ros_topic: str) -> str:
    """Return the Foxglove topic of a relative ROS topic name (from the root namespace)."""
    return '/' + ros_topic.lstrip('/')


_TRACKING_UNITS = {'t': 's', 'x1_1': 'm', 'x1_2': 'm', 'x2_1': 'm/s', 'x2_2': 'm/s', 'e1': 'm',
                   'e2': 'm', 'position_error': 'm', 'heading_error': 'rad'}
_DISTURBANCE_UNITS = {'t': 's', 'd_hat_1': 'm/s^2', 'd_hat_2': 'm/s^2'}

SERIES: Dict[str, Series] = {s.key: s for s in (
    Series('torques', COMMAND_TOPIC, foxglove_topic(COMMAND_TOPIC), 'wmr_adp_control.WheelTorques',
           COMMAND_FIELDS, ('N m',) * len(COMMAND_FIELDS),
           'wheel torques commanded by the controller (right, left)'),
    Series('d_hat', private_topic(CONTROLLER_NODE, DISTURBANCE_TOPIC),
           foxglove_topic(private_topic(CONTROLLER_NODE, DISTURBANCE_TOPIC)),
           'wmr_adp_control.DisturbanceEstimate', DISTURBANCE_FIELDS,
           tuple(_DISTURBANCE_UNITS[f] for f in DISTURBANCE_FIELDS),
           'lumped disturbance estimate d_hat of the observer (DESIGN 4) at the state stamp t'),
    Series('tracking_error', private_topic(CONTROLLER_NODE, TRACKING_ERROR_TOPIC),
           foxglove_topic(private_topic(CONTROLLER_NODE, TRACKING_ERROR_TOPIC)),
           'wmr_adp_control.TrackingError', TRACKING_ERROR_FIELDS,
           tuple(_TRACKING_UNITS[f] for f in TRACKING_ERROR_FIELDS),
           'tracking error coordinates (DESIGN 3) at the state stamp t'),
    Series('critic_weights', private_topic(CONTROLLER_NODE, CRITIC_WEIGHTS_TOPIC),
           foxglove_topic(private_topic(CONTROLLER_NODE, CRITIC_WEIGHTS_TOPIC)),
           'wmr_adp_control.CriticWeights', CRITIC_WEIGHT_FIELDS,
           ('',) * len(CRITIC_WEIGHT_FIELDS),
           'critic weights W over the quadratic basis of DESIGN 5.1 (cost units)'),
    Series('odom_twist', ODOM_TOPIC, foxglove_topic(ODOM_TOPIC) + '/twist',
           'wmr_adp_control.BodyTwist', TWIST_FIELDS, ('m/s', 'm/s', 'rad/s'),
           'twist of M in base_link from the odometry: forward speed, lateral slip speed, '
           'yaw rate'),
)}

# Scene channels (Foxglove schemas, protobuf): key -> (ROS topic, Foxglove topic, schema).
SCENE_CHANNELS: Dict[str, Tuple[str, str, str]] = {
    'tf': (ODOM_TOPIC, '/tf', 'foxglove.FrameTransforms'),
    'odom': (ODOM_TOPIC, foxglove_topic(ODOM_TOPIC), 'foxglove.PoseInFrame'),
    'reference': (REFERENCE_TOPIC, foxglove_topic(REFERENCE_TOPIC), 'foxglove.PoseInFrame'),
    'reference_path': (REFERENCE_PATH_TOPIC, foxglove_topic(REFERENCE_PATH_TOPIC),
                       'foxglove.PosesInFrame'),
}

# Every channel key, in the order of the viewer's ``channels`` default.
CHANNELS: Tuple[str, ...] = tuple(SCENE_CHANNELS) + tuple(SERIES)

# The ROS topics the channels are fed from.
ROS_TOPICS: Tuple[str, ...] = tuple(dict.fromkeys(
    [v[0] for v in SCENE_CHANNELS.values()] + [s.ros_topic for s in SERIES.values()]))


def series_schema(series: Series) -> dict:
    """
    Return the JSON schema of a series: an object with one number property per field.

    The properties carry the unit in their description, so Foxglove's plot panel and message
    path auto-completion list each field by name.
    """
    props = {}
    for f, u in zip(series.fields, series.units):
        props[f] = {'type': 'number', 'description': f'{f} [{u}]' if u else f}
    return {'title': series.title, 'description': series.description, 'type': 'object',
            'properties': props, 'required': list(series.fields)}


def _number(v: float) -> Optional[float]:
    v = float(v)
    return v if math.isfinite(v) else None


def series_message(series: Series, values: Iterable[float]) -> Dict[str, Optional[float]]:
    """
    Return ``{field: value}`` of one message of ``series``.

    Parameters
    ----------
    series : Series
        The channel.
    values : iterable of float
        The values in the order of ``series.fields`` (SI units as the ROS topic carries them).

    Returns
    -------
    dict
        JSON-ready: a non-finite value becomes None (JSON null; JSON has no NaN).

    Raises
    ------
    ValueError
        Not one value per field.

    """
    data = [_number(v) for v in values]
    if len(data) != len(series.fields):
        raise ValueError(f'{series.topic}: {len(data)} values for {len(series.fields)} fields')
    return dict(zip(series.fields, data))


def clamp_log_time(ns: int) -> int:
    """Return a Foxglove log time [ns]: unsigned, so a negative stamp is sent as 0."""
    return max(0, int(ns))


def series_log_time_ns(values: Mapping[str, Optional[float]], fallback_ns: int) -> int:
    """
    Return the log time [ns] of a series message: its ``t`` field [s] if it has a finite one.

    ``fallback_ns`` (the viewer's clock) otherwise.
    """
    t = values.get('t')
    if t is None:
        return clamp_log_time(fallback_ns)
    return clamp_log_time(seconds_to_ns(t))


def labelled_values(series: Series, fields: Sequence[str], data: Sequence[float]
                    ) -> Dict[str, Optional[float]]:
    """
    Return the series message of a labelled array whose label lists ``fields``.

    Raises
    ------
    ValueError
        The label does not list exactly the series' fields in its order.

    """
    if tuple(fields) != series.fields:
        raise ValueError(f"{series.ros_topic}: fields {','.join(fields) or '(no label)'}, "
                         f"expected {','.join(series.fields)}")
    return series_message(series, data)
