"""Stand-in for the state estimator while nabi_estimation's EKF is being written. No ROS.

`estimate_from_ground_truth` builds the `StateEstimate` the gait controller consumes from the
simulator's true base state, with the attitude taken from the IMU's onboard filter (as the real
robot would have it) and the foot positions from leg kinematics. The controller only ever sees a
StateEstimate, so the EKF replaces this function without any change to the controller.
Duck-typed on purpose: this core must not import the simulator package.
"""
from __future__ import annotations

import numpy as np

from nabi_model.robot_interface import ImuSample, StateEstimate
from nabi_model.rotation import unit_quat_xyzw_to_matrix


def estimate_from_ground_truth(ground_truth, imu: ImuSample | None = None,
                               foot_position_B_m: np.ndarray | None = None,
                               foot_contact: np.ndarray | None = None) -> StateEstimate:
    """A StateEstimate from the simulator's truth.

    Args:
        ground_truth: anything with ``stamp_s``, ``position_world_m`` (3,),
            ``orientation_world_xyzw`` (4,), ``linear_velocity_world_m_s`` (3,) and
            ``angular_velocity_base_rad_s`` (3,) (nabi_sim's GroundTruth); world = odom here.
        imu: when given, its orientation (the onboard filter's attitude) replaces the true one.
        foot_position_B_m: (2, 3) feet in base_link (LEG_NAMES order), to express in odom;
            zeros when None.
        foot_contact: (2,) bool, e.g. from the simulator's contacts; all False when None.
    """
    q = np.asarray(imu.orientation_xyzw if imu is not None
                   else ground_truth.orientation_world_xyzw, dtype=float)
    r = np.asarray(ground_truth.position_world_m, dtype=float)
    feet = np.zeros((2, 3))
    if foot_position_B_m is not None:
        feet = r + np.asarray(foot_position_B_m, dtype=float) @ unit_quat_xyzw_to_matrix(q.tolist()).T
    contact = np.zeros(2, dtype=bool) if foot_contact is None else np.asarray(foot_contact, bool)
    return StateEstimate(stamp_s=float(ground_truth.stamp_s), position_odom_m=r.copy(),
                         orientation_odom_xyzw=q.copy(),
                         linear_velocity_odom_m_s=np.array(ground_truth.linear_velocity_world_m_s,
                                                           dtype=float),
                         angular_velocity_base_rad_s=np.array(
                             ground_truth.angular_velocity_base_rad_s, dtype=float),
                         foot_position_odom_m=feet, foot_contact=contact, healthy=True)
