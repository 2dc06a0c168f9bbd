"""The estimate's height while pronking (issue 14): 20 s of in-place pronking in the simulator,
driven by the gait controller on the truth, replayed through both filters with the proprioceptive
contacts, as the estimator node runs them. The dissertation's filter alone (no flat ground: its
height is only relative to the feet, and each landing anchors them at the drifted height) lets
the height wander off by more than the 5 cm the issue allows; with the flat-ground measurement
both filters hold it. And the covariance while pronking: honest with the adaptive accelerometer
noise, ten times overconfident in velocity without it."""
from dataclasses import replace

import numpy as np
import pytest

from bench_estimator import ControllerDriver
from scenarios import GaitScenario, record, replay

from nabi_estimation.core.ekf import EkfConfig

SECONDS = 20.0
BOUND_M = 0.05


@pytest.fixture(scope="module")
def pronking(kinematics):
    scenario = GaitScenario(lambda sim, kin: ControllerDriver(sim, kin, "pronk", 0.0), duration_s=SECONDS,
                            name="pronk")
    log = record(scenario, seed=3, kinematics=kinematics)
    assert not log.fault
    return log


def height_errors(log, kinematics, flat: bool) -> dict:
    rec = replay(log, estimators=("ekf", "invariant_ekf"), kinematics=kinematics,
                 ekf_config=replace(EkfConfig(), flat_ground=flat))
    flights = ~rec.true_contact.any(axis=1)
    assert flights.mean() > 0.2   # it did pronk
    return {name: np.abs(e["position_m"][:, 2] - rec.truth_position_m[:, 2])
            for name, e in rec.estimates.items()}


def test_the_height_is_held_over_20_s_of_pronking(pronking, kinematics):
    for name, err in height_errors(pronking, kinematics, flat=True).items():
        assert err.max() <= BOUND_M, (name, err.max())
        assert err[-2000:].mean() < 0.02, name   # not just inside the bound: near the truth


def test_without_the_ground_the_dissertations_filter_drifts_out_of_the_bound(pronking, kinematics):
    """What the issue found (today's code before the change): the same run, flat_ground off."""
    err = height_errors(pronking, kinematics, flat=False)["ekf"]
    assert err.max() > BOUND_M


def velocity_nees_windows(log, kinematics, **config) -> tuple[float, float]:
    """Share of 1 s windows whose mean velocity NEES (3 dof) is inside the 95 % interval of one
    chi-square(3) sample, and the run's mean NEES (the dissertation's EKF)."""
    rec = replay(log, estimators=("ekf",), kinematics=kinematics, ekf_config=replace(EkfConfig(), **config))
    e = rec.estimates["ekf"]
    err = e["velocity_m_s"] - rec.truth_velocity_m_s
    P = e["covariance"][:, 3:6, 3:6]
    nees = np.einsum("ni,ni->n", err, np.linalg.solve(P, err[..., None])[..., 0])
    window = np.floor(rec.t_s - rec.t_s[0]).astype(int)
    means = np.array([nees[window == k].mean() for k in range(window.max() + 1)])
    return float(np.mean((means > 0.2158) & (means < 9.3484))), float(nees.mean())


def test_the_velocity_covariance_is_honest_while_pronking(pronking, kinematics):
    inside, mean = velocity_nees_windows(pronking, kinematics)
    assert inside >= 0.85 and 0.3 < mean < 9.35, (inside, mean)
    inside_off, mean_off = velocity_nees_windows(pronking, kinematics, accel_vibration_gain=0.0)
    assert inside_off < 0.5 and mean_off > 30.0, (inside_off, mean_off)   # the sensor's noise alone


def replay_in_batches(log, kinematics, most: int, **config) -> tuple[float, float]:
    """The estimator node's catch-up (a starved node fuses 5-7 samples a step, merged by
    `merge_imu_samples`), offline: the horizontal velocity RMSE and the largest height error."""
    from nabi_estimation.core.contact import ContactDetector
    from nabi_estimation.core.ekf import LegImuEkf
    from nabi_estimation.estimator_node import merge_imu_samples

    rng = np.random.default_rng(0)
    f = LegImuEkf(kinematics, replace(EkfConfig(), **config))
    detector = ContactDetector(kinematics, initial_contact=log.true_contact[0])
    truth0 = log.truth[0]
    f.initialize(log.imu[0].stamp_s, log.joints[0].position_rad, log.true_contact[0],
                 truth0.orientation_world_xyzw, truth0.position_world_m)
    k, v_err, z_err = 1, [], []
    while k < len(log.imu):
        batch = log.imu[k:k + int(rng.integers(most - 2, most + 1))]
        k += len(batch)
        imu = merge_imu_samples(batch) if len(batch) > 1 else batch[0]
        joints, truth = log.joints[k - 1], log.truth[k - 1]
        contact = detector.update_measurements(joints, R_WB=f.R_WB, v_base_world_m_s=f.velocity_m_s,
                                               omega_base_rad_s=imu.angular_velocity_rad_s).in_contact
        f.step_sample(imu, joints.position_rad, contact)
        v_err.append(f.velocity_m_s[:2] - truth.linear_velocity_world_m_s[:2])
        z_err.append(f.position_m[2] - truth.position_world_m[2])
    return float(np.sqrt(np.mean(np.sum(np.square(v_err), axis=1)))), float(np.abs(z_err).max())


@pytest.fixture(scope="module")
def directional(kinematics):
    """Directional pronking at 0.4 m/s, 12 s (the stand-up and the spread included)."""
    scenario = GaitScenario(lambda sim, kin: ControllerDriver(sim, kin, "jump", 0.4), duration_s=12.0,
                            name="jump")
    log = record(scenario, seed=0, kinematics=kinematics)
    assert not log.fault
    return log


def test_a_starved_estimator_s_catch_up_steps_keep_the_estimate(directional, kinematics):
    """Through the running graph on the wall clock the estimator, starved, fused 5-7 samples a
    step, and the adaptive accelerometer noise applied to those merged samples biased the
    velocity until directional pronking fell; it is for single samples only."""
    v_rmse, z_max = replay_in_batches(directional, kinematics, 7)
    assert v_rmse < 0.03 and z_max < BOUND_M, (v_rmse, z_max)
    v_rmse_all, _ = replay_in_batches(directional, kinematics, 7, max_sample_interval_s=1.0)
    assert v_rmse_all > 2 * v_rmse   # what it did with the term on every step
