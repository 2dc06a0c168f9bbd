"""Every kind of estimator behind the one interface (core/estimator.py, core/kinds.py): each is an
`Estimator`, and its interface calls do what its own calls do, on a seeded synthetic run."""
import math

import numpy as np
import pytest

from nabi_model.robot_interface import ImuSample
from nabi_estimation.core.ekf import EkfConfig, LegImuEkf
from nabi_estimation.core.estimator import Estimator, EstimatorReport
from nabi_estimation.core.invariant_ekf import InvariantEkf
from nabi_estimation.core.kinematic_estimator import KinematicEstimator
from nabi_estimation.core.kinds import ESTIMATORS, make_estimator

from synthetic import make_run, sway


@pytest.fixture(scope="module")
def run(kinematics, q_stand):
    return make_run(kinematics, q_stand, duration_s=0.5, seed=30,
                    trajectory=sway([0.02, 0.01, 0.02], 1.0), yaw_rate_rad_s=0.05,
                    gyro_noise_std=1.2e-3, accel_noise_std=0.028)


def imu_at(run, k) -> ImuSample:
    return ImuSample(run.t_s[k], run.orientation_xyzw[k], run.gyro_rad_s[k], run.accel_m_s2[k])


def test_every_kind_is_an_estimator_and_an_unknown_one_is_refused(kinematics):
    kinds = {"ekf": LegImuEkf, "invariant_ekf": InvariantEkf, "kinematic": KinematicEstimator}
    assert tuple(ESTIMATORS) == tuple(kinds)
    for kind, cls in kinds.items():
        est = make_estimator(kind, kinematics, EkfConfig())
        assert type(est) is cls and isinstance(est, Estimator)
    with pytest.raises(ValueError, match="unknown estimator"):
        make_estimator("ukf", kinematics)


@pytest.mark.parametrize("cls", [LegImuEkf, InvariantEkf])
def test_a_filters_interface_is_its_step(kinematics, run, cls):
    """step_imu is step with the sample's fields (a stale joint state: NaN angles, no update);
    initialize_from_imu and report as the filter's own."""
    a, b = cls(kinematics), cls(kinematics)
    for f in (a, b):
        f.initialize_from_imu(imu_at(run, 0), run.q_rad[0], run.contact[0], foot_height_m=0.02)
    for k in range(1, len(run.t_s)):
        fresh = k % 7 != 0
        imu = imu_at(run, k)
        ok_a = a.step_imu(imu, run.q_rad[k], run.dq_rad_s[k], run.contact[k], joints_fresh=fresh)
        q = run.q_rad[k] if fresh else np.full(6, math.nan)
        ok_b = b.step(imu.stamp_s, imu.angular_velocity_rad_s, imu.linear_acceleration_m_s2, q,
                      run.contact[k], orientation_xyzw=imu.orientation_xyzw)
        assert ok_a == ok_b
    assert np.array_equal(a.covariance, b.covariance) and np.array_equal(a.position_m, b.position_m)
    r, d = a.report(), b.diagnostics()
    assert r.healthy == d.healthy and r.reset_count == d.reset_count
    assert r.nis == [v if v == v else -1.0 for v in d.nis.tolist()]
    assert r.position_std_m == max(d.position_std_m.tolist())
    R_WB, v_W = a.contact_motion()
    assert np.array_equal(R_WB, a.R_WB) and np.array_equal(v_W, a.velocity_m_s)
    pose, vel = a.pose_velocity_covariance()
    assert pose.shape == (6, 6) and vel.shape == (3, 3)
    assert a.diagnostic_values()["flat_ground"] == "True" and a.flat_ground


def test_the_baseline_behind_the_interface_is_its_step_with_nothing_of_a_filter(kinematics, run):
    a, b = KinematicEstimator(kinematics), KinematicEstimator(kinematics)
    a.initialize_from_imu(imu_at(run, 0), run.q_rad[0], run.contact[0], foot_height_m=0.02)
    b.initialize(run.t_s[0], run.q_rad[0], run.contact[0], run.orientation_xyzw[0])
    for k in range(1, len(run.t_s)):
        assert a.step_imu(imu_at(run, k), run.q_rad[k], run.dq_rad_s[k], run.contact[k],
                          joints_fresh=k % 7 != 0) is True
        b.step(run.t_s[k], run.orientation_xyzw[k], run.gyro_rad_s[k], run.accel_m_s2[k],
               run.q_rad[k], run.dq_rad_s[k], run.contact[k])
    assert np.array_equal(a.position_m, b.position_m)
    assert np.array_equal(a.velocity_m_s, b.velocity_m_s)
    assert a.contact_motion() is None and a.pose_velocity_covariance() is None
    assert a.report() == EstimatorReport() and a.diagnostic_values() == {}
    assert (a.reset_count, a.last_reset_reason, a.health_reason, a.flat_ground) == (0, "", "", False)
    a.reconfigure(EkfConfig())   # nothing to take
