"""
Benchmarks: the numpy reference as an oracle of the DOB + ADP step, and smoke runs of `bench`.

No test asserts on wall-clock time (DESIGN 11: benchmarks print numbers, they are not timed tests).
"""
import json
import math
import os

import numpy as np
import pytest

from wmr_adp_control.controllers.factory import make_controller
from wmr_adp_control.reference_numpy import basis, basis_jacobian, NumpyDobAdp
from wmr_adp_control.tools.bench import cli, common, driver, ros_graph

SCENARIO = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'scenarios',
                        'circle_combined.yaml')

# The gradient law from zero weights barely moves in a few hundred steps; start it near W* so
# that u_op, the regressor and the stabilising term are all exercised.
GRADIENT_START = 'controller.critic.initial_weights=[8, 0, 6, 0, 9, 0, 12, 5, 0, 27]'


def _close(a, b, tol=1e-12):
    """Return the largest elementwise |a - b| / max(1, |b|) (the callers compare it to 1e-12)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


# (case, overrides): the default concurrent law; the gradient law; and a cost (R = 0.1 I) under
# which the concurrent law runs unstable at alpha 4, so the safety supervisor restores weights.
CASES = {
    'concurrent': ['controller.critic.update_law=concurrent'],
    'gradient': ['controller.critic.update_law=gradient', GRADIENT_START],
    'supervised': ['controller.critic.update_law=concurrent',
                   'controller.critic.R=[0.1, 0, 0, 0.1]'],
}


@pytest.fixture(scope='module', params=sorted(CASES))
def replay(request):
    rep = common.record_replay(SCENARIO, 4.0, CASES[request.param])
    return request.param, rep


def test_basis_jacobian_is_the_derivative_of_the_basis():
    rng = np.random.default_rng(3)
    x, v = rng.normal(size=4), rng.normal(size=4)
    eps = 1e-6
    fd = (basis(x + eps * v) - basis(x - eps * v)) / (2 * eps)
    np.testing.assert_allclose(basis_jacobian(x) @ v, fd, rtol=1e-8, atol=1e-10)


def test_numpy_reference_matches_the_controller(replay):
    case, rep = replay
    cp = rep['scenario'].controller.params
    fast, ref = make_controller(cp), NumpyDobAdp(cp)
    rows = rep['rows']
    assert len(rows) >= 300
    worst = {'tau': 0.0, 'W': 0.0, 'd_hat': 0.0}
    moved = 0.0
    W0 = np.array(cp.critic.initial_weights)
    for t, meas, r, _ in rows:
        ta = fast.step(t, meas, r)
        tb = ref.step(t, meas, r)
        worst['tau'] = max(worst['tau'], _close(ta, tb))
        worst['W'] = max(worst['W'], _close(fast.critic.W, ref.W))
        worst['d_hat'] = max(worst['d_hat'], _close(fast.status.d_hat, ref.d_hat))
        moved = max(moved, float(np.max(np.abs(ref.W - W0))))
    assert all(v <= 1e-12 for v in worst.values()), worst
    assert fast.status.unsafe_events == ref.unsafe_events
    if case == 'supervised':
        assert ref.unsafe_events > 0 and ref.rate_scale < 1.0
    # The comparison means something: the weights learned and the observer saw a disturbance.
    assert moved > 0.01
    assert np.max(np.abs(ref.d_hat)) > 1e-3
    # And the oracle can fail: a perturbed reference (different gain) disagrees.
    other = NumpyDobAdp(cp)
    other.ld = cp.observer_gain * 1.01
    diffs = [abs(other.step(t, m, r)[0] - fast_t[0]) for (t, m, r, fast_t) in rows[:100]]
    assert max(diffs) > 1e-6


def test_numpy_reference_guards_like_the_controller(replay):
    """A non-finite measurement mid-run: both give zero torque, reset the observer, agree after."""
    _, rep = replay
    cp = rep['scenario'].controller.params
    fast, ref = make_controller(cp), NumpyDobAdp(cp)
    rows = rep['rows'][:200]
    for k, (t, meas, r, _) in enumerate(rows):
        if k == 100:
            meas = meas._replace(chi=math.nan)
        ta, tb = fast.step(t, meas, r), ref.step(t, meas, r)
        if k == 100:
            assert ta == (0.0, 0.0) and tb == (0.0, 0.0)
        assert _close(ta, tb) <= 1e-12
    assert fast.status.rejected == ref.rejected == 1


def test_accuracy_smoke(tmp_path):
    out = tmp_path / 'bench'
    rc = cli.main(['--out', str(out), 'accuracy', '--scenarios', 'circle_nominal',
                   '--methods', 'dob_adp', 'pid', '--duration', '3', '--plants', 'analytic',
                   '--jobs', '2'])
    assert rc == 0
    data = json.loads((out / 'accuracy.json').read_text())
    assert data['scenarios'] == ['circle_nominal']
    assert data['plants'] == ['analytic'] and list(data['by_plant']) == ['analytic']
    assert {(r['scenario'], r['method']) for r in data['runs']} == {
        ('circle_nominal', 'dob_adp'), ('circle_nominal', 'pid')}
    for r in data['runs']:
        assert r['completed']
        assert r['eval_window_s'] == [1.5, 3.0]
        for key in ('rms_control_point_error_m', 'max_control_point_error_m',
                    'rms_position_error_m', 'max_position_error_m', 'rms_heading_error_rad',
                    'mean_abs_torque_Nm'):
            assert math.isfinite(r[key]) and r[key] >= 0.0, key
    assert data['ratios_rms_control_point']['circle_nominal']['pid'] > 0.0
    md = (out / 'accuracy.md').read_text()
    assert '| scenario | dob_adp | pid |' in md
    assert '| circle_nominal |' in md


def test_accuracy_has_a_mujoco_column(tmp_path):
    # Both plants (the default): a result per scenario x method x plant. The top-level keys
    # stay the analytic plant's (the consumers of accuracy.json before there were plants).
    out = tmp_path / 'bench'
    rc = cli.main(['--out', str(out), 'accuracy', '--scenarios', 'circle_*_mismatch',
                   '--methods', 'dob_adp', 'pid', '--duration', '3', '--jobs', '2'])
    assert rc == 0
    data = json.loads((out / 'accuracy.json').read_text())
    assert data['plants'] == ['analytic', 'mujoco'] and data['plant'] == 'analytic'
    by = data['by_plant']
    assert data['runs'] == by['analytic']['runs']
    assert data['ratios_rms_control_point'] == by['analytic']['ratios_rms_control_point']
    assert {r['plant'] for r in data['runs']} == {'analytic'}
    mj = by['mujoco']['runs']
    assert [(r['scenario'], r['method']) for r in mj] == [
        (r['scenario'], r['method']) for r in data['runs']] == [
        ('circle_payload_mismatch', 'dob_adp'), ('circle_payload_mismatch', 'pid')]
    for a, m in zip(data['runs'], mj):
        assert m['plant'] == 'mujoco' and m['completed'] and not m.get('refused')
        assert set(m) - set(a) == {'mujoco_floor'}           # the same metric keys
        assert m['mujoco_floor'] == {'mu': 0.9, 'patches': [[1.0, 3.0, -1.0, 1.0, 0.03]]}
        assert m['eval_window_s'] == [1.5, 3.0]
        for key in ('rms_control_point_error_m', 'max_control_point_error_m', 'cost_J'):
            assert math.isfinite(m[key]) and m[key] >= 0.0, key
        assert m['rms_control_point_error_m'] != a['rms_control_point_error_m']
    assert by['mujoco']['ratios_rms_control_point']['circle_payload_mismatch']['pid'] > 0.0
    md = (out / 'accuracy.md').read_text()
    assert '| scenario | dob_adp | dob_adp (mujoco) | pid | pid (mujoco) |' in md
    assert 'runs, on MuJoCo, the MuJoCo floor of its file' in md
    assert 'floor mu 0.9, patches: mu 0.03 on x 1 to 3 m, y -1 to 1 m' in md


def test_accuracy_keeps_a_run_the_plant_refuses(tmp_path):
    # A chassis whose roll and pitch inertias cannot carry its vertical one (I_G 4 + payload
    # 1.2 against 2 x (1.0 + 0.6)): MuJoCo refuses the model, the analytic plant (which has no
    # such axes) runs it; the MuJoCo cell says so and the other plant's results stand.
    src = open(os.path.join(os.path.dirname(SCENARIO), 'circle_payload_mismatch.yaml'),
               encoding='utf-8').read()
    heavy = tmp_path / 'heavy_payload.yaml'
    line = '    payload: {mass: 3.0, inertia: 1.2}\n'
    assert line in src
    heavy.write_text(src.replace(line, line + '    mujoco: {body_inertia: [1.0, 1.0]}\n'),
                     encoding='utf-8')
    out = tmp_path / 'bench'
    rc = cli.main(['--out', str(out), 'accuracy', '--scenarios', str(heavy), '--methods', 'pid',
                   '--duration', '2', '--jobs', '1'])
    assert rc == 0
    data = json.loads((out / 'accuracy.json').read_text())
    (a,), (m,) = data['runs'], data['by_plant']['mujoco']['runs']
    assert a['completed'] and not a.get('refused')
    assert not m['completed'] and m['rms_control_point_error_m'] is None
    assert m['refused'].startswith('plant.mujoco.body_inertia')
    assert data['by_plant']['mujoco']['refused'] == ['heavy_payload/pid']
    md = (out / 'accuracy.md').read_text()
    assert '| heavy_payload |' in md and '| refused |' in md


def test_accuracy_rejects_an_unknown_scenario(tmp_path):
    with pytest.raises(SystemExit):
        cli.main(['--out', str(tmp_path), 'accuracy', '--scenarios', 'no_such_scenario'])


def test_compute_smoke(tmp_path):
    rc = cli.main(['--out', str(tmp_path), 'compute', '--steps', '200', '--replay', '2',
                   '--warmup', '20', '--rounds', '2'])
    assert rc == 0
    data = json.loads((tmp_path / 'compute.json').read_text())
    res = data['results_us']
    for key in ('dob_adp', 'pid', 'backstepping', 'oracle', 'numpy_reference'):
        assert res[key]['steps'] == 200
        for q in ('p50', 'p99', 'mean'):
            assert res[key][q] > 0.0
        assert res[key]['p50'] <= res[key]['p99']
    assert all(v > 0.0 for v in data['ratio_numpy_over_scalar_p50'].values())
    assert 'p50 [us]' in (tmp_path / 'compute.md').read_text()


def test_sim_smoke(tmp_path):
    rc = cli.main(['--out', str(tmp_path), 'sim', '--duration', '1', '--rates', '100',
                   '--repeat', '1', '--e2e-duration', '1', '--e2e-repeat', '1',
                   '--prototype-duration', '0.5'])
    assert rc == 0
    data = json.loads((tmp_path / 'sim.json').read_text())
    rates = {r['integration_rate_hz']: r for r in data['runs']}
    assert set(rates) == {100.0, 1000.0}        # the 1 kHz reference is always run
    assert rates[1000.0]['max_path_difference_to_1khz_m'] == 0.0
    # 100 Hz RK4 against 1 kHz on the default scenario: round-off-level, not zero (2e-10 m
    # over 120 s; one second here).
    assert 0.0 < rates[100.0]['max_path_difference_to_1khz_m'] < 1e-8
    assert data['end_to_end'][0]['real_time_factor'] > 0.0
    assert data['prototype']['real_time_factor'] > 0.0
    assert data['components_us_per_call']['plant_period_compiled'] > 0.0


def test_percentiles():
    p = common.percentiles(list(range(1, 101)))
    assert (p['p50'], p['p90'], p['p99'], p['max']) == (50, 90, 99, 100)


def test_ros_without_nodes_is_a_clean_skip(tmp_path, monkeypatch):
    monkeypatch.setattr(ros_graph, 'nodes_available', lambda: (False, 'test'))
    monkeypatch.setattr(ros_graph, 'ping_pong', lambda n, env, timeout_s=30.0: {
        'round_trips': n, 'rtt_us': {'p50': 1.0, 'p99': 2.0}, 'round_trips_per_s': 1.0})
    assert cli.main(['--out', str(tmp_path), 'ros', '--pings', '10']) == 0
    data = json.loads((tmp_path / 'ros.json').read_text())
    assert data['skipped'] == 'nodes not available'


def test_cpu_per_step_interpolates_the_samples_over_the_steps_seen():
    # CPU samples every 0.2 s at 1 s of CPU per wall second; 100 steps of 10 ms in 0.5 s.
    cpu = [(int(i * 0.2e9), i * 0.2) for i in range(6)]
    clock = [(int(0.3e9 + k * 5e6), 0, k * 0.01) for k in range(101)]
    assert abs(ros_graph.cpu_per_step(cpu, clock, 0.01) - 5000.0) < 1e-6
    assert ros_graph.cpu_per_step(cpu[2:], clock, 0.01) is None    # samples start too late
    assert ros_graph.cpu_per_step([], clock, 0.01) is None


def test_lockstep_statistics_pairs_states_with_the_next_command():
    ms = 1_000_000
    # (source, received, stamp): states every 10 ms of wall time, 10 ms of sim time
    odom = [(k * 10 * ms, k * 10 * ms + 100_000, 0.01 * k) for k in range(4)]
    cmds = [(2 * ms, 2 * ms + 300_000), (12 * ms, 12 * ms + 500_000), (35 * ms, 35 * ms + 100_000)]
    clock = [(0, 0, 0.0), (30 * ms, 30 * ms, 0.03)]
    s = ros_graph.lockstep_statistics(odom, cmds, clock, 0.01)
    assert s['states_without_command'] == 1          # the state at 20 ms
    assert s['round_trip_us']['p50'] == pytest.approx(2500.0)   # of 2300, 2500, 5100
    assert s['round_trip_us']['max'] == pytest.approx(5100.0)
    assert s['controller_turnaround_us']['min'] == pytest.approx(2000.0)
    assert s['real_time_factor'] == pytest.approx(1.0)
    assert s['step_wall_us']['p50'] == pytest.approx(10000.0)


def test_driver_statistics_latency_answers_and_deadline_misses():
    ms = 1_000_000
    states = [t * ms for t in (0, 10, 20, 40, 50, 60)]     # the driver late once (20 -> 40)
    # (mark, received, source): state 10 answered twice, 50 never, one watchdog zero
    cmds = [(0, 1 * ms, ms // 2), (10 * ms, 12 * ms, 11 * ms), (10 * ms, 13 * ms, 12 * ms),
            (20 * ms, 21 * ms, 20 * ms + ms // 2), (None, 35 * ms, 35 * ms),
            (40 * ms, 41 * ms, 40 * ms + ms // 2), (60 * ms, 61 * ms, 60 * ms + ms // 2)]
    s = driver.driver_statistics(states, cmds, 0.01, 0.01)
    assert (s['answered'], s['answered_twice'], s['unmarked_commands']) == (5, 1, 1)
    assert s['driver_deadline_misses'] == 1
    assert s['controller_deadline_misses'] == 2      # 20 -> 40 and 40 -> 60 ms
    assert s['latency_us']['max'] == pytest.approx(3000.0)
    assert s['latency_us']['p50'] == pytest.approx(1000.0)     # 1, 2, 3, 1, 1, 1 ms


@pytest.mark.integration
def test_ping_pong_between_two_processes():
    pytest.importorskip('rclpy')
    res = ros_graph.ping_pong(50, ros_graph.ros_environment(), timeout_s=30.0)
    assert res['round_trips'] == 50
    assert res['rtt_us']['p50'] > 0.0


@pytest.mark.integration
def test_ros_real_time_runs_against_the_driver(tmp_path, install_prefix):
    """
    A short ``bench ros``: the driver runs at both rates get every answer once (DESIGN 22).

    Counts only: each run saw states and marked answers, none answered twice; no figure is
    checked against time.
    """
    pytest.importorskip('rclpy')
    ok, why = ros_graph.nodes_available()
    if not ok:
        pytest.skip(why)
    assert cli.main(['--out', str(tmp_path), 'ros', '--duration', '1', '--realtime-duration',
                     '3', '--pings', '20']) == 0
    data = json.loads((tmp_path / 'ros.json').read_text())
    runs = data['realtime']
    assert [(r['rate_hz'], r['driver_hz']) for r in runs] == [(100.0, 97.0), (500.0, 500.0)]
    for r in runs:
        assert r['states'] > 0 and r['answered'] > 0, r
        assert r['answered_twice'] == 0 and r['latency_us'] is not None, r
    assert 'real time 500 Hz, driver 500 Hz' in (tmp_path / 'ros.md').read_text()
