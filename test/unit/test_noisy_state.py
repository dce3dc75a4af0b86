"""
The controller on noisy measurements (DESIGN 4.4, 13, 15).

* The wheel-spin guard on a robot that rolls without slip, measured with white noise: the
  share of steps on which it reports a spin setting in, with the noise margin, is within the
  Gaussian tail bound of 4.5 sigma (no more than a few in 10^4); without the margin it is that
  of a 1.4-sigma test (more than 5 %).
* The closed loop of ``circle_sensors`` (the default scenario with noise at scale 1 on odom
  and the encoders, its 60-120 s window): the Kalman form of the observer cuts the RMS torque
  change per step at least fivefold against the lag observer on the same seeded noise, and
  the mean torque with it.
* Robustness (DESIGN 4.4): on ``circle_lateral_skid`` at noise scale 3 the default (d a
  random walk) keeps the local law in charge (no fall-back), below the torque limit, within
  1 cm; the variant with a slope state (``q_d = 0.05``, ``q_r = 3``, better on the default
  scenario) loses the local region there: the reason it is not the default.
"""

import math
import random

import numpy as np
import pytest

from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.factory import make_controller
from wmr_adp_control.tools.simulate import log_metrics
from wmr_adp_control.traction import TractionGuard, TractionParams

R, B, I_W = 0.15, 0.3, 0.1
DT = 0.01
SIG_W, SIG_CHI, SIG_OMEGA = 0.05, 0.01, 0.01


def _false_onsets(margin_sigmas: float, steps: int = 20000) -> float:
    g = TractionGuard(TractionParams(noise_sigmas=margin_sigmas), R, B, I_W)
    g.set_noise(SIG_CHI ** 2, SIG_OMEGA ** 2, SIG_W ** 2)
    rng = random.Random(7)
    chi, omega = 0.5, 0.25
    w_R, w_L = (chi + B * omega) / R, (chi - B * omega) / R
    hits = 0
    for _ in range(steps):
        m = (w_R + rng.gauss(0, SIG_W), w_L + rng.gauss(0, SIG_W), chi + rng.gauss(0, SIG_CHI),
             omega + rng.gauss(0, SIG_OMEGA))
        # A slip already past onset_slip, as on a wet patch at the kinematic ratio 0.1.
        m = (m[0] / 0.9, m[1] / 0.9, m[2], m[3])
        hits += g.spinning(*m)
        g.limit(*m, 0.0, 0.0, DT)
    return hits / steps


def test_guard_margin_keeps_noise_from_looking_like_a_spin():
    with_margin = _false_onsets(4.5)
    without = _false_onsets(0.0)
    print(f'false onsets per step: {with_margin:.2e} with the 4.5 sigma margin, '
          f'{without:.2e} without')
    # Per step two wheels, each a one-sided test of a difference at >= 4.5 sigma.
    assert with_margin <= 2 * 0.5 * math.erfc(4.5 / math.sqrt(2)) * 10 + 1e-4
    assert without > 0.05


@pytest.fixture(scope='module')
def noisy_runs(source_root):
    path = str(source_root / 'config' / 'scenarios' / 'circle_sensors.yaml')
    out = {}
    for observer in ('true', 'false'):
        sc = load_scenario(path, [f'controller.observer.kalman.enabled={observer}'])
        out[observer] = log_metrics(sc, run_closed_loop(sc))
    return out


def test_kalman_observer_cuts_chatter(noisy_runs):
    k, lag = noisy_runs['true'], noisy_runs['false']
    print({n: (round(m['rms_control_point_error_m'] * 1e3, 3),
               round(m['rms_torque_change_per_step_Nm'], 3)) for n, m in noisy_runs.items()})
    assert k['rms_torque_change_per_step_Nm'] * 5 <= lag['rms_torque_change_per_step_Nm']
    assert k['mean_abs_torque_Nm'] < lag['mean_abs_torque_Nm']


def _skid_run(source_root, extra):
    path = str(source_root / 'config' / 'scenarios' / 'circle_lateral_skid.yaml')
    sc = load_scenario(path, ['plant.sensors.noise_scale=3', 'controller.encoder_speed_sigma=0.15',
                              'simulation.duration_s=60.0',
                              'simulation.eval_window_s=[30.0, 60.0]'] + extra)
    ctrl = make_controller(sc.controller.params)
    out = run_closed_loop(sc, controller=ctrl)
    m = log_metrics(sc, out)
    peak = float(np.max(np.abs(out['log'][:, [LOG_FIELDS.index('tau_R'),
                                              LOG_FIELDS.index('tau_L')]])))
    return m, ctrl.status.fallbacks, peak


def test_random_walk_disturbance_is_robust_where_the_slope_model_is_not(source_root):
    m, fallbacks, peak = _skid_run(source_root, [])
    print(f"random walk: {m['rms_control_point_error_m'] * 1e3:.2f} mm, {fallbacks} fall-backs, "
          f'peak {peak:.2f} N m')
    assert fallbacks == 0
    assert peak < 20.0
    assert m['rms_control_point_error_m'] < 0.01
    m, fallbacks, peak = _skid_run(source_root, ['controller.observer.kalman.disturbance_psd=0.05',
                                                 'controller.observer.kalman.'
                                                 'disturbance_rate_psd=3.0'])
    print(f"slope model: {m['rms_control_point_error_m'] * 1e3:.2f} mm, {fallbacks} fall-backs")
    assert fallbacks > 0
