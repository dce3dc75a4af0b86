"""
``plant_mujoco`` in the ROS graph: the lockstep graph is ``simulate --plant mujoco`` (DESIGN 24).

The installed ``plant_mujoco``, ``controller`` and ``trajectory`` run as separate processes
over DDS on localhost; the offline run is the installed ``simulate --plant mujoco`` on the same
parameter file, as a process of its own. The physics engine is deterministic, so the graph's
ground truth (pose, torque) must equal the offline log at every step, through the crossing of
the ice patch (mu 0.03) that the default scenario puts on the circle from about 5 s on.
"""
from __future__ import annotations

import signal
import subprocess

from nodes_harness import data as _data, no_traceback as _no_traceback, params as _params
import numpy as np
import pytest

pytestmark = pytest.mark.integration

DURATION = 12.0          # s: the first lap's patch crossing (about 5.3-9.6 s) included
TOLERANCE = 1e-9         # m, rad, N m: the same engine on the same inputs
START_TIMEOUT = 30.0     # s: process start + discovery on a loaded 2-core machine


def test_lockstep_graph_with_plant_mujoco_equals_simulate(launcher, probe, config_file,
                                                          installed_exe, tmp_path):
    from std_msgs.msg import Float64MultiArray

    from wmr_adp_control.closed_loop import LOG_FIELDS
    from wmr_sim.interfaces import GROUND_TRUTH_FIELDS

    gt, gt_sub = probe.subscribe(Float64MultiArray, '/plant/ground_truth', _data,
                                 transient_local=True)
    plant = launcher.start('plant_mujoco', *_params(config_file))
    ctrl = launcher.start('controller', *_params(config_file))
    assert probe.spin_until(lambda: gt_sub.get_publisher_count() > 0, START_TIMEOUT), \
        plant.output() + ctrl.output()
    traj = launcher.start('trajectory', *_params(config_file))
    last_t = DURATION - 0.01 - 1e-9
    assert probe.spin_until(lambda: bool(gt) and gt[-1][1][0] >= last_t, 240.0), \
        f'lockstep run did not reach t = {DURATION} s:\n{plant.output()[-2000:]}'
    assert 'mujoco plant' in plant.output(), plant.output()[-2000:]

    out = tmp_path / 'sim'
    r = subprocess.run([installed_exe('simulate'), '--config', str(config_file), '--plant',
                        'mujoco', '--duration', str(DURATION), '--set',
                        f'simulation.eval_window_s=[{DURATION / 2},{DURATION}]', '--quiet',
                        '--out', str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    offline = np.load(out / 'log.npz')['log']
    f = {name: i for i, name in enumerate(LOG_FIELDS)}
    g = {name: i for i, name in enumerate(GROUND_TRUTH_FIELDS)}
    rows = {round(row[g['t']], 6): row for _, row in gt}
    missing = [t for t in offline[:, f['t']] if round(t, 6) not in rows]
    assert not missing, f'{len(missing)} steps without ground truth, first at t = {missing[0]}'
    keys = ('x', 'y', 'psi', 'w_R', 'w_L', 'tau_R', 'tau_L', 'delta_dot_R', 'delta_dot_L')
    logged = ('x', 'y', 'psi', None, None, 'tau_R', 'tau_L', 'delta_dot_R', 'delta_dot_L')
    graph = np.array([[rows[round(t, 6)][g[k]] for k in keys] for t in offline[:, f['t']]])
    for j, (k, lk) in enumerate(zip(keys, logged)):
        if lk is None:
            continue
        diff = np.abs(graph[:, j] - offline[:, f[lk]]).max()
        print(f'max |{k} graph - offline| = {diff:.3g}')
        assert diff <= TOLERANCE, (k, diff)
    # The run crossed the ice: the wheels slipped there (the comparison covers real slip).
    on_ice = (offline[:, f['x']] > 1.0) & (np.abs(offline[:, f['y']]) < 1.0)
    assert on_ice.sum() > 100
    assert np.abs(offline[on_ice][:, [f['delta_dot_R'], f['delta_dot_L']]]).max() > 1e-4

    assert plant.stop(signal.SIGTERM) == 0, plant.stderr()
    assert traj.stop(signal.SIGINT) == 0, traj.stderr()
    assert ctrl.stop(signal.SIGINT) == 0, ctrl.stderr()
    _no_traceback(plant, traj, ctrl)


def test_plant_mujoco_in_real_time_tracks_and_stops_cleanly(launcher, probe, config_file):
    """
    Real time (wall clock, no /clock): plant_mujoco steps the engine at ``publish_rate_hz``.

    The event-driven controller (DESIGN 22) closes the loop over DDS; after the 10 cm start
    offset the control-point error falls to millimetres (the analytic plant's real-time runs:
    1.7-2.4 mm, README), the odometry is stamped every 10 ms (100 Hz), and SIGINT ends the plant
    with exit code 0.
    """
    import math

    from nav_msgs.msg import Odometry
    from std_msgs.msg import Float64MultiArray

    from wmr_adp_control.interfaces import TRACKING_ERROR_FIELDS

    wall = ['-p', 'use_sim_time:=false']
    e = {name: i for i, name in enumerate(TRACKING_ERROR_FIELDS)}
    te, _ = probe.subscribe(Float64MultiArray, '/controller/tracking_error', _data,
                            reliable=False)
    odom, _ = probe.subscribe(Odometry, '/odom',
                              lambda m: m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                              reliable=False)
    plant = launcher.start('plant_mujoco', *_params(config_file), '-p', 'lockstep:=false')
    ctrl = launcher.start('controller', *_params(config_file), '-p', 'lockstep:=false', *wall)
    assert probe.spin_until(lambda: len(odom) > 10, START_TIMEOUT), plant.output()[-2000:]
    traj = launcher.start('trajectory', *_params(config_file), *wall)
    # Stamps are wall-clock times: count from the first tracking error.
    assert probe.spin_until(lambda: bool(te) and te[-1][1][e['t']] - te[0][1][e['t']] >= 12.0,
                            90.0), ctrl.output()[-2000:]
    t_first = te[0][1][e['t']]
    late = [math.hypot(r[e['x1_1']], r[e['x1_2']]) for _, r in te
            if r[e['t']] - t_first >= 8.0]
    rms = math.sqrt(sum(v * v for v in late) / len(late))
    print(f'real time, plant_mujoco: RMS |x1| over 8-12 s = {rms * 1e3:.2f} mm '
          f'({len(late)} samples)')
    assert rms < 0.01
    # The plant's publishing period from its own stamps (a sample the best-effort probe
    # missed widens one gap, not the median).
    stamps = sorted({st for _, st in odom})
    gaps = np.diff(stamps[-200:])
    period = float(np.median(gaps))
    print(f'odom: median stamp period {period * 1e3:.1f} ms over {len(gaps)} gaps')
    assert abs(period - 0.01) < 0.003
    assert 'mujoco plant' in plant.output() and 'real time' in plant.output()
    assert plant.stop(signal.SIGINT) == 0, plant.stderr()
    assert traj.stop(signal.SIGINT) == 0, traj.stderr()
    assert ctrl.stop(signal.SIGINT) == 0, ctrl.stderr()
    _no_traceback(plant, traj, ctrl)
