"""What the EKF reports: its state, covariance, estimate and diagnostics, and its Jacobians. No ROS.

`EkfReadout` is a part of `ekf.LegImuEkf` (a mixin): its methods read the filter's state, set up
in `LegImuEkf.__init__`; none of them changes the estimate. Besides the filter's own readings
(`state`, `covariance`, `diagnostics`, ...) it answers the `estimator.Estimator` interface's
(`report`, `contact_motion`, `diagnostic_values`, `flat_ground`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from nabi_model.robot_interface import StateEstimate

from nabi_estimation.core.ekf_model import (_F0, _POSE_IDX, ERR_BF, ERR_BW, ERR_PHI, ERR_R, ERR_V,
                                            N_ERR, N_LEGS, EkfState)
from nabi_estimation.core.estimator import EstimatorReport, nan_as
from nabi_estimation.core.so3 import matrix_to_quat_xyzw


@dataclass
class EkfDiagnostics:
    """What the filter reports besides the state. Per-leg arrays in LEG_NAMES order; NaN where a
    foot was not updated at the last step.

    innovation_m (N_LEGS, 3): s~_i - s_hat_i in B; nis (N_LEGS,): y_i^T S_ii^-1 y_i (3 dof);
    innovation_covariance_m2 (N_LEGS, 3, 3): S_ii; rejected (N_LEGS,): gated by nis_gate;
    position_std_m, velocity_std_m_s, attitude_std_rad (3,): sqrt of the covariance diagonal.
    health_reason: why ``healthy`` is False ("" when it is True): the reset of this step, or
    the running mean NIS over its bound. ground_innovation_m (N_LEGS,): g - p_i,z of the last
    step's ground-height measurement (NaN: none); ground_rejected: stance-foot measurements
    beyond the gate since the start; mean_nis_per_dof: the larger running mean of the
    consistency check (kinematic, ground-height).
    """
    stamp_s: float
    healthy: bool
    innovation_m: np.ndarray
    nis: np.ndarray
    innovation_covariance_m2: np.ndarray
    rejected: np.ndarray
    reset_count: int
    last_reset_reason: str
    last_reset_stamp_s: float
    skipped_imu_samples: int
    position_std_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity_std_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    attitude_std_rad: np.ndarray = field(default_factory=lambda: np.zeros(3))
    health_reason: str = ""
    ground_innovation_m: np.ndarray = field(default_factory=lambda: np.full(N_LEGS, np.nan))
    ground_rejected: int = 0
    mean_nis_per_dof: float = math.nan


class EkfReadout:
    """The readings of `ekf.LegImuEkf` (module docstring)."""

    # --- Jacobians, for the tests and for anyone who wants them ------------------------------
    def transition_jacobian(self, dt_s: float, gyro_rad_s, accel_m_s2) -> np.ndarray:
        """F (21, 21) of the prediction from the current state (the one `predict` uses)."""
        b = self._x[ERR_BF.start:ERR_BW.stop].tolist()
        w = np.asarray(gyro_rad_s, dtype=float).tolist()
        f = np.asarray(accel_m_s2, dtype=float).tolist()
        self._transition(float(dt_s), w[0] - b[3], w[1] - b[4], w[2] - b[5], f[0] - b[0],
                         f[1] - b[1], f[2] - b[2], self._R.ravel().tolist())
        return self._F.copy()

    def process_noise(self, dt_s: float) -> np.ndarray:
        """Q_d (21, 21) for dt_s with the current contact flags."""
        self._set_process_noise(float(dt_s))
        return self._Q.copy()

    def measurement_jacobian(self, legs=tuple(range(N_LEGS))) -> np.ndarray:
        """H (3 len(legs), 21) of the foot measurement (4.62) at the current state."""
        b = self._buffers[tuple(legs)]
        self._fill_H(b)
        return b.H.copy()

    # --- state access -------------------------------------------------------------------------
    @property
    def stamp_s(self) -> float:
        return self._stamp

    @property
    def state(self) -> EkfState:
        """A copy of the nominal state."""
        x = self._x
        return EkfState(x[ERR_R].copy(), x[ERR_V].copy(), self._R.copy(),
                        x[_F0:_F0 + 3 * N_LEGS].reshape(N_LEGS, 3).copy(), x[ERR_BF].copy(),
                        x[ERR_BW].copy())

    def set_state(self, state: EkfState, covariance=None) -> None:
        """Overwrite the nominal state (and the covariance (21, 21) when given). For tests."""
        x = self._x
        x[ERR_R] = state.position_m
        x[ERR_V] = state.velocity_m_s
        x[ERR_PHI] = 0.0
        x[_F0:_F0 + 3 * N_LEGS] = np.asarray(state.foot_position_m, dtype=float).ravel()
        x[ERR_BF] = state.accel_bias_m_s2
        x[ERR_BW] = state.gyro_bias_rad_s
        self._R[:] = state.R_WB
        if covariance is not None:
            P = np.asarray(covariance, dtype=float)
            if P.shape != (N_ERR, N_ERR):
                raise ValueError(f"covariance must be ({N_ERR}, {N_ERR}), got {P.shape}")
            self._P[:] = P

    @property
    def covariance(self) -> np.ndarray:
        """A copy of P (21, 21), error-state order ERROR_STATE_SLICES."""
        return self._P.copy()

    def pose_velocity_covariance(self) -> tuple[np.ndarray, np.ndarray]:
        """The blocks a nav_msgs/Odometry carries, without copying P whole: the pose's (6, 6)
        in the order (r, phi) -- m^2, m rad, rad^2 -- and the velocity's (3, 3) in W, m^2/s^2."""
        P = self._P
        return P[_POSE_IDX], P[ERR_V, ERR_V]

    @property
    def contact(self) -> np.ndarray:
        return np.array(self._contact, dtype=bool)

    @property
    def ground_height_m(self) -> float:
        """The plane the stance feet's contact points stand on (flat_ground), z in W; NaN
        before a foot has touched the ground."""
        return self._ground_z

    @property
    def health_reason(self) -> str:
        """Why the estimate is not healthy: the last reset's reason on the step that reset, the
        consistency check's otherwise; "" when healthy."""
        if not self._healthy:
            return f"reset: {self.last_reset_reason}"
        return self._consistency_reason

    @property
    def healthy(self) -> bool:
        return self._healthy and not self._consistency_reason

    @property
    def position_m(self) -> np.ndarray:
        return self._x[ERR_R].copy()

    @property
    def velocity_m_s(self) -> np.ndarray:
        return self._x[ERR_V].copy()

    @property
    def R_WB(self) -> np.ndarray:
        return self._R.copy()

    @property
    def orientation_xyzw(self) -> np.ndarray:
        return matrix_to_quat_xyzw(self._R)

    @property
    def accel_bias_m_s2(self) -> np.ndarray:
        return self._x[ERR_BF].copy()

    @property
    def gyro_bias_rad_s(self) -> np.ndarray:
        return self._x[ERR_BW].copy()

    @property
    def foot_position_m(self) -> np.ndarray:
        """(N_LEGS, 3) in W: the filter's contact point for a stance foot, the kinematic foot
        position r + R s~ for a foot in the air."""
        out = self._x[_F0:_F0 + 3 * N_LEGS].reshape(N_LEGS, 3) + np.array(self._roll_W)
        for i in range(N_LEGS):
            if not self._contact[i]:
                out[i] = self._x[ERR_R] + self._R @ self._s_meas[i]
        return out

    def estimate(self) -> StateEstimate:
        """The current estimate as the stack's StateEstimate (odom frame)."""
        return StateEstimate(stamp_s=self._stamp, position_odom_m=self.position_m,
                             orientation_odom_xyzw=self.orientation_xyzw,
                             linear_velocity_odom_m_s=self.velocity_m_s,
                             angular_velocity_base_rad_s=np.array(self._omega_B),
                             foot_position_odom_m=self.foot_position_m,
                             foot_contact=self.contact, healthy=self.healthy)

    def diagnostics(self) -> EkfDiagnostics:
        """Innovations, NIS and covariances of the last step, and the reset record."""
        innov = np.full((N_LEGS, 3), np.nan)
        nis = np.full(N_LEGS, np.nan)
        S_ii = np.full((N_LEGS, 3, 3), np.nan)
        rejected = np.zeros(N_LEGS, dtype=bool)
        records = []
        last = self._last
        while last is not None:  # a gated update keeps the full attempt as its `attempt`
            records.append(last)
            last = last.attempt
        for r in reversed(records):
            b = r.buffers
            for k, i in enumerate(b.legs):
                innov[i] = r.innovation[3 * k:3 * k + 3]
                nis[i] = r.nis[k]
                S_ii[i] = b.S[3 * k:3 * k + 3, 3 * k:3 * k + 3]
                rejected[i] = r.rejected[k]
        d = np.sqrt(np.maximum(self._P.diagonal(), 0.0))
        return EkfDiagnostics(self._stamp, self.healthy, innov, nis, S_ii, rejected,
                              self.reset_count, self.last_reset_reason, self.last_reset_stamp_s,
                              self.skipped_imu_samples, d[ERR_R].copy(), d[ERR_V].copy(),
                              d[ERR_PHI].copy(), self.health_reason,
                              np.array(self._ground_y), self.ground_rejected,
                              max(self._mean_nis, key=lambda m: -math.inf if m != m else m))

    # --- as an estimator.Estimator ----------------------------------------------------------------
    @property
    def flat_ground(self) -> bool:
        """Whether the stance feet are held on the plane the filter started on (EkfConfig)."""
        return self._flat

    def contact_motion(self) -> tuple[np.ndarray, np.ndarray]:
        """(R_WB, v_W): the estimate before the next sample, for the contact detector's
        foot-speed test (a foot moving through the air is not standing however the leg's
        torques read)."""
        return self.R_WB, self.velocity_m_s

    def report(self) -> EstimatorReport:
        """`diagnostics` as estimator/status's figures."""
        d = self.diagnostics()
        # (per value in Python: numpy's calls on these two- and three-element arrays cost
        # more than the values; NaN, "no update this step", goes out as -1)
        return EstimatorReport(
            healthy=bool(d.healthy), health_reason=d.health_reason, reset_count=int(d.reset_count),
            last_reset_reason=d.last_reset_reason,
            mean_nis_per_dof=nan_as(float(d.mean_nis_per_dof)),
            ground_innovation_m=d.ground_innovation_m.tolist(),  # (NaN: in the air)
            ground_rejected_count=int(d.ground_rejected),
            innovation_norm_m=[nan_as(math.sqrt(x * x + y * y + z * z))
                               for x, y, z in d.innovation_m.tolist()],
            nis=[nan_as(v) for v in d.nis.tolist()],
            # (square roots of the clipped diagonal: finite, or the filter has reset)
            position_std_m=max(d.position_std_m.tolist()),
            velocity_std_m_s=max(d.velocity_std_m_s.tolist()))

    def diagnostic_values(self) -> dict[str, str]:
        """Resets, flat ground, the ground measurements refused and re-levels, health."""
        return {"resets": str(self.reset_count), "last_reset_reason": self.last_reset_reason,
                "flat_ground": str(bool(self.flat_ground)),
                "ground_rejected": str(self.ground_rejected),
                "ground_relevels": str(self.ground_relevels), "health_reason": self.health_reason}
