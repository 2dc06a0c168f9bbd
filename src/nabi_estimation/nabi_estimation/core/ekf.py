"""Error-state EKF fusing the IMU with leg kinematics, the foot contact points kept in the state.

Method: Bloesch et al. 2012 ("State estimation for legged robots: consistent fusion of leg
kinematics and IMU"), as used on NABi-2 in dissertation sections 4.5-4.6 (eqs 4.42-4.62). No ROS.

Where it is:
    ekf_model    the model: state layout (4.42-4.45), prediction (4.48-4.53), F, Q_d, the foot
                 measurement (4.55-4.62), H, R_i, rolling feet, flat ground; reference code
    ekf_config   EkfConfig (noise figures, gates, limits) and the named noise models
    ekf_predict  the prediction's hot path (`EkfPrediction`)
    ekf_update   the update's hot path (`EkfUpdate`, `UpdateRecord`)
    ekf          this module: `LegImuEkf` (initialisation, the per-sample `step`, the
                 consistency and divergence checks, reset, state access, diagnostics)
The names that were defined here before the split (EkfConfig, EkfState, ERR_*, boxplus, ...)
are imported here too, so ``from nabi_estimation.core.ekf import ...`` keeps working.

Consistency: the normalised innovation squared per degree of freedom of each kind of update,
the kinematic one (its feet's NIS / 3) and the ground's (NIS / 1), each 1 on average when the
filter's covariance is honest, is averaged over ``nis_window_s`` (an exponential moving average
in the IMU's time, one sample per step that made such an update). Either mean above
``max_mean_nis_per_dof`` means the filter's errors exceed what its covariance claims: the
estimate is reported unhealthy with the reason (`health_reason`), not reset (its state may
still be the best there is; a consumer decides). It is the self-check a filter can make without
the truth, the running-average NIS test of Bar-Shalom et al. (2001), section 5.4.

Divergence: a non-finite state or covariance, a velocity or tilt covariance past its limit, or
feet whose NIS stays over the gate for `max_rejected_steps` steps reset the filter with a reason
string (`last_reset_reason`); a single foot whose NIS stays high is re-anchored (slip).
"""
from __future__ import annotations

import math

import numpy as np

from nabi_model.config_schema import changed, declarations
from nabi_model.errors import ConfigError, NabiError
from nabi_model.robot_interface import ImuSample

from nabi_estimation.core.ekf_config import (NOISE_MODELS, SIMULATOR_NOISE,  # noqa: F401 (re-exported)
                                             EkfConfig, noise_model)
from nabi_estimation.core.ekf_model import (ERR_BF, ERR_BW, ERR_FOOT, ERR_PHI,  # noqa: F401 (re-exported)
                                            ERR_R, ERR_V, ERROR_STATE_SLICES, N_ERR, N_LEGS,
                                            EkfState, boxminus, boxplus, predicted_foot_measurement,
                                            propagate_nominal)
from nabi_estimation.core.ekf_predict import EkfPrediction
from nabi_estimation.core.ekf_readout import EkfDiagnostics, EkfReadout
from nabi_estimation.core.ekf_update import EkfUpdate, UpdateRecord
from nabi_estimation.core.foot_kinematics import FootKinematics
from nabi_estimation.core.so3 import quat_xyzw_to_matrix

__all__ = ["ERR_BF", "ERR_BW", "ERR_FOOT", "ERR_PHI", "ERR_R", "ERR_V", "ERROR_STATE_SLICES", "N_ERR",
           "N_LEGS", "NOISE_MODELS", "SIMULATOR_NOISE", "EkfConfig", "EkfDiagnostics", "EkfState",
           "EstimatorError", "LegImuEkf", "UpdateRecord", "boxminus", "boxplus", "noise_model",
           "predicted_foot_measurement", "propagate_nominal"]


class EstimatorError(NabiError):
    """The estimator was used out of order (e.g. stepped before it was initialised)."""


