"""The invariant EKF (invariant_ekf.py) on its own: its error dynamics and measurement against
finite differences of the nominal model in its own error convention, the touchdown that does not
depend on the attitude, the covariance handed out in the EKF's convention, and the synthetic runs
of test_ekf.py."""
import numpy as np
import pytest

from nabi_estimation.core.ekf import (ERR_BF, ERR_BW, ERR_FOOT, ERR_PHI, ERR_R, ERR_V, N_ERR, EkfConfig,
                                      EkfState, LegImuEkf, boxminus, propagate_nominal)
from nabi_estimation.core.invariant_ekf import InvariantEkf
from nabi_estimation.core.so3 import exp_so3, log_so3, right_jacobian

from synthetic import constant_velocity, make_run, sway

POINT_FOOT = EkfConfig(foot_radius_m=0.0, flat_ground=False)
BOTH = (True, True)


def random_state(rng) -> EkfState:
    return EkfState(rng.normal(size=3), rng.normal(size=3), exp_so3(rng.normal(size=3)),
                    rng.normal(size=(2, 3)), 0.1 * rng.normal(size=3), 0.1 * rng.normal(size=3))


def invariant_error(true: EkfState, est: EkfState) -> np.ndarray:
    """xi with true = exp(xi) est on SE_K(3), zeta = b_true - b_est (the filter's convention)."""
    xi = np.zeros(N_ERR)
    phi = log_so3(true.R_WB @ est.R_WB.T)
    E, Jl = exp_so3(phi), right_jacobian(phi).T
    xi[ERR_PHI] = phi
    for sl, a, b in ((ERR_R, true.position_m, est.position_m), (ERR_V, true.velocity_m_s, est.velocity_m_s),
                     *((ERR_FOOT[i], true.foot_position_m[i], est.foot_position_m[i]) for i in range(2))):
        xi[sl] = np.linalg.solve(Jl, a - E @ b)
    xi[ERR_BF] = true.accel_bias_m_s2 - est.accel_bias_m_s2
    xi[ERR_BW] = true.gyro_bias_rad_s - est.gyro_bias_rad_s
    return xi


_SCRATCH = {}


def perturbed(kinematics, q_stand, state: EkfState, xi) -> EkfState:
    """exp(xi) X with the filter's own exponential (`InvariantEkf._inject`)."""
    f = _SCRATCH.get(id(kinematics))
    if f is None:
        f = _SCRATCH[id(kinematics)] = InvariantEkf(kinematics, POINT_FOOT)
        f.initialize(0.0, q_stand, BOTH, [0, 0, 0, 1])
    f.set_state(state)
    f._inject(np.asarray(xi, dtype=float))
    return f.state


@pytest.fixture
def iekf(kinematics, q_stand):
    f = InvariantEkf(kinematics, POINT_FOOT)
    f.initialize(0.0, q_stand, BOTH, [0, 0, 0, 1], position_m=[0, 0, 0.72])
    return f


