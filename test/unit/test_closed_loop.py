"""
Closed-loop oracles on the default scenario (DESIGN 10).

The default scenario is config/wmr.yaml: a circle through a slippery, skidding patch under a
sinusoidal wheel-torque disturbance.

Over the evaluation window [60, 120] s of the 120 s run:

* control-point error RMS |x1| <= 2 mm; M position error RMS and max <= 3 cm;
* the concurrent critic's final weights within 5 % of the local W* (tracking.model_terms at the
  window means of e1, e2, omega);
* the DOB estimate follows the true lumped disturbance;
* the ADP-without-DOB ablation (controller.method=adp) is worse on the control-point RMS:
  without the DOB nothing removes the matched disturbance (which includes the reference
  feed-forward), so theory says it must be;
* two runs of the same seeded scenario give bit-identical logs.

Measured (main at d6f2126 + these tests, 500 Hz plant, 2 cores): dob_adp control-point RMS
1.76 mm (max 2.53 mm), position RMS 4.0 mm (max 11.9 mm), ||W - W*|| / ||W*|| = 0.57 %, DOB
error RMS 3.0e-3 m/s^2 against |d| RMS 0.10 m/s^2; adp control-point RMS 109 m (the robot is
lost). ~3.3 s per 120 s run. (Before the DOB fix: 1.50 mm, 3.9 mm, 0.56 %, 2.5e-3.)
"""

import numpy as np
import pytest

from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
from wmr_adp_control.config import load_scenario
from wmr_adp_control.metrics import compute_metrics
from wmr_adp_control.riccati import local_riccati_weights
from wmr_adp_control.tracking import model_terms
from wmr_adp_control.trajectories import reference

COL = {name: i for i, name in enumerate(LOG_FIELDS)}


@pytest.fixture(scope='module')
def config_path(source_root):
    return str(source_root / 'config' / 'wmr.yaml')


@pytest.fixture(scope='module')
def default_run(config_path):
    sc = load_scenario(config_path)
    return sc, run_closed_loop(sc)


@pytest.fixture(scope='module')
def adp_run(config_path):
    sc = load_scenario(config_path, ['controller.method=adp'])
    return sc, run_closed_loop(sc)


def window(sc, out):
    log = out['log']
    lo, hi = sc.simulation.eval_window_s
    t = log[:, COL['t']]
    return (t >= lo - 1e-9) & (t <= hi + 1e-9)


def rms(a):
    return float(np.sqrt(np.mean(np.square(a))))


def control_point_error(log):
    return np.hypot(log[:, COL['x1_1']], log[:, COL['x1_2']])


def test_run_covers_the_scenario(default_run):
    sc, out = default_run
    log = out['log']
    dt = 1.0 / sc.controller.params.rate_hz
    assert log.shape == (12000, len(LOG_FIELDS)) and out['weights'].shape == (12000, 10)
    assert log[:, COL['t']] == pytest.approx(np.arange(12000) * dt, abs=1e-9)
    assert np.all(np.isfinite(log))
    sel = window(sc, out)
    # The window really contains slip (the patch is crossed) and the disturbance torque.
    assert np.abs(log[sel, COL['delta_dot_R']]).max() > 0.05
    assert np.abs(log[sel, COL['eta_dot']]).max() > 0.005
    assert np.abs(log[sel, COL['tau_d_R']]).max() > 0.9
    # The torque never left the limits; the logged reference is the trajectory's.
    assert np.abs(log[:, [COL['tau_R'], COL['tau_L']]]).max() <= sc.controller.params.torque_limit
    for k in (0, 777, 6000, 11999):
        ref = reference(log[k, COL['t']], sc.trajectory.params)
        assert (log[k, COL['ref_x']], log[k, COL['ref_y']], log[k, COL['ref_theta']]) == \
            pytest.approx((ref.x, ref.y, ref.theta), abs=1e-12)


