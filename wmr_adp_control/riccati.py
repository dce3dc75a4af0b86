"""
The critic's correctness anchor: the Riccati weights of the frozen tracking model (DESIGN 5.5).

For the tracking model frozen at K, N (steady tracking) the HJB solution in the quadratic basis
is the CARE solution ``P``; :func:`local_riccati_weights` maps it onto the critic's basis (W*).
Evaluation only (the tools, the tests): scipy is not needed by the controller itself.
"""
from __future__ import annotations

from typing import Sequence, Tuple

import numpy as np
from scipy.linalg import solve_continuous_are

from wmr_adp_control.controllers.params import ControllerParams
from wmr_adp_control.critic import matrix_to_weights, tracking_drift
from wmr_adp_control.tracking import model_terms

__all__ = ['riccati_weights', 'local_riccati_weights', 'wstar_at']


def riccati_weights(A, B, Q, R) -> Tuple[float, ...]:
    """Critic weights of the LTI optimum: CARE solution P mapped to the basis."""
    return matrix_to_weights(solve_continuous_are(np.asarray(A, float), np.asarray(B, float),
                                                  np.asarray(Q, float), np.asarray(R, float)))


def local_riccati_weights(N: Sequence[float], K: Sequence[float], lam: float,
                          Q: Sequence[float], R: Sequence[float]) -> Tuple[float, ...]:
    """W* of DESIGN 5: the Riccati weights of the tracking model frozen at K, N."""
    A = np.asarray(tracking_drift(K, lam)).reshape(4, 4)
    B = np.vstack([np.zeros((2, 2)), np.asarray(N, float).reshape(2, 2)])
    return riccati_weights(A, B, np.asarray(Q, float).reshape(4, 4), np.asarray(R,
                                                                                float).reshape(2,
                                                                                               2))


def wstar_at(cp: ControllerParams, e1: float, e2: float, omega: float) -> Tuple[float, ...]:
    """
    Return W* of the controller's tracking model frozen at ``e1``, ``e2`` [m], ``omega`` [rad/s].

    The metrics take it at the evaluation-window means of the run.
    """
    mt = model_terms(e1, e2, omega, cp.tracking)
    return local_riccati_weights(mt.N, mt.K, cp.tracking.lam, cp.critic.Q, cp.critic.R)
