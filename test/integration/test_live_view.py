"""
``demo --live``: what a Foxglove client decodes off the viewer equals the bag of the same run.

A WebSocket client on loopback (test/support/foxglove_client.py: the Foxglove protocol and a
protobuf decoder that takes the field names from the FileDescriptorSets the server advertises)
subscribes to every channel before the loop starts (``--live-wait``), records until the viewer
closes, and each channel's messages are compared with the bag's messages of the topic it comes
from, in order: payload values exactly (floats bit for bit) and the log time with the ROS stamp.
The one exception, stated: a message repeating an earlier one (same stamp, same values) counts
once. Those are the plant's step-0 handshake (DESIGN 8.3: the state stamped 0, re-sent every
0.1 s until the first command) and what answers it; a subscriber that matched the plant a
little after the recorder gets fewer of the re-sends, which carry nothing new (the
trajectory's path, sent again to each new reader, DESIGN 17.2, likewise). The demo activates
the controller only once both have matched every topic of the plant, the controller and the
trajectory (DESIGN 17.2), so neither misses a message of the run, references included. The
run ends with its last step, ``duration - dt``: what the plant still publishes while it is
being stopped reaches one subscriber and not the other, so the comparison ends there.
The layout file's plots and 3D topics name channels and fields the server advertises.
"""

import json
import pathlib
import re
import socket
import subprocess
import threading
import time

import foxglove_client
import pytest

from wmr_adp_control.bag import reader as bag_reader
from wmr_adp_control.interfaces import (CRITIC_WEIGHT_FIELDS, DISTURBANCE_FIELDS,
                                        TRACKING_ERROR_FIELDS)
from wmr_sim.interfaces import COMMAND_FIELDS, COMMAND_STAMP_LABEL

pytestmark = pytest.mark.integration

ROOT = pathlib.Path(__file__).resolve().parents[2]
URL = re.compile(r'live view on (ws://[0-9.]+:\d+)')
DURATION_S, DT = 8, 0.01
# The stamp of the run's last step [ns]: the demo stops the graph once the controller took it.
END_NS = round((DURATION_S - DT) * 1e9)


@pytest.fixture(autouse=True)
def own_domain(private_ros_domain):
    """Run the demo's processes in a ROS domain of their own."""


@pytest.fixture
def demo_exe(installed_exe):
    return installed_exe('demo')


def _ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _ts(stamp):
    return {'seconds': stamp.sec, 'nanos': stamp.nanosec}


def _vec(v):
    return {'x': v.x, 'y': v.y, 'z': v.z}


def _quat(q):
    return {'x': q.x, 'y': q.y, 'z': q.z, 'w': q.w}


def _pose(position, orientation):
    return {'position': _vec(position), 'orientation': _quat(orientation)}


def _labelled(msg):
    fields = msg.layout.dim[0].label.split(',')
    return dict(zip(fields, (float(v) for v in msg.data)))


def _expected(bag):
    """Return ``{foxglove topic: [(log_time or None, message)]}`` from the bag (the oracle)."""
    m = bag.messages
    exp = {}
    odom = [msg for _, msg in m['/odom']]
    exp['/tf'] = [(_ns(o.header.stamp), {'transforms': [{
        'timestamp': _ts(o.header.stamp), 'parent_frame_id': o.header.frame_id,
        'child_frame_id': o.child_frame_id, 'translation': _vec(o.pose.pose.position),
        'rotation': _quat(o.pose.pose.orientation)}]}) for o in odom]
    exp['/odom'] = [(_ns(o.header.stamp), {
        'timestamp': _ts(o.header.stamp), 'frame_id': o.header.frame_id,
        'pose': _pose(o.pose.pose.position, o.pose.pose.orientation)}) for o in odom]
    exp['/odom/twist'] = [(_ns(o.header.stamp), {
        'chi': o.twist.twist.linear.x, 'eta_dot': o.twist.twist.linear.y,
        'omega': o.twist.twist.angular.z}) for o in odom]
    exp['/reference'] = [(_ns(r.header.stamp), {
        'timestamp': _ts(r.header.stamp), 'frame_id': r.header.frame_id,
        'pose': _pose(r.points[0].transforms[0].translation, r.points[0].transforms[0].rotation)})
        for _, r in m['/reference']]
    exp['/reference_path'] = [(_ns(p.header.stamp), {
        'timestamp': _ts(p.header.stamp), 'frame_id': p.header.frame_id,
        'poses': [_pose(ps.pose.position, ps.pose.orientation) for ps in p.poses]})
        for _, p in m['/reference_path']]
    cmds = []
    for _, c in m['/wheel_effort_controller/commands']:
        mark = c.layout.dim[1].label
        assert mark.startswith(COMMAND_STAMP_LABEL)      # lockstep commands carry their step
        if int(mark[len(COMMAND_STAMP_LABEL):]) < 0:
            continue     # the zero command once the plant is gone (DESIGN 8.3): after the run
        # (the shutdown zero answers the step after the last, DESIGN 17.2: also after it)
        cmds.append((int(mark[len(COMMAND_STAMP_LABEL):]),
                     dict(zip(COMMAND_FIELDS, (float(v) for v in c.data)))))
    exp['/wheel_effort_controller/commands'] = cmds
    for topic in ('/controller/tracking_error', '/controller/disturbance_estimate'):
        exp[topic] = [(round(_labelled(a)['t'] * 1e9), _labelled(a)) for _, a in m[topic]]
    # No stamp in the weights: the viewer logs them at its clock; the values are compared.
    exp['/controller/critic_weights'] = [(None, _labelled(a))
                                         for _, a in m['/controller/critic_weights']]
    return exp


