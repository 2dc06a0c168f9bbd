"""The error-state EKF (ekf.py) on its own: Jacobians against finite differences, the update
against filterpy, and seeded synthetic runs with a known truth."""
import math

import numpy as np
import pytest

from nabi_model.errors import ConfigError
from nabi_estimation.core.ekf import (ERR_BW, ERR_FOOT, ERR_PHI, ERR_V, N_ERR, EkfConfig,
                                      EkfState, EstimatorError, LegImuEkf, boxminus, boxplus,
                                      predicted_foot_measurement, propagate_nominal)
from nabi_estimation.core.so3 import exp_so3, log_so3, quat_xyzw_to_matrix

from synthetic import constant_velocity, make_run, sway

POINT_FOOT = EkfConfig(foot_radius_m=0.0)   # synthetic feet are points: no rolling to undo
BOTH = (True, True)


def random_state(rng) -> EkfState:
    return EkfState(rng.normal(size=3), rng.normal(size=3), exp_so3(rng.normal(size=3)),
                    rng.normal(size=(2, 3)), 0.1 * rng.normal(size=3), 0.1 * rng.normal(size=3))


def random_spd(rng, n=N_ERR, scale=1e-2):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T / n + 0.1 * np.eye(n))


@pytest.fixture
def ekf(kinematics, q_stand):
    f = LegImuEkf(kinematics, POINT_FOOT)
    f.initialize(0.0, q_stand, BOTH, [0, 0, 0, 1], position_m=[0, 0, 0.72])
    return f


def run_filter(f: LegImuEkf, run, start=1, contact=None):
    """Step through a SyntheticRun; return the estimates (r, v, R) per step."""
    out_r, out_v, out_R, ok = [], [], [], []
    for k in range(start, len(run.t_s)):
        c = run.contact[k] if contact is None else contact
        ok.append(f.step(run.t_s[k], run.gyro_rad_s[k], run.accel_m_s2[k], run.q_rad[k], c,
                         run.orientation_xyzw[k]))
        out_r.append(f.position_m)
        out_v.append(f.velocity_m_s)
        out_R.append(f.R_WB)
    return np.array(out_r), np.array(out_v), np.array(out_R), np.array(ok)


def init_from_run(f: LegImuEkf, run, **kwargs):
    f.initialize(run.t_s[0], run.q_rad[0], run.contact[0], run.orientation_xyzw[0],
                 position_m=run.r_m[0], velocity_m_s=run.v_m_s[0], **kwargs)


# --- Jacobians -----------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_transition_jacobian_matches_finite_differences(ekf, seed):
    rng = np.random.default_rng(seed)
    state = random_state(rng)
    ekf.set_state(state)
    dt, gyro, accel = 0.02, rng.normal(size=3), rng.normal(size=3) + [0, 0, 9.81]
    F = ekf.transition_jacobian(dt, gyro, accel)
    nominal = propagate_nominal(state, dt, gyro, accel)
    eps = 1e-6
    F_fd = np.zeros((N_ERR, N_ERR))
    for j in range(N_ERR):
        e = np.zeros(N_ERR)
        e[j] = eps
        plus = boxminus(propagate_nominal(boxplus(state, e), dt, gyro, accel), nominal)
        minus = boxminus(propagate_nominal(boxplus(state, -e), dt, gyro, accel), nominal)
        F_fd[:, j] = (plus - minus) / (2 * eps)
    np.testing.assert_allclose(F, F_fd, atol=1e-8)
    # and it is not the identity: the blocks that matter are there
    assert np.abs(F[ERR_V, ERR_PHI]).max() > 1e-3 and np.abs(F[ERR_PHI, ERR_BW]).max() > 1e-3


@pytest.mark.parametrize("legs", [(0,), (1,), (0, 1)])
def test_measurement_jacobian_matches_finite_differences(ekf, legs):
    rng = np.random.default_rng(len(legs))
    state = random_state(rng)
    ekf.set_state(state)
    H = ekf.measurement_jacobian(legs)
    rows = np.r_[tuple(slice(3 * i, 3 * i + 3) for i in legs)]
    eps = 1e-6
    H_fd = np.zeros((3 * len(legs), N_ERR))
    for j in range(N_ERR):
        e = np.zeros(N_ERR)
        e[j] = eps
        plus = predicted_foot_measurement(boxplus(state, e)).ravel()[rows]
        minus = predicted_foot_measurement(boxplus(state, -e)).ravel()[rows]
        H_fd[:, j] = (plus - minus) / (2 * eps)
    np.testing.assert_allclose(H, H_fd, atol=1e-8)


