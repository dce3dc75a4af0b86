"""
The installed `demo`: validation, a short run reported as simulate computes it, and Ctrl-C.

A short lockstep run's report equals simulate's metrics, and a Ctrl-C still leaves a complete
bag and no process behind. In real time the robot stands still, un-armed, until the first
command (DESIGN 8.4).
"""

import json
import math
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

from wmr_adp_control.bag import reader as bag_reader
from wmr_adp_control.bag import storage as bag_storage

import yaml

pytestmark = pytest.mark.integration

KEYS = ('rms_control_point_error_m', 'rms_position_error_m', 'max_position_error_m',
        'rms_heading_error_rad', 'critic_convergence_time_s', 'mean_abs_torque_Nm',
        'duration_s')


@pytest.fixture(autouse=True)
def own_domain(private_ros_domain):
    """Every test here starts processes: each in a ROS domain of its own."""


@pytest.fixture
def demo_exe(installed_exe):
    return installed_exe('demo')


def test_invalid_configuration_exits_2_naming_the_parameter(demo_exe, tmp_path):
    r = subprocess.run([demo_exe, '--runs', str(tmp_path / 'runs'), '--set',
                        'controller.lookahead=-1.0'], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2, r.stderr
    assert 'lookahead' in r.stderr
    r = subprocess.run([demo_exe, '--runs', str(tmp_path / 'runs'), '--config',
                        str(tmp_path / 'missing.yaml')], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and 'missing.yaml' in r.stderr
    r = subprocess.run([demo_exe, '--runs', str(tmp_path / 'runs'), '--set', 'nosuch.key=1'],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and 'nosuch' in r.stderr
    assert not (tmp_path / 'runs').exists()


def _simulate_metrics(config, engine='analytic'):
    """Return what `simulate` computes for the config (run_closed_loop + compute_metrics)."""
    from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
    from wmr_adp_control.config import load_scenario
    from wmr_adp_control.metrics import compute_metrics

    sc = load_scenario(str(config))
    out = run_closed_loop(sc, engine=engine)
    col = {n: out['log'][:, i] for i, n in enumerate(LOG_FIELDS)}
    return compute_metrics(col['t'], np.hypot(col['x1_1'], col['x1_2']), col['position_error'],
                           col['heading_error'],
                           np.column_stack([col['tau_R'], col['tau_L']]), out['weights'],
                           sc.simulation.eval_window_s, sc.simulation.convergence_tolerance)


def test_lockstep_demo_report_equals_simulate(demo_exe, install_prefix, tmp_path):
    runs = tmp_path / 'runs'
    t0 = time.monotonic()
    r = subprocess.run([demo_exe, '--runs', str(runs), '--name', 'short', '--duration', '6',
                        '--quiet'], capture_output=True, text=True, timeout=400)
    wall = time.monotonic() - t0
    assert r.returncode == 0, r.stdout + r.stderr
    run = runs / 'short'
    cfg = yaml.safe_load((run / 'config.yaml').read_text())
    assert cfg['simulation']['ros__parameters']['duration_s'] == 6.0
    assert cfg['simulation']['ros__parameters']['eval_window_s'] == [3.0, 6.0]
    assert bag_storage.bag_is_complete(run / 'bag')
    # MCAP by default, as rosbag2 since Iron: the metadata says so and the file is one.
    meta = yaml.safe_load((run / 'bag' / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['storage_identifier'] == 'mcap'
    sid, bag_file = bag_storage.storage_file(run / 'bag')
    assert sid == 'mcap' and bag_file.read_bytes()[:8] == b'\x89MCAP0\r\n'
    for name in ('recorder', 'plant', 'controller', 'trajectory'):
        assert (run / 'logs' / f'{name}.log').is_file()
    report = run / 'report'
    assert (report / 'summary.md').is_file()
    assert (report / 'fig3_path.png').is_file() and (report / 'fig8_critic_weights.png').is_file()
    got = json.loads((report / 'metrics.json').read_text())
    want = _simulate_metrics(run / 'config.yaml')
    for k in KEYS:
        assert math.isclose(got[k], want[k], rel_tol=0.01, abs_tol=1e-9), (k, got[k], want[k])
    np.testing.assert_allclose(got['critic_weights_final'], want['critic_weights_final'],
                               rtol=0.01, atol=1e-6)
    assert got['eval_window_s'] == want['eval_window_s']
    assert got['samples_in_window'] == want['samples_in_window']
    print(f'demo of 6 s simulated: {wall:.1f} s wall')


def test_composed_demo_report_equals_simulate(demo_exe, tmp_path):
    """``demo --composed``: plant, controller, trajectory in one process (DESIGN 23)."""
    runs = tmp_path / 'runs'
    r = subprocess.run([demo_exe, '--runs', str(runs), '--name', 'composed', '--duration', '6',
                        '--composed', '--quiet'], capture_output=True, text=True, timeout=400)
    assert r.returncode == 0, r.stdout + r.stderr
    run = runs / 'composed'
    assert bag_storage.bag_is_complete(run / 'bag')
    assert (run / 'logs' / 'composed.log').is_file()
    assert not (run / 'logs' / 'plant.log').exists()
    got = json.loads((run / 'report' / 'metrics.json').read_text())
    want = _simulate_metrics(run / 'config.yaml')
    for k in KEYS:
        assert math.isclose(got[k], want[k], rel_tol=0.01, abs_tol=1e-9), (k, got[k], want[k])
    assert got['samples_in_window'] == want['samples_in_window']


@pytest.mark.parametrize('composed', [False, True], ids=['processes', 'composed'])
def test_mujoco_demo_report_equals_simulate_on_mujoco(demo_exe, tmp_path, composed):
    """``demo --plant mujoco``: the node plant is plant_mujoco (DESIGN 24), alone or composed."""
    runs = tmp_path / 'runs'
    r = subprocess.run([demo_exe, '--runs', str(runs), '--name', 'mj', '--duration', '6',
                        '--plant', 'mujoco', '--quiet'] + (['--composed'] if composed else []),
                       capture_output=True, text=True, timeout=400)
    assert r.returncode == 0, r.stdout + r.stderr
    run = runs / 'mj'
    assert bag_storage.bag_is_complete(run / 'bag')
    log = run / 'logs' / ('composed.log' if composed else 'plant_mujoco.log')
    assert 'mujoco plant' in log.read_text()
    got = json.loads((run / 'report' / 'metrics.json').read_text())
    want = _simulate_metrics(run / 'config.yaml', 'mujoco')
    other = _simulate_metrics(run / 'config.yaml')
    for k in KEYS:
        assert math.isclose(got[k], want[k], rel_tol=0.01, abs_tol=1e-9), (k, got[k], want[k])
    # Not the analytic plant's run: the two plants differ (the wet strip is only analytic).
    assert not math.isclose(got['rms_position_error_m'], other['rms_position_error_m'],
                            rel_tol=0.01)


def test_ctrl_c_stops_the_graph_and_finalises_the_bag(demo_exe, install_prefix, tmp_path):
    runs = tmp_path / 'runs'
    p = subprocess.Popen([demo_exe, '--runs', str(runs), '--name', 'cc', '--duration', '300'],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(iter(p.stdout.readline, '')),
                              daemon=True)
    reader.start()
    try:
        end = time.monotonic() + 180
        while time.monotonic() < end and not any('up and running' in x for x in lines):
            assert p.poll() is None, ''.join(lines)
            time.sleep(0.1)
        time.sleep(3.0)
        p.send_signal(signal.SIGINT)
        p.wait(timeout=180)
        reader.join(timeout=10)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    out = ''.join(lines)
    assert p.returncode == 130, out
    bag = runs / 'cc' / 'bag'
    assert bag_storage.bag_is_complete(bag), out
    b = bag_reader.read_bag(bag)
    assert b.counts['/controller/tracking_error'] > 10
    # Every child was stopped (none needed escalation) and nothing is left running.
    assert 'needed SIG' not in out, out
    ps = subprocess.run(['ps', '-eo', 'args'], capture_output=True, text=True).stdout
    assert str(runs / 'cc') not in ps
    assert (runs / 'cc' / 'report' / 'metrics.json').is_file(), out


def test_realtime_demo_records_and_reports(demo_exe, install_prefix, tmp_path):
    runs = tmp_path / 'runs'
    r = subprocess.run([demo_exe, '--runs', str(runs), '--name', 'rt', '--duration', '4',
                        '--realtime', '--set', 'trajectory.speed=1', '--quiet'],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    run = runs / 'rt'
    cfg = yaml.safe_load((run / 'config.yaml').read_text())
    assert cfg['plant']['ros__parameters']['lockstep'] is False
    assert cfg['controller']['ros__parameters']['use_sim_time'] is False
    assert cfg['trajectory']['ros__parameters']['speed'] == 1.0      # typed as the double
    b = bag_reader.read_bag(run / 'bag')
    assert b.counts['/odom'] > 100 and '/clock' not in b.counts     # no /clock in real time
    # Real time on a loaded 2-core machine is not deterministic: only ask for a report.
    got = json.loads((run / 'report' / 'metrics.json').read_text())
    assert got['samples_in_window'] > 0 and got['duration_s'] > 1.0
    # Start-up: the recorder has the plant's topics before the trajectory starts, so the bag
    # holds the state before the first control step: the initial pose exactly, zero torque,
    # no disturbance (not armed); after it the disturbance acts (1 N m sinusoid).
    from wmr_adp_control.interfaces import TRACKING_ERROR_FIELDS
    from wmr_sim.interfaces import GROUND_TRUTH_FIELDS
    g = {k: i for i, k in enumerate(GROUND_TRUTH_FIELDS)}
    gt = [list(m.data) for _, m in b.messages['/plant/ground_truth']]
    first = b.messages['/controller/tracking_error'][0][1].data[TRACKING_ERROR_FIELDS.index('t')]
    before = [r for r in gt if r[g['t']] < first]
    after = [r for r in gt if r[g['t']] > first + 0.5]
    pose = tuple(cfg['plant']['ros__parameters']['initial_pose'])
    assert len(before) > 10 and after, (len(before), len(after))
    assert all((r[g['x']], r[g['y']], r[g['psi']]) == pose for r in before), before[-1]
    assert all(r[g[k]] == 0.0 for r in before for k in ('tau_R', 'tau_L', 'tau_d_R', 'tau_d_L'))
    assert any(r[g['tau_d_R']] != 0.0 for r in after)
    assert 'armed at t = ' in (run / 'logs' / 'plant.log').read_text()
