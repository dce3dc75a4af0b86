"""The sweep's failure definition and summary (DESIGN 21), on hand-made runs."""
import numpy as np
import pytest
from wmr_adp_control.closed_loop import LOG_FIELDS
from wmr_adp_control.tools.sweep.draws import FailureBounds
from wmr_adp_control.tools.sweep.runner import classify, longest_saturation_s
from wmr_adp_control.tools.sweep.summary import summarise

BOUNDS = FailureBounds(rms_control_point_error_m=0.05, saturation_s=1.0, divergence_error_m=2.0)


def _log(tau_r, tau_l):
    log = np.zeros((len(tau_r), len(LOG_FIELDS)))
    log[:, LOG_FIELDS.index('tau_R')] = tau_r
    log[:, LOG_FIELDS.index('tau_L')] = tau_l
    return log


def test_longest_saturation_is_the_longest_stretch_at_the_limit():
    n = 400
    r, left = np.zeros(n), np.zeros(n)
    r[10:60] = 20.0                 # 50 steps
    left[55:170] = -20.0            # joins: 10..169 = 160 steps with one wheel at the limit
    r[300:390] = 19.999             # below the limit: not saturated
    assert longest_saturation_s(_log(r, left), 20.0, 0.01) == pytest.approx(1.6)
    assert longest_saturation_s(_log(np.zeros(n), np.zeros(n)), 20.0, 0.01) == 0.0


@pytest.mark.parametrize('metrics, completed, reasons', [
    ({'rms_control_point_error_m': 0.01, 'max_control_point_error_m': 0.02,
      'longest_saturation_s': 0.5}, True, []),
    ({'rms_control_point_error_m': 0.06, 'max_control_point_error_m': 0.1,
      'longest_saturation_s': 0.0}, True, ['error_bound']),
    ({'rms_control_point_error_m': 0.01, 'max_control_point_error_m': 0.02,
      'longest_saturation_s': 1.01}, True, ['saturated']),
    ({'rms_control_point_error_m': 0.9, 'max_control_point_error_m': 2.5,
      'longest_saturation_s': 3.0}, True, ['diverged', 'saturated', 'error_bound']),
    ({'rms_control_point_error_m': 0.01, 'max_control_point_error_m': 0.02,
      'longest_saturation_s': 0.0}, False, ['diverged']),
    ({'rms_control_point_error_m': None, 'max_control_point_error_m': None,
      'longest_saturation_s': 0.0}, True, ['diverged']),
    (None, False, ['diverged']),
])
def test_failure_reasons(metrics, completed, reasons):
    assert classify(metrics, completed, BOUNDS) == {'failed': bool(reasons), 'reasons': reasons}


def test_summary_percentiles_and_failure_rate():
    runs = []
    for i, e in enumerate([0.001 * k for k in range(1, 21)]):       # 1..20 mm
        failed = e > 0.0185
        metrics = {'rms_control_point_error_m': e, 'max_control_point_error_m': 2 * e}
        runs.append({'index': i, 'method': 'dob_adp', 'metrics': metrics,
                     'failure': {'failed': failed, 'reasons': ['error_bound'] if failed else []}})
    runs.append({'index': 20, 'method': 'dob_adp', 'metrics': None,
                 'failure': {'failed': True, 'reasons': ['diverged']}})
    s = summarise(runs, ['dob_adp'])['dob_adp']
    assert (s['n'], s['failures']) == (21, 3)
    assert s['failure_rate'] == pytest.approx(3 / 21)
    assert s['reasons'] == {'diverged': 1, 'saturated': 0, 'error_bound': 2}
    rms = s['rms_control_point_error_m']
    assert rms['n'] == 20
    assert rms['p50'] == pytest.approx(0.010)       # nearest rank: the 10th of 20
    assert rms['p95'] == pytest.approx(0.019)       # the 19th
    assert rms['max'] == pytest.approx(0.020)
    assert s['max_control_point_error_m']['max'] == pytest.approx(0.040)
