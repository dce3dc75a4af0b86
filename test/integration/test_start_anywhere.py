"""
Start anywhere (DESIGN 14): DOB + ADP converges to the nominal error from 200 seeded starts.

On each of two paths, in the time and with the torque the issue allows.

Each start is within 3 m of the path, at any heading, with a forward speed up to 1 m/s and a
yaw rate up to 1 rad/s (``start_grid.start_states``). The oracle of convergence is the same
controller's run from the scenario's own start: after the transient the error must be that
run's error (RMS |x1| over 40-60 s within 10 %), which holds only if the state has reached the
path, the observer tracks the disturbance and the critic has learned the same weights. The
critic's final weights are checked against the Riccati solution W* (DESIGN 5.5), computed by
scipy independently of the learning law. The plant integrates at 100 Hz (DESIGN 2.5: 2e-10 m
from 500 Hz on the default scenario) to keep the 400 runs in about 4 minutes on two cores.
"""
import multiprocessing as mp

import numpy as np
import pytest

from wmr_adp_control.tools.bench.start import DURATION, OVERRIDES, paths, WINDOW
from wmr_adp_control.tools.bench.start_grid import (classify, nominal_rms, run_start,
                                                    start_states)

N_STARTS = 200


def _job(args):
    path, start = args
    return run_start(path, 'dob_adp', start, DURATION, WINDOW, OVERRIDES)


@pytest.fixture(scope='module', params=sorted(paths()))
def grid(request):
    path = paths()[request.param]
    starts = start_states(path, N_STARTS, seed=15)
    with mp.get_context('spawn').Pool(2) as pool:
        results = pool.map(_job, [(path, s) for s in starts], chunksize=4)
    nominal = nominal_rms(path, 'dob_adp', DURATION, WINDOW, OVERRIDES)
    return request.param, nominal, results


def test_every_start_converges_to_the_nominal_error(grid):
    name, nominal, results = grid
    assert len(results) >= 200
    outcome = [classify(r, nominal) for r in results]
    bad = [(o, r['start'], r['rms_m']) for o, r in zip(outcome, results) if o != 'converged']
    assert not bad, (name, nominal, bad[:5])


def test_time_to_converge_and_the_torque_limit(grid):
    name, _, results = grid
    t = np.array([r['t_converge_s'] for r in results])
    p50, p95 = np.percentile(t, [50, 95])
    figures = (name, float(p50), float(p95), float(t.max()))
    assert p95 <= 15.0, figures
    assert np.isfinite(t).all(), figures
    at_limit = max(r['at_limit_s'] for r in results)
    assert at_limit <= 2.0, (name, at_limit)


def test_the_critic_ends_at_the_riccati_weights_in_every_run(grid):
    name, _, results = grid
    err = [r['weight_error'] for r in results]
    assert None not in err
    assert max(err) <= 0.05, (name, max(err))
