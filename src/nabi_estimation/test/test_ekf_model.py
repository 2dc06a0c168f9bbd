"""The EKF's model (ekf_model.py) against its hot path (ekf_predict.py, ekf_update.py): the reference
Jacobians are the ones the filter computes, and the reference prediction the one it runs."""
import numpy as np
import pytest

from nabi_estimation.core import ekf_model
from nabi_estimation.core.ekf import EkfConfig, LegImuEkf
from nabi_estimation.core.ekf_model import (ERR_BW, ERR_PHI, ERR_V, EkfState, boxminus,
                                            propagate_nominal)
from nabi_estimation.core.so3 import exp_so3

POINT_FOOT = EkfConfig(foot_radius_m=0.0)


def random_state(rng) -> EkfState:
    return EkfState(rng.normal(size=3), rng.normal(size=3), exp_so3(rng.normal(size=3)),
                    rng.normal(size=(2, 3)), 0.1 * rng.normal(size=3), 0.1 * rng.normal(size=3))


@pytest.fixture
def ekf(kinematics, q_stand):
    f = LegImuEkf(kinematics, POINT_FOOT)
    f.initialize(0.0, q_stand, (True, True), [0, 0, 0, 1], position_m=[0, 0, 0.72])
    return f


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_hot_paths_transition_jacobian_is_the_models(ekf, seed):
    rng = np.random.default_rng(seed)
    state = random_state(rng)
    ekf.set_state(state)
    dt, gyro, accel = 0.0025 * (1 + seed), rng.normal(size=3), rng.normal(size=3) + [0, 0, 9.81]
    F = ekf_model.transition_jacobian(state, dt, gyro, accel)
    np.testing.assert_allclose(ekf.transition_jacobian(dt, gyro, accel), F, rtol=0, atol=1e-13)
    assert np.abs(F[ERR_V, ERR_PHI]).max() > 1e-3 and np.abs(F[ERR_PHI, ERR_BW]).max() > 1e-4


@pytest.mark.parametrize("legs", [(0,), (1,), (0, 1)])
def test_the_hot_paths_measurement_jacobian_is_the_models(ekf, legs):
    state = random_state(np.random.default_rng(10 + len(legs)))
    ekf.set_state(state)
    np.testing.assert_allclose(ekf.measurement_jacobian(legs),
                               ekf_model.foot_measurement_jacobian(state, legs), rtol=0,
                               atol=1e-13)


def test_the_hot_paths_prediction_is_the_models(ekf):
    rng = np.random.default_rng(4)
    state = random_state(rng)
    ekf.set_state(state)
    dt, gyro, accel = 0.0025, rng.normal(size=3), rng.normal(size=3) + [0, 0, 9.81]
    ekf.predict(dt, gyro, accel)
    np.testing.assert_allclose(boxminus(ekf.state, propagate_nominal(state, dt, gyro, accel)),
                               0.0, atol=1e-12)
