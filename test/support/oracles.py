"""
Independent oracles shared by several test files: the critic's quadratic basis in numpy.

Written from DESIGN 5.1 (basis order X0X0, X0X1, X0X2, X0X3, X1X1, ... X3X3;
``V = W^T Phi(x) = x^T P x``), not from the code under test.
"""
import numpy as np


def basis(x):
    """Phi(x): x_i x_j, i <= j, order X0X0, X0X1, X0X2, X0X3, X1X1, ... X3X3."""
    return np.array([x[i] * x[j] for i in range(4) for j in range(i, 4)])


def basis_jacobian(x):
    """
    Return the Jacobian d Phi / dx (10 x 4) by central differences.

    Exact for a quadratic up to round-off.
    """
    x = np.asarray(x, float)
    return np.column_stack([(basis(x + e) - basis(x - e)) / 2.0 for e in np.eye(4)])


def weights_of(M):
    """Weights w with w^T Phi(x) = x^T M x for symmetric M."""
    M = 0.5 * (M + M.T)
    return np.array([M[i, j] if i == j else 2 * M[i, j] for i in range(4) for j in range(i, 4)])


def sym_of(w):
    """Symmetric P with x^T P x = w^T Phi(x)."""
    P = np.zeros((4, 4))
    k = 0
    for i in range(4):
        for j in range(i, 4):
            if i == j:
                P[i, i] = w[k]
            else:
                P[i, j] = P[j, i] = w[k] / 2
            k += 1
    return P
