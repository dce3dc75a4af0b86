"""
report on bags written directly (no ROS graph) from the offline closed loop.

test/support/fake_graph.py builds, per control step, the messages the graph publishes; here
they are serialized and written with wmr_adp_control.bag.writer (stamps = simulated time), so
the report must give exactly the metrics that compute_metrics gives on the closed-loop log.
"""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from wmr_adp_control.bag import reader as bag_reader  # noqa: E402
from wmr_adp_control.bag import writer as bag_writer
from wmr_adp_control.config import load_scenario  # noqa: E402
from wmr_adp_control.metrics import compute_metrics  # noqa: E402
from wmr_adp_control.tools.report.cli import write_report  # noqa: E402
from wmr_adp_control.tools.report.data import extract  # noqa: E402
from wmr_adp_control.tools.report.figures import FIGURES  # noqa: E402
from wmr_adp_control.tools.report.summary import DESIGN_METRIC_KEYS  # noqa: E402

import yaml

DURATION = 8.0
WINDOW = [4.0, 8.0]


def _config(tmp_path, source_root):
    raw = yaml.safe_load((source_root / 'config' / 'wmr.yaml').read_text())
    raw['simulation']['ros__parameters'].update(duration_s=DURATION, eval_window_s=WINDOW)
    path = tmp_path / 'config.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


def write_bag(path, sc, namespace='', ground_truth=True, drop_commands=()):
    """Write a bag of what the graph publishes from the closed loop; return the loop's log."""
    import fake_graph
    from rclpy.serialization import serialize_message

    ref_path, frames, log = fake_graph.build_frames(sc, DURATION, ground_truth)
    names = {}
    for key, (name, cls) in fake_graph.TOPICS.items():
        full = name if name.startswith('/') else f'{namespace}/{name}'
        names[key] = (full, f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}")
    with bag_writer.BagWriter(path) as w:
        for key, (topic, msgtype) in names.items():
            if key != 'gt' or ground_truth:
                w.add_topic(topic, msgtype)
        w.write(names['reference_path'][0], 0, serialize_message(ref_path))
        for k, frame in enumerate(frames):
            t_ns = int(round(log['t'][k] * 1e9))
            for key, msg in frame:
                if key == 'commands' and k in drop_commands:
                    continue
                w.write(names[key][0], t_ns, serialize_message(msg))
    return log


@pytest.fixture(scope='module')
def scenario_and_bag(tmp_path_factory, source_root):
    d = tmp_path_factory.mktemp('report')
    cfg = _config(d, source_root)
    sc = load_scenario(str(cfg))
    log = write_bag(d / 'bag', sc)
    return d, cfg, sc, log


def _log_metrics(log, window):
    return compute_metrics(log['t'], log['cpe'], log['pe'], log['he'],
                           np.column_stack([log['tau_R'], log['tau_L']]), log['W'], window)


def _same(a, b, rel):
    for key in DESIGN_METRIC_KEYS:
        x, y = a[key], b[key]
        if isinstance(x, list):
            np.testing.assert_allclose(x, y, rtol=rel, atol=1e-12, err_msg=key)
        elif x is None or y is None:
            assert x == y, key
        else:
            assert math.isclose(x, y, rel_tol=rel, abs_tol=1e-12), (key, x, y)


def test_report_writes_figures_metrics_and_summary(scenario_and_bag):
    d, cfg, _sc, log = scenario_and_bag
    out = d / 'out'
    m = write_report(d / 'bag', out)          # config.yaml found next to the bag
    for name in FIGURES:
        png = out / name
        assert png.is_file(), name
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    metrics = json.loads((out / 'metrics.json').read_text())
    assert set(DESIGN_METRIC_KEYS) <= set(metrics)
    assert metrics['eval_window_s'] == WINDOW
    assert len(metrics['critic_weights_final']) == 10
    assert metrics == json.loads(json.dumps(m))
    summary = (out / 'summary.md').read_text()
    for name in FIGURES:
        assert f']({name})' in summary
    assert '| `rms_control_point_error_m` |' in summary
    assert str(cfg) in summary
    # The patch of the default scenario, W* and the true disturbance were all available.
    assert 'critic_local_wstar' in metrics and metrics['rms_d_hat_error'] is not None


