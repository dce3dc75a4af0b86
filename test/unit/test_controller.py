"""
Oracles for the composite DOB + ADP controller (DESIGN 6).

* the torque never leaves +-torque_limit, whatever the state, and saturation is reported;
* a non-finite measurement, reference or time gives zero torque and is counted in
  status.rejected (non-finite internal values in status.nonfinite);
* one step of tau = u_op - N^-1 d_hat + probing, saturated, recomputed with numpy from the
  DESIGN formulas (error coordinates, kappa, Mbar, critic policy, probing signal), with the
  observer fed the applied (saturated) torque;
* the ADP-without-DOB ablation has d_hat = 0 and tau = u_op + probing.
"""

import dataclasses
import math

import numpy as np
from oracles import sym_of  # weights -> symmetric P, the critic tests' oracle
import pytest

from wmr_adp_control.controllers.dob_adp import DobAdpController, probing_torque
from wmr_adp_control.controllers.factory import make_law
from wmr_adp_control.controllers.interface import Measurement
from wmr_adp_control.controllers.params import ControllerParams, ProbingParams
from wmr_adp_control.critic import CriticParams
from wmr_adp_control.observer import DisturbanceObserver
from wmr_adp_control.riccati import local_riccati_weights
from wmr_adp_control.supervisor import SupervisorParams
from wmr_adp_control.tracking import model_terms, TrackingParams
from wmr_adp_control.trajectories import reference, TrajectoryParams
from wmr_sim.geometry import wrap_angle

TRAJ = TrajectoryParams(kind='circle', speed=0.5, ramp_time_s=2.0)
TRACK = TrackingParams(lookahead=0.2, lam=1.3, e1_min=0.05)
Q = (40.0, 0, 0, 0, 0, 40.0, 0, 0, 0, 0, 4.0, 0, 0, 0, 0, 4.0)
R = (2.0, 0.3, 0.3, 1.0)             # not the identity: R^-1 must be used


def w_star():
    mt = model_terms(TRACK.lookahead, 0.0, 0.25, TRACK)
    return np.array(local_riccati_weights(mt.N, mt.K, TRACK.lam, Q, R))


def controller_params(method='dob_adp', limit=20.0, probing=ProbingParams(), weights=None,
                      **critic):
    kw = {'Q': Q, 'R': R, 'initial_weights': tuple(w_star() * 1.2 if weights is None else weights)}
    kw.update(critic)
    # The local law alone: the start-anywhere supervisor has its own tests (DESIGN 14).
    return ControllerParams(method=method, rate_hz=100.0, torque_limit=limit, tracking=TRACK,
                            observer_gain=30.0, critic=CriticParams(**kw), probing=probing,
                            supervisor=SupervisorParams(enabled=False))


def random_measurement(rng, ref, spread=0.3):
    psi = ref.theta + rng.uniform(-spread, spread)
    return Measurement(ref.x + rng.uniform(-spread, spread), ref.y + rng.uniform(-spread, spread),
                       psi, rng.uniform(0.2, 0.8), rng.uniform(-0.05, 0.05), rng.uniform(0.0, 0.5),
                       rng.uniform(0, 6), rng.uniform(0, 6))


# --------------------------------------------------------------------------------------------
# Independent numpy model of one step
# --------------------------------------------------------------------------------------------

def H(psi):
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, s], [-s, c]])


def np_x(meas, ref, tp):
    L = tp.lookahead
    T = np.array([ref.x + L * math.cos(ref.theta), ref.y + L * math.sin(ref.theta)])
    Tdot = np.array([ref.vx - L * ref.omega * math.sin(ref.theta),
                     ref.vy + L * ref.omega * math.cos(ref.theta)])
    e = H(meas.psi) @ (T - np.array([meas.x, meas.y]))
    edot = (meas.omega * np.array([e[1], -e[0]]) + H(meas.psi) @ Tdot
            - np.array([meas.chi, meas.eta_dot]))
    x1 = e - np.array([L, 0.0])
    return e, np.concatenate([x1, edot + tp.lam * x1])


