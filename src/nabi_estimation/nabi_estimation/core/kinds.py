"""The kinds of estimator by name, each an `estimator.Estimator`, and `make_estimator`. No ROS.

ekf            `ekf.LegImuEkf`, the Bloesch 2012 error-state EKF (dissertation section 4.5)
invariant_ekf  `invariant_ekf.InvariantEkf` (Hartley et al. 2020), on the same inputs
kinematic      `kinematic_estimator.KinematicEstimator`, the section 4.6 baseline
"""
from __future__ import annotations

from nabi_estimation.core.ekf import EkfConfig, LegImuEkf
from nabi_estimation.core.estimator import Estimator
from nabi_estimation.core.foot_kinematics import FootKinematics
from nabi_estimation.core.invariant_ekf import InvariantEkf
from nabi_estimation.core.kinematic_estimator import KinematicEstimator

ESTIMATORS = {
    "ekf": lambda kinematics, config, feet: LegImuEkf(kinematics, config, foot_kinematics=feet),
    "invariant_ekf": lambda kinematics, config, feet: InvariantEkf(kinematics, config,
                                                                   foot_kinematics=feet),
    # (its own configuration's defaults: the EkfConfig's noise figures are not its)
    "kinematic": lambda kinematics, config, feet: KinematicEstimator(kinematics,
                                                                     foot_kinematics=feet),
}
"""kind -> builder(kinematics, EkfConfig, FootKinematics or None), in the order the node lists."""


def make_estimator(kind: str, kinematics, config: EkfConfig = EkfConfig(),
                   foot_kinematics: FootKinematics | None = None) -> Estimator:
    """The estimator of ``kind`` (one of ESTIMATORS) on `nabi_model.kinematics.LegKinematics`
    ``kinematics``, with ``config`` for the filters and ``foot_kinematics`` to share.

    Raises:
        ValueError: an unknown kind.
    """
    if kind not in ESTIMATORS:
        raise ValueError(f"unknown estimator {kind!r}; choose from {tuple(ESTIMATORS)}")
    return ESTIMATORS[kind](kinematics, config, foot_kinematics)
