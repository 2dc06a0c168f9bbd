"""The section 4.6 baseline (kinematic_estimator.py) on seeded synthetic runs."""
import math

import numpy as np
import pytest

from nabi_estimation.core.kinematic_estimator import (KinematicEstimator,
                                                      KinematicEstimatorConfig)
from nabi_estimation.core.so3 import quat_xyzw_to_matrix, yaw_of

from synthetic import constant_velocity, make_run, quat_z_xyzw, sway


def run_baseline(est, run, imu_quats=None):
    quats = run.orientation_xyzw if imu_quats is None else imu_quats
    r, v = [], []
    for k in range(1, len(run.t_s)):
        est.step(run.t_s[k], quats[k], run.gyro_rad_s[k], run.accel_m_s2[k], run.q_rad[k],
                 run.dq_rad_s[k], run.contact[k])
        r.append(est.position_m)
        v.append(est.velocity_m_s)
    return np.array(r), np.array(v)


def test_stance_velocity_and_position_from_the_kinematics(kinematics, q_stand):
    run = make_run(kinematics, q_stand, duration_s=1.0, seed=20,
                   trajectory=sway([0.02, 0.01, 0.02], 1.0), yaw_rate_rad_s=0.05,
                   gyro_noise_std=1.2e-3, accel_noise_std=0.028)
    est = KinematicEstimator(kinematics)
    est.initialize(run.t_s[0], run.q_rad[0], run.contact[0], run.orientation_xyzw[0],
                   run.r_m[0], run.v_m_s[0])
    r, v = run_baseline(est, run)
    # the finite-difference joint rates of the synthetic run limit the velocity accuracy
    assert np.sqrt(np.mean((v[2:-2] - run.v_m_s[3:-2]) ** 2)) < 0.003
    assert np.abs(r - run.r_m[1:]).max() < 1e-6            # exact leg odometry
    est_state = est.estimate()
    assert est_state.foot_contact.all()
    np.testing.assert_allclose(est_state.foot_position_odom_m, run.foot_W_m[-1], atol=1e-6)


def test_heading_offset_of_the_imu_is_removed(kinematics, q_stand):
    run = make_run(kinematics, q_stand, duration_s=0.5, seed=21,
                   trajectory=constant_velocity([0.05, 0.0, 0.0]))
    offset = 0.3
    imu_quats = np.array([quat_z_xyzw(offset + yaw_of(quat_xyzw_to_matrix(q)))
                          for q in run.orientation_xyzw])
    est = KinematicEstimator(kinematics)
    est.initialize(run.t_s[0], run.q_rad[0], run.contact[0], imu_quats[0], run.r_m[0],
                   run.v_m_s[0], orientation_xyzw=run.orientation_xyzw[0])
    r, v = run_baseline(est, run, imu_quats)
    np.testing.assert_allclose(v[-1], [0.05, 0.0, 0.0], atol=2e-3)
    assert yaw_of(est.R_WB) == pytest.approx(yaw_of(run.R[-1]), abs=1e-9)


def hop_trajectory(v_lo, t_thrust=0.08, t_land=0.06, r0=(0.0, 0.0, 0.72)):
    """Thrust from rest to v_lo, ballistic flight back to the liftoff height, then a constant
    deceleration to rest; returns (trajectory, t_liftoff, t_touchdown, r_liftoff)."""
    r0, v_lo = np.asarray(r0, dtype=float), np.asarray(v_lo, dtype=float)
    g = np.array([0.0, 0.0, -9.81])
    a1 = v_lo / t_thrust
    r_lo = r0 + 0.5 * a1 * t_thrust ** 2
    t_air = 2 * v_lo[2] / 9.81
    v_td = v_lo + g * t_air
    r_td = r_lo + v_lo * t_air + 0.5 * g * t_air ** 2
    a3 = -v_td / t_land
    t_lo, t_td = t_thrust, t_thrust + t_air

    def traj(t):
        if t < t_lo:
            return r0 + 0.5 * a1 * t ** 2, a1 * t, a1.copy()
        if t < t_td:
            tf = t - t_lo
            return r_lo + v_lo * tf + 0.5 * g * tf ** 2, v_lo + g * tf, g.copy()
        tl = min(t - t_td, t_land)
        return r_td + v_td * tl + 0.5 * a3 * tl ** 2, v_td + a3 * tl, (
            a3.copy() if t - t_td < t_land else np.zeros(3))

    return traj, t_lo, t_td, r_lo


def test_flight_integrates_the_raw_imu_and_touchdown_reanchors(kinematics, q_stand):
    traj, t_lo, t_td, r_lo = hop_trajectory([0.15, 0.0, 0.5])
    r0 = traj(0.0)[0]
    s_lo = kinematics.p_foot_B(q_stand) - (r_lo - r0)   # legs held in the air
    run = make_run(kinematics, q_stand, duration_s=t_td + 0.08, seed=22, trajectory=traj,
                   swing=lambda t, i: s_lo[i] if t_lo <= t < t_td else None)
    est = KinematicEstimator(kinematics, KinematicEstimatorConfig())
    est.initialize(run.t_s[0], run.q_rad[0], run.contact[0], run.orientation_xyzw[0],
                   run.r_m[0])
    r, v = run_baseline(est, run)
    in_air = ~run.contact[1:, 0]
    assert in_air.sum() > 30
    assert np.abs(r[in_air] - run.r_m[1:][in_air]).max() < 0.01
    # landed about 15 cm ahead: the new footholds are anchored there and hold the position
    np.testing.assert_allclose(est.estimate().foot_position_odom_m, run.foot_W_m[-1],
                               atol=0.01)
    np.testing.assert_allclose(r[-1], run.r_m[-1], atol=0.01)


def test_config_validation():
    from nabi_model.errors import ConfigError

    with pytest.raises(ConfigError):
        KinematicEstimatorConfig(gravity_m_s2=math.inf)