def test_inject_and_the_invariant_error_are_inverse(kinematics, q_stand):
    rng = np.random.default_rng(0)
    state = random_state(rng)
    xi = 0.3 * rng.normal(size=N_ERR)
    xi_back = invariant_error(perturbed(kinematics, q_stand, state, xi), state)
    np.testing.assert_allclose(xi_back, xi, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_transition_matches_finite_differences_of_the_nominal_model(iekf, kinematics, q_stand, seed):
    """Phi xi against the invariant error of the nominal model propagated from exp(xi) X_hat;
    Phi is the second-order exp(A dt), the model a first-order hold: they agree to O(dt^2)."""
    rng = np.random.default_rng(seed)
    state = random_state(rng)
    iekf.set_state(state)
    dt, gyro, accel = 0.0025, rng.normal(size=3), rng.normal(size=3) + [0, 0, 9.81]
    Phi = iekf.transition_jacobian(dt, gyro, accel)
    nominal = propagate_nominal(state, dt, gyro, accel)
    eps = 1e-6
    for j in range(N_ERR):
        e = np.zeros(N_ERR)
        e[j] = eps
        plus = invariant_error(propagate_nominal(perturbed(kinematics, q_stand, state, e), dt, gyro, accel), nominal)
        minus = invariant_error(propagate_nominal(perturbed(kinematics, q_stand, state, -e), dt, gyro, accel),
                                nominal)
        column = (plus - minus) / (2 * eps)
        np.testing.assert_allclose(column, Phi[:, j], atol=3e-4 * max(1.0, np.abs(Phi[:, j]).max()),
                                   err_msg=f"column {j}")
    # without the bias columns the error dynamics do not depend on the estimate (log-linear)
    iekf.set_state(random_state(rng))
    Phi2 = iekf.transition_jacobian(dt, gyro, accel)
    group = slice(0, ERR_BF.start)
    np.testing.assert_allclose(Phi2[group, group], Phi[group, group], atol=1e-15)


def test_the_foot_measurement_is_linear_in_the_invariant_error(iekf, kinematics, q_stand):
    rng = np.random.default_rng(3)
    state = random_state(rng)
    iekf.set_state(state)
    H = iekf.measurement_jacobian((0, 1))
    xi = 1e-5 * rng.normal(size=N_ERR)
    true = perturbed(kinematics, q_stand, state, xi)
    # the measurement the true state would give, s = R^T (d - r), into the estimate's innovation
    iekf._s_meas = (true.foot_position_m - true.position_m) @ true.R_WB
    _, y = iekf._fill_H(iekf._buffers[(0, 1)])
    np.testing.assert_allclose(y, H @ xi, rtol=1e-3, atol=1e-12)
    assert not np.any(H[:, ERR_PHI]) and not np.any(H[:, ERR_BW])   # constant, no attitude in it


def test_touchdown_does_not_correlate_the_new_foot_with_the_attitude(iekf, q_stand):
    P = iekf.invariant_covariance
    P[ERR_PHI, ERR_PHI] = 0.04 * np.eye(3)   # a poorly known attitude
    iekf.set_state(iekf.state, P)
    iekf.update(q_stand, (False, True))       # the front foot lifts off ...
    iekf.update(q_stand, (True, True))        # ... and lands: anchored
    Pi = iekf.invariant_covariance
    np.testing.assert_allclose(Pi[ERR_FOOT[0], ERR_PHI], Pi[ERR_R, ERR_PHI], atol=1e-15)
    # in the EKF's convention the same foot is uncertain by its lever arm times the attitude's
    # uncertainty (the EKF's anchor: -R s^x dphi)
    assert np.abs(iekf.covariance[ERR_FOOT[0], ERR_FOOT[0]] - Pi[ERR_FOOT[0], ERR_FOOT[0]]).max() > 1e-3


def test_the_covariance_handed_out_is_the_ekf_convention(kinematics, q_stand):
    """Sampled errors: draws of xi ~ N(0, P_inv) mapped to the EKF's (additive r, v, attitude in
    B) have the covariance `covariance` says."""
    rng = np.random.default_rng(4)
    f = InvariantEkf(kinematics, POINT_FOOT)
    f.initialize(0.0, q_stand, BOTH, [0.1, 0.0, 0.2, 0.97], position_m=[1.0, -2.0, 0.7],
                 velocity_m_s=[0.5, 0.1, 0.0])
    P = 1e-4 * np.eye(N_ERR)
    f.set_state(f.state, P)
    est = f.state
    L = np.linalg.cholesky(P)
    n = 20000
    samples = np.array([boxminus(perturbed(kinematics, q_stand, est, L @ rng.normal(size=N_ERR)), est)
                        for _ in range(n)])
    expected = f.covariance
    np.testing.assert_allclose(np.cov(samples.T), expected, atol=4 * np.sqrt(2 / n) * expected.diagonal().max())
    assert np.abs(f.covariance - P).max() > 5e-5   # not the identity map


@pytest.mark.parametrize("cls", [LegImuEkf, InvariantEkf])
def test_synthetic_runs_are_tracked_by_both(kinematics, q_stand, cls):
    runs = [make_run(kinematics, q_stand, duration_s=2.0, seed=31, trajectory=constant_velocity([0.04, -0.02, -0.01]),
                     yaw_rate_rad_s=0.05, gyro_bias=(2e-4, 1e-4, -3e-4), accel_bias=(0.01, 0.0, -0.01),
                     gyro_noise_std=1.2e-3, accel_noise_std=0.028),
            make_run(kinematics, q_stand, duration_s=2.0, seed=32, trajectory=sway([0.02, 0.01, 0.02], 1.0),
                     gyro_noise_std=1.2e-3, accel_noise_std=0.028)]
    for run in runs:
        f = cls(kinematics, POINT_FOOT)
        f.initialize(run.t_s[0], run.q_rad[0], run.contact[0], run.orientation_xyzw[0], position_m=run.r_m[0],
                     velocity_m_s=run.v_m_s[0])
        v_err = []
        for k in range(1, len(run.t_s)):
            assert f.step(run.t_s[k], run.gyro_rad_s[k], run.accel_m_s2[k], run.q_rad[k], run.contact[k])
            v_err.append(f.velocity_m_s - run.v_m_s[k])
        assert np.sqrt(np.mean(np.square(v_err[100:]), axis=0)).max() < 0.004
        assert np.linalg.norm(f.position_m - run.r_m[-1]) < 0.005
        tilt = log_so3(f.R_WB.T @ run.R[-1])[:2]
        assert np.abs(tilt).max() < 0.003
        assert f.reset_count == 0 and f.healthy
