"""The flat-ground height measurement and the consistency check, in both filters (the
dissertation's EKF and the invariant EKF), on seeded synthetic runs with a known truth."""
import math

import numpy as np
import pytest

from nabi_estimation.core.ekf import EkfConfig, LegImuEkf
from nabi_estimation.core.invariant_ekf import InvariantEkf

from synthetic import make_run, sway

FILTERS = (LegImuEkf, InvariantEkf)
POINT_FOOT = EkfConfig(foot_radius_m=0.0)
BOTH = (True, True)


def init_from_run(f, run, k=0):
    f.initialize(run.t_s[k], run.q_rad[k], run.contact[k], run.orientation_xyzw[k],
                 position_m=run.r_m[k], velocity_m_s=run.v_m_s[k])


def step(f, run, k):
    return f.step(run.t_s[k], run.gyro_rad_s[k], run.accel_m_s2[k], run.q_rad[k], run.contact[k],
                  run.orientation_xyzw[k])


def shift_height(f, dz):
    """Move the estimated base and feet up by dz: the ratchet of a drifted flight, at once."""
    s = f.state
    s.position_m[2] += dz
    s.foot_position_m[:, 2] += dz
    f.set_state(s)


@pytest.fixture(scope="module")
def standing(kinematics, q_stand):
    return make_run(kinematics, q_stand, duration_s=2.0, seed=21, gyro_noise_std=1.2e-3,
                    accel_noise_std=0.028, trajectory=sway([0.01, 0.0, 0.01], 1.0))


@pytest.mark.parametrize("cls", FILTERS)
@pytest.mark.parametrize("flat", [True, False])
def test_a_height_error_is_pulled_back_to_the_ground_only_on_flat_ground(kinematics, standing, cls, flat):
    run = standing
    f = cls(kinematics, EkfConfig(foot_radius_m=0.0, flat_ground=flat))
    init_from_run(f, run)
    plane = f.ground_height_m
    assert plane == pytest.approx(run.foot_W_m[0, :, 2].mean(), abs=1e-9)
    for k in range(1, 200):
        assert step(f, run, k)
    shift_height(f, 0.03)
    for k in range(200, len(run.t_s)):
        assert step(f, run, k)
    error = f.position_m[2] - run.r_m[-1, 2]
    if flat:
        assert abs(error) < 0.003
        assert f.ground_height_m == plane   # the plane stays where it was
    else:
        assert error == pytest.approx(0.03, abs=0.003)   # the kinematics alone cannot see it
    assert f.healthy


@pytest.mark.parametrize("cls", FILTERS)
def test_an_estimate_beyond_the_gate_is_put_back_on_the_plane(kinematics, standing, cls):
    """Both feet 20 cm off the plane (a reset in the air, lost samples): the gate keeps the
    measurement out, and after ground_relevel_s of it the estimate is moved back."""
    run = standing
    f = cls(kinematics, POINT_FOOT)
    init_from_run(f, run)
    for k in range(1, 200):
        step(f, run, k)
    shift_height(f, -0.2)
    for k in range(200, 200 + int(f.config.ground_relevel_s / 0.0025) - 2):
        step(f, run, k)
    assert f.ground_relevels == 0 and f.position_m[2] - run.r_m[k, 2] == pytest.approx(-0.2, abs=0.01)
    for k in range(k + 1, len(run.t_s)):
        step(f, run, k)
    assert f.ground_relevels == 1
    assert abs(f.position_m[2] - run.r_m[-1, 2]) < 0.003 and f.healthy