class LegImuEkf(EkfPrediction, EkfUpdate, EkfReadout):
    """The Bloesch 2012 error-state EKF of dissertation 4.5 (see the module docstring).

    Args:
        kinematics: `nabi_model.kinematics.LegKinematics` of the robot (foot positions and
            Jacobians in the base frame). Not shared with other threads.
        config: noise model and limits.
        foot_kinematics: a `FootKinematics` to share with the contact detector (one pinocchio
            pass per joint measurement); default one of its own.

    Use: `initialize` (known pose) or `initialize_from_imu`, then `step` once per IMU sample
    with the latest joint angles and contact flags (from `contact.ContactDetector` or the gait
    state). Read `estimate()`, `state`, `covariance` and `diagnostics()`. Not thread-safe.

    The prediction's and the update's hot paths are its bases `EkfPrediction` (ekf_predict) and
    `EkfUpdate` (ekf_update), its readings `EkfReadout` (ekf_readout); the model they implement
    is in ekf_model. It is an `estimator.Estimator` (`initialize_from_imu`, `step_imu`, ...).
    """

    def __init__(self, kinematics, config: EkfConfig = EkfConfig(),
                 foot_kinematics: FootKinematics | None = None):
        if not isinstance(config, EkfConfig):
            raise ValueError(f"config must be an EkfConfig, got {type(config).__name__}")
        self.kinematics = kinematics
        self.config = config
        c = config
        self._g = float(c.gravity_m_s2)
        self._x = np.zeros(N_ERR)   # r, v, (unused phi slot), feet, b_f, b_w
        self._R = np.eye(3)
        self._R_tmp = np.empty((3, 3))
        self._P = np.eye(N_ERR)
        self._P_tmp = np.empty((N_ERR, N_ERR))
        self._F = np.eye(N_ERR)
        # flat indices of the F entries that change at every step, in the order _transition
        # lists them: rows r, v, phi of the phi columns; rows r, v of b_f; phi rows of b_w; the
        # diagonal of F[r, v]
        idx = np.arange(N_ERR * N_ERR).reshape(N_ERR, N_ERR)
        diag3 = np.arange(3)
        self._F_idx = np.concatenate([idx[0:9, ERR_PHI].ravel(), idx[0:6, ERR_BF].ravel(),
                                      idx[ERR_PHI, ERR_BW].ravel(),
                                      idx[ERR_R.start + diag3, ERR_V.start + diag3]])
        self._Q = np.zeros((N_ERR, N_ERR))
        # Q_d's entries (all on the diagonals of its 3x3 blocks), in the order
        # _set_process_noise lists them: r-r, r-v, v-r, v-v, phi, the feet, b_f, b_w
        pairs = [(ERR_R, ERR_R), (ERR_R, ERR_V), (ERR_V, ERR_R), (ERR_V, ERR_V), (ERR_PHI, ERR_PHI),
                 *((fs, fs) for fs in ERR_FOOT), (ERR_BF, ERR_BF), (ERR_BW, ERR_BW)]
        self._Q_idx = np.concatenate([idx[a.start + diag3, b.start + diag3] for a, b in pairs])
        # the kinematic update's buffers per set of stance legs, and (created when first
        # needed) those of the stacked update with ground-height rows, per (legs, ground feet)
        self._buffers = {legs: self._make_buffers(legs, ()) for legs in self._leg_sets()}
        self._joint_buffers = {(legs, ()): b for legs, b in self._buffers.items()}
        self._rho = float(c.foot_radius_m)
        self._feet = foot_kinematics or FootKinematics(kinematics)
        if self._rho > 0.0:
            self._feet.rotations = True        # the rolling compensation needs the tibia's
        self._s_meas = self._feet.p_foot_B     # s~_i (4.56), overwritten at every update
        self._J = self._feet.J_foot_B          # J_kin,i (4.60)
        self._contact = [False] * N_LEGS
        self._omega_B = [0.0, 0.0, 0.0]
        self._dt = 0.0
        self._roll_W = [[0.0, 0.0, 0.0] for _ in range(N_LEGS)]   # d_i (W), since touchdown
        self._take_noise(c)
        self._a_W2 = 0.0       # |a_W|^2 of the last sample (the foot noise's evidence)
        self._R_B_foot_prev = [np.eye(3).tolist() for _ in range(N_LEGS)]
        self._stamp = math.nan
        self.initialized = False
        self.reset_count = 0
        self.last_reset_reason = ""
        self.last_reset_stamp_s = math.nan
        self.skipped_imu_samples = 0
        self._healthy = True
        self._pending_reason = ""
        self._n_steps = 0
        self._rejected_steps = [0] * N_LEGS
        self._all_rejected_steps = 0
        self._last: UpdateRecord | None = None   # what the last update did (ekf_update)
        self._flat = bool(c.flat_ground)
        self._f_prev = None  # the previous sample's specific force (the adaptive accelerometer noise)
        self._ground_z = math.nan    # the plane's height in W (contact points), NaN until known
        self._ground_y = [math.nan] * N_LEGS
        self.ground_rejected = 0
        self.ground_relevels = 0     # times the estimate was put back on the plane (_relevel_if_lost)
        self._ground_lost_s = 0.0
        self._mean_nis = [math.nan, math.nan]   # running mean NIS per dof: kinematics, ground
        self._consistency_reason = ""

    def _take_noise(self, c: EkfConfig) -> None:
        """The squares and switches of `c`'s noise figures the steps use."""
        self._var_s = c.kinematics_noise_std_m ** 2
        self._var_alpha = c.encoder_noise_std_rad ** 2
        self._q_stance2 = c.foot_stance_noise_density_m_rts ** 2
        self._q_swing2 = c.foot_swing_noise_density_m_rts ** 2
        self._k_a2 = c.foot_accel_noise_gain ** 2
        self._k_k2 = c.kinematics_accel_noise_gain ** 2
        self._note_accel = bool(self._k_a2 or self._k_k2)
        self._var_g = c.ground_height_noise_std_m ** 2

    def reconfigure(self, config: EkfConfig) -> None:
        """Step on `config`'s noise figures, gates and limits from the next sample on; the state
        and its covariance are kept (the initial_* figures count from the next reset). Only the
        fields the schema calls tunable may differ from the configuration in effect
        (nabi_model.config_schema): gravity, the foot radius, the covariance update's form and
        flat ground are built into the filter; a change to one raises ConfigError naming it."""
        tunable = {d.name for d in declarations(config) if d.param.tunable}
        fixed = [name for name, _, _ in changed(self.config, config) if name not in tunable]
        if fixed:
            raise ConfigError(fixed[0], "is read-only: it cannot change while the filter runs")
        self.config = config
        self._take_noise(config)

    @staticmethod
    def _leg_sets():
        legs = range(N_LEGS)
        return [tuple(legs[i:j]) for i in range(N_LEGS) for j in range(i + 1, N_LEGS + 1)]

    # --- initialisation ---------------------------------------------------------------------
    def initialize(self, stamp_s: float, q_joints_rad, contact, orientation_xyzw,
                   position_m=(0.0, 0.0, 0.0), velocity_m_s=(0.0, 0.0, 0.0),
                   accel_bias_m_s2=(0.0, 0.0, 0.0), gyro_bias_rad_s=(0.0, 0.0, 0.0)) -> None:
        """Start from a known pose: base position (m) and orientation (x, y, z, w) in W,
        velocity (m/s), biases; the stance feet (``contact`` (N_LEGS,) bool) are placed from
        the kinematics of ``q_joints_rad`` (6,), rad. The covariance is the configured prior.

        Raises:
            ValueError: an input is not finite or has the wrong shape.
        """
        vecs = {}
        for name, value in (("position_m", position_m), ("velocity_m_s", velocity_m_s),
                            ("accel_bias_m_s2", accel_bias_m_s2),
                            ("gyro_bias_rad_s", gyro_bias_rad_s)):
            arr = np.asarray(value, dtype=float)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
            vecs[name] = arr
        q = self._check_q(q_joints_rad)
        R = quat_xyzw_to_matrix(orientation_xyzw)
        self._init_common(float(stamp_s), q, self._check_contact(contact), R, vecs["position_m"],
                          vecs["velocity_m_s"], vecs["accel_bias_m_s2"], vecs["gyro_bias_rad_s"])

    def initialize_from_imu(self, imu: ImuSample, q_joints_rad, contact,
                            foot_height_m: float = 0.0) -> None:
        """Start from the IMU's attitude and the kinematics: orientation from
        ``imu.orientation_xyzw`` (the onboard filter), base at x = y = 0 and at the height that
        puts the stance feet's centres ``foot_height_m`` above the odom origin (z = 0 if no foot
        is down), at rest, zero biases."""
        q = self._check_q(q_joints_rad)
        c = self._check_contact(contact)
        R = quat_xyzw_to_matrix(imu.orientation_xyzw)
        s = self.kinematics.p_foot_B(q)
        heights = [float((R @ s[i])[2]) for i in range(N_LEGS) if c[i]]
        z = foot_height_m - sum(heights) / len(heights) if heights else 0.0
        zeros = np.zeros(3)
        self._init_common(float(imu.stamp_s), q, c, R, np.array([0.0, 0.0, z]), zeros, zeros,
                          zeros)

    def _init_common(self, stamp_s, q, contact, R, r, v, b_f, b_w) -> None:
        c = self.config
        x = self._x
        x[:] = 0.0
        x[ERR_R] = r
        x[ERR_V] = v
        x[ERR_BF] = b_f
        x[ERR_BW] = b_w
        self._R[:] = R
        P = self._P
        P[:] = 0.0
        diag = np.concatenate([
            np.full(3, c.initial_position_std_m), np.full(3, c.initial_velocity_std_m_s),
            np.asarray(c.initial_attitude_std_rad, dtype=float),
            np.full(3 * N_LEGS, c.initial_swing_foot_std_m),
            np.full(3, c.initial_accel_bias_std_m_s2), np.full(3, c.initial_gyro_bias_std_rad_s)])
        P[np.diag_indices(N_ERR)] = diag ** 2
        self._kinematics(q)
        self._R_B_foot_prev = self._feet.R_B_foot.tolist()
        for i in range(N_LEGS):
            self._anchor_foot(i)  # stance feet keep it; swing feet get the large prior back
            if not contact[i]:
                fs = ERR_FOOT[i]
                P[fs, :] = 0.0
                P[:, fs] = 0.0
                P[fs, fs] = c.initial_swing_foot_std_m ** 2 * np.eye(3)
        self._contact = list(contact)
        heights = [float(x[ERR_FOOT[i]][2]) for i in range(N_LEGS) if contact[i]]
        self._ground_z = sum(heights) / len(heights) if heights else math.nan
        self._ground_y = [math.nan] * N_LEGS
        self._mean_nis = [math.nan, math.nan]
        self._consistency_reason = ""
        self._ground_lost_s = 0.0
        self._stamp = stamp_s
        self._rejected_steps = [0] * N_LEGS
        self._all_rejected_steps = 0
        self._last = None
        self._pending_reason = ""
        self._healthy = True
        self.initialized = True

    # --- the filter ---------------------------------------------------------------------------
    def step(self, stamp_s: float, gyro_rad_s, accel_m_s2, q_joints_rad, contact,
             orientation_xyzw=None) -> bool:
        """One IMU sample: prediction over (last stamp, stamp_s], then the stacked kinematic
        update of the stance feet, then the divergence checks.

        Args:
            stamp_s: IMU sample time, s.
            gyro_rad_s, accel_m_s2: (3,) raw gyro and specific force in B (4.16-4.17).
            q_joints_rad: (6,) joint angles, JOINT_NAMES order, rad, at (about) stamp_s.
            contact: (N_LEGS,) bool, which feet are on the ground.
            orientation_xyzw: the IMU's own attitude, used only to re-initialise after a reset.

        Returns:
            True when the step gave an estimate; False when this step reset the filter
            (`last_reset_reason` says why) or the sample was skipped. `healthy` says more: it is
            also False while the consistency check fails (`health_reason`).

        Raises:
            EstimatorError: not initialised.
        """
        if not self.initialized:
            raise EstimatorError("LegImuEkf.step called before initialize")
        w = gyro_rad_s.tolist() if isinstance(gyro_rad_s, np.ndarray) else list(gyro_rad_s)
        f = accel_m_s2.tolist() if isinstance(accel_m_s2, np.ndarray) else list(accel_m_s2)
        dt = stamp_s - self._stamp
        if not (dt > 0.0 and math.isfinite(w[0] + w[1] + w[2] + f[0] + f[1] + f[2])):
            self.skipped_imu_samples += 1  # out of order, repeated or corrupt: no change
            return False
        q = np.asarray(q_joints_rad, dtype=float)
        if dt > self.config.max_imu_gap_s:
            self.reset(f"IMU gap of {dt:.3f} s > {self.config.max_imu_gap_s} s", stamp_s, q,
                       contact, orientation_xyzw)
            return False
        self._stamp = stamp_s
        self._predict(dt, w, f)
        if math.isfinite(q.sum()):
            self.update(q, contact)
        self._n_steps += 1
        if not self._n_steps & 7:   # rounding asymmetry grows slowly: symmetrise now and then
            P = self._P
            np.add(P, P.T, out=P)
            P *= 0.5
        reason = self._check_health(full=not self._n_steps & 3)
        if reason:
            self.reset(reason, stamp_s, q, contact, orientation_xyzw)
            return False
        self._healthy = True
        bound = self.config.max_mean_nis_per_dof
        reason = ""
        for kind, m in zip(("kinematic", "ground-height"), self._mean_nis):
            if m > bound:
                reason = (f"{kind} innovations inconsistent: mean NIS per dof {m:.2f} over "
                          f"{self.config.nis_window_s:g} s > {bound:g} (the covariance is too small "
                          f"for the errors)")
                break
        self._consistency_reason = reason
        return True

    def step_sample(self, imu: ImuSample, q_joints_rad, contact) -> bool:
        """`step` with the fields of an ImuSample."""
        return self.step(imu.stamp_s, imu.angular_velocity_rad_s, imu.linear_acceleration_m_s2,
                         q_joints_rad, contact, imu.orientation_xyzw)

    def step_imu(self, imu: ImuSample, q_joints_rad, dq_joints_rad_s, contact,
                 joints_fresh: bool = True) -> bool:
        """`step` as an `estimator.Estimator`: the joint rates are not used; a joint state that is
        not fresh gives no kinematic update (the prediction alone, as for NaN angles)."""
        q = q_joints_rad if joints_fresh else np.full(3 * N_LEGS, math.nan)
        return self.step(imu.stamp_s, imu.angular_velocity_rad_s, imu.linear_acceleration_m_s2,
                         q, contact, orientation_xyzw=imu.orientation_xyzw)

    def _check_health(self, full: bool = True) -> str:
        """The divergence checks: every step NaN/inf anywhere and the NIS gating record; with
        ``full`` (every 4th step) also the variance limits."""
        c = self.config
        if self._pending_reason:
            reason, self._pending_reason = self._pending_reason, ""
            return reason
        if not math.isfinite(float(self._x.sum()) + float(self._P.sum())):
            return "non-finite state or covariance"
        if self._all_rejected_steps > c.max_rejected_steps:
            nis = self._last.nis if self._last is not None else []
            return (f"kinematic updates gated for {self._all_rejected_steps} steps "
                    f"(NIS {', '.join(f'{n:.3g}' for n in nis)} > {c.nis_gate})")
        if not full:
            return ""
        d = self._P.diagonal().tolist()
        if min(d) < 0.0:
            return "covariance lost positive definiteness (negative variance)"
        v_var = max(d[3:6])
        if v_var > c.max_velocity_std_m_s ** 2:
            return (f"velocity covariance blow-up: std {math.sqrt(v_var):.3g} m/s > "
                    f"{c.max_velocity_std_m_s} m/s")
        tilt_var = max(d[6:8])
        if tilt_var > c.max_tilt_std_rad ** 2:
            return (f"tilt covariance blow-up: std {math.sqrt(tilt_var):.3g} rad > "
                    f"{c.max_tilt_std_rad} rad")
        return ""

    def reset(self, reason: str, stamp_s: float, q_joints_rad, contact,
              orientation_xyzw=None) -> None:
        """Re-initialise after a divergence: keep the last finite position (the odom frame stays
        put), take the IMU's attitude when given, zero velocity, keep finite biases, the prior
        covariance; record ``reason``."""
        x = self._x
        r = x[ERR_R].copy() if np.all(np.isfinite(x[ERR_R])) else np.zeros(3)
        R = None
        if orientation_xyzw is not None:
            try:
                R = quat_xyzw_to_matrix(orientation_xyzw)
            except ValueError:
                R = None
        if R is None:
            R = self._R.copy() if np.all(np.isfinite(self._R)) else np.eye(3)
        b_f = x[ERR_BF].copy() if np.all(np.isfinite(x[ERR_BF])) else np.zeros(3)
        b_w = x[ERR_BW].copy() if np.all(np.isfinite(x[ERR_BW])) else np.zeros(3)
        q = np.asarray(q_joints_rad, dtype=float)
        if not np.all(np.isfinite(q)):
            q = np.zeros(len(q))
        ground_z = self._ground_z
        c = self._check_contact(contact)
        self._init_common(float(stamp_s), q, c, R, r, np.zeros(3), b_f, b_w)
        if self._flat and ground_z == ground_z:
            # flat ground: the base at the height that puts the stance feet on the plane again
            if self._ground_z == self._ground_z:
                dz = ground_z - self._ground_z
                self._x[2] += dz
                for i in range(N_LEGS):
                    self._x[ERR_FOOT[i].start + 2] += dz
            self._ground_z = ground_z
        self.reset_count += 1
        self.last_reset_reason = reason
        self.last_reset_stamp_s = float(stamp_s)
        self._healthy = False

    # --- input checks ------------------------------------------------------------------------
    @staticmethod
    def _check_q(q_joints_rad) -> np.ndarray:
        q = np.asarray(q_joints_rad, dtype=float)
        if q.shape != (3 * N_LEGS,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q_joints_rad must be {3 * N_LEGS} finite angles, got {q!r}")
        return q

    @staticmethod
    def _check_contact(contact) -> list:
        c = [bool(v) for v in np.asarray(contact).ravel()]
        if len(c) != N_LEGS:
            raise ValueError(f"contact must have {N_LEGS} flags, got {contact!r}")
        return c