def np_model(e, omega, tp):
    rb = tp.nominal
    m = rb.m_G + 2 * rb.m_W
    inertia = rb.I_G + rb.m_G * rb.a ** 2 + 2 * rb.m_W * rb.b ** 2 + 2 * rb.I_D
    k = rb.r ** 2 / (4 * rb.b ** 2)
    Mb = np.array([[k * (m * rb.b ** 2 + inertia) + rb.I_W, k * (m * rb.b ** 2 - inertia)],
                   [k * (m * rb.b ** 2 - inertia), k * (m * rb.b ** 2 + inertia) + rb.I_W]])
    e1 = max(e[0], tp.e1_min)
    kap = rb.r / (2 * rb.b) * np.array([[e[1] - rb.b, -(e[1] + rb.b)], [-e1, e1]])
    Bm = rb.a * rb.m_G * rb.r ** 2 / (2 * rb.b) * omega * np.array([[0.0, 1.0], [-1.0, 0.0]])
    N = kap @ np.linalg.inv(Mb)
    K = -N @ Bm @ np.linalg.inv(kap)
    return N, K


def np_policy(W, x, N, R):
    P = sym_of(W)
    B = np.vstack([np.zeros((2, 2)), N])
    return -np.linalg.solve(np.array(R).reshape(2, 2), B.T @ P @ x)


def np_probe(t, p):
    if p.amplitude == 0.0 or t >= p.until_s or t < 0.0:
        return np.zeros(2)
    a = p.amplitude * math.exp(-t / p.decay_s)
    w = [2 * math.pi * f * t for f in p.frequencies_hz]
    return a * np.array([sum(math.sin(wk + k) for k, wk in enumerate(w)),
                         sum(math.sin(1.3 * wk + 2 * k) for k, wk in enumerate(w))])


def saturate(tau, lim):
    return np.clip(tau, -lim, lim)


# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('method', ['dob_adp', 'adp'])
def test_composite_law_against_numpy(method):
    probing = ProbingParams(amplitude=0.4, until_s=50.0, decay_s=20.0)
    cp = controller_params(method=method, limit=3.0, probing=probing)
    ctrl = make_law(cp)
    assert isinstance(ctrl, DobAdpController)
    shadow = DisturbanceObserver(cp.observer_gain, TRACK.lam)
    rng = np.random.default_rng(1)
    dt = 1.0 / cp.rate_hz
    saturated = unsaturated = 0
    for k in range(60):
        t = 1.0 + k * dt
        ref = reference(t, TRAJ)
        meas = random_measurement(rng, ref, spread=0.3 if k % 3 else 0.05)
        W_before = np.array(ctrl.critic.W)
        tau = np.array(ctrl.step(t, meas, ref))
        e, x = np_x(meas, ref, TRACK)
        N, K = np_model(e, meas.omega, TRACK)
        u = np_policy(W_before, x, N, R)
        if method == 'dob_adp':
            d_hat = np.array(shadow.estimate(tuple(x)))
            # DESIGN 14.4: the estimate is bounded by what the actuators can produce.
            comp = np.abs(np.linalg.solve(N, d_hat)).max()
            if comp > cp.torque_limit:
                d_hat *= cp.torque_limit / comp
                shadow.d_hat[:] = list(d_hat)
        else:
            d_hat = np.zeros(2)
        raw = u - np.linalg.solve(N, d_hat) + np_probe(t, probing)
        expected = saturate(raw, cp.torque_limit)
        st = ctrl.status
        assert np.array(st.x) == pytest.approx(x, abs=1e-12)
        assert np.array(st.u_op) == pytest.approx(u, rel=1e-9, abs=1e-12)
        assert np.array(st.d_hat) == pytest.approx(d_hat, rel=1e-9, abs=1e-12)
        assert tau == pytest.approx(expected, rel=1e-9, abs=1e-12)
        assert st.saturated == bool(np.any(np.abs(raw) > cp.torque_limit))
        saturated += st.saturated
        unsaturated += not st.saturated
        assert (st.e1, st.e2) == pytest.approx(tuple(e), abs=1e-12)
        assert st.heading_error == pytest.approx(math.remainder(ref.theta - meas.psi, 2 * math.pi),
                                                 abs=1e-12)
        # The observer sees the applied (saturated) torque over the control period.
        shadow.propagate(tuple(x), tuple(K.ravel()), tuple(N.ravel()), tuple(tau), dt)
    assert saturated > 0 and unsaturated > 0
    assert ctrl.critic.W != list(w_star() * 1.2)        # it learned on the way