@pytest.mark.parametrize("cls", FILTERS)
def test_a_foot_that_lands_off_the_plane_is_not_used(kinematics, q_stand, cls):
    s_front = kinematics.p_foot_B(q_stand, "front")

    def swing(t, i):   # the front foot steps 8 cm up, onto a step, from 0.3 to 0.8 s
        if i != 0 or not 0.3 <= t < 0.8:
            return None
        u = (t - 0.3) / 0.5
        return s_front + [0.03 * u, 0.0, 0.08 * u + 0.04 * math.sin(math.pi * u)]

    run = make_run(kinematics, q_stand, duration_s=1.6, seed=22, swing=swing, gyro_noise_std=1.2e-3,
                   accel_noise_std=0.028)
    assert run.foot_W_m[-1, 0, 2] - run.foot_W_m[0, 0, 2] == pytest.approx(0.08, abs=1e-3)
    errors = {}
    for gate in (0.05, 1.0):   # the default, and one that lets the step in
        f = cls(kinematics, EkfConfig(foot_radius_m=0.0, ground_height_gate_m=gate))
        init_from_run(f, run)
        for k in range(1, len(run.t_s)):
            assert step(f, run, k)
        errors[gate] = np.abs(f.position_m - run.r_m[-1]).max()
        if gate == 0.05:
            assert f.ground_rejected > 250   # the front foot on the step, every sample
            assert f.diagnostics().ground_innovation_m[0] == pytest.approx(-0.08, abs=0.005)
    assert errors[0.05] < 0.004
    assert errors[1.0] > 3 * errors[0.05]   # the gate is what kept it out


@pytest.mark.parametrize("cls", FILTERS)
def test_a_reset_puts_the_base_back_on_the_plane(kinematics, standing, cls):
    run = standing
    f = cls(kinematics, POINT_FOOT)
    init_from_run(f, run)
    for k in range(1, 100):
        step(f, run, k)
    shift_height(f, 0.2)
    f.reset("test", run.t_s[99], run.q_rad[99], BOTH, run.orientation_xyzw[99])
    assert f.position_m[2] == pytest.approx(run.r_m[99, 2], abs=0.003)
    assert f.health_reason == "reset: test" and not f.healthy
    assert step(f, run, 100) and f.healthy


