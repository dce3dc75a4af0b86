"""Unit tests of the baseline controllers (DESIGN 7) and of the common controller contract."""
import math

import numpy as np
import pytest

from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.factory import make_controller
from wmr_adp_control.controllers.interface import Measurement
from wmr_adp_control.controllers.params import ControllerParams, METHODS
from wmr_adp_control.supervisor import SupervisorParams
from wmr_adp_control.tracking import model_terms, tracking_state
from wmr_adp_control.trajectories import Reference

F = list(LOG_FIELDS)
STILL = Reference(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _params(method, **kw):
    """Parameters of the method's own law: the start-anywhere supervisor off (DESIGN 14)."""
    return ControllerParams(method=method, supervisor=SupervisorParams(enabled=False), **kw)


@pytest.mark.parametrize('method', METHODS)
def test_every_method_saturates_and_guards(method):
    rng = np.random.default_rng(3)
    ctrl = make_controller(ControllerParams(method=method, torque_limit=2.0))   # supervised
    for k in range(300):
        meas = Measurement(*rng.normal(0, 2, 3), *rng.normal(0, 1, 3), *rng.normal(0, 20, 2))
        ref = Reference(*rng.normal(0, 2, 9))
        tau = ctrl.step(0.01 * k, meas, ref)
        assert all(math.isfinite(v) and abs(v) <= 2.0 for v in tau)
    rejected = ctrl.status.rejected
    assert ctrl.step(3.0, Measurement(float('nan'), 0, 0, 0, 0, 0, 0, 0), STILL) == (0.0, 0.0)
    assert ctrl.step(3.01, Measurement(0, 0, 0, 0, 0, 0, 0, 0),
                     STILL._replace(vx=float('inf'))) == (0.0, 0.0)
    assert ctrl.status.rejected == rejected + 2


def test_pid_longitudinal_error_gives_common_torque():
    """
    A target straight ahead of the control point gives the same PID torque on both wheels.

    Target point straight ahead of the control point, all at rest: x1 = (dx, 0), x1_dot = 0,
    so the first step is kp dx + ki dt dx on both wheels (DESIGN 7: PID on the control-point
    error).
    """
    p = _params('pid')
    g, dx = p.baseline, 0.05
    tau = make_controller(p).step(0.0, Measurement(0, 0, 0, 0, 0, 0, 0, 0), STILL._replace(x=dx))
    expected = g.pid_kp[0] * dx + g.pid_ki[0] * dx / p.rate_hz
    assert tau == pytest.approx((expected, expected), rel=1e-12)


def test_pid_lateral_error_gives_differential_torque():
    """Target to the left of the control point: turn left, tau_R = -tau_L > 0."""
    p = _params('pid')
    g, dy = p.baseline, 0.04
    tau = make_controller(p).step(0.0, Measurement(0, 0, 0, 0, 0, 0, 0, 0), STILL._replace(y=dy))
    expected = g.pid_kp[1] * dy + g.pid_ki[1] * dy / p.rate_hz
    assert tau == pytest.approx((expected, -expected), rel=1e-9)


def test_backstepping_on_the_reference_with_matched_wheels_applies_no_torque():
    p = _params('backstepping')
    n = p.tracking.nominal
    v, w = 0.5, 0.25
    ref = Reference(1.0, 2.0, 0.3, v * math.cos(0.3), v * math.sin(0.3), w, 0.0, 0.0, 0.0)
    meas = Measurement(1.0, 2.0, 0.3, v, 0.0, w, (v + n.b * w) / n.r, (v - n.b * w) / n.r)
    assert make_controller(p).step(0.0, meas, ref) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_backstepping_wheel_loop_is_pi_on_the_speed_error():
    p = _params('backstepping')
    g, n = p.baseline, p.tracking.nominal
    v = 0.5
    ref = Reference(0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, 0.0, 0.0)
    deficit = 0.7
    meas = Measurement(0.0, 0.0, 0.0, v, 0.0, 0.0, v / n.r - deficit, v / n.r)
    tau = make_controller(p).step(0.0, meas, ref)
    assert tau == pytest.approx((g.wheel_kp * deficit + g.wheel_ki * deficit / p.rate_hz, 0.0),
                                abs=1e-12)


@pytest.mark.parametrize('method', ['fl_pd', 'dob_pd'])
def test_feedback_linearising_pd_imposes_the_linear_closed_loop(method):
    """N tau = -K (x2 - lambda x1) - k1 x1 - k2 x2 (first step: d_hat = 0), with numpy."""
    p = _params(method, torque_limit=1e6)
    g, tp = p.baseline, p.tracking
    ref = Reference(0.1, 0.05, 0.2, 0.4, 0.1, 0.3, 0.0, 0.0, 0.0)
    meas = Measurement(-0.15, 0.02, 0.1, 0.35, 0.01, 0.2, 2.0, 2.5)
    tau = np.array(make_controller(p).step(0.0, meas, ref))
    ts = tracking_state(meas.x, meas.y, meas.psi, meas.chi, meas.eta_dot, meas.omega, ref, tp)
    mt = model_terms(ts.e1, ts.e2, meas.omega, tp)
    x = np.array(ts.x)
    K, N = np.array(mt.K).reshape(2, 2), np.array(mt.N).reshape(2, 2)
    y = x[2:] - tp.lam * x[:2]
    np.testing.assert_allclose(N @ tau, -K @ y - g.pd_k1 * x[:2] - g.pd_k2 * x[2:],
                               rtol=1e-10, atol=1e-12)


@pytest.fixture(scope='module')
def short_runs(source_root):
    out = {}
    for scenario in ('circle_nominal', 'circle_combined'):
        for method in ('pid', 'backstepping', 'fl_pd', 'dob_pd'):
            sc = load_scenario(str(source_root / 'config' / 'scenarios' / f'{scenario}.yaml'),
                               [f'controller.method={method}'])
            log = run_closed_loop(sc, 30.0)['log']
            sel = log[:, F.index('t')] >= 20.0
            cp = np.hypot(log[sel, F.index('x1_1')], log[sel, F.index('x1_2')])
            out[scenario, method] = float(np.sqrt(np.mean(cp ** 2)))
    return out


@pytest.mark.parametrize('method', ['pid', 'backstepping', 'fl_pd', 'dob_pd'])
def test_baselines_track_the_nominal_circle(short_runs, method):
    """
    Each baseline is a working tracker: control-point RMS over [20, 30] s below 2 cm.

    Measured: at most 1 mm on the nominal circle.
    """
    assert short_runs['circle_nominal', method] < 0.02


def test_the_observer_helps_the_pd_where_theory_says(short_runs):
    """
    Under the combined disturbance DOB + PD beats the same PD without the observer by 5x.

    Under the combined slip, payload and torque disturbance the matched d is what the DOB
    removes: DOB + PD must beat the same PD without it (RMS below 0.2 times; measured 0.71 mm
    against 33 mm).
    """
    assert short_runs['circle_combined', 'dob_pd'] < 0.2 * short_runs['circle_combined', 'fl_pd']