def test_predict_matches_the_reference_model_and_propagates_the_covariance(ekf):
    rng = np.random.default_rng(3)
    state = random_state(rng)
    P0 = random_spd(rng)
    ekf.set_state(state, P0)
    dt, gyro, accel = 0.0025, rng.normal(size=3), rng.normal(size=3)
    F = ekf.transition_jacobian(dt, gyro, accel)
    Q = ekf.process_noise(dt)
    ekf.predict(dt, gyro, accel)
    np.testing.assert_allclose(boxminus(ekf.state, propagate_nominal(state, dt, gyro, accel)),
                               0.0, atol=1e-12)
    np.testing.assert_allclose(ekf.covariance, F @ P0 @ F.T + Q, rtol=1e-10, atol=1e-15)


def test_process_noise_is_filterpys_white_acceleration_model(ekf):
    from filterpy.common import Q_continuous_white_noise

    c = ekf.config
    dt = 0.0025
    Q = ekf.process_noise(dt)
    expected = Q_continuous_white_noise(2, dt, c.accel_noise_density_m_s2_rthz ** 2,
                                        block_size=3, order_by_dim=False)
    np.testing.assert_allclose(Q[0:6, 0:6], expected, rtol=1e-12)
    np.testing.assert_allclose(np.diag(Q[ERR_BW, ERR_BW]),
                               dt * c.gyro_bias_random_walk_rad_s2_rthz ** 2)
    assert Q[ERR_FOOT[0], ERR_FOOT[0]][0, 0] == pytest.approx(
        dt * c.foot_stance_noise_density_m_rts ** 2)


def test_a_foot_in_the_air_gets_the_inflated_process_noise(ekf, q_stand):
    ekf.update(q_stand, (False, True))
    Q = ekf.process_noise(0.0025)
    c = ekf.config
    assert Q[ERR_FOOT[0], ERR_FOOT[0]][0, 0] == pytest.approx(
        0.0025 * c.foot_swing_noise_density_m_rts ** 2)
    assert Q[ERR_FOOT[1], ERR_FOOT[1]][0, 0] == pytest.approx(
        0.0025 * c.foot_stance_noise_density_m_rts ** 2)


@pytest.mark.parametrize("joseph", [False, True])
def test_stacked_update_matches_filterpy(kinematics, q_stand, joseph):
    """One 6-row update equals filterpy's Joseph-form `update` on the error state."""
    from filterpy.kalman import update as kf_update

    rng = np.random.default_rng(4)
    f = LegImuEkf(kinematics, EkfConfig(foot_radius_m=0.0, joseph_form=joseph, flat_ground=False))
    f.initialize(0.0, q_stand, BOTH, [0, 0, 0, 1])
    state = f.state
    state.position_m += [0.003, -0.002, 0.004]          # off from the kinematics a little
    state.R_WB = state.R_WB @ exp_so3([0.01, -0.02, 0.005])
    P0 = random_spd(rng, scale=1e-4)
    f.set_state(state, P0)
    q = q_stand + 0.01 * rng.normal(size=6)
    # the measurement and its covariance, computed independently of the filter
    s_meas = kinematics.p_foot_B(q)
    y = (s_meas - predicted_foot_measurement(state)).ravel()
    H = f.measurement_jacobian()
    c = f.config
    R = np.zeros((6, 6))
    for i, leg in enumerate(("front", "back")):
        J = kinematics.J_foot_B(q, leg)
        R[3 * i:3 * i + 3, 3 * i:3 * i + 3] = (c.kinematics_noise_std_m ** 2 * np.eye(3)
                                               + c.encoder_noise_std_rad ** 2 * J @ J.T)
    dx, P_ref = kf_update(np.zeros(N_ERR), P0, y, R, H)
    f.update(q, BOTH)
    np.testing.assert_allclose(boxminus(f.state, boxplus(state, dx)), 0.0, atol=1e-12)
    np.testing.assert_allclose(f.covariance, P_ref, rtol=1e-9, atol=1e-16)
    d = f.diagnostics()
    np.testing.assert_allclose(d.innovation_m.ravel(), y, atol=1e-15)
    S = H @ P0 @ H.T + R
    for i in range(2):
        yi, Si = y[3 * i:3 * i + 3], S[3 * i:3 * i + 3, 3 * i:3 * i + 3]
        assert d.nis[i] == pytest.approx(yi @ np.linalg.solve(Si, yi), rel=1e-9)


