"""Filter consistency on simulated runs: the normalised estimation error squared (NEES) of the
EKF's velocity and position against the simulator's truth, averaged over seeded runs of the
scripted sway-and-squat motion, within its chi-square bounds (Bar-Shalom's ensemble test).

The filter here is configured with the simulator's noise (its IMU figures, its practically exact
kinematics), because consistency is a property of a filter whose model matches the data; the
defaults carry margins for the real robot and are conservative in the simulator. The adaptive
accelerometer noise (accel_vibration_gain) is off here: in this smooth scripted motion the
sensor's model is the whole truth, and the term would only make the filter timid; where it is
needed, pronking, its consistency is checked in test/test_estimation_height.py.
"""
import numpy as np
import pytest
from scipy.stats import chi2

from nabi_estimation.core.ekf import EkfConfig
from nabi_estimation.core.so3 import log_so3

from scenarios import SwaySquatScenario, record, replay

SEEDS = (1, 2, 3)
DURATION_S = 3.0
SIM_MATCHED = EkfConfig(
    accel_noise_density_m_s2_rthz=1.4e-3, gyro_noise_density_rad_s_rthz=6.1e-5,
    accel_bias_random_walk_m_s3_rthz=4e-4, gyro_bias_random_walk_rad_s2_rthz=2e-5,
    initial_accel_bias_std_m_s2=5e-3, initial_gyro_bias_std_rad_s=5e-4,
    initial_position_std_m=1e-4, initial_attitude_std_rad=(1e-4, 1e-4, 1e-4),
    initial_velocity_std_m_s=0.01, kinematics_noise_std_m=1e-5, encoder_noise_std_rad=1e-5,
    foot_stance_noise_density_m_rts=1.5e-4, accel_vibration_gain=0.0)
N = len(SEEDS)
LO, HI = chi2.ppf(0.025, 3 * N) / N, chi2.ppf(0.975, 3 * N) / N   # 95 % two-sided, 3 dof


@pytest.fixture(scope="module")
def logs(kinematics):
    return [record(SwaySquatScenario(duration_s=DURATION_S), seed=s, kinematics=kinematics)
            for s in SEEDS]


def ensemble_nees(logs, kinematics, config, estimator="ekf"):
    """Per time step, the NEES averaged over the runs, for position, velocity, attitude."""
    out = {"position": [], "velocity": [], "attitude": []}
    recs = [replay(log, estimators=(estimator,), contact_source="truth", ekf_config=config,
                   kinematics=kinematics) for log in logs]
    for rec in recs:
        e = rec.estimates[estimator]
        P = e["covariance"]
        errors = {"position": e["position_m"] - rec.truth_position_m,
                  "velocity": e["velocity_m_s"] - rec.truth_velocity_m_s,
                  "attitude": np.array([log_so3(Re.T @ Rt)
                                        for Re, Rt in zip(e["R"], rec.truth_R)])}
        for k, (name, err) in enumerate(errors.items()):
            Pb = P[:, 3 * k:3 * k + 3, 3 * k:3 * k + 3]
            out[name].append(np.einsum("ni,ni->n", err,
                                       np.linalg.solve(Pb, err[..., None])[..., 0]))
        assert e["resets"] == 0
    return {name: np.mean(v, axis=0) for name, v in out.items()}, recs


@pytest.fixture(scope="module")
def matched(logs, kinematics):
    return ensemble_nees(logs, kinematics, SIM_MATCHED)


@pytest.fixture(scope="module", params=["ekf", "invariant_ekf"])
def matched_both(request, logs, kinematics, matched):
    """The dissertation's EKF and the invariant EKF, the same runs and noise model (the
    invariant filter's covariance in the EKF's convention, see invariant_ekf.py)."""
    return matched if request.param == "ekf" else ensemble_nees(logs, kinematics, SIM_MATCHED, request.param)


def test_velocity_nees_within_chi_square_bounds(matched_both):
    nees = matched_both[0]["velocity"]
    assert LO < nees.mean() < HI
    assert np.mean((nees > LO) & (nees < HI)) > 0.85


def test_position_and_attitude_nees_within_chi_square_bounds(matched_both):
    for name in ("position", "attitude"):
        nees = matched_both[0][name]
        assert LO < nees.mean() < HI, name
        assert np.mean(nees > HI) < 0.05, name       # never overconfident for long


def test_an_overconfident_filter_fails_the_same_check(logs, kinematics):
    from dataclasses import replace

    c = SIM_MATCHED
    overconfident = replace(c, accel_noise_density_m_s2_rthz=c.accel_noise_density_m_s2_rthz / 10,
                            foot_stance_noise_density_m_rts=c.foot_stance_noise_density_m_rts / 10,
                            nis_gate=1e9)
    nees = ensemble_nees(logs[:1], kinematics, overconfident)[0]["velocity"]
    assert nees.mean() > HI


def test_rolling_foot_compensation_reduces_the_velocity_error(logs, kinematics, matched):
    from dataclasses import replace

    def rmse_x(recs):
        return np.sqrt(np.mean([np.mean((r.estimates["ekf"]["velocity_m_s"][:, 0]
                                         - r.truth_velocity_m_s[:, 0]) ** 2) for r in recs]))

    point_foot = [replay(log, estimators=("ekf",), contact_source="truth",
                         ekf_config=replace(SIM_MATCHED, foot_radius_m=0.0),
                         kinematics=kinematics) for log in logs]
    assert rmse_x(matched[1]) < 0.6 * rmse_x(point_foot)


def test_detected_contacts_and_default_filter_against_the_baseline(logs, kinematics):
    """With the proprioceptive contacts and the default (robot) tuning: no reset, contacts
    right, and the EKF's horizontal velocity better than the section 4.6 baseline's."""
    rec = replay(logs[0], kinematics=kinematics)
    assert rec.estimates["ekf"]["resets"] == 0
    assert np.mean(rec.used_contact == rec.true_contact) > 0.99

    def rmse_xy(name):
        err = rec.estimates[name]["velocity_m_s"][:, :2] - rec.truth_velocity_m_s[:, :2]
        return np.sqrt(np.mean(np.sum(err ** 2, axis=1)))

    assert rmse_xy("ekf") < 0.01
    assert rmse_xy("ekf") < rmse_xy("baseline")