def test_adp_ablation_never_estimates_a_disturbance():
    ctrl = make_law(controller_params(method='adp'))
    rng = np.random.default_rng(2)
    for k in range(50):
        ref = reference(3.0 + 0.01 * k, TRAJ)
        ctrl.step(3.0 + 0.01 * k, random_measurement(rng, ref), ref)
        assert ctrl.status.d_hat == (0.0, 0.0)
        assert ctrl.observer.initialised is False


@pytest.mark.parametrize('limit', [0.5, 5.0])
def test_torque_never_exceeds_the_limit(limit):
    cp = controller_params(limit=limit, probing=ProbingParams(amplitude=3.0, until_s=1e9))
    ctrl = make_law(cp)
    rng = np.random.default_rng(3)
    for k in range(400):
        t = 0.01 * k
        ref = reference(t, TRAJ)
        # errors from tiny to metres, targets behind the robot (clamp) included
        meas = random_measurement(rng, ref, spread=[0.01, 0.3, 3.0][k % 3])
        tau = ctrl.step(t, meas, ref)
        assert all(math.isfinite(v) and abs(v) <= limit for v in tau)
    assert ctrl.status.rejected == 0 and ctrl.status.nonfinite == 0


def test_e1_clamp_is_reported():
    ctrl = make_law(controller_params())
    ref = reference(5.0, TRAJ)
    # M one metre ahead of the reference on its heading: the target is behind the axle.
    meas = Measurement(ref.x + math.cos(ref.theta), ref.y + math.sin(ref.theta), ref.theta,
                       0.5, 0.0, 0.25, 3.0, 3.0)
    tau = ctrl.step(5.0, meas, ref)
    assert ctrl.status.e1 < 0 and ctrl.status.e1_clamped
    assert all(math.isfinite(v) for v in tau)
    ctrl.step(5.01, Measurement(ref.x, ref.y, ref.theta, 0.5, 0.0, 0.25, 3.0, 3.0), ref)
    assert not ctrl.status.e1_clamped


BAD = [math.nan, math.inf, -math.inf]


@pytest.mark.parametrize('bad', BAD, ids=['nan', 'inf', '-inf'])
@pytest.mark.parametrize('field',
                         list(Measurement._fields) + ['ref.x', 'ref.omega', 'ref.alpha', 't'])
def test_non_finite_input_gives_zero_torque_and_is_counted(field, bad):
    ctrl = make_law(controller_params())
    rng = np.random.default_rng(4)
    ref = reference(4.0, TRAJ)
    good = random_measurement(rng, ref)
    ctrl.step(3.99, good, ref)                        # observer running, weights moved
    weights = list(ctrl.critic.W)
    meas, r, t = good, ref, 4.0
    if field == 't':
        t = bad
    elif field.startswith('ref.'):
        r = ref._replace(**{field[4:]: bad})
    else:
        meas = good._replace(**{field: bad})
    assert ctrl.step(t, meas, r) == (0.0, 0.0)
    assert ctrl.status.rejected == 1 and ctrl.status.steps == 2
    assert ctrl.status.tau == (0.0, 0.0)
    assert ctrl.critic.W == weights                   # nothing learned from garbage
    # The observer restarts (d_hat = 0) on the next good step.
    ctrl.step(4.01, good, ref)
    assert ctrl.status.d_hat == (0.0, 0.0)
    assert ctrl.status.rejected == 1


def test_non_finite_internal_value_gives_zero_torque_and_is_counted():
    ctrl = make_law(controller_params(weights=(1e308,) * 10, weight_bound=1e9))
    ref = reference(4.0, TRAJ)
    meas = Measurement(ref.x - 0.1, ref.y + 0.1, ref.theta, 0.5, 0.0, 0.25, 3.0, 3.0)
    assert ctrl.step(4.0, meas, ref) == (0.0, 0.0)
    assert ctrl.status.nonfinite == 1 and ctrl.status.rejected == 0


def test_probing_signal():
    p = ProbingParams(amplitude=0.7, until_s=30.0, decay_s=10.0)
    for t in np.linspace(-1.0, 40.0, 83):
        assert np.array(probing_torque(t, p)) == pytest.approx(np_probe(t, p), abs=1e-14)
    assert probing_torque(30.0, p) == (0.0, 0.0) and probing_torque(-0.1, p) == (0.0, 0.0)
    assert probing_torque(5.0, ProbingParams()) == (0.0, 0.0)