def test_short_form_update_agrees_with_joseph(kinematics, q_stand):
    rng = np.random.default_rng(5)
    q = q_stand + 0.003 * rng.normal(size=6)
    P0 = random_spd(rng, scale=1e-4)
    results = []
    for joseph in (True, False):
        f = LegImuEkf(kinematics, EkfConfig(foot_radius_m=0.0, joseph_form=joseph))
        f.initialize(0.0, q_stand, BOTH, [0, 0, 0, 1])
        f.set_state(f.state, P0)
        f.update(q, BOTH)
        results.append((f.covariance, f.position_m))
    np.testing.assert_allclose(results[0][0], results[1][0], rtol=1e-6, atol=1e-14)
    np.testing.assert_allclose(results[0][1], results[1][1], atol=1e-12)


# --- synthetic runs with a known truth -----------------------------------------------------
def test_static_robot_with_imu_biases_stays_put(kinematics, q_stand):
    run = make_run(kinematics, q_stand, duration_s=4.0, seed=10, gyro_bias=(4e-4, -3e-4, 2e-4),
                   accel_bias=(0.004, -0.003, 0.005), gyro_noise_std=1.2e-3,
                   accel_noise_std=0.028)
    f = LegImuEkf(kinematics, POINT_FOOT)
    init_from_run(f, run)
    r, v, R, ok = run_filter(f, run)
    assert ok.all()
    assert np.sqrt(np.mean(v[200:] ** 2)) < 0.003
    assert np.abs(r - run.r_m[1:]).max() < 0.003
    tilt = np.array([log_so3(Re.T @ Rt)[:2] for Re, Rt in zip(R, run.R[1:])])
    assert np.abs(tilt).max() < 0.003
    # the gyro bias in roll and pitch is observable through the kinematics and gravity
    assert np.abs(f.gyro_bias_rad_s[:2] - run.gyro_bias[:2]).max() < 2e-4


def test_constant_velocity_base_over_fixed_feet(kinematics, q_stand):
    run = make_run(kinematics, q_stand, duration_s=2.0, seed=11,
                   trajectory=constant_velocity([0.04, -0.02, -0.01]), yaw_rate_rad_s=0.05,
                   gyro_bias=(2e-4, 1e-4, -3e-4), accel_bias=(0.01, 0.0, -0.01),
                   gyro_noise_std=1.2e-3, accel_noise_std=0.028)
    f = LegImuEkf(kinematics, POINT_FOOT)
    init_from_run(f, run)
    r, v, R, ok = run_filter(f, run)
    assert ok.all()
    err_v = v - run.v_m_s[1:]
    assert np.sqrt(np.mean(err_v[100:] ** 2, axis=0)).max() < 0.004
    assert np.linalg.norm(r[-1] - run.r_m[-1]) < 0.004
    yaw_err = [log_so3(Re.T @ Rt)[2] for Re, Rt in zip(R, run.R[1:])]
    assert abs(yaw_err[-1]) < 0.003


def test_velocity_converges_from_a_wrong_start(kinematics, q_stand):
    run = make_run(kinematics, q_stand, duration_s=1.0, seed=12,
                   trajectory=sway([0.02, 0.0, 0.02], 1.0), gyro_noise_std=1.2e-3,
                   accel_noise_std=0.028)
    f = LegImuEkf(kinematics, POINT_FOOT)
    f.initialize(run.t_s[0], run.q_rad[0], BOTH, run.orientation_xyzw[0], run.r_m[0],
                 velocity_m_s=run.v_m_s[0] + [0.2, -0.1, 0.1])
    r, v, R, ok = run_filter(f, run)
    err = np.linalg.norm(v - run.v_m_s[1:], axis=1)
    assert err[0] > 0.1
    assert err[-100:].max() < 0.005


