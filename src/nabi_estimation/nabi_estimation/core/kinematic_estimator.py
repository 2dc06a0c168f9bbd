"""The kinematic estimator NABi-2 used before the EKF (dissertation section 4.6): the baseline.

"While the feet are in contact with the ground, the joint encoders can be used to describe the
configuration of the feet in the body frame, while the IMU can be used to measure orientation
... During flight, the positions and velocities of the body in the world frame can only be
obtained through integration of the IMU." No ROS. Concretely, at every IMU sample:

* orientation: the IMU's onboard attitude, R_WB = R_align R_imu (R_align removes the heading
  offset between the IMU's world frame and odom, fixed at `initialize`);
* stance (some foot in contact): each stance foot's world position is anchored when it touches
  down, ``a_i = r + R_WB s_i``; the base position is the mean of ``a_i - R_WB s_i`` over the feet
  that were already down, and the base velocity the mean over the stance feet of the
  stance-foot velocity mapped back, ``v = -R_WB (J_i dq_i + w x s_i)`` (the foot is at rest);
* flight (no foot down): ``a = R_WB f~ + g``, ``v += a dt``, ``r += v dt + a dt^2 / 2``, with the
  raw accelerometer (no bias estimate, which is why it drifts).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nabi_model.errors import ConfigError
from nabi_model.names import LEG_NAMES
from nabi_model.robot_interface import ImuSample, JointMeasurements, StateEstimate

from nabi_estimation.core.estimator import EstimatorReport
from nabi_estimation.core.foot_kinematics import FootKinematics
from nabi_estimation.core.so3 import matrix_to_quat_xyzw, quat_xyzw_to_matrix, rot_z, yaw_of

N_LEGS = len(LEG_NAMES)


@dataclass(frozen=True)
class KinematicEstimatorConfig:
    """gravity_m_s2: |g|; max_imu_gap_s: longer IMU intervals are not integrated across (the
    step only re-reads the kinematics)."""
    gravity_m_s2: float = 9.81
    max_imu_gap_s: float = 0.05

    def __post_init__(self):
        for key, value in self.__dict__.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(key, f"must be finite and > 0, got {value!r}")


class KinematicEstimator:
    """Leg odometry in stance, IMU integration in flight, IMU attitude throughout (4.6).

    Args:
        kinematics: `nabi_model.kinematics.LegKinematics` of the robot.
        config: see KinematicEstimatorConfig.
        foot_kinematics: a `FootKinematics` to share; default one of its own.

    It is an `estimator.Estimator` with nothing of a filter to report: no covariance, no
    resets, always healthy, no ground model (`report` gives EstimatorReport's defaults).
    """
    reset_count = 0
    last_reset_reason = ""
    health_reason = ""
    flat_ground = False

    def __init__(self, kinematics, config: KinematicEstimatorConfig = KinematicEstimatorConfig(),
                 foot_kinematics: FootKinematics | None = None):
        if not isinstance(config, KinematicEstimatorConfig):
            raise ValueError("config must be a KinematicEstimatorConfig")
        self.config = config
        self._feet = foot_kinematics or FootKinematics(kinematics)
        self._g = np.array([0.0, 0.0, -config.gravity_m_s2])
        self._r = np.zeros(3)
        self._v = np.zeros(3)
        self._R = np.eye(3)
        self._R_align = np.eye(3)
        self._omega = np.zeros(3)
        self._anchor = np.zeros((N_LEGS, 3))
        self._foot_W = np.zeros((N_LEGS, 3))
        self._contact = [False] * N_LEGS
        self._stamp = math.nan
        self.initialized = False

    def initialize(self, stamp_s: float, q_joints_rad, contact, imu_orientation_xyzw,
                   position_m=(0.0, 0.0, 0.0), velocity_m_s=(0.0, 0.0, 0.0),
                   orientation_xyzw=None) -> None:
        """Start at ``position_m`` / ``velocity_m_s`` (W). With ``orientation_xyzw`` (the known
        base attitude in odom), the heading offset between it and ``imu_orientation_xyzw`` is
        removed from every later IMU attitude; without it odom is the IMU's world frame."""
        R_imu = quat_xyzw_to_matrix(imu_orientation_xyzw)
        self._R_align = np.eye(3)
        if orientation_xyzw is not None:
            R_true = quat_xyzw_to_matrix(orientation_xyzw)
            self._R_align = rot_z(yaw_of(R_true) - yaw_of(R_imu))
        self._R = self._R_align @ R_imu
        self._r = np.array(position_m, dtype=float)
        self._v = np.array(velocity_m_s, dtype=float)
        s, _ = self._feet.compute(np.asarray(q_joints_rad, dtype=float))
        self._contact = [bool(c) for c in contact]
        self._anchor = self._r + s @ self._R.T
        self._foot_W = self._anchor.copy()
        self._stamp = float(stamp_s)
        self.initialized = True

    def step(self, stamp_s: float, imu_orientation_xyzw, gyro_rad_s, accel_m_s2, q_joints_rad,
             dq_joints_rad_s, contact) -> None:
        """One IMU sample with the latest joint angles (6,) rad and rates (6,) rad/s and the
        contact flags (N_LEGS,) bool."""
        dt = stamp_s - self._stamp
        if not dt > 0.0:
            return
        self._stamp = stamp_s
        R = self._R_align @ quat_xyzw_to_matrix(imu_orientation_xyzw)
        self._R = R
        self._omega = np.asarray(gyro_rad_s, dtype=float)
        s, _ = self._feet.compute(np.asarray(q_joints_rad, dtype=float))
        v_rel_B = self._feet.foot_velocity_B(dq_joints_rad_s) + np.cross(self._omega, s)
        c = [bool(v) for v in contact]
        kept = [i for i in range(N_LEGS) if c[i] and self._contact[i]]
        stance = [i for i in range(N_LEGS) if c[i]]
        s_W = s @ R.T
        if kept:    # leg odometry from the anchored footholds
            self._r = np.mean([self._anchor[i] - s_W[i] for i in kept], axis=0)
        elif dt <= self.config.max_imu_gap_s:   # flight (or the first touchdown): integrate
            a = R @ np.asarray(accel_m_s2, dtype=float) + self._g
            self._r = self._r + self._v * dt + 0.5 * dt * dt * a
            self._v = self._v + a * dt
        if stance:
            self._v = -np.mean(v_rel_B[stance] @ R.T, axis=0)
        for i in stance:
            if not self._contact[i]:
                self._anchor[i] = self._r + s_W[i]   # touchdown: anchor the foothold
        self._foot_W = self._r + s_W
        for i in stance:
            self._foot_W[i] = self._anchor[i]
        self._contact = c

    def step_sample(self, imu: ImuSample, joints: JointMeasurements, contact) -> None:
        """`step` with an ImuSample and the latest JointMeasurements."""
        self.step(imu.stamp_s, imu.orientation_xyzw, imu.angular_velocity_rad_s,
                  imu.linear_acceleration_m_s2, joints.position_rad, joints.velocity_rad_s,
                  contact)

    # --- as an estimator.Estimator ----------------------------------------------------------------
    def initialize_from_imu(self, imu: ImuSample, q_joints_rad, contact,
                            foot_height_m: float = 0.0) -> None:
        """`initialize` at the odom origin, odom the IMU's world frame. ``foot_height_m`` is
        not used: the baseline's position is relative to where it started."""
        self.initialize(imu.stamp_s, q_joints_rad, contact, imu.orientation_xyzw)

    def step_imu(self, imu: ImuSample, q_joints_rad, dq_joints_rad_s, contact,
                 joints_fresh: bool = True) -> bool:
        """`step` with an ImuSample; the latest joint state however old (``joints_fresh`` is
        not used: the leg odometry has nothing else to go on). Always True."""
        self.step(imu.stamp_s, imu.orientation_xyzw, imu.angular_velocity_rad_s,
                  imu.linear_acceleration_m_s2, q_joints_rad, dq_joints_rad_s, contact)
        return True

    def contact_motion(self) -> None:
        """None: the baseline's velocity comes from the contacts (the detector uses the IMU's
        attitude alone)."""
        return None

    def pose_velocity_covariance(self) -> None:
        """None: the baseline keeps no covariance."""
        return None

    def report(self) -> EstimatorReport:
        return EstimatorReport()

    def diagnostic_values(self) -> dict[str, str]:
        return {}

    def reconfigure(self, config) -> None:
        """The EKF's configuration (the node's ekf.* parameters) is not the baseline's: kept for
        nothing."""

    # --- state access ---------------------------------------------------------------------------
    @property
    def position_m(self) -> np.ndarray:
        return self._r.copy()

    @property
    def velocity_m_s(self) -> np.ndarray:
        return self._v.copy()

    @property
    def R_WB(self) -> np.ndarray:
        return self._R.copy()

    def estimate(self) -> StateEstimate:
        return StateEstimate(stamp_s=self._stamp, position_odom_m=self._r.copy(),
                             orientation_odom_xyzw=matrix_to_quat_xyzw(self._R),
                             linear_velocity_odom_m_s=self._v.copy(),
                             angular_velocity_base_rad_s=self._omega.copy(),
                             foot_position_odom_m=self._foot_W.copy(),
                             foot_contact=np.array(self._contact, dtype=bool))
