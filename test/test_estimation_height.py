"""The estimate's height while pronking (issue 14): 20 s of in-place pronking in the simulator,
driven by the gait controller on the truth, replayed through both filters with the proprioceptive
contacts, as the estimator node runs them. The dissertation's filter alone (no flat ground: its
height is only relative to the feet, and each landing anchors them at the drifted height) lets
the height wander off by more than the 5 cm the issue allows; with the flat-ground measurement
both filters hold it. And the covariance while pronking: honest with the adaptive accelerometer
noise, ten times overconfident in velocity without it."""
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "src" / "nabi_estimation" / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

from bench_estimator import ControllerDriver  # noqa: E402
from scenarios import GaitScenario, record, replay  # noqa: E402

from nabi_estimation.core.ekf import EkfConfig  # noqa: E402
from nabi_model.kinematics import LegKinematics  # noqa: E402
from nabi_model.model import load_pinocchio  # noqa: E402

SECONDS = 20.0
BOUND_M = 0.05


@pytest.fixture(scope="module")
def kinematics():
    return LegKinematics(load_pinocchio())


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