def test_swing_inflates_the_foot_and_touchdown_reanchors_it(kinematics, q_stand):
    s_front = kinematics.p_foot_B(q_stand, "front")

    def swing(t, i):   # front foot: lift 5 cm, move 4 cm forward, put down, from 0.3 to 0.8 s
        if i != 0 or not 0.3 <= t < 0.8:
            return None
        u = (t - 0.3) / 0.5
        return s_front + [0.04 * u, 0.0, 0.05 * math.sin(math.pi * u)]

    run = make_run(kinematics, q_stand, duration_s=1.5, seed=13, swing=swing,
                   trajectory=constant_velocity([0.02, 0.0, 0.0]), gyro_noise_std=1.2e-3,
                   accel_noise_std=0.028)
    f = LegImuEkf(kinematics, POINT_FOOT)
    init_from_run(f, run)
    var_front = []
    for k in range(1, len(run.t_s)):
        assert f.step(run.t_s[k], run.gyro_rad_s[k], run.accel_m_s2[k], run.q_rad[k],
                      run.contact[k])
        var_front.append(f.covariance[ERR_FOOT[0], ERR_FOOT[0]].trace())
        if not run.contact[k, 0]:
            assert np.isnan(f.diagnostics().nis[0])   # no update for a foot in the air
        else:
            np.testing.assert_allclose(f.state.foot_position_m[0], run.foot_W_m[k, 0],
                                       atol=0.004)
    var_front = np.array(var_front)
    swing_steps = ~run.contact[1:, 0]
    assert var_front[swing_steps].max() > 100 * var_front[:100].max()   # inflated in the air
    assert var_front[-1] < 1e-4                                         # re-anchored
    assert np.abs(f.velocity_m_s - run.v_m_s[-1]).max() < 0.005
    # the swing foot is reported where the kinematics puts it
    np.testing.assert_allclose(f.foot_position_m[1], run.foot_W_m[-1, 1], atol=0.004)


def test_flight_integrates_the_imu(kinematics, q_stand):
    """A thrust of 80 ms from rest, then 0.25 s of ballistic flight with the legs held."""
    v0 = np.array([0.2, 0.0, 0.6])
    r0 = np.array([0.0, 0.0, 0.72])
    t_lo = 0.08
    a_thrust = v0 / t_lo
    g = np.array([0.0, 0.0, -9.81])
    r_lo = r0 + 0.5 * a_thrust * t_lo ** 2
    s_lo = kinematics.p_foot_B(q_stand) - (r_lo - r0)   # feet in B at liftoff (level body)

    def jump(t):
        if t < t_lo:
            return r0 + 0.5 * a_thrust * t ** 2, a_thrust * t, a_thrust.copy()
        tf = t - t_lo
        return r_lo + v0 * tf + 0.5 * g * tf ** 2, v0 + g * tf, g.copy()

    run = make_run(kinematics, q_stand, duration_s=t_lo + 0.25, seed=14, trajectory=jump,
                   swing=lambda t, i: s_lo[i] if t >= t_lo else None, gyro_noise_std=1.2e-3,
                   accel_noise_std=0.028)
    f = LegImuEkf(kinematics, POINT_FOOT)
    init_from_run(f, run)
    r, v, R, ok = run_filter(f, run)
    assert ok.all()
    assert not f.contact.any()
    # in the air the velocity changes as the IMU says (the acceleration step at liftoff costs
    # the zero-order hold one sample, hence the change over the flight, not the value)
    k_lo = int(np.argmax(~run.contact[1:, 0]))
    dv_est, dv_true = v[-1] - v[k_lo], run.v_m_s[-1] - run.v_m_s[k_lo + 1]
    assert np.abs(dv_est - dv_true).max() < 0.005
    assert np.abs(v[-1] - run.v_m_s[-1]).max() < 0.06
    assert np.abs(r[-1] - run.r_m[-1]).max() < 0.015


# --- divergence and resets -----------------------------------------------------------------
def test_nan_covariance_resets_with_a_reason(ekf, q_stand):
    P = ekf.covariance
    P[3, 5] = P[5, 3] = math.nan
    ekf.set_state(ekf.state, P)
    healthy = ekf.step(0.0025, np.zeros(3), [0, 0, 9.81], q_stand, BOTH, [0, 0, 0, 1])
    assert not healthy
    assert ekf.reset_count == 1 and "non-finite" in ekf.last_reset_reason
    assert np.isfinite(ekf.covariance).all() and np.isfinite(ekf.position_m).all()
    assert not ekf.estimate().healthy
    assert ekf.step(0.005, np.zeros(3), [0, 0, 9.81], q_stand, BOTH)   # runs on afterwards
    assert ekf.estimate().healthy


def test_imu_gap_resets(ekf, q_stand):
    assert not ekf.step(1.0, np.zeros(3), [0, 0, 9.81], q_stand, BOTH)
    assert "IMU gap" in ekf.last_reset_reason