def test_the_ground_rows_join_the_kinematic_update_as_filterpy_does(kinematics, q_stand):
    """The dissertation's filter with flat ground: its step's one update equals filterpy's
    `update` on the error state with the kinematic rows (6) and the ground's (2, H_g = e_z in each
    foot's columns, z = g - p_z) stacked -- and equals filterpy's two updates in turn, kinematic
    then ground, as the linear ground rows with their own noise must."""
    from filterpy.kalman import update as kf_update

    from nabi_estimation.core.ekf import ERR_FOOT, N_ERR, boxminus, boxplus, predicted_foot_measurement

    rng = np.random.default_rng(6)
    f = LegImuEkf(kinematics, EkfConfig(foot_radius_m=0.0))
    f.initialize(0.0, q_stand, BOTH, [0, 0, 0, 1])
    g = f.ground_height_m
    state = f.state
    state.foot_position_m[:, 2] += (0.01, -0.007)          # feet off the plane a little
    A = rng.normal(size=(N_ERR, N_ERR))
    P0 = 1e-4 * (A @ A.T / N_ERR + 0.1 * np.eye(N_ERR))
    f.set_state(state, P0)
    q = q_stand + 0.01 * rng.normal(size=6)
    c = f.config
    y = (kinematics.p_foot_B(q) - predicted_foot_measurement(state)).ravel()
    H = f.measurement_jacobian()
    R = np.zeros((6, 6))
    for i, leg in enumerate(("front", "back")):
        J = kinematics.J_foot_B(q, leg)
        R[3 * i:3 * i + 3, 3 * i:3 * i + 3] = c.kinematics_noise_std_m ** 2 * np.eye(3) + \
            c.encoder_noise_std_rad ** 2 * J @ J.T
    Hg = np.zeros((2, N_ERR))
    zs = [ERR_FOOT[0].start + 2, ERR_FOOT[1].start + 2]
    Hg[0, zs[0]] = Hg[1, zs[1]] = 1.0
    y_g = g - state.foot_position_m[:, 2]
    R_all = np.zeros((8, 8))
    R_all[:6, :6] = R
    R_all[6:, 6:] = c.ground_height_noise_std_m ** 2 * np.eye(2)
    dx, P = kf_update(np.zeros(N_ERR), P0, np.concatenate([y, y_g]), R_all, np.vstack([H, Hg]))
    dx1, P1 = kf_update(np.zeros(N_ERR), P0, y, R, H)
    dx2, P2 = kf_update(dx1, P1, y_g, c.ground_height_noise_std_m ** 2 * np.eye(2), Hg)
    np.testing.assert_allclose(dx, dx2, rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(P, P2, rtol=1e-7, atol=1e-14)
    f.update(q, BOTH)
    np.testing.assert_allclose(boxminus(f.state, boxplus(state, dx)), 0.0, atol=1e-12)
    np.testing.assert_allclose(f.covariance, P, rtol=1e-7, atol=1e-14)
    # the innovation it reports is the ground's before the update
    np.testing.assert_allclose(f.diagnostics().ground_innovation_m, y_g, atol=1e-12)


def test_the_ground_measurement_matches_its_linearisation(kinematics, q_stand):
    """The invariant filter's H_g = e_z^T (xi_d - d^ xi_R): the foot's height after a small
    left perturbation X = exp(xi) X_hat, against H_g xi."""
    f = InvariantEkf(kinematics, POINT_FOOT)
    f.initialize(0.0, q_stand, BOTH, [0.05, -0.02, 0.3, 0.95], position_m=[0.3, -0.2, 0.72])
    rng = np.random.default_rng(5)
    h = f._ground_H([1])[0]
    before = f.state.foot_position_m[1, 2]
    xi = 1e-6 * rng.normal(size=len(h))
    f._inject(xi)
    np.testing.assert_allclose(f.state.foot_position_m[1, 2] - before, h @ xi, rtol=1e-4, atol=1e-13)


@pytest.mark.parametrize("cls", FILTERS)
def test_innovations_larger_than_the_covariance_says_make_the_estimate_unhealthy(kinematics, standing, cls):
    run = standing
    noisy = np.random.default_rng(7).normal(scale=1e-3, size=run.q_rad.shape)   # encoders
    verdicts = {}
    for name, config in (("honest", EkfConfig(foot_radius_m=0.0)),
                         ("overconfident", EkfConfig(foot_radius_m=0.0, encoder_noise_std_rad=1e-4,
                                                     kinematics_noise_std_m=1e-5))):
        f = cls(kinematics, config)
        init_from_run(f, run)
        healthy = []
        for k in range(1, len(run.t_s)):
            assert f.step(run.t_s[k], run.gyro_rad_s[k], run.accel_m_s2[k], run.q_rad[k] + noisy[k], BOTH)
            healthy.append(f.healthy)
        verdicts[name] = (np.mean(healthy[200:]), f.diagnostics())
    assert verdicts["honest"][0] == 1.0
    assert verdicts["honest"][1].mean_nis_per_dof < 2.0
    share, d = verdicts["overconfident"]
    assert share < 0.05 and not d.healthy and f.reset_count == 0
    assert "inconsistent" in d.health_reason and d.mean_nis_per_dof > EkfConfig().max_mean_nis_per_dof
    assert not f.estimate().healthy


def test_the_config_checks_the_new_keys():
    from nabi_model.errors import ConfigError

    for key, value in (("flat_ground", 1), ("ground_height_gate_m", 0.0), ("nis_window_s", math.inf),
                       ("max_mean_nis_per_dof", -1.0), ("ground_height_noise_std_m", math.nan)):
        with pytest.raises(ConfigError) as err:
            EkfConfig(**{key: value})
        assert err.value.key == key


def test_the_feet_start_on_the_plane_in_the_air_too(kinematics, q_stand):
    """Started with both feet in the air, the plane is taken at the first touchdown."""
    f = LegImuEkf(kinematics, POINT_FOOT)
    f.initialize(0.0, q_stand, (False, False), [0, 0, 0, 1], position_m=[0, 0, 0.9])
    assert math.isnan(f.ground_height_m)
    f.step(0.0025, np.zeros(3), [0, 0, 9.81], q_stand, (True, False))
    assert f.ground_height_m == pytest.approx(f.state.foot_position_m[0, 2])