def test_set_params_keeps_weights_and_observer():
    cp = controller_params()
    ctrl = make_law(cp)
    rng = np.random.default_rng(5)
    for k in range(5):
        ref = reference(2.0 + 0.01 * k, TRAJ)
        ctrl.step(2.0 + 0.01 * k, random_measurement(rng, ref), ref)
    W, sigma = list(ctrl.critic.W), list(ctrl.observer.sigma)
    new = ControllerParams(method='dob_adp', rate_hz=50.0, torque_limit=7.0, tracking=TRACK,
                           observer_gain=10.0, critic=cp.critic)
    ctrl.set_params(new)
    assert ctrl.critic.W == W and ctrl.observer.sigma == sigma and ctrl.observer.initialised
    assert ctrl.params.torque_limit == 7.0 and ctrl.observer.gain == 10.0
    assert ctrl.dt == pytest.approx(1.0 / 50.0, rel=1e-15)
    with pytest.raises(ValueError, match='method'):
        ctrl.set_params(ControllerParams(method='adp', tracking=TRACK, critic=cp.critic))


@pytest.mark.parametrize('kw, match', [
    ({'method': 'pid2'}, 'controller.method'), ({'rate_hz': 0.0}, 'rate_hz'),
    ({'torque_limit': -1.0}, 'torque_limit'), ({'observer_gain': 0.0}, 'observer.gain')])
def test_invalid_controller_params(kw, match):
    with pytest.raises(ValueError, match=match):
        ControllerParams(**kw)


@pytest.mark.parametrize('a, expected', [(0.0, 0.0), (math.pi / 2, math.pi / 2),
                                         (3 * math.pi / 2, -math.pi / 2),
                                         (-7.0, -7.0 + 2 * math.pi), (math.pi, -math.pi)])
def test_wrap_angle(a, expected):
    assert wrap_angle(a) == pytest.approx(expected, abs=1e-12)


# --------------------------------------------------------------------------------------------
# restart (a new run: the plant restarted, or weights loaded at start-up)
# --------------------------------------------------------------------------------------------

def _drive(ctrl, rng, t0, n):
    out = []
    for k in range(n):
        t = t0 + 0.01 * k
        ref = reference(t, TRAJ)
        out.append((ctrl.step(t, random_measurement(rng, ref), ref),
                    tuple(ctrl.critic.W) if ctrl.critic is not None else ()))
    return out


@pytest.mark.parametrize('method', ['dob_adp', 'adp', 'dob_pd', 'fl_pd', 'pid', 'backstepping'])
def test_restart_is_a_fresh_controller_with_the_weights_learned_so_far(method):
    """
    After restart() the controller behaves bit for bit as one built with its current weights.

    A controller restarted is the same as one built with its current weights as initial
    weights: observer, integrators, the critic's learning state (stored-state cycle, rate scale
    after unsafe events) and the safety check's phase start afresh.
    """
    cp = controller_params(method=method, weights=w_star() * 3.0)   # unsafe events likely
    used = make_law(cp)
    _drive(used, np.random.default_rng(1), 0.0, 137)     # 137: off the safety check's phase
    counters = (used.status.steps, used.status.unsafe_events)
    if used.critic is not None:
        W = tuple(used.critic.W)
        assert W != cp.critic.initial_weights
        fresh = make_law(dataclasses.replace(
            cp, critic=dataclasses.replace(cp.critic, initial_weights=W)))
    else:
        fresh = make_law(cp)
        with pytest.raises(ValueError, match='no critic'):
            used.restart([0.0] * 10)
    used.restart()
    assert (used.status.steps, used.status.unsafe_events) == counters    # counters carry on
    a = _drive(used, np.random.default_rng(2), 0.0, 300)
    b = _drive(fresh, np.random.default_rng(2), 0.0, 300)
    assert a == b
    if used.critic is not None:
        # reset() (a data gap: the observer only) is not a restart: the run differs.
        again = make_law(cp)
        _drive(again, np.random.default_rng(1), 0.0, 137)
        again.reset()
        assert _drive(again, np.random.default_rng(2), 0.0, 300) != b


def test_restart_with_weights_sets_them_and_the_fallback():
    ctrl = DobAdpController(controller_params())
    W = tuple(w_star() * 1.1)
    ctrl.restart(W)
    assert tuple(ctrl.critic.W) == W and tuple(ctrl._safe_weights) == W
    with pytest.raises(ValueError):
        ctrl.restart([float('nan')] * 10)
    assert tuple(ctrl.critic.W) == W      # a refused restart changes nothing