def test_corrupt_or_repeated_imu_samples_are_skipped(ekf, q_stand):
    before = ekf.state
    assert not ekf.step(0.0025, [math.nan, 0, 0], [0, 0, 9.81], q_stand, BOTH)
    assert not ekf.step(0.0, np.zeros(3), [0, 0, 9.81], q_stand, BOTH)
    assert ekf.skipped_imu_samples == 2 and ekf.reset_count == 0
    np.testing.assert_array_equal(ekf.state.position_m, before.position_m)


def test_kinematics_that_contradict_the_state_are_gated_then_reset(ekf, q_stand):
    q_bad = q_stand.copy()
    q_bad[[1, 4]] += (0.3, -0.3)                # both feet 10 cm off where the filter has them
    healthy = [ekf.step(0.0025 * k, np.zeros(3), [0, 0, 9.81], q_bad, BOTH, [0, 0, 0, 1])
               for k in range(1, 11)]
    d = ekf.diagnostics()
    assert all(healthy) and d.rejected.all() and (d.nis > ekf.config.nis_gate).all()
    np.testing.assert_allclose(ekf.position_m, [0, 0, 0.72], atol=1e-3)   # not dragged along
    healthy += [ekf.step(0.0025 * k, np.zeros(3), [0, 0, 9.81], q_bad, BOTH, [0, 0, 0, 1])
                for k in range(11, 60)]
    assert ekf.reset_count == 1 and "gated" in ekf.last_reset_reason
    assert healthy.count(False) == 1
    # after the reset the feet are re-anchored from the new kinematics and updates resume
    assert ekf.step(0.0025 * 61, np.zeros(3), [0, 0, 9.81], q_bad, BOTH)
    assert not ekf.diagnostics().rejected.any()


def test_a_slipping_foot_is_reanchored_without_a_reset(ekf, q_stand):
    q_slip = q_stand.copy()
    q_slip[1] += 0.2                            # the front foot jumps away, the back one holds
    for k in range(1, 80):
        ekf.step(0.0025 * k, np.zeros(3), [0, 0, 9.81], q_slip, BOTH)
    assert ekf.reset_count == 0
    assert not ekf.diagnostics().rejected.any()
    np.testing.assert_allclose(ekf.position_m, [0, 0, 0.72], atol=0.01)


def test_blow_up_of_the_velocity_covariance_resets(ekf, q_stand):
    P = ekf.covariance
    P[ERR_V, ERR_V] = 100.0 * np.eye(3)
    ekf.set_state(ekf.state, P)
    for k in range(1, 5):
        ekf.step(0.0025 * k, np.zeros(3), [0, 0, 9.81], q_stand, (False, False))
    assert ekf.reset_count == 1 and "velocity covariance" in ekf.last_reset_reason


# --- initialisation, outputs, configuration ------------------------------------------------
def test_initialize_from_imu_puts_the_feet_on_the_ground(kinematics, q_stand):
    from nabi_model.robot_interface import ImuSample

    q_tilt = np.array([0.02, -0.03, 0.01, 0.7071068])
    imu = ImuSample(1.5, q_tilt / np.linalg.norm(q_tilt), np.zeros(3), np.array([0, 0, 9.81]))
    f = LegImuEkf(kinematics)
    f.initialize_from_imu(imu, q_stand, BOTH, foot_height_m=0.02)
    assert f.stamp_s == 1.5
    np.testing.assert_allclose(f.R_WB, quat_xyzw_to_matrix(imu.orientation_xyzw), atol=1e-12)
    feet = f.foot_position_m
    assert np.mean(feet[:, 2]) == pytest.approx(0.02, abs=1e-9)
    np.testing.assert_allclose(f.position_m[:2], 0.0)
    est = f.estimate()
    assert est.foot_position_odom_m.shape == (2, 3) and est.foot_contact.all()


def test_step_before_initialize_raises(kinematics, q_stand):
    with pytest.raises(EstimatorError):
        LegImuEkf(kinematics).step(0.0, np.zeros(3), np.zeros(3), q_stand, BOTH)


@pytest.mark.parametrize("key,value", [("kinematics_noise_std_m", -1.0),
                                       ("nis_gate", math.nan), ("joseph_form", 1),
                                       ("initial_attitude_std_rad", (0.1, 0.1)),
                                       ("foot_swing_noise_density_m_rts", 1e-4),
                                       ("foot_accel_noise_gain", -1e-4),
                                       ("foot_radius_m", -0.01)])
def test_config_rejects_bad_values_naming_the_key(key, value):
    with pytest.raises(ConfigError) as err:
        EkfConfig(**{key: value})
    assert err.value.key == key


