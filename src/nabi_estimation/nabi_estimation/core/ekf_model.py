"""The EKF's model: its state, process and measurement models and their Jacobians (no hot path).

Method: Bloesch et al. 2012 ("State estimation for legged robots: consistent fusion of leg
kinematics and IMU"), as used on NABi-2 in dissertation sections 4.5-4.6 (eqs 4.42-4.62). No ROS.
This module holds the equations and their plain numpy reference implementations (the state
layout, `EkfState`, `boxplus` / `boxminus`, `propagate_nominal` and its Jacobian
`transition_jacobian`, `predicted_foot_measurement` and its Jacobian `foot_measurement_jacobian`);
`ekf.LegImuEkf` runs the same model in its optimised per-sample path (`ekf_predict`,
`ekf_update`), and the tests check the two agree.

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
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nabi_model.names import LEG_NAMES

from nabi_estimation.core.so3 import exp_so3, log_so3, right_jacobian, skew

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


def transition_jacobian(state: EkfState, dt_s: float, gyro_rad_s, accel_m_s2) -> np.ndarray:
    """Reference F (N_ERR, N_ERR) of `propagate_nominal` in the error state (4.45), the module
    docstring's: identity but for F[r, v] = dt I, F[r, phi] = -dt^2/2 R f^x,
    F[r, b_f] = -dt^2/2 R, F[v, phi] = -dt R f^x, F[v, b_f] = -dt R, F[phi, phi] = exp(dt w)^T,
    F[phi, b_w] = -dt J_r(dt w), with f = f~ - b_f, w = w~ - b_w. `LegImuEkf.transition_jacobian`
    is the hot path's; the tests check they agree."""
    f = np.asarray(accel_m_s2, dtype=float) - state.accel_bias_m_s2
    w = np.asarray(gyro_rad_s, dtype=float) - state.gyro_bias_rad_s
    R = state.R_WB
    R_fx = R @ skew(f)
    F = np.eye(N_ERR)
    F[ERR_R, ERR_V] = dt_s * np.eye(3)
    F[ERR_R, ERR_PHI] = -0.5 * dt_s ** 2 * R_fx
    F[ERR_R, ERR_BF] = -0.5 * dt_s ** 2 * R
    F[ERR_V, ERR_PHI] = -dt_s * R_fx
    F[ERR_V, ERR_BF] = -dt_s * R
    F[ERR_PHI, ERR_PHI] = exp_so3(dt_s * w).T
    F[ERR_PHI, ERR_BW] = -dt_s * right_jacobian(dt_s * w)
    return F


def foot_measurement_jacobian(state: EkfState, legs=tuple(range(N_LEGS))) -> np.ndarray:
    """Reference H (3 len(legs), N_ERR) of `predicted_foot_measurement` for the feet ``legs``
    (4.62): H_i = [-R^T, 0, s_i^x, R^T in foot i's columns, 0, 0], s_i = R^T (p_i - r) (a foot
    that has not rolled since touchdown; `LegImuEkf.measurement_jacobian` is the hot path's)."""
    R = state.R_WB
    s = predicted_foot_measurement(state)
    H = np.zeros((3 * len(legs), N_ERR))
    for k, i in enumerate(legs):
        rows = slice(3 * k, 3 * k + 3)
        H[rows, ERR_R] = -R.T
        H[rows, ERR_PHI] = skew(s[i])
        H[rows, ERR_FOOT[i]] = R.T
    return H