def _collapse(messages):
    """
    Drop each message that repeats an earlier one: the same stamp and the same values.

    Those are the step-0 handshake's re-sends and their answers (the trajectory answers each
    re-sent ``/clock`` 0 with its instants 0 and dt again, so they alternate). Unstamped
    messages (the weights) drop only a repeat of the one just before.
    """
    seen, out = set(), []
    for i, (stamp, payload) in enumerate(messages):
        if stamp is None:
            if i == 0 or (stamp, payload) != messages[i - 1]:
                out.append((stamp, payload))
            continue
        key = (stamp, json.dumps(payload, sort_keys=True))
        if key not in seen:
            seen.add(key)
            out.append((stamp, payload))
    return out


def _run_demo(demo_exe, runs):
    p = subprocess.Popen([demo_exe, '--runs', str(runs), '--name', 'live',
                          '--duration', str(DURATION_S), '--live', '--live-port', '0',
                          '--live-wait', '120', '--no-report', '--quiet'],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(iter(p.stdout.readline, '')),
                              daemon=True)
    reader.start()
    return p, lines, reader


def test_the_live_view_carries_the_bag_of_the_same_run(demo_exe, install_prefix, tmp_path):
    runs = tmp_path / 'runs'
    p, lines, reader = _run_demo(demo_exe, runs)
    client = None
    try:
        end = time.monotonic() + 180
        url = None
        while url is None and time.monotonic() < end and p.poll() is None:
            url = next((URL.search(x).group(1) for x in list(lines) if URL.search(x)), None)
            time.sleep(0.05)
        assert url is not None and url.startswith('ws://127.0.0.1:'), ''.join(lines)
        client = foxglove_client.Client(url).start()
        assert client.subscribed.wait(60), client.error
        p.wait(timeout=400)
        reader.join(timeout=10)
        # The viewer stops last: its server closes the connection.
        assert client.join(60), 'the client still connected after the demo ended'
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    out = ''.join(lines)
    assert p.returncode == 0, out
    assert client.error is None, repr(client.error)
    assert 'needed SIG' not in out, out           # the viewer ended on SIGINT, cleanly
    log = (runs / 'live' / 'logs' / 'viewer.log').read_text()
    assert 'Traceback' not in log and 'ignored a message' not in log, log
    assert 'Failed to publish log message' not in log, log      # nothing logged after shutdown

    chans = client.by_topic()
    expected = _expected(bag_reader.read_bag(runs / 'live' / 'bag'))
    assert set(chans) == set(expected)
    # Encodings: the scene in Foxglove's protobuf schemas, the series as JSON with named fields
    # (the interfaces' labels, in order).
    assert chans['/tf'].schema_name == 'foxglove.FrameTransforms'
    assert chans['/reference_path'].schema_name == 'foxglove.PosesInFrame'
    assert {chans[t].encoding for t in ('/tf', '/odom', '/reference', '/reference_path')} == {
        'protobuf'}
    for topic, fields in (('/controller/tracking_error', TRACKING_ERROR_FIELDS),
                          ('/controller/disturbance_estimate', DISTURBANCE_FIELDS),
                          ('/controller/critic_weights', CRITIC_WEIGHT_FIELDS),
                          ('/wheel_effort_controller/commands', COMMAND_FIELDS)):
        assert chans[topic].encoding == 'json'
        assert tuple(chans[topic].json_schema()['properties']) == fields, topic

    odom_stamps = {t for t, _ in expected['/odom']}
    # One weights message per step, after the step's tracking error.
    steps = sum(t <= END_NS for t, _ in expected['/controller/tracking_error'])
    assert steps == DURATION_S / DT
    report = {}
    for topic, want in expected.items():
        got = chans[topic].decoded()
        if topic == '/controller/critic_weights':
            assert len(got) >= steps and len(want) >= steps
            got, want = [(None, msg) for _, msg in got[:steps]], want[:steps]
        else:
            got = [m for m in got if m[0] <= END_NS]
            want = [m for m in want if m[0] <= END_NS]
        got, want = _collapse(got), _collapse(want)
        report[topic] = (len(got), len(want))
        assert len(want) > 0, topic
        # Every message of the bag, in order, with its values and stamp.
        assert got == want, (topic, len(got), len(want))
    # The series' stamps are the steps' (those of the odometry they answer).
    for topic in ('/controller/tracking_error', '/controller/disturbance_estimate',
                  '/wheel_effort_controller/commands'):
        assert {t for t, _ in expected[topic] if t <= END_NS} <= odom_stamps, topic
    assert report['/odom'] == (steps, steps)
    print('live view vs bag, messages received / in the bag:', report)

    # The layout plots channels and fields the server advertises.
    layout = json.loads((ROOT / 'config' / 'foxglove' / 'wmr_layout.json').read_text())
    for panel, cfg in layout['configById'].items():
        for path in cfg.get('paths', []):
            topic, field = path['value'].rsplit('.', 1)
            assert field in chans[topic].json_schema()['properties'], (panel, path)
        for topic in cfg.get('topics', {}):
            assert topic in chans, (panel, topic)


def test_the_viewer_refuses_an_unknown_channel_and_a_busy_port(installed_exe):
    viewer = installed_exe('viewer')
    r = subprocess.run([viewer, '--ros-args', '-p', 'channels:=[tf, nope]'],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert 'viewer.channels: unknown nope' in r.stderr
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        r = subprocess.run([viewer, '--ros-args', '-p', f'port:={port}'],
                           capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert f'viewer.port: cannot serve on 127.0.0.1:{port}' in r.stderr
    assert 'Traceback' not in r.stderr
