"""
``simulate --plant``: the engine is a choice of the run, and a halted run keeps its log.

A MuJoCo robot on a floor that ends 1 m ahead of it drives off the edge and falls (DESIGN
24.2): the plant halts with its reason, ``simulate`` writes the log up to there, names why on
stderr and exits 1 without metrics. A model MuJoCo refuses is a configuration error (exit 2,
nothing written).
"""
from __future__ import annotations

import numpy as np

from wmr_adp_control.closed_loop import LOG_FIELDS
from wmr_adp_control.tools.simulate import main


def _off_the_edge(out, window):
    """Run 10 s on a floor that ends 1 m ahead of M; return simulate's exit code."""
    # M starts at (0, -2.1), its front caster 0.714 m ahead; the path runs on past the edge.
    return main(['--plant', 'mujoco', '--quiet', '--duration', '10', '--out', str(out),
                 '--set', 'plant.mujoco.floor.extent=[-1.0,1.0,-3.0,3.0]',
                 '--set', 'plant.mujoco.patches.enabled=false',
                 '--set', f'simulation.eval_window_s={list(window)}'])


def test_a_robot_that_leaves_the_floor_halts_and_its_log_is_kept(tmp_path, capsys):
    out = tmp_path / 'run'
    rc = _off_the_edge(out, (5.0, 10.0))
    err = capsys.readouterr().err
    assert rc == 1, err
    assert 'fell off the floor' in err and 'no metrics' in err
    log = np.load(out / 'log.npz')['log']
    x = log[:, LOG_FIELDS.index('x')]
    assert 0.0 < len(log) < 1000       # it ended before 10 s
    assert x[-1] > 1.0 - 0.714 - 0.05   # at the edge: the front caster went over it first
    assert not (out / 'metrics.json').exists()


def test_an_inertia_mujoco_refuses_is_a_configuration_error(tmp_path, capsys):
    out = tmp_path / 'run'
    rc = main(['--plant', 'mujoco', '--quiet', '--duration', '2', '--out', str(out),
               '--set', 'plant.robot.I_D=0.01', '--set', 'simulation.eval_window_s=[1.0,2.0]'])
    err = capsys.readouterr().err
    assert rc == 2
    assert 'plant.robot.I_D' in err
    assert not out.exists()
    # The analytic plant has no such rule: the same file runs.
    assert main(['--quiet', '--duration', '2', '--out', str(out), '--set', 'plant.robot.I_D=0.01',
                 '--set', 'simulation.eval_window_s=[1.0,2.0]']) == 0
    capsys.readouterr()


def test_a_start_off_the_floor_is_a_configuration_error(tmp_path, capsys):
    out = tmp_path / 'run'
    rc = main(['--plant', 'mujoco', '--quiet', '--duration', '2', '--out', str(out),
               '--set', 'plant.initial_pose=[8.0,0.0,0.0]',
               '--set', 'plant.mujoco.floor.extent=[-5.0,5.0,-5.0,5.0]',
               '--set', 'simulation.eval_window_s=[1.0,2.0]'])
    err = capsys.readouterr().err
    assert rc == 2 and 'plant.initial_pose' in err and 'floor' in err
    assert not out.exists()


def test_a_robot_that_falls_inside_the_window_is_reported_halted(tmp_path, capsys):
    import json

    out = tmp_path / 'run'
    rc = _off_the_edge(out, (0.5, 10.0))
    err = capsys.readouterr().err
    assert rc == 1 and 'inside the evaluation window' in err
    metrics = json.loads((out / 'metrics.json').read_text())
    log = np.load(out / 'log.npz')['log']
    assert metrics['plant_halted_at_s'] == float(log[-1, 0]) < 10.0


def test_the_loop_returns_why_the_plant_halted():
    from wmr_adp_control.closed_loop import run_closed_loop
    from wmr_adp_control.config import load_scenario
    from wmr_adp_control.tools.paths import default_config

    sc = load_scenario(default_config(), ['plant.mujoco.floor.extent=[-1.0,1.0,-3.0,3.0]'])
    out = run_closed_loop(sc, 10.0, engine='mujoco')
    assert 'fell off the floor' in out['halt_reason'] and len(out['log']) < 1000
    assert run_closed_loop(sc, 0.5)['halt_reason'] == ''     # the analytic plant runs on