def test_bad_initial_inputs_raise(kinematics, q_stand):
    f = LegImuEkf(kinematics)
    with pytest.raises(ValueError):
        f.initialize(0.0, q_stand[:5], BOTH, [0, 0, 0, 1])
    with pytest.raises(ValueError):
        f.initialize(0.0, q_stand, BOTH, [0, 0, 0, 0])
    with pytest.raises(ValueError):
        f.initialize(0.0, q_stand, (True,), [0, 0, 0, 1])


def test_the_accelerometer_noise_grows_with_what_the_hold_misses(kinematics, q_stand):
    """The adaptive accelerometer noise: the sensor's figure while the specific force changes
    by its noise only, more when it jumps from one sample to the next (the legs ringing, an
    impact), and the sensor's again with accel_vibration_gain 0."""
    dt = 0.0025
    f = LegImuEkf(kinematics, POINT_FOOT)
    q0 = f.config.accel_noise_density_m_s2_rthz ** 2
    rng = np.random.default_rng(8)
    sigma = f.config.accel_noise_density_m_s2_rthz / math.sqrt(dt)   # per sample
    quiet = [f._accel_variance_density(dt, [0.0, 0.0, 9.81] + sigma * rng.normal(size=3)) for _ in range(400)]
    assert np.mean(np.array(quiet) > q0) < 0.03   # its noise alone: the sensor's figure
    f._accel_variance_density(dt, [0.0, 0.0, 9.81])
    jolt = f._accel_variance_density(dt, [3.0, 0.0, 15.0])
    k = f.config.accel_vibration_gain
    assert jolt == pytest.approx(q0 + k * k * (9.0 + 5.19 ** 2 - 2 * 11.345 * q0 / dt) * dt, rel=1e-6)
    off = LegImuEkf(kinematics, EkfConfig(foot_radius_m=0.0, accel_vibration_gain=0.0))
    off._accel_variance_density(dt, [0.0, 0.0, 9.81])
    assert off._accel_variance_density(dt, [3.0, 0.0, 15.0]) == q0


def test_the_simulator_noise_model_has_the_simulators_imu_figures():
    from nabi_sim.core.imu import ImuConfig
    from nabi_estimation.core.ekf import SIMULATOR_NOISE, noise_model
    imu = ImuConfig()
    for key in ("accel_noise_density_m_s2_rthz", "gyro_noise_density_rad_s_rthz",
                "accel_bias_random_walk_m_s3_rthz", "gyro_bias_random_walk_rad_s2_rthz"):
        assert SIMULATOR_NOISE[key] == getattr(imu, key), key
    assert SIMULATOR_NOISE["initial_accel_bias_std_m_s2"] == imu.accel_bias_initial_std_m_s2
    assert SIMULATOR_NOISE["initial_gyro_bias_std_rad_s"] == imu.gyro_bias_initial_std_rad_s
    assert noise_model("robot") == EkfConfig()
    assert noise_model("simulator", flat_ground=False).flat_ground is False
    with pytest.raises(ConfigError) as err:
        noise_model("lab")
    assert err.value.key == "noise_model"


def test_a_hard_push_widens_the_stance_feet_and_the_kinematics(kinematics, q_stand):
    """|a_W| = |R (f - b_f) - g| drives the load-driven terms; at rest they add nothing."""
    config = EkfConfig(foot_radius_m=0.0, flat_ground=False, foot_stance_noise_density_m_rts=1e-4,
                       foot_accel_noise_gain=2e-4, kinematics_accel_noise_gain=1e-4)
    f = LegImuEkf(kinematics, config)
    f.initialize(0.0, q_stand, BOTH, [0, 0, 0, 1], position_m=[0, 0, 0.72])
    dt = 0.0025
    f.predict(dt, np.zeros(3), [0.0, 0.0, 9.81])             # at rest
    assert f._foot_variance_density(0) == pytest.approx(1e-8)
    f.update(q_stand, BOTH)
    f.predict(dt, np.zeros(3), [3.0, 0.0, 9.81 + 4.0])       # |a_W| = 5 m/s^2
    assert f._foot_variance_density(0) == pytest.approx(1e-8 + (2e-4 * 5.0) ** 2)
    b = f._make_buffers((0,), ())
    f._measurement_noise(b)
    assert b.Rm[0, 0] - config.encoder_noise_std_rad ** 2 * (f._J[0][0] @ f._J[0][0]) == pytest.approx(
        config.kinematics_noise_std_m ** 2 + (1e-4 * 5.0) ** 2)
