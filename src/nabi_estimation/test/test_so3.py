"""SO(3) helpers (so3.py): exp/log, the right Jacobian, quaternion conversions."""
import math

import numpy as np
import pytest

from nabi_estimation.core.so3 import (exp_flat, exp_jr_flat, exp_so3, log_so3, matrix_to_quat_xyzw,
                                      quat_xyzw_to_matrix, right_jacobian, skew)


@pytest.mark.parametrize("angle", [0.0, 1e-7, 0.3, 2.0, math.pi - 1e-4, math.pi])
def test_exp_log_round_trip(angle):
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    phi = angle * axis
    R = exp_so3(phi)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    back = log_so3(R)
    if angle < math.pi:
        np.testing.assert_allclose(back, phi, atol=1e-9)
    else:  # at pi the axis sign is arbitrary
        np.testing.assert_allclose(exp_so3(back), R, atol=1e-9)
    np.testing.assert_allclose(np.array(exp_flat(*phi)).reshape(3, 3), R, atol=1e-15)


def test_skew_is_the_cross_product():
    a, b = np.array([1.0, -2.0, 0.5]), np.array([0.3, 0.7, -1.1])
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b))


@pytest.mark.parametrize("phi", [[1e-9, 0, 0], [0.2, -0.1, 0.4], [1.5, 0.5, -1.0]])
def test_right_jacobian_by_finite_differences(phi):
    phi = np.array(phi, dtype=float)
    Jr = right_jacobian(phi)
    eps = 1e-6
    for j in range(3):
        d = np.zeros(3)
        d[j] = eps
        col = log_so3(exp_so3(phi).T @ exp_so3(phi + d)) / eps
        np.testing.assert_allclose(col, Jr[:, j], atol=1e-5)
    np.testing.assert_allclose(np.array(exp_jr_flat(*phi)[1]).reshape(3, 3), Jr)


def test_quaternion_round_trip_and_convention():
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q = q if q[3] >= 0 else -q
        np.testing.assert_allclose(matrix_to_quat_xyzw(quat_xyzw_to_matrix(q)), q, atol=1e-12)
    # (x, y, z, w) of 90 deg about z maps x to y
    s = math.sqrt(0.5)
    np.testing.assert_allclose(quat_xyzw_to_matrix([0, 0, s, s]) @ [1, 0, 0], [0, 1, 0],
                               atol=1e-12)
    with pytest.raises(ValueError):
        quat_xyzw_to_matrix([0, 0, 0, 0])
