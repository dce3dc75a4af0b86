"""
The live view's conversions (DESIGN 19) against independent expectations, and its layout file.

Field names are the interfaces' labels; a scene message, encoded by foxglove-sdk and decoded
with the FileDescriptorSet of its own schema (test/support/foxglove_client.py), carries the
numbers given; a yaw quaternion turns the robot's x axis where the yaw says; the layout plots
only channels and fields the viewer serves.
"""
import json
import math
import pathlib

from foxglove.messages import FrameTransforms, PoseInFrame, PosesInFrame
from foxglove_client import Descriptors
import pytest

from wmr_adp_control.interfaces import (CRITIC_WEIGHT_FIELDS, DISTURBANCE_FIELDS,
                                        TRACKING_ERROR_FIELDS)
from wmr_adp_control.live import channels as lc
from wmr_adp_control.live import scene
from wmr_sim.interfaces import BASE_FRAME, COMMAND_FIELDS, ODOM_FRAME

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _decode(cls, msg):
    return Descriptors(cls.get_schema().data).decode(cls.get_schema().name, msg.encode())


def _rotate(q, v):
    """Rotate ``v`` by the unit quaternion ``q`` (x, y, z, w): q v q*, written out."""
    x, y, z, w = q
    u = (x, y, z)
    dot = sum(a * b for a, b in zip(u, v))
    cross = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
    return tuple(2 * dot * u[i] + (w * w - sum(a * a for a in u)) * v[i]
                 + 2 * w * cross[i] for i in range(3))


def test_the_series_are_named_with_the_interfaces_labels():
    assert lc.SERIES['tracking_error'].fields == TRACKING_ERROR_FIELDS
    assert lc.SERIES['d_hat'].fields == DISTURBANCE_FIELDS
    assert lc.SERIES['critic_weights'].fields == CRITIC_WEIGHT_FIELDS
    assert lc.SERIES['torques'].fields == COMMAND_FIELDS == ('tau_R', 'tau_L')
    topics = {s.topic for s in lc.SERIES.values()}
    assert topics == {'/wheel_effort_controller/commands', '/controller/disturbance_estimate',
                      '/controller/tracking_error', '/controller/critic_weights', '/odom/twist'}
    for s in lc.SERIES.values():
        schema = lc.series_schema(s)
        assert schema['type'] == 'object' and schema['title'] == s.title
        assert list(schema['properties']) == list(s.fields) == schema['required']
        assert {p['type'] for p in schema['properties'].values()} == {'number'}
    te = lc.series_schema(lc.SERIES['tracking_error'])['properties']
    assert te['heading_error']['description'] == 'heading_error [rad]'
    assert te['x2_1']['description'] == 'x2_1 [m/s]'
    assert lc.series_schema(lc.SERIES['torques'])['properties']['tau_L']['description'] == (
        'tau_L [N m]')


def test_series_messages_are_json_with_null_for_non_finite_values():
    s = lc.SERIES['d_hat']
    msg = lc.series_message(s, [0.25, float('nan'), -math.inf])
    assert msg == {'t': 0.25, 'd_hat_1': None, 'd_hat_2': None}
    assert json.loads(json.dumps(msg, allow_nan=False)) == msg
    with pytest.raises(ValueError):
        lc.series_message(s, [1.0, 2.0])
    assert lc.labelled_values(s, DISTURBANCE_FIELDS, [1.0, 2.0, 3.0])['d_hat_2'] == 3.0
    with pytest.raises(ValueError):
        lc.labelled_values(s, ('t', 'd_hat_2', 'd_hat_1'), [1.0, 2.0, 3.0])   # other order
    with pytest.raises(ValueError):
        lc.labelled_values(s, (), [1.0, 2.0, 3.0])                             # no label


def test_series_log_time_is_the_t_field_else_the_clock():
    # 3.99 s is not a binary fraction: the stamp the controller wrote, 3 990 000 000 ns.
    assert lc.series_log_time_ns({'t': 3.99}, 7) == 3_990_000_000
    assert lc.series_log_time_ns({'t': 399 * 0.01}, 7) == 3_990_000_000
    assert lc.series_log_time_ns({'X0X0': 1.0}, 12345) == 12345
    assert lc.series_log_time_ns({'t': None}, 12345) == 12345
    assert lc.series_log_time_ns({'t': -1.0}, 5) == 0


