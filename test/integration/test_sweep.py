"""
The installed ``sweep`` (DESIGN 21): a run's result depends on the seed and its index only.

The same ``runs`` with one local worker, two, and a Dask ``LocalCluster`` on loopback; one
run's metrics equal those of ``simulate`` given that run's overrides (what ran is what was
drawn). No test asserts on wall-clock time.
"""
import json
import os
import subprocess

import pytest
import yaml

pytestmark = pytest.mark.integration

RUNS, DURATION, SEED = 4, 2.0, 3
METHODS = ('dob_adp', 'pid')


@pytest.fixture(scope='module')
def sweep_file(install_prefix):
    path = install_prefix / 'share' / 'wmr_adp_control' / 'config' / 'sweep.yaml'
    assert path.is_file(), path
    return str(path)


def _sweep(exe, sweep_file, out, *extra):
    cmd = [exe, '--config', sweep_file, '--runs', str(RUNS), '--duration', str(DURATION),
           '--seed', str(SEED), '--methods', *METHODS, '--out', str(out), *extra]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(out / 'sweep.json', encoding='utf-8') as fh:
        return json.load(fh), proc


@pytest.fixture(scope='module')
def one_worker(installed_exe, sweep_file, tmp_path_factory):
    out = tmp_path_factory.mktemp('sweep_j1')
    data, proc = _sweep(installed_exe('sweep'), sweep_file, out, '--jobs', '1')
    return out, data, proc


def test_the_outputs_are_written(one_worker):
    out, data, proc = one_worker
    for name in ('sweep.json', 'sweep.md', 'error_cdf.png', 'error_vs_params.png'):
        assert (out / name).stat().st_size > 0, name
    assert not [p for p in os.listdir(out) if p.startswith('.sweep-partial')]
    runs = data['runs']
    assert [(r['index'], r['method']) for r in runs] == [
        (i, m) for i in range(RUNS) for m in METHODS]
    assert set(data['summary']) == set(METHODS)
    for m, s in data['summary'].items():
        mine = [r for r in runs if r['method'] == m]
        assert s['n'] == RUNS
        assert s['failure_rate'] == sum(r['failure']['failed'] for r in mine) / RUNS
        errs = sorted(r['metrics']['rms_control_point_error_m'] for r in mine)
        assert s['rms_control_point_error_m']['max'] == errs[-1]
    assert 'ETA' in proc.stderr and f'{len(runs)}/{len(runs)} done' in proc.stderr
    # The draws differ between indices; the methods of one index share theirs.
    assert runs[0]['params'] == runs[1]['params'] != runs[2]['params']


def test_two_workers_give_the_same_runs(one_worker, installed_exe, sweep_file, tmp_path):
    data, _ = _sweep(installed_exe('sweep'), sweep_file, tmp_path, '--jobs', '2')
    assert data['runs'] == one_worker[1]['runs']


def test_a_dask_cluster_gives_the_same_runs(one_worker, installed_exe, sweep_file, tmp_path):
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host='127.0.0.1', dashboard_address=None) as cluster:
        data, _ = _sweep(installed_exe('sweep'), sweep_file, tmp_path,
                         '--scheduler', cluster.scheduler_address)
    assert data['runs'] == one_worker[1]['runs']
    assert data['executor'].startswith('scheduler tcp://127.0.0.1')


def test_a_run_is_what_simulate_gives_for_its_overrides(one_worker, installed_exe, tmp_path):
    _, data, _ = one_worker
    run = data['runs'][3]         # index 1, pid: not the first draw nor the default method
    cmd = [installed_exe('simulate'), '--config', data['scenario'], '--duration', str(DURATION),
           '--quiet', '--out', str(tmp_path)]
    for o in run['overrides']:
        cmd += ['--set', o]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(tmp_path / 'metrics.json', encoding='utf-8') as fh:
        simulated = json.load(fh)
    mine = {k: v for k, v in run['metrics'].items() if k != 'longest_saturation_s'}
    assert mine == {k: simulated[k] for k in mine}
    with open(tmp_path / 'config.yaml', encoding='utf-8') as fh:
        ran = yaml.safe_load(fh)['plant']['ros__parameters']
    drawn = 10.0 * (1.0 + run['params']['body_mass'])
    assert ran['robot.m_G'] == drawn
    assert ran['sensors.seed'] == run['params']['sensor_seed']


def test_a_bad_sweep_file_exits_2_and_writes_nothing(installed_exe, sweep_file, tmp_path):
    with open(sweep_file, encoding='utf-8') as fh:
        doc = yaml.safe_load(fh)
    doc['sweep']['parameters']['body_mass']['relative'] = 2.0
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(doc), encoding='utf-8')
    out = tmp_path / 'out'
    proc = subprocess.run([installed_exe('sweep'), '--config', str(bad), '--runs', '2',
                           '--duration', '1', '--seed', '0', '--out', str(out)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert 'sweep.parameters.body_mass.relative' in proc.stderr
    assert not out.exists()


def test_a_mujoco_run_is_what_simulate_mujoco_gives(installed_exe, sweep_file, tmp_path):
    # Two runs on the MuJoCo plant (DESIGN 24): the second equals simulate --plant mujoco
    # with its overrides, and the drawn floor is the one that ran.
    cmd = [installed_exe('sweep'), '--config', sweep_file, '--runs', '2', '--duration',
           str(DURATION), '--seed', str(SEED), '--plant', 'mujoco', '--jobs', '1', '--out',
           str(tmp_path / 'sweep')]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(tmp_path / 'sweep' / 'sweep.json', encoding='utf-8') as fh:
        data = json.load(fh)
    assert data['plant'] == 'mujoco'
    assert 'on the mujoco plant' in (tmp_path / 'sweep' / 'sweep.md').read_text()
    run = data['runs'][1]
    assert 'floor_mu' in run['params'] and 'patch_slip' not in run['params']
    assert not any(o.startswith('plant.slip.') for o in run['overrides'])
    cmd = [installed_exe('simulate'), '--config', data['scenario'], '--duration', str(DURATION),
           '--plant', 'mujoco', '--quiet', '--out', str(tmp_path / 'sim')]
    for o in run['overrides']:
        cmd += ['--set', o]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(tmp_path / 'sim' / 'metrics.json', encoding='utf-8') as fh:
        simulated = json.load(fh)
    assert simulated['plant'] == 'mujoco'
    mine = {k: v for k, v in run['metrics'].items() if k != 'longest_saturation_s'}
    assert mine == {k: simulated[k] for k in mine}
    with open(tmp_path / 'sim' / 'config.yaml', encoding='utf-8') as fh:
        ran = yaml.safe_load(fh)['plant']['ros__parameters']
    assert ran['mujoco.floor.mu'] == run['params']['floor_mu']
    assert ran['mujoco.patches.rectangles'][4] == run['params']['patch_mu']
    assert ran['mujoco.patches.rectangles'][0] == 1.0 + run['params']['mj_patch_shift_x']