def test_tracking_error_bounds(default_run):
    sc, out = default_run
    log = out['log']
    sel = window(sc, out)
    cp = control_point_error(log)[sel]
    pos = np.hypot(log[sel, COL['ref_x']] - log[sel, COL['x']],
                   log[sel, COL['ref_y']] - log[sel, COL['y']])
    assert pos == pytest.approx(log[sel, COL['position_error']], abs=1e-12)
    assert rms(cp) <= 0.002
    assert rms(pos) <= 0.03
    assert pos.max() <= 0.03
    # metrics.compute_metrics reports the same numbers.
    m = compute_metrics(log[:, COL['t']], control_point_error(log), log[:, COL['position_error']],
                        log[:, COL['heading_error']], log[:, [COL['tau_R'], COL['tau_L']]],
                        out['weights'], sc.simulation.eval_window_s)
    assert m['rms_control_point_error_m'] == pytest.approx(rms(cp), rel=1e-12)
    assert m['rms_position_error_m'] == pytest.approx(rms(pos), rel=1e-12)
    assert m['max_position_error_m'] == pytest.approx(pos.max(), rel=1e-12)
    assert m['samples_in_window'] == int(sel.sum()) == 6000       # t = 60.00 ... 119.99


def test_critic_converges_to_the_local_riccati_weights(default_run):
    sc, out = default_run
    log = out['log']
    sel = window(sc, out)
    cp = sc.controller.params
    e1, e2, om = (float(np.mean(log[sel, COL[k]])) for k in ('e1', 'e2', 'omega'))
    assert e1 == pytest.approx(cp.tracking.lookahead, abs=0.01)          # steady tracking
    assert om == pytest.approx(0.25, abs=0.01)                           # 0.5 m/s on R = 2 m
    mt = model_terms(e1, e2, om, cp.tracking)
    W_star = np.array(local_riccati_weights(mt.N, mt.K, cp.tracking.lam, cp.critic.Q, cp.critic.R))
    W = out['weights'][-1]
    assert np.linalg.norm(W - W_star) <= 0.05 * np.linalg.norm(W_star)


def test_observer_follows_the_true_lumped_disturbance(default_run):
    """Measured: RMS(d_hat - d) = 3.0e-3 against RMS(d) = 0.10 m/s^2 (2.9 %); bound 10 %."""
    sc, out = default_run
    log = out['log']
    sel = window(sc, out)
    d = log[sel][:, [COL['d_true_1'], COL['d_true_2']]]
    d_hat = log[sel][:, [COL['d_hat_1'], COL['d_hat_2']]]
    assert rms(d) > 0.05
    assert rms(d_hat - d) <= 0.1 * rms(d)


def test_adp_without_dob_is_worse(default_run, adp_run):
    sc, out = default_run
    sc_adp, out_adp = adp_run
    assert sc_adp.controller.params.method == 'adp'
    assert np.all(out_adp['log'][:, [COL['d_hat_1'], COL['d_hat_2']]] == 0.0)
    dob = rms(control_point_error(out['log'])[window(sc, out)])
    adp = rms(control_point_error(out_adp['log'])[window(sc_adp, out_adp)])
    assert adp > 2.0 * dob


def test_runs_are_bit_identical(config_path):
    """Seeded scenario with band-limited noise on top of the default disturbance."""
    overrides = ['plant.disturbance.noise.rms=0.3', 'plant.disturbance.noise.seed=17']
    a = run_closed_loop(load_scenario(config_path, overrides), duration=8.0)
    b = run_closed_loop(load_scenario(config_path, overrides), duration=8.0)
    assert a['log'].tobytes() == b['log'].tobytes()
    assert a['weights'].tobytes() == b['weights'].tobytes()
    c = run_closed_loop(load_scenario(config_path, ['plant.disturbance.noise.rms=0.3',
                                                    'plant.disturbance.noise.seed=18']),
                        duration=8.0)
    assert not np.array_equal(a['log'], c['log'])            # the seed matters