def test_report_metrics_equal_those_of_the_closed_loop_log(scenario_and_bag):
    d, cfg, sc, log = scenario_and_bag
    m = write_report(d / 'bag', d / 'out2', config=str(cfg))
    _same(m, _log_metrics(log, WINDOW), 1e-12)


def test_true_disturbance_from_ground_truth_matches_the_closed_loop(scenario_and_bag):
    d, _cfg, sc, log = scenario_and_bag
    run = extract(bag_reader.read_bag(d / 'bag'), sc)
    np.testing.assert_allclose(run.d_true[:, 0], log['d1'], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(run.d_true[:, 1], log['d2'], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(run.d_hat[:, 0], log['dh1'], atol=1e-12)
    assert run.patch == ((1.0, 3.0), (-1.0, 1.0))
    assert run.w_star is not None and run.w_star.shape == (10,)


def test_until_crops_a_run_that_went_on_longer(scenario_and_bag):
    d, cfg, sc, log = scenario_and_bag
    m = write_report(d / 'bag', d / 'out3', config=str(cfg), eval_window=(2.0, 6.0),
                     until=6.0)
    sel = log['t'] < 6.0 - 1e-9
    cut = {k: v[sel] for k, v in log.items()}
    _same(m, _log_metrics(cut, (2.0, 6.0)), 1e-12)


def test_namespaced_bag_without_ground_truth(tmp_path, source_root):
    cfg = _config(tmp_path, source_root)
    sc = load_scenario(str(cfg))
    log = write_bag(tmp_path / 'bag', sc, namespace='/robot1', ground_truth=False)
    out = tmp_path / 'out'
    m = write_report(tmp_path / 'bag', out, config=str(cfg))
    _same(m, _log_metrics(log, WINDOW), 1e-12)
    summary = (out / 'summary.md').read_text()
    assert 'plant/ground_truth missing' in summary
    assert '/robot1/odom' in summary
    assert (out / 'fig9_disturbance.png').is_file()   # the estimate alone


@pytest.mark.parametrize('ground_truth', [True, False])
def test_commands_missing_some_steps(tmp_path, source_root, ground_truth):
    """
    Commands not one per control step.

    The plant's ground truth gives the applied torque exactly; without it the command received
    last before each instant is held.
    """
    cfg = _config(tmp_path, source_root)
    sc = load_scenario(str(cfg))
    log = write_bag(tmp_path / 'bag', sc, ground_truth=ground_truth,
                    drop_commands={100, 101, 500})
    run = extract(bag_reader.read_bag(tmp_path / 'bag'), sc)
    tau = np.column_stack([log['tau_R'], log['tau_L']])
    if ground_truth:
        assert any('taken from plant/ground_truth' in n for n in run.notes)
        np.testing.assert_array_equal(run.tau, tau)
    else:
        assert any('matched by receive time' in n for n in run.notes)
        ok = np.ones(len(tau), bool)
        ok[[100, 101, 500]] = False
        np.testing.assert_array_equal(run.tau[ok], tau[ok])
        np.testing.assert_array_equal(run.tau[100], tau[99])   # held from the step before


def test_report_cli_exit_codes(tmp_path, source_root, scenario_and_bag):
    d, cfg, _sc, _log = scenario_and_bag
    env = dict(os.environ, PYTHONPATH=str(source_root) + os.pathsep
               + os.environ.get('PYTHONPATH', ''))
    run = [sys.executable, '-m', 'wmr_adp_control.tools.report']
    r = subprocess.run(run + [str(tmp_path / 'nope'), '--out', str(tmp_path / 'o')],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 1 and 'no such bag' in r.stderr
    bad = tmp_path / 'bad.yaml'
    bad.write_text('controller:\n  ros__parameters:\n    lookahead: -1.0\n')
    r = subprocess.run(run + [str(d / 'bag'), '--out', str(tmp_path / 'o'), '--config', str(bad)],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2 and 'lookahead' in r.stderr
    r = subprocess.run(run + [str(d / 'bag'), '--out', str(tmp_path / 'o'), '--eval-window',
                              '100', '200'], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 1 and 'evaluation window' in r.stderr
