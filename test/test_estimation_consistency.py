"""An honest covariance (issue 14): the filters with the simulator's noise model
(`ekf.SIMULATOR_NOISE`) against the simulator's truth, standing with pushes and pronking, both
filters: the position and velocity NEES inside the 95 % bounds of one 3-dof sample in at least
90 % of the 1 s windows, as bench_estimator.py measures it. And why the load-driven terms are
there: the same figures without them (a fixed stance-foot noise and kinematic error) are
inside in too few windows in at least one of the two runs."""

import pytest

from bench_estimator import TRUTH_PRIORS, ControllerDriver, nees_windows, scenarios
from scenarios import GaitScenario, record, replay

from nabi_estimation.core.ekf import noise_model

WINDOWS_INSIDE = 0.9
PRONK_S = 12.0


@pytest.fixture(scope="module")
def logs(kinematics):
    stand = scenarios(quick=False)["stand_push"]()     # 10 s, six pushes
    pronk = GaitScenario(lambda sim, kin: ControllerDriver(sim, kin, "pronk", 0.0), duration_s=PRONK_S,
                         name="pronk")
    out = {"stand_push": record(stand, seed=1, kinematics=kinematics),
           "pronk": record(pronk, seed=1, kinematics=kinematics)}
    assert not any(log.fault for log in out.values())
    return out


def windows_inside(log, kinematics, config) -> dict:
    """(run's filter, block) -> the share of 1 s windows whose mean NEES is inside the bounds."""
    rec = replay(log, estimators=("ekf", "invariant_ekf"), kinematics=kinematics, ekf_config=config)
    out = {}
    for name, e in rec.estimates.items():
        P = e["covariance"]
        for k, (block, est, true) in enumerate((("position", e["position_m"], rec.truth_position_m),
                                                ("velocity", e["velocity_m_s"], rec.truth_velocity_m_s))):
            out[name, block] = nees_windows(rec.t_s, est - true,
                                            P[:, 3 * k:3 * k + 3, 3 * k:3 * k + 3])["windows_inside"]
    return out


def test_the_simulators_noise_model_gives_an_honest_position_and_velocity(logs, kinematics):
    config = noise_model("simulator", **TRUTH_PRIORS)
    for run, log in logs.items():
        inside = windows_inside(log, kinematics, config)
        assert all(v >= WINDOWS_INSIDE for v in inside.values()), (run, inside)


def test_without_the_load_driven_terms_the_same_figures_are_not_honest(logs, kinematics):
    config = noise_model("simulator", **TRUTH_PRIORS, foot_accel_noise_gain=0.0,
                         kinematics_accel_noise_gain=0.0)
    worst = min(min(windows_inside(log, kinematics, config).values()) for log in logs.values())
    assert worst < WINDOWS_INSIDE