def test_a_frame_transform_carries_the_pose_given():
    p = (1.5, -2.25, 0.0, 0.0, 0.6, -0.8)
    got = _decode(FrameTransforms, scene.frame_transforms(3_000_000_007, ODOM_FRAME, BASE_FRAME,
                                                          p))
    assert got == {'transforms': [{
        'timestamp': {'seconds': 3, 'nanos': 7}, 'parent_frame_id': 'odom',
        'child_frame_id': 'base_link', 'translation': {'x': 1.5, 'y': -2.25, 'z': 0.0},
        'rotation': {'x': 0.0, 'y': 0.0, 'z': 0.6, 'w': -0.8}}]}


@pytest.mark.parametrize('yaw', [0.0, 0.3, math.pi / 2, 2.5, -math.pi / 3, math.pi])
def test_a_yaw_quaternion_turns_the_x_axis_by_the_yaw(yaw):
    """The quaternion lands in x, y, z, w order: the child's x axis points along the yaw."""
    p = (0.5, 0.25, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    got = _decode(PoseInFrame, scene.pose_in_frame(10, ODOM_FRAME, p))
    o = got['pose']['orientation']
    q = (o['x'], o['y'], o['z'], o['w'])
    axis = _rotate(q, (1.0, 0.0, 0.0))
    assert axis == pytest.approx((math.cos(yaw), math.sin(yaw), 0.0), abs=1e-12)
    assert got['pose']['position'] == {'x': 0.5, 'y': 0.25, 'z': 0.0}
    assert got['timestamp'] == {'seconds': 0, 'nanos': 10} and got['frame_id'] == 'odom'


def test_a_path_keeps_every_pose_in_order_and_negative_times_become_zero():
    poses = [(math.cos(k), math.sin(k), 0.0, 0.0, math.sin(k / 2), math.cos(k / 2))
             for k in range(50)]
    got = _decode(PosesInFrame, scene.poses_in_frame(-5, ODOM_FRAME, poses))
    assert got['timestamp'] == {'seconds': 0, 'nanos': 0}
    want = [(p[0], p[1], p[4], p[5]) for p in poses]
    assert [(g['position']['x'], g['position']['y'], g['orientation']['z'],
             g['orientation']['w']) for g in got['poses']] == want
    assert scene.timestamp(2_000_000_001).sec == 2 and scene.timestamp(2_000_000_001).nsec == 1


def test_the_channel_table_names_each_topic_once():
    topics = [v[1] for v in lc.SCENE_CHANNELS.values()] + [s.topic for s in lc.SERIES.values()]
    assert len(topics) == len(set(topics)) == len(lc.CHANNELS)
    assert lc.SCENE_CHANNELS['tf'][1] == '/tf'
    assert set(lc.ROS_TOPICS) == {'odom', 'reference', 'reference_path',
                                  'wheel_effort_controller/commands',
                                  'controller/disturbance_estimate', 'controller/tracking_error',
                                  'controller/critic_weights'}


def _panel_ids(node):
    if isinstance(node, str):
        return [node]
    return _panel_ids(node['first']) + _panel_ids(node['second'])


def test_the_layout_shows_the_viewers_channels():
    layout = json.loads((ROOT / 'config' / 'foxglove' / 'wmr_layout.json').read_text())
    panels = layout['configById']
    assert sorted(_panel_ids(layout['layout'])) == sorted(panels)
    series = {s.topic: s.fields for s in lc.SERIES.values()}
    scene_topics = {v[1] for v in lc.SCENE_CHANNELS.values()}
    plotted = set()
    for pid, cfg in panels.items():
        if pid.startswith('Plot!'):
            for path in cfg['paths']:
                topic, field = path['value'].rsplit('.', 1)
                assert field in series[topic], (pid, path)
                assert path['timestampMethod'] == 'receiveTime'     # the log time: the stamp
                plotted.add(topic)
        elif pid.startswith('3D!'):
            assert cfg['followTf'] == ODOM_FRAME and cfg['followMode'] == 'follow-none'
            assert set(cfg['topics']) <= scene_topics
    assert plotted == set(series)        # every series has a plot
