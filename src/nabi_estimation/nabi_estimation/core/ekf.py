"""Error-state EKF fusing the IMU with leg kinematics, the foot contact points kept in the state.

Method: Bloesch et al. 2012 ("State estimation for legged robots: consistent fusion of leg
kinematics and IMU"), as used on NABi-2 in dissertation sections 4.5-4.6 (eqs 4.42-4.62). No ROS.

State (4.42-4.43), all in the world-fixed odom frame W unless noted:
    r      base position, m                     v      base velocity, m/s
    R_WB   base orientation (C(q_BW)^T)         p_i    contact point of foot i (front, back), m
    b_f    accelerometer bias in B, m/s^2       b_w    gyro bias in B, rad/s
Error state (4.45), dimension 21, in this order (ERROR_STATE_SLICES):
    dx = (dr, dv, dphi, dp_front, dp_back, db_f, db_w),  R_WB = R_WB_hat exp(dphi)
so the orientation error is a rotation vector in the base frame (Bloesch's choice: it gives the
-w^x dphi error dynamics). Hamilton quaternions (x, y, z, w) at the interfaces.

Prediction, eqs 4.48-4.53 with f = f~ - b_f and w = w~ - b_w held over the IMU interval dt:
    r+ = r + dt v + dt^2/2 a,   v+ = v + dt a,   a = R_WB f + g            (4.48, 4.49)
    R+ = R_WB exp(dt w)                                                     (4.50)
    p_i+ = p_i,   b_f+ = b_f,   b_w+ = b_w                                  (4.51-4.53)
This is the first-order discretisation (the sample at t_k held over (t_k-1, t_k]); Bloesch 2012
adds the Gamma-function terms for the rotation during dt, e.g. v+ = v + dt (R Gamma_1 f + g) with
Gamma_1 = I + dt/2 w^x + ..., a difference of dt^2/2 |w x f| = 3e-5 m/s per step at 1 rad/s and
1 g, well inside the accelerometer noise (2.8e-3 m/s^2/sqrt(Hz) -> 1.4e-4 m/s per step).
Its exact error-state Jacobian F (checked against finite differences in the tests) is identity
except
    F[r, v] = dt I,  F[r, phi] = -dt^2/2 R f^x,  F[r, b_f] = -dt^2/2 R
    F[v, phi] = -dt R f^x,  F[v, b_f] = -dt R
    F[phi, phi] = exp(dt w)^T,  F[phi, b_w] = -dt J_r(dt w)
Process noise Q_d: the accelerometer white noise integrated exactly through the r-v double
integrator (as filterpy's Q_continuous_white_noise), the other blocks to first order in dt:
dt * sigma^2 I for the gyro, the two bias random walks and the foot motion n_p (4.51). The foot
noise is isotropic, so C^T Q_p C = Q_p. While a foot is off the ground its noise density is
inflated to `foot_swing_noise_density_m_rts` (4.51: "very large when the foot comes off the
ground") and no kinematic update is made for it; at touchdown its state is re-initialised from
the kinematics, p_i = r + R_WB s~_i, with the consistent covariance of that expression
(a landmark initialisation), so no huge numbers ever enter the covariance.

Measurement, eqs 4.55-4.62: s~_i = f_kin,i(alpha~) = R_WB^T (p_i - r) + n_i, with
R_i = R_s + J_i R_alpha J_i^T (4.61), J_i = d f_kin,i / d alpha_i (4.60) from pinocchio through
`nabi_model.kinematics.LegKinematics`. Both stance feet are one stacked 6-row update with
    H_i = [-R^T, 0, s^x, (R^T in the foot-i columns), 0, 0],   s = R^T (p_i - r)
Rolling feet: the foot is a capsule of radius `foot_radius_m` across the tibia's y axis, and one
that rolls without slipping carries its centre (the kinematic foot point) along, r * (rotation
about the axis). The foot state is then the point p_i = c_i - d_i that does stay put, d_i being
the rolling displacement since touchdown integrated from the tibia's rotation (kinematics and
gyro), and the measurement s~_i = R^T (p_i + d_i - r): d_i is a known input, whose error enters
H only at second order. Without it a swaying robot's velocity is off by r * (tibia rate).
and the Joseph-form covariance update (or the short P - K S K^T, `joseph_form`; the tests compare
both with filterpy's `update`).

Flat ground (``flat_ground``, on by default; off for terrain that is not flat): a foot on the
ground stands on the horizontal plane z = g of the odom frame, g the height its contact point had
when the filter started (``initialize_from_imu`` puts it at the foot radius above the origin).
Each stance foot adds the scalar measurement
    g = e_z^T p_i + n_g,   n_g ~ N(0, ground_height_noise_std_m^2),   H_g = e_z^T in foot i's
columns (the contact point's height: the rolling displacement d_i is horizontal),
rows stacked under the kinematic ones in the step's one update (the ground rows are linear and
their noise independent: the result of a sequential update after the kinematic one, for the
cost of one). The dissertation's filter (4.42-4.62) has no such
term: the height is then observed only relative to the feet, whose heights are free (4.51), and
every flight integrates the IMU with nothing to hold it; a foot that lands is anchored at the
drifted height (above), so the error ratchets from hop to hop (measured: 3.5 cm/s of height
drift while pronking). An innovation larger than ``ground_height_gate_m`` is not used (a step, a
slope: the ground is not where the plane says) and counted; when every foot on the ground has
been beyond it for ``ground_relevel_s``, it is the estimate that moved, and it is put back on the
plane (a flat-ground robot on a platform then measures its height above the platform).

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
from dataclasses import dataclass, field

import numpy as np

from nabi_model.config_schema import changed, check_fields, declarations, param
from nabi_model.errors import ConfigError, NabiError
from nabi_model.names import LEG_NAMES
from nabi_model.robot_interface import ImuSample, StateEstimate

from nabi_estimation.core.foot_kinematics import FootKinematics
from nabi_estimation.core.so3 import (exp_flat, exp_jr_flat, exp_so3, log_so3, matrix_to_quat_xyzw,
                                      quat_xyzw_to_matrix, skew)

N_LEGS = len(LEG_NAMES)
N_ERR = 9 + 3 * N_LEGS + 6
"""Error-state dimension: 21 for the two legs."""

ERR_R = slice(0, 3)
ERR_V = slice(3, 6)
ERR_PHI = slice(6, 9)
ERR_FOOT = tuple(slice(9 + 3 * i, 12 + 3 * i) for i in range(N_LEGS))
ERR_BF = slice(9 + 3 * N_LEGS, 12 + 3 * N_LEGS)
ERR_BW = slice(12 + 3 * N_LEGS, 15 + 3 * N_LEGS)
_POSE_IDX = np.ix_([0, 1, 2, 6, 7, 8], [0, 1, 2, 6, 7, 8])   # (ERR_R, ERR_PHI) x (ERR_R, ERR_PHI)
ERROR_STATE_SLICES = {"r": ERR_R, "v": ERR_V, "phi": ERR_PHI,
                      **{f"p_{leg}": ERR_FOOT[i] for i, leg in enumerate(LEG_NAMES)},
                      "b_f": ERR_BF, "b_w": ERR_BW}
"""Where each block of the error state (4.45) sits in the 21-vector and the covariance."""

_F0 = ERR_FOOT[0].start  # first foot column; the feet are contiguous


_NOISE_DIFFERENCE_99 = 2.0 * 11.345
"""|f_k - f_k-1|^2 of white noise alone stays below this many sigma_f^2 / dt 99 % of the time."""


class EstimatorError(NabiError):
    """The estimator was used out of order (e.g. stepped before it was initialised)."""


@dataclass(frozen=True)
class EkfConfig:
    """Noise model and limits of `LegImuEkf`. SI units; densities are one-sided, per sqrt(Hz).

    IMU figures (Table 4.1) default to twice the VN-100 datasheet values the simulator uses
    (the dissertation advises "slightly larger values" than the stationary sensor model).

    accel_noise_density_m_s2_rthz, gyro_noise_density_rad_s_rthz: white noise R_f, R_w.
    accel_bias_random_walk_m_s3_rthz, gyro_bias_random_walk_rad_s2_rthz: R_bf, R_bw.
    foot_stance_noise_density_m_rts: Q_p of a foot on the ground, m/sqrt(s): slip, the rolling
        of the foot capsule and the contact compliance, none of which the point-foot model has.
    foot_swing_noise_density_m_rts: Q_p while the foot is in the air (inflated).
    foot_accel_noise_gain: k_a, a stance foot's Q_p density grows by k_a |a_W| [m/sqrt(s) per
        m/s^2], a_W = R (f - b_f) - g the base's acceleration in W from this sample: a foot on
        the ground creeps and slides while the ground pushes the robot hard (a push, a hop's
        stance), and stands still while nothing does. 0 (the default) turns it off.
    kinematics_accel_noise_gain: k_k, the kinematic model error R_s grows to
        R_s + k_k^2 |a_W|^2 [m per m/s^2]: under load the foot's contact compresses and rolls
        away from the point foot of the model; at rest the model is as good as its geometry.
        0 (the default) turns it off.
    kinematics_noise_std_m: R_s, kinematic model error of the foot position (4.55).
    encoder_noise_std_rad: R_alpha, joint-angle noise (4.57), mapped through J (4.61).
    initial_*_std: the prior covariance P0 at `initialize` and after a reset; the attitude
        prior is (roll, pitch, yaw) about the base axes.
    nis_gate: a foot whose normalised innovation squared (3 dof) exceeds this is not used.
    max_rejected_steps: consecutive gated steps after which a foot is re-anchored (one foot)
        or the filter reset (every stance foot gated).
    max_velocity_std_m_s, max_tilt_std_rad: covariance blow-up limits that reset the filter.
    max_imu_gap_s: an IMU interval longer than this resets the filter.
    foot_radius_m: radius of the foot capsule (model/nabi2.xml; a test checks they agree) for
        the rolling compensation; 0 treats the foot as a point that stays put.
    flat_ground: the stance feet stand on the horizontal plane the filter started on (the
        ground-height measurement of the module docstring); False for terrain that is not flat.
    ground_height_noise_std_m: how far a stance foot's contact point may be from that plane
        (unevenness, the contact's compliance), m.
    ground_height_gate_m: a stance foot further than this from the plane is not used, m.
    ground_relevel_s: every stance foot beyond the gate for this long (stance time): the
        estimate is put back on the plane (`_relevel_if_lost`), s.
    accel_vibration_gain: kappa of the adaptive accelerometer noise (`_accel_variance_density`:
        the change of the specific force from one sample to the next, beyond the sensor's noise,
        counts as white noise over the interval); 0 turns it off.
    max_sample_interval_s: a step over a longer interval is a catch-up step of merged samples
        (the estimator node's, when it runs behind): no adaptive accelerometer noise and no
        part in the consistency check (a merged sample's errors are the merge's), s.
    nis_window_s: the time constant of the running mean NIS per degree of freedom, s.
    max_mean_nis_per_dof: above it the estimate is unhealthy (its covariance is too small for
        its errors; 1 when the covariance is honest).
    joseph_form: the Joseph covariance update P = (I - KH) P (I - KH)^T + K R K^T (default,
        as filterpy's `update`: stays positive definite under rounding), or the short form
        P - PH^T S^-1 H P, equal in exact arithmetic (the tests check both against filterpy)
        and about 5 us cheaper. Either way P is re-symmetrised every 8 steps and a negative
        variance resets the filter.
    """
    gravity_m_s2: float = param(9.81, "gravity", "m/s^2", (0.0, math.inf), lo_open=True)
    accel_noise_density_m_s2_rthz: float = param(2.8e-3,
                                                 "accelerometer white noise R_f (Table 4.1)",
                                                 "m/s^2/sqrt(Hz)", (0.0, math.inf), lo_open=True,
                                                 tunable=True)
    gyro_noise_density_rad_s_rthz: float = param(1.2e-4, "gyro white noise R_w (Table 4.1)",
                                                 "rad/s/sqrt(Hz)", (0.0, math.inf), lo_open=True,
                                                 tunable=True)
    accel_bias_random_walk_m_s3_rthz: float = param(8.0e-4, "accelerometer bias random walk R_bf",
                                                    "m/s^3/sqrt(Hz)", (0.0, math.inf), lo_open=True,
                                                    tunable=True)
    gyro_bias_random_walk_rad_s2_rthz: float = param(4.0e-5, "gyro bias random walk R_bw",
                                                     "rad/s^2/sqrt(Hz)", (0.0, math.inf),
                                                     lo_open=True, tunable=True)
    foot_stance_noise_density_m_rts: float = param(2.0e-3,
                                                   "Q_p of a foot on the ground: slip, rolling, "
                                                   "compliance", "m/sqrt(s)", (0.0, math.inf),
                                                   lo_open=True, tunable=True)
    foot_swing_noise_density_m_rts: float = param(1.0,
                                                  "Q_p of a foot in the air (at least the stance "
                                                  "one)", "m/sqrt(s)", (0.0, math.inf),
                                                  lo_open=True, tunable=True)
    foot_accel_noise_gain: float = param(0.0,
                                         "k_a: a stance foot's Q_p density grows by k_a |a_W| (0: "
                                         "off)", "m/sqrt(s) per m/s^2", (0.0, math.inf),
                                         tunable=True)
    kinematics_accel_noise_gain: float = param(0.0,
                                               "k_k: R_s grows to R_s + k_k^2 |a_W|^2 (0: off)",
                                               "m per m/s^2", (0.0, math.inf), tunable=True)
    accel_vibration_gain: float = param(0.5, "kappa of the adaptive accelerometer noise (0: off)",
                                        "", (0.0, math.inf), tunable=True)
    max_sample_interval_s: float = param(0.005,
                                         "a longer step is a catch-up step of merged samples", "s",
                                         (0.0, math.inf), lo_open=True, tunable=True)
    kinematics_noise_std_m: float = param(2.0e-3,
                                          "R_s: kinematic model error of the foot position (4.55)",
                                          "m", (0.0, math.inf), lo_open=True, tunable=True)
    encoder_noise_std_rad: float = param(1.0e-3, "R_alpha: joint-angle noise (4.57)", "rad",
                                         (0.0, math.inf), lo_open=True, tunable=True)
    initial_position_std_m: float = param(1.0e-3, "prior position std at start and after a reset",
                                          "m", (0.0, math.inf), lo_open=True, tunable=True)
    initial_velocity_std_m_s: float = param(0.1, "prior velocity std at start and after a reset",
                                            "m/s", (0.0, math.inf), lo_open=True, tunable=True)
    initial_attitude_std_rad: tuple = param((0.01, 0.01, 0.01),
                                            "prior attitude std (roll, pitch, yaw) at start and "
                                            "after a reset", "rad", (0.0, math.inf), lo_open=True,
                                            tunable=True)
    initial_accel_bias_std_m_s2: float = param(0.02,
                                               "prior accelerometer bias std at start and after a "
                                               "reset", "m/s^2", (0.0, math.inf), lo_open=True,
                                               tunable=True)
    initial_gyro_bias_std_rad_s: float = param(2.0e-3,
                                               "prior gyro bias std at start and after a reset",
                                               "rad/s", (0.0, math.inf), lo_open=True, tunable=True)
    initial_swing_foot_std_m: float = param(1.0, "prior std of a foot in the air", "m",
                                            (0.0, math.inf), lo_open=True, tunable=True)
    nis_gate: float = param(100.0, "a foot whose NIS (3 dof) exceeds this is not used", "",
                            (0.0, math.inf), lo_open=True, tunable=True)
    max_rejected_steps: int = param(40,
                                    "consecutive gated steps before a foot is re-anchored or the "
                                    "filter reset", "", (1, 1000000), tunable=True)
    max_velocity_std_m_s: float = param(5.0, "a velocity std beyond this resets the filter", "m/s",
                                        (0.0, math.inf), lo_open=True, tunable=True)
    max_tilt_std_rad: float = param(0.5, "a tilt std beyond this resets the filter", "rad",
                                    (0.0, math.inf), lo_open=True, tunable=True)
    max_imu_gap_s: float = param(0.05, "an IMU interval longer than this resets the filter", "s",
                                 (0.0, math.inf), lo_open=True, tunable=True)
    foot_radius_m: float = param(0.02,
                                 "foot capsule radius of the rolling compensation "
                                 "(model/nabi2.xml); 0: a point foot", "m", (0.0, math.inf))
    joseph_form: bool = param(True, "the Joseph covariance update (false: the short form)")
    flat_ground: bool = param(True,
                              "the stance feet stand on the horizontal plane the filter started on "
                              "(false: terrain that is not flat)")
    ground_height_noise_std_m: float = param(5.0e-3,
                                             "how far a stance foot's contact point may be from "
                                             "that plane", "m", (0.0, math.inf), lo_open=True,
                                             tunable=True)
    ground_height_gate_m: float = param(0.05,
                                        "a stance foot further than this from the plane is not "
                                        "used", "m", (0.0, math.inf), lo_open=True, tunable=True)
    ground_relevel_s: float = param(0.1,
                                    "every stance foot beyond the gate this long: the estimate is "
                                    "put back on the plane", "s", (0.0, math.inf), lo_open=True,
                                    tunable=True)
    nis_window_s: float = param(1.0, "time constant of the running mean NIS per degree of freedom",
                                "s", (0.0, math.inf), lo_open=True, tunable=True)
    max_mean_nis_per_dof: float = param(4.0, "above it the estimate is unhealthy", "",
                                        (0.0, math.inf), lo_open=True, tunable=True)

    def __post_init__(self):
        check_fields(self)  # each field against its schema (the param(...) above)
        if self.foot_swing_noise_density_m_rts < self.foot_stance_noise_density_m_rts:
            raise ConfigError("foot_swing_noise_density_m_rts",
                              "must not be below foot_stance_noise_density_m_rts")


SIMULATOR_NOISE = {
    # the simulator's IMU (nabi_sim.core.imu.ImuConfig; a test checks they agree)
    "accel_noise_density_m_s2_rthz": 1.4e-3, "gyro_noise_density_rad_s_rthz": 6.1e-5,
    "accel_bias_random_walk_m_s3_rthz": 4.0e-4, "gyro_bias_random_walk_rad_s2_rthz": 2.0e-5,
    "initial_accel_bias_std_m_s2": 5.0e-3, "initial_gyro_bias_std_rad_s": 5.0e-4,
    # its kinematics are the model's own (model/nabi2.xml) and its encoders 18-bit: the point
    # foot's error is what the contact does under load, the load-driven terms
    "kinematics_noise_std_m": 1.0e-4, "encoder_noise_std_rad": 2.0e-5,
    "kinematics_accel_noise_gain": 1.0e-4,
    "foot_stance_noise_density_m_rts": 1.0e-4, "foot_accel_noise_gain": 2.0e-4,
}
"""EkfConfig fields of the filter that describes the simulator (`noise_model("simulator")`): a
covariance is honest only where the filter's noise model is the data's. Measured offline
(docs/BENCHMARKS.md, State estimation, session 21): position and velocity NEES inside the 95 %
bounds in 90-100 % of the 1 s windows standing with pushes, pronking, directional pronking
and walking, both filters, 3 seeds. The robot's defaults (EkfConfig()) keep margins for what
the simulator does not have (link lengths, calibration, a rubber foot).

A foot on the ground stands still in the simulator until the ground pushes the robot hard;
then it creeps (a soft contact under tangential force) and its contact point moves under
the point foot of the model. Both follow the base's acceleration |a_W|, which the filter has
from every sample: Q_p density q_s + k_a |a_W| in quadrature, R_s + k_k^2 |a_W|^2. With the
stance noise and kinematic error fixed instead, no one figure fitted both quiet standing
(where any noise large enough for the landings made the covariance ten times too wide) and
hopping (where one small enough for standing let directional pronking drift 13 times further
and claim more than it knew)."""

NOISE_MODELS = ("robot", "simulator")


def noise_model(name: str, **overrides) -> "EkfConfig":
    """The EkfConfig of a named noise model ("robot": the defaults; "simulator":
    SIMULATOR_NOISE), with `overrides` on top. An unknown name raises ConfigError."""
    if name not in NOISE_MODELS:
        raise ConfigError("noise_model", f"{name!r} is not one of {NOISE_MODELS}")
    fields = dict(SIMULATOR_NOISE) if name == "simulator" else {}
    fields.update(overrides)
    return EkfConfig(**fields)


@dataclass
class EkfState:
    """The nominal state (4.42). position_m, velocity_m_s (3,) in W; R_WB (3, 3);
    foot_position_m (N_LEGS, 3) in W, LEG_NAMES order; accel_bias_m_s2, gyro_bias_rad_s (3,)
    in B."""
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    R_WB: np.ndarray
    foot_position_m: np.ndarray
    accel_bias_m_s2: np.ndarray
    gyro_bias_rad_s: np.ndarray

    def copy(self) -> "EkfState":
        return EkfState(*(np.array(a, dtype=float) for a in (
            self.position_m, self.velocity_m_s, self.R_WB, self.foot_position_m,
            self.accel_bias_m_s2, self.gyro_bias_rad_s)))


def boxplus(state: EkfState, dx) -> EkfState:
    """state [+] dx: additive on the vectors, R_WB exp(dphi) on the orientation (4.35, 4.47)."""
    dx = np.asarray(dx, dtype=float)
    return EkfState(state.position_m + dx[ERR_R], state.velocity_m_s + dx[ERR_V],
                    state.R_WB @ exp_so3(dx[ERR_PHI]),
                    state.foot_position_m + dx[_F0:_F0 + 3 * N_LEGS].reshape(N_LEGS, 3),
                    state.accel_bias_m_s2 + dx[ERR_BF], state.gyro_bias_rad_s + dx[ERR_BW])


def boxminus(a: EkfState, b: EkfState) -> np.ndarray:
    """a [-] b: the error dx (21,) with a = b [+] dx (4.34)."""
    dx = np.empty(N_ERR)
    dx[ERR_R] = a.position_m - b.position_m
    dx[ERR_V] = a.velocity_m_s - b.velocity_m_s
    dx[ERR_PHI] = log_so3(b.R_WB.T @ a.R_WB)
    dx[_F0:_F0 + 3 * N_LEGS] = (a.foot_position_m - b.foot_position_m).ravel()
    dx[ERR_BF] = a.accel_bias_m_s2 - b.accel_bias_m_s2
    dx[ERR_BW] = a.gyro_bias_rad_s - b.gyro_bias_rad_s
    return dx


def propagate_nominal(state: EkfState, dt_s: float, gyro_rad_s, accel_m_s2,
                      gravity_m_s2: float = 9.81) -> EkfState:
    """Reference implementation of the discrete prediction (4.48-4.53, see the module docstring).

    `LegImuEkf.predict` does the same in its hot path; the tests check that they agree and that
    `LegImuEkf.transition_jacobian` is the derivative of this function.
    """
    f = np.asarray(accel_m_s2, dtype=float) - state.accel_bias_m_s2
    w = np.asarray(gyro_rad_s, dtype=float) - state.gyro_bias_rad_s
    a = state.R_WB @ f + np.array([0.0, 0.0, -gravity_m_s2])
    return EkfState(state.position_m + dt_s * state.velocity_m_s + 0.5 * dt_s ** 2 * a,
                    state.velocity_m_s + dt_s * a, state.R_WB @ exp_so3(dt_s * w),
                    state.foot_position_m.copy(), state.accel_bias_m_s2.copy(),
                    state.gyro_bias_rad_s.copy())


def predicted_foot_measurement(state: EkfState) -> np.ndarray:
    """h(x) of eq 4.62: s_i = R_WB^T (p_i - r), shape (N_LEGS, 3), base frame, m."""
    return (state.foot_position_m - state.position_m) @ state.R_WB


def _block_nis(S: list, y: list, m: int) -> list:
    """y_k^T S_kk^-1 y_k for each 3x3 diagonal block k of S (nested lists), closed form.

    The marginal NIS of foot k (3 dof): adj(A) / det(A) for the symmetric block
    A = [[a, b, c], [b, d, e], [c, e, f]]. NaN when the block is singular.
    """
    out = []
    for k in range(m):
        i = 3 * k
        r0, r1, r2 = S[i], S[i + 1], S[i + 2]
        a, b, c, d, e, f = r0[i], r0[i + 1], r0[i + 2], r1[i + 1], r1[i + 2], r2[i + 2]
        y0, y1, y2 = y[i], y[i + 1], y[i + 2]
        A00, A01, A02 = d * f - e * e, c * e - b * f, b * e - c * d
        A11, A12, A22 = a * f - c * c, b * c - a * e, a * d - b * b
        det = a * A00 + b * A01 + c * A02
        quad = (A00 * y0 * y0 + A11 * y1 * y1 + A22 * y2 * y2
                + 2.0 * (A01 * y0 * y1 + A02 * y0 * y2 + A12 * y1 * y2))
        out.append(quad / det if det > 0.0 else math.nan)
    return out


class _UpdateBuffers:
    """Preallocated matrices of the stacked update for one set of stance legs (contiguous) and
    one set of feet whose ground height is measured: 3 rows per leg, then 1 per ground foot."""

    def __init__(self, legs: tuple[int, ...], ground: tuple[int, ...] = ()):
        n_k = 3 * len(legs)
        n = n_k + len(ground)
        self.legs = legs
        self.ground = ground
        self.n_k = n_k
        self.H = np.zeros((n, N_ERR))
        # flat indices of H's non-zero blocks, leg by leg: -R^T (r), s^x (phi), R^T (foot)
        idx = np.arange(n * N_ERR).reshape(n, N_ERR)
        self.H_idx = np.concatenate([np.concatenate([
            idx[3 * k:3 * k + 3, ERR_R].ravel(), idx[3 * k:3 * k + 3, ERR_PHI].ravel(),
            idx[3 * k:3 * k + 3, ERR_FOOT[i]].ravel()]) for k, i in enumerate(legs)] or [[]]
                                    ).astype(int)
        self.Rm = np.zeros((n, n))
        self.ground_diag = [n_k * n + n_k + k * (n + 1) for k in range(len(ground))]
        self.S = np.zeros((n, n))
        self.I_n = np.eye(N_ERR)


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


class LegImuEkf:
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
        self._last = None           # (buffers, y, nis list, rejected list) of the last update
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

    def predict(self, dt_s: float, gyro_rad_s, accel_m_s2) -> None:
        """Prediction only (4.48-4.53) over dt_s [s] with the raw IMU sample (3,), (3,)."""
        w = np.asarray(gyro_rad_s, dtype=float).tolist()
        f = np.asarray(accel_m_s2, dtype=float).tolist()
        self._stamp += dt_s
        self._predict(float(dt_s), w, f)

    def _transition(self, dt, wx, wy, wz, fx, fy, fz, Rl):
        """Fill self._F for the current state (R_WB as the flat list Rl); return exp(dt w)."""
        ex, jr = exp_jr_flat(wx * dt, wy * dt, wz * dt)
        # R f^x, row i: [R_i1 fz - R_i2 fy, R_i2 fx - R_i0 fz, R_i0 fy - R_i1 fx]
        rk = []
        for i in (0, 3, 6):
            r0, r1, r2 = Rl[i], Rl[i + 1], Rl[i + 2]
            rk += (r1 * fz - r2 * fy, r2 * fx - r0 * fz, r0 * fy - r1 * fx)
        h = -0.5 * dt * dt
        m = -dt
        # F[r, phi] = -dt^2/2 R f^x, F[v, phi] = -dt R f^x, F[phi, phi] = exp(dt w)^T,
        # F[r, b_f] = -dt^2/2 R, F[v, b_f] = -dt R, F[phi, b_w] = -dt J_r(dt w)
        self._F.flat[self._F_idx] = (
            [h * e for e in rk] + [m * e for e in rk]
            + [ex[0], ex[3], ex[6], ex[1], ex[4], ex[7], ex[2], ex[5], ex[8]]
            + [h * e for e in Rl] + [m * e for e in Rl] + [m * e for e in jr] + [dt, dt, dt])
        return ex

    def _predict(self, dt: float, w: list, f: list) -> None:
        x, R, P = self._x, self._R, self._P
        xl = x.tolist()
        r0, r1, r2, v0, v1, v2 = xl[0:6]
        bf0, bf1, bf2, bw0, bw1, bw2 = xl[ERR_BF.start:ERR_BW.stop]
        wx, wy, wz = w[0] - bw0, w[1] - bw1, w[2] - bw2
        fx, fy, fz = f[0] - bf0, f[1] - bf1, f[2] - bf2
        self._omega_B = [wx, wy, wz]
        self._dt = dt
        # (every step: on the robot the IMU's stamps jitter, so dt changes from sample to sample,
        # and while hopping the adaptive accelerometer noise does too)
        Rl = R.ravel().tolist()
        # a_W = R f - g (R before this step, as in F): the nominal state's and the load terms'
        ax = Rl[0] * fx + Rl[1] * fy + Rl[2] * fz
        ay = Rl[3] * fx + Rl[4] * fy + Rl[5] * fz
        az = Rl[6] * fx + Rl[7] * fy + Rl[8] * fz - self._g
        self._a_W2 = ax * ax + ay * ay + az * az
        self._set_process_noise(dt, self._accel_variance_density(dt, f))
        ex = self._transition(dt, wx, wy, wz, fx, fy, fz, Rl)
        # nominal state (4.48-4.50)
        h = 0.5 * dt * dt
        x[0:6] = [r0 + dt * v0 + h * ax, r1 + dt * v1 + h * ay, r2 + dt * v2 + h * az,
                  v0 + dt * ax, v1 + dt * ay, v2 + dt * az]
        np.matmul(R, np.array(ex).reshape(3, 3), out=self._R_tmp)
        self._R, self._R_tmp = self._R_tmp, R
        # covariance: P = F P F^T + Q_d
        np.matmul(self._F, P, out=self._P_tmp)
        np.matmul(self._P_tmp, self._F.T, out=P)
        P += self._Q

    def _set_process_noise(self, dt: float, q_a: float | None = None) -> None:
        """Q_d for an interval dt with the accelerometer's variance density q_a (default the
        sensor's) and the present contact flags, in one write of its non-zero entries (the
        diagonals of its 3x3 blocks: 21, and 3 per leg).

        White acceleration through the double integrator: the same blocks as filterpy's
        Q_continuous_white_noise(2, dt, sigma^2, block_size=3, order_by_dim=False), which the
        tests compare with (filterpy is not imported here: it pulls in scipy, seconds); the
        rest first order in dt, diagonal."""
        c = self.config
        if q_a is None:
            q_a = c.accel_noise_density_m_s2_rthz ** 2
        rr, rv, vv = dt ** 3 / 3.0 * q_a, dt ** 2 / 2.0 * q_a, dt * q_a
        g = dt * c.gyro_noise_density_rad_s_rthz ** 2
        feet = [v for i in range(N_LEGS) for v in (dt * self._foot_variance_density(i),) * 3]
        bf = dt * c.accel_bias_random_walk_m_s3_rthz ** 2
        bw = dt * c.gyro_bias_random_walk_rad_s2_rthz ** 2
        self._Q.flat[self._Q_idx] = ([rr, rr, rr, rv, rv, rv, rv, rv, rv, vv, vv, vv, g, g, g]
                                     + feet + [bf, bf, bf, bw, bw, bw])

    def _accel_variance_density(self, dt: float, f: list) -> float:
        """The accelerometer's white-noise variance density for this sample [m^2/s^3]: the
        sensor's, plus the change since the previous sample beyond what the sensor's white
        noise explains, q = sigma_f^2 + kappa^2 max(0, |f_k - f_k-1|^2 - c_99 sigma_f^2 / dt) dt,
        c_99 = 2 x 11.34 (a difference of two samples; 11.34 the 99 % point of chi-square(3)):
        noise alone leaves the sensor's figure 99 times in 100.

        The prediction holds each sample over its interval (4.48-4.49); what the specific force
        did in between is not seen. A smooth motion changes little from one sample to the next
        and the hold is exact to first order; the legs ringing at hundreds of hertz, or an
        impact, change it by a lot, and the velocity is then off by about |f_k - f_k-1| dt per
        step, white from step to step. Measured in the simulator (a sampled accelerometer):
        while pronking the filter with the sensor's noise alone claimed a velocity 10 times
        better than it had (NEES 120 for 3 dof) where standing it was honest, and a constant
        density large enough for pronking made standing far too timid. kappa
        (``accel_vibration_gain``) 0 turns it off. Only for an interval of one sample
        (dt <= ``max_sample_interval_s``): a catch-up step's merged sample is already the
        mean over its interval, and two such means differ by the motion, not by what a hold
        misses (with it, batches of 5-7 samples biased the velocity by 0.1-0.5 m/s)."""
        c = self.config
        q0 = c.accel_noise_density_m_s2_rthz ** 2
        prev = self._f_prev
        self._f_prev = f
        if prev is None or c.accel_vibration_gain == 0.0 or dt > c.max_sample_interval_s:
            return q0
        d0, d1, d2 = f[0] - prev[0], f[1] - prev[1], f[2] - prev[2]
        excess = d0 * d0 + d1 * d1 + d2 * d2 - _NOISE_DIFFERENCE_99 * q0 / dt
        k = c.accel_vibration_gain
        return q0 + k * k * excess * dt if excess > 0.0 else q0

    def _note_world_accel(self, fx: float, fy: float, fz: float) -> None:
        """|a_W|^2 = |R f - g e_z|^2 of this sample (f bias-corrected), for the load-driven
        terms (`_foot_variance_density`, `_kinematic_variance`); the EKF's prediction has a_W
        already and sets it itself."""
        r = self._R.ravel().tolist()
        ax = r[0] * fx + r[1] * fy + r[2] * fz
        ay = r[3] * fx + r[4] * fy + r[5] * fz
        az = r[6] * fx + r[7] * fy + r[8] * fz - self._g
        self._a_W2 = ax * ax + ay * ay + az * az

    def _foot_variance_density(self, i: int) -> float:
        """Q_p's variance density q^2 of foot i (4.51) [m^2/s]: inflated while it is in the air;
        on the ground q^2 = q_s^2 + k_a^2 |a_W|^2 (EkfConfig's foot_stance_noise_density_m_rts
        and foot_accel_noise_gain; k_a 0: q_s^2).

        Measured in the simulator (docs/BENCHMARKS.md, State estimation, sessions 20 and 21): a
        standing foot does not move, and a fixed stance noise small enough for the position
        covariance of standing and walking to be honest let the hopping gaits move the feet
        unseen (directional pronking drifted 13 times further); one large enough for hopping
        made standing claim ten times less than it knew. A foot creeps while the ground pushes
        the robot hard: the noise follows the base's acceleration. (A noise decaying with the
        time since touchdown was tried too and fitted no better: session 21.)"""
        if not self._contact[i]:
            return self._q_swing2
        return self._q_stance2 + self._k_a2 * self._a_W2

    def _kinematic_variance(self) -> float:
        """R_s's variance now [m^2]: R_s + k_k^2 |a_W|^2 (kinematics_accel_noise_gain)."""
        return self._var_s + self._k_k2 * self._a_W2

    def _kinematics(self, q: np.ndarray) -> None:
        self._s_meas, self._J = self._feet.compute(q)   # (4.56), (4.60)

    def _roll(self, stance: list) -> None:
        """Advance the rolling displacement d_i of the stance feet over the last interval.

        The foot is a capsule of radius rho across the tibia's y axis a. Rolling without slip on
        flat ground moves its centre by v_c = rho (w_T . a) a x e_z, w_T the tibia's angular
        rate; the filter's contact point is the virtual point p_i = c_i - d_i that stays put,
        d_i = integral of v_c since touchdown. The tibia's rotation about a over the interval is
        its rotation relative to B (from the kinematics) plus the base's (gyro, bias-corrected).
        """
        now = self._feet.R_B_foot.tolist()
        prev = self._R_B_foot_prev
        self._R_B_foot_prev = now
        R = self._R.ravel().tolist()
        wx, wy, wz = self._omega_B
        dt, rho = self._dt, self._rho
        for i in stance:
            (p00, _, p02), (p10, _, p12), (p20, _, p22) = prev[i]
            (n00, a0, n02), (n10, a1, n12), (n20, a2, n22) = now[i]   # column 1: the axis a
            # rotation of the tibia about its y axis relative to B: M = P^T N, the angle is
            # atan2(M02 - M20, M00 + M22)
            dtheta = (math.atan2(p00 * n02 + p10 * n12 + p20 * n22 - p02 * n00 - p12 * n10
                                 - p22 * n20,
                                 p00 * n00 + p10 * n10 + p20 * n20 + p02 * n02 + p12 * n12
                                 + p22 * n22)
                      + dt * (wx * a0 + wy * a1 + wz * a2))
            ax = R[0] * a0 + R[1] * a1 + R[2] * a2          # a in W
            ay = R[3] * a0 + R[4] * a1 + R[5] * a2
            d = self._roll_W[i]
            d[0] += rho * dtheta * ay                       # rho dtheta (a x e_z)
            d[1] -= rho * dtheta * ax

    def update(self, q_joints_rad, contact) -> None:
        """Kinematic update (4.55-4.62) of the stance feet from the joint angles (6,), rad.

        A foot that has just touched down is re-initialised from the kinematics instead; a foot
        in the air gets no update (its process noise is the inflated one).
        """
        c = [bool(contact[i]) for i in range(N_LEGS)]
        self._kinematics(q_joints_rad)
        stance = []
        for i in range(N_LEGS):
            if c[i] and not self._contact[i]:
                self._anchor_foot(i)   # touchdown
                if self._ground_z != self._ground_z:   # NaN: started in the air
                    self._ground_z = float(self._x[ERR_FOOT[i]][2])
            elif c[i]:
                stance.append(i)
        if self._rho > 0.0:
            if stance:
                self._roll(stance)
            else:
                self._R_B_foot_prev = self._feet.R_B_foot.tolist()
        ground, ground_y = self._ground_rows(c) if self._flat else ((), [])
        self._contact = c
        self._last = None
        if stance or ground:
            self._stacked_update(tuple(stance), ground, ground_y)

    def _ground_rows(self, contact: list) -> tuple[tuple[int, ...], list]:
        """The flat-ground measurement (module docstring) of the feet on the ground within the
        gate: g = p_i,z + n_g, H_g = e_z in foot i's columns, rows of this step's stacked update.
        Returns the feet and their innovations g - p_i,z; re-levels a lost estimate."""
        g = self._ground_z
        gate = self.config.ground_height_gate_m
        feet, ys, off = [], [], []
        for i in range(N_LEGS):
            if not contact[i]:
                self._ground_y[i] = math.nan
                continue
            y = g - float(self._x[_F0 + 3 * i + 2])
            self._ground_y[i] = y
            if not abs(y) <= gate:   # (NaN too: no plane yet)
                self.ground_rejected += 1
                if y == y:
                    off.append(y)
                continue
            feet.append(i)
            ys.append(y)
        if feet:
            self._ground_lost_s = 0.0
        elif off:
            self._relevel_if_lost(off)
        return tuple(feet), ys

    def _relevel_if_lost(self, off: list) -> None:
        """Every foot on the ground beyond the gate for ``ground_relevel_s`` of stance: the
        estimate, not the ground, has moved (a reset in the air, a starved estimator's lost
        samples: the gate would keep the plane out for good). The base and the feet are moved
        by the feet's mean height error, onto the plane; counted in `ground_relevels`."""
        self._ground_lost_s += self._dt
        if self._ground_lost_s < self.config.ground_relevel_s:
            return
        dz = sum(off) / len(off)
        x = self._x
        x[2] += dz
        for fs in ERR_FOOT:
            x[fs.start + 2] += dz
        self.ground_relevels += 1
        self._ground_lost_s = 0.0

    def _ground_H(self, feet) -> np.ndarray:
        """H_g of the feet's ground measurements: e_z in each foot's columns."""
        H = np.zeros((len(feet), N_ERR))
        for k, i in enumerate(feet):
            H[k, _F0 + 3 * i + 2] = 1.0
        return H

    def _make_buffers(self, legs: tuple[int, ...], ground: tuple[int, ...]) -> _UpdateBuffers:
        b = _UpdateBuffers(legs, ground)
        if ground:
            b.H[b.n_k:] = self._ground_H(ground)   # constant here; _fill_ground_H refills it
        return b

    def _fill_ground_H(self, b: _UpdateBuffers) -> None:
        """The ground rows of H at the current state: constant in this filter (e_z)."""

    def _track_nis(self, kind: int, nis_per_dof: float) -> None:
        """The running mean NIS per degree of freedom of one kind of update (0 kinematics,
        1 ground; module docstring), in the IMU's time; single-sample steps only."""
        if self._dt > self.config.max_sample_interval_s:
            return
        m = self._mean_nis[kind]
        if m != m:
            self._mean_nis[kind] = nis_per_dof
            return
        a = min(1.0, self._dt / self.config.nis_window_s)
        self._mean_nis[kind] = m + a * (nis_per_dof - m)

    def _fill_H(self, b: _UpdateBuffers) -> tuple[list, list]:
        """H for the legs of ``b`` at the current state (4.62):
        H_k = [-R^T, 0, s_hat_k^x, R^T in foot k's columns, 0, 0].

        Returns s_hat (m lists of 3, base frame) and the innovation y = s~ - s_hat (flat list).
        Python floats: two legs of 3-vectors are cheaper than a chain of tiny numpy calls.
        """
        R0, R1, R2, R3, R4, R5, R6, R7, R8 = self._R.ravel().tolist()
        RT = [R0, R3, R6, R1, R4, R7, R2, R5, R8]
        mRT = [-R0, -R3, -R6, -R1, -R4, -R7, -R2, -R5, -R8]
        x = self._x.tolist()
        r0, r1, r2 = x[0], x[1], x[2]
        meas = self._s_meas.tolist()
        s_hat, y, values = [], [], []
        for i in b.legs:
            d = self._roll_W[i]
            j = _F0 + 3 * i
            e0, e1, e2 = x[j] + d[0] - r0, x[j + 1] + d[1] - r1, x[j + 2] + d[2] - r2
            s0 = R0 * e0 + R3 * e1 + R6 * e2                 # s = R^T (p + d - r)
            s1 = R1 * e0 + R4 * e1 + R7 * e2
            s2 = R2 * e0 + R5 * e1 + R8 * e2
            s_hat.append([s0, s1, s2])
            m = meas[i]
            y += (m[0] - s0, m[1] - s1, m[2] - s2)
            values += mRT
            values += (0.0, -s2, s1, s2, 0.0, -s0, -s1, s0, 0.0)   # s_hat^x
            values += RT
        b.H.flat[b.H_idx] = values
        return s_hat, y

    def _measurement_noise(self, b: _UpdateBuffers) -> None:
        """R_i = R_s + J_i R_alpha J_i^T (4.61) into the block diagonal b.Rm, then the ground
        rows' variance on their diagonal."""
        var_s, var_a = self._kinematic_variance(), self._var_alpha
        Js = self._J.tolist()
        n = b.Rm.shape[0]
        flat = [0.0] * (n * n)
        for k, i in enumerate(b.legs):
            (a, b_, c), (d, e, f), (g, h, l) = Js[i]
            xx = var_a * (a * a + b_ * b_ + c * c) + var_s
            xy = var_a * (a * d + b_ * e + c * f)
            xz = var_a * (a * g + b_ * h + c * l)
            yy = var_a * (d * d + e * e + f * f) + var_s
            yz = var_a * (d * g + e * h + f * l)
            zz = var_a * (g * g + h * h + l * l) + var_s
            o = 3 * k * n + 3 * k
            flat[o:o + 3] = (xx, xy, xz)
            flat[o + n:o + n + 3] = (xy, yy, yz)
            flat[o + 2 * n:o + 2 * n + 3] = (xz, yz, zz)
        for o in b.ground_diag:
            flat[o] = self._var_g
        b.Rm.flat[:] = flat

    def _stacked_update(self, legs: tuple[int, ...], ground: tuple[int, ...] = (),
                        ground_y: list = ()) -> None:
        """One update with every measurement of this step: the kinematic rows of the stance
        ``legs`` (4.55-4.62) and the ground-height rows of the feet ``ground`` (innovations
        ``ground_y``). One update of stacked rows with independent noises is the sequential
        updates' result for the linear ground rows, at the cost of one."""
        b = self._joint_buffers.get((legs, ground))
        if b is None:
            b = self._joint_buffers[(legs, ground)] = self._make_buffers(legs, ground)
        P = self._P
        H = b.H
        _, y_list = self._fill_H(b)
        if ground:
            self._fill_ground_H(b)
            y_list = y_list + list(ground_y)
        y = np.array(y_list)
        self._measurement_noise(b)
        PHt = P @ H.T
        S = b.S
        np.matmul(H, PHt, out=S)
        S += b.Rm
        S_list = S.tolist()
        nis = _block_nis(S_list, y_list, len(legs))
        gate = self.config.nis_gate
        rejected = [not (n <= gate) for n in nis]  # NaN counts as rejected
        self._last = (b, y, nis, rejected)
        if any(rejected):
            self._handle_rejection(legs, rejected, ground, ground_y)
            return
        if legs:
            for i in legs:
                self._rejected_steps[i] = 0
            self._all_rejected_steps = 0
            self._track_nis(0, sum(nis) / (3.0 * len(nis)))
        if ground:   # the marginal NIS per foot (1 dof), averaged
            n_k = b.n_k
            self._track_nis(1, sum(v * v / S_list[n_k + k][n_k + k]
                                   for k, v in enumerate(ground_y)) / len(ground))
        try:
            K = PHt @ np.linalg.inv(S)
        except np.linalg.LinAlgError:
            self._pending_reason = "singular innovation covariance"
            return
        dx = K @ y
        if self.config.joseph_form:   # P = (I - K H) P (I - K H)^T + K R K^T
            I_KH = b.I_n - K @ H
            np.matmul(I_KH, P, out=self._P_tmp)
            np.matmul(self._P_tmp, I_KH.T, out=P)
            P += K @ b.Rm @ K.T
        else:                          # P = P - K S K^T
            P -= PHt @ K.T
        self._inject(dx)

    def _handle_rejection(self, legs, rejected, ground=(), ground_y=()) -> None:
        kept = tuple(i for i, rej in zip(legs, rejected) if not rej)
        for i, rej in zip(legs, rejected):
            if rej:
                self._rejected_steps[i] += 1
        if kept:
            self._all_rejected_steps = 0
            for i in legs:
                if self._rejected_steps[i] > self.config.max_rejected_steps:
                    self._anchor_foot(i)   # the foot slipped: put it where the kinematics says
                    self._rejected_steps[i] = 0
                    # (its ground row, if any, measures the foot where it now is)
                    ground_y = [self._ground_z - float(self._x[_F0 + 3 * j + 2]) for j in ground]
        else:
            self._all_rejected_steps += 1
        if kept or ground:   # the rest of the step's measurements
            last = self._last
            self._stacked_update(kept, ground, ground_y)
            if self._last is not None:  # keep the gated foot's NIS in the diagnostics
                self._last = (self._last[0], self._last[1], self._last[2], self._last[3], last)

    def _inject(self, dx: np.ndarray) -> None:
        x = self._x
        x += dx
        ex = exp_flat(*x[ERR_PHI].tolist())
        np.matmul(self._R, np.array(ex).reshape(3, 3), out=self._R_tmp)
        self._R, self._R_tmp = self._R_tmp, self._R
        x[ERR_PHI] = 0.0

    def _anchor_foot(self, i: int) -> None:
        """(Re-)initialise foot i from the kinematics: p_i = r + R s~_i, with the covariance of
        that expression, dp_i = dr - R s~^x dphi + R n_i (n_i ~ N(0, R_i) of 4.61)."""
        P, R = self._P, self._R
        s = self._s_meas[i]
        fs = ERR_FOOT[i]
        A = np.zeros((3, N_ERR))
        A[:, ERR_R] = np.eye(3)
        A[:, ERR_PHI] = -R @ skew(s)
        J = self._J[i]
        Ri = self._var_alpha * J @ J.T
        Ri.flat[::4] += self._kinematic_variance()
        row = A @ P
        Ppp = row @ A.T + R @ Ri @ R.T
        P[fs, :] = row
        P[:, fs] = row.T
        P[fs, fs] = 0.5 * (Ppp + Ppp.T)
        self._x[fs] = self._x[ERR_R] + R @ s
        self._roll_W[i] = [0.0, 0.0, 0.0]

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
            nis = self._last[2] if self._last else []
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
        while last is not None:  # a gated update keeps the full attempt as its 5th element
            records.append(last[:4])
            last = last[4] if len(last) > 4 else None
        for b, y, nis_list, rej in reversed(records):
            for k, i in enumerate(b.legs):
                innov[i] = y[3 * k:3 * k + 3]
                nis[i] = nis_list[k]
                S_ii[i] = b.S[3 * k:3 * k + 3, 3 * k:3 * k + 3]
                rejected[i] = rej[k]
        d = np.sqrt(np.maximum(self._P.diagonal(), 0.0))
        return EkfDiagnostics(self._stamp, self.healthy, innov, nis, S_ii, rejected,
                              self.reset_count, self.last_reset_reason, self.last_reset_stamp_s,
                              self.skipped_imu_samples, d[ERR_R].copy(), d[ERR_V].copy(),
                              d[ERR_PHI].copy(), self.health_reason,
                              np.array(self._ground_y), self.ground_rejected,
                              max(self._mean_nis, key=lambda m: -math.inf if m != m else m))
