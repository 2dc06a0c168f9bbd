"""The one interface every kind of estimator implements (`Estimator`), and what it reports. No ROS.

The kinds: the dissertation's EKF (`ekf.LegImuEkf`, section 4.5), the invariant EKF
(`invariant_ekf.InvariantEkf`) and the kinematic baseline (`kinematic_estimator.
KinematicEstimator`, section 4.6); `kinds.make_estimator` builds one by name. The estimator node
calls only this interface, so it runs each kind alike: a kind without a covariance, resets or
innovations (the baseline) says so through the same calls (None, 0, "", an `EstimatorReport` of
defaults) instead of the node asking which kind it runs.
"""
from __future__ import annotations

from typing import NamedTuple, Protocol, Sequence, runtime_checkable

import numpy as np

from nabi_model.robot_interface import ImuSample, StateEstimate


class EstimatorReport(NamedTuple):
    """The figures of nabi_msgs/EstimatorStatus an estimator gives (its other fields are the
    node's). Plain numbers; a NaN figure ("no update this step") goes out as -1 (`nan_as`).
    The defaults are those of an estimator that has no filter to report on (the baseline)."""
    healthy: bool = True
    health_reason: str = ""
    reset_count: int = 0
    last_reset_reason: str = ""
    mean_nis_per_dof: float = 0.0
    ground_innovation_m: Sequence[float] = ()
    ground_rejected_count: int = 0
    innovation_norm_m: Sequence[float] = ()
    nis: Sequence[float] = ()
    position_std_m: float = 0.0
    velocity_std_m_s: float = 0.0


def nan_as(value: float, fill: float = -1.0) -> float:
    """`value`, or `fill` where it is NaN (what np.nan_to_num(value, nan=fill) gives for a
    finite value or NaN; an infinity goes out as itself, where nan_to_num made it +-1.8e308)."""
    return fill if value != value else value


@runtime_checkable
class Estimator(Protocol):
    """What the estimator node runs, one IMU sample at a time (module docstring).

    Attributes: ``initialized``; ``reset_count`` and ``last_reset_reason`` (divergence resets
    since the start); ``health_reason`` ("" while healthy); ``flat_ground`` (whether it holds
    the stance feet on a horizontal plane).
    """
    initialized: bool
    reset_count: int
    last_reset_reason: str

    @property
    def health_reason(self) -> str: ...

    @property
    def flat_ground(self) -> bool: ...

    def initialize_from_imu(self, imu: ImuSample, q_joints_rad, contact,
                            foot_height_m: float = 0.0) -> None:
        """Start at the first sample: attitude from the IMU, feet from the joint angles (6,)
        rad and the contacts (N_LEGS,) bool, the stance feet ``foot_height_m`` above odom's
        origin where the kind places its base by them."""

    def step_imu(self, imu: ImuSample, q_joints_rad, dq_joints_rad_s, contact,
                 joints_fresh: bool = True) -> bool:
        """One IMU sample with the latest joint angles (6,) rad and rates (6,) rad/s and the
        contacts; ``joints_fresh`` False: the joint state is too old for a kinematic update.
        True when the step gave an estimate to publish."""

    def estimate(self) -> StateEstimate:
        """The current estimate (odom frame)."""

    def contact_motion(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(R_WB (3, 3), v_W (3,) m/s) for the contact detector's foot-speed test, or None
        where the estimate's velocity comes from the contacts themselves."""

    def pose_velocity_covariance(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The pose's (6, 6) covariance (r, phi) and the velocity's (3, 3) in W, or None."""

    def report(self) -> EstimatorReport:
        """The estimator/status figures of the last step."""

    def diagnostic_values(self) -> dict[str, str]:
        """The key-value pairs it adds to the node's diagnostics."""

    def reconfigure(self, config) -> None:
        """Take a new `EkfConfig` from the next sample on (a kind without its figures keeps
        them for nothing)."""
