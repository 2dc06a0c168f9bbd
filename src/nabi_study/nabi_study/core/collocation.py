"""The integral form of orthogonal collocation (section 6.5, eqs 6.17-6.24).

On each mesh interval of a phase, with N collocation points t_1..t_N (Legendre-Gauss-Radau, the
last at the interval's end, as GPOPS-II uses), the Lagrange polynomials of the points (eq 6.19)
interpolate the state derivatives (eq 6.20) and their integrals give the integration matrix

    A_ji = integral_{t_0}^{t_j} L_i(tau) d tau,                      (eq 6.22)
    x(t_j) = x(t_0) + sum_i A_ji f_i,  i.e. X_N = X_0 + A F(X_N).    (eqs 6.23, 6.24)

Its last row holds the quadrature weights over the interval. Here on the unit interval; an
interval of length h scales A by h.
"""
from __future__ import annotations

import numpy as np
from numpy.polynomial import polynomial as P


def radau_points(degree: int) -> np.ndarray:
    """The `degree` Legendre-Gauss-Radau points on (0, 1], the last one 1 (flipped LGR)."""
    if degree < 1:
        raise ValueError(f"radau_points: degree must be >= 1, got {degree}")
    if degree == 1:
        return np.array([1.0])
    # Roots of P_{N-1}(s) + P_N(s) on [-1, 1) include -1; flip to (-1, 1] then map to (0, 1].
    legendre = np.polynomial.legendre
    coefficients = np.zeros(degree + 1)
    coefficients[degree - 1] = 1.0
    coefficients[degree] = 1.0
    roots = np.sort(legendre.legroots(coefficients))
    return np.sort((1.0 - roots) / 2.0)


def integration_matrix(points: np.ndarray) -> np.ndarray:
    """A (N x N) of eq 6.22 for collocation points `points` on (0, 1], t_0 = 0."""
    points = np.asarray(points, dtype=float)
    n = len(points)
    A = np.zeros((n, n))
    for i in range(n):
        basis = np.array([1.0])  # L_i, eq 6.19, as power-series coefficients
        for j in range(n):
            if j != i:
                basis = P.polymul(basis, np.array([-points[j], 1.0]) / (points[i] - points[j]))
        antiderivative = P.polyint(basis)
        A[:, i] = P.polyval(points, antiderivative) - P.polyval(0.0, antiderivative)
    return A
