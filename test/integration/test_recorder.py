"""
The installed `recorder` executable against a publisher process (test/support/fake_graph.py).

Every message published is in the bag and deserialises; SIGINT and SIGTERM close a complete
bag; after SIGKILL, wmr_adp_control.bag.recovery recovers it up to the last flush.
"""

import os
import pathlib
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from wmr_adp_control.bag import reader as bag_reader
from wmr_adp_control.bag import storage as bag_storage
from wmr_adp_control.tools.processes import Process

import yaml

pytestmark = pytest.mark.integration

SUPPORT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'support')
STEP_TOPICS = ('/wheel_effort_controller/commands', '/odom', '/joint_states',
               '/plant/ground_truth', '/reference', '/controller/critic_weights',
               '/controller/disturbance_estimate', '/controller/tracking_error', '/clock')


class Proc(Process):
    """A child process (tools.processes.Process) whose output goes to ``log``, read by polling."""

    def __init__(self, cmd, log):
        super().__init__(pathlib.Path(log).stem, cmd, log=log)

    @property
    def lines(self):
        """Return the output lines so far (while it runs, the complete ones only)."""
        running = self.alive()
        text = self.output()
        if running and not text.endswith('\n'):
            text = text.rpartition('\n')[0]
        return text.splitlines()

    @property
    def text(self):
        return '\n'.join(self.lines)

    def wait_for(self, pattern, timeout):
        """Tell whether a line matches ``pattern`` within ``timeout`` s (or before it exits)."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            running = self.alive()
            if any(rx.search(x) for x in self.lines):
                return True
            if not running:
                return False
            time.sleep(0.05)
        return False

    def kill(self):
        self.stop(signal.SIGKILL, timeout=20)


@pytest.fixture(autouse=True)
def own_domain(private_ros_domain):
    """Every test here starts processes: each in a ROS domain of its own."""


@pytest.fixture
def recorder_exe(installed_exe):
    return installed_exe('recorder')


def start_recorder(exe, out, *params, debug=False, sim_time=True):
    cmd = [exe, '--ros-args', '-p', f'output:={out}',
           '-p', f"use_sim_time:={'true' if sim_time else 'false'}"]
    for p in params:
        cmd += ['-p', p]
    if debug:
        cmd += ['--log-level', 'recorder:=debug']
    rec = Proc(cmd, out.parent / 'recorder.log')
    assert rec.wait_for(r'recording \d+ topics', 30), rec.text
    return rec


def fake_graph(source_root, log, *args):
    return Proc([sys.executable, os.path.join(SUPPORT, 'fake_graph.py'), '--config',
                 str(source_root / 'config' / 'wmr.yaml'), *args], log)


ALL_TOPICS = STEP_TOPICS + ('/reference_path', '/diagnostics')


def run_graph(source_root, rec, tmp_path, *args):
    """Start the fake graph; let it publish once the recorder matched all its publishers."""
    go = tmp_path / 'go'
    g = fake_graph(source_root, tmp_path / 'fake_graph.log', '--go-file', str(go), *args)
    assert g.wait_for(r'^READY', 120), g.text
    for topic in ALL_TOPICS:
        assert rec.wait_for(f'matched a publisher on {topic}$', 30), rec.text
    go.touch()
    return g


def check_complete_bag(path, steps):
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    ts = bag_storage.jazzy_typestore()
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    for name, t in topics.items():
        meta = t['topic_metadata']
        assert meta['type_description_hash'] == ts.hash_rihs01(meta['type']), name
        assert meta['offered_qos_profiles'], name
    path_qos = topics['/reference_path']['topic_metadata']['offered_qos_profiles']
    assert [q['durability'] for q in path_qos] == ['transient_local']

    bag = bag_reader.read_bag(path)           # deserialises every message
    assert not bag.recovered
    for topic in STEP_TOPICS:
        assert bag.counts[topic] == steps, (topic, bag.counts)
    assert bag.counts['/reference_path'] == 1
    assert bag.counts['/diagnostics'] == steps // 100
    # Receive times are simulated time: each message of step k carries t_k.
    for t_ns, msg in bag.messages['/controller/tracking_error']:
        assert abs(t_ns - round(msg.data[0] * 1e9)) < 1000
    for t_ns, msg in bag.messages['/odom']:
        assert t_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    return bag


@pytest.mark.parametrize('storage,sig', [('sqlite3', signal.SIGINT), ('sqlite3', signal.SIGTERM),
                                         ('mcap', signal.SIGINT), ('mcap', signal.SIGTERM)])
def test_signal_closes_a_complete_bag_with_every_message(tmp_path, source_root, recorder_exe,
                                                         storage, sig):
    out = tmp_path / 'bag'
    rec = start_recorder(recorder_exe, out, f'storage:={storage}')
    g = None
    try:
        # 10x real time: 100 steps per simulated second at 1000 steps per wall second.
        g = run_graph(source_root, rec, tmp_path, '--duration', '4', '--rate', '1000')
        assert g.wait_for(r'^DONE', 120), g.text
        assert g.wait(60) == 0, g.text
        assert rec.stop(sig, timeout=20) == 0, rec.text
    finally:
        if g is not None:
            g.kill()
        rec.kill()
    assert 'dropped by the middleware: 0 (publisher sequence gaps)' in rec.text, rec.text
    check_complete_bag(out, 400)


@pytest.mark.parametrize('storage', bag_storage.STORAGES)
def test_sigkill_leaves_a_bag_recoverable_up_to_the_last_flush(tmp_path, source_root,
                                                               recorder_exe, storage):
    out = tmp_path / 'bag'
    rec = start_recorder(recorder_exe, out, f'storage:={storage}', 'flush_period_s:=0.2',
                         debug=True)
    g = None
    try:
        g = run_graph(source_root, rec, tmp_path, '--duration', '20', '--rate', '100')  # 1x
        assert g.wait_for(r'^STARTED', 120), g.text
        time.sleep(2.5)
        assert rec.wait_for(r'flushed: [1-9]\d* messages', 10), rec.text
        rec.send(signal.SIGKILL)
        rec.kill()
    finally:
        if g is not None:
            g.kill()
        rec.kill()
    flushed = [int(m.group(1)) for m in
               (re.search(r'flushed: (\d+) messages on disk', x) for x in rec.lines) if m]
    assert flushed and flushed[-1] > 0
    assert not bag_storage.bag_is_complete(out)
    bag = bag_reader.read_bag(out)
    assert bag.recovered
    total = sum(bag.counts.values())
    # Everything up to the last flush that was logged survives (a later flush may have
    # committed more before the kill); nothing is invented.
    assert total >= flushed[-1], (total, flushed[-1])
    assert total <= flushed[-1] + 0.6 * 100 * 10, (total, flushed[-1])
    ticks = np.array([m.data[0] for _t, m in bag.messages['/controller/tracking_error']])
    assert len(ticks) > 100
    np.testing.assert_allclose(ticks, 0.01 * np.arange(len(ticks)), atol=1e-9)  # no gap
    assert bag_storage.bag_is_complete(out)


def test_without_sim_time_messages_carry_their_wall_clock_reception_time(
        tmp_path, source_root, recorder_exe):
    out = tmp_path / 'bag'
    rec = start_recorder(recorder_exe, out, sim_time=False)
    g = None
    try:
        g = run_graph(source_root, rec, tmp_path, '--duration', '2', '--rate', '200')
        t0 = time.time_ns()
        assert g.wait_for(r'^DONE', 120), g.text
        t1 = time.time_ns()
        assert g.wait(60) == 0, g.text
        assert rec.stop(signal.SIGINT, timeout=20) == 0, rec.text
    finally:
        if g is not None:
            g.kill()
        rec.kill()
    bag = bag_reader.read_bag(out)
    for topic in STEP_TOPICS:
        assert bag.counts[topic] == 200, (topic, bag.counts)
    stamps = np.array([t for t, _m in bag.messages['/odom']])
    assert t0 - 2e9 <= stamps[0] and stamps[-1] <= t1 + 1e9
    assert np.all(np.diff(stamps) > 0)


def test_invalid_parameter_stops_the_recorder_naming_it(tmp_path, recorder_exe):
    r = subprocess.run([recorder_exe, '--ros-args', '-p', f"output:={tmp_path / 'b'}",
                        '-p', 'storage:=tape'], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert 'storage' in r.stderr and 'tape' in r.stderr
    (tmp_path / 'exists').mkdir()
    r = subprocess.run([recorder_exe, '--ros-args', '-p', f"output:={tmp_path / 'exists'}"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and 'output' in r.stderr
    # The recorder's parameters are a declared table, as every node's: an unknown key is refused.
    r = subprocess.run([recorder_exe, '--ros-args', '-p', f"output:={tmp_path / 'c'}",
                        '-p', 'flush_period:=2.0'], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and 'recorder.flush_period: unknown parameter' in r.stderr
    assert not (tmp_path / 'c').exists()


def test_stopped_before_any_topic_appeared_leaves_an_empty_complete_bag(tmp_path, recorder_exe):
    out = tmp_path / 'bag'
    rec = start_recorder(recorder_exe, out, "topics:=['/never_published']")
    time.sleep(0.5)
    assert rec.stop(signal.SIGINT, timeout=20) == 0, rec.text
    assert 'never published: /never_published' in rec.text
    bag = bag_reader.read_bag(out)
    assert not bag.recovered and bag.counts == {}
