"""Seeded synthetic runs with a known truth for the estimator tests.

The base follows a prescribed trajectory with a constant yaw rate; the stance feet stay at fixed
world points and their joint angles come from inverse kinematics of s_i = R^T (p_i - r), so the
kinematics is exactly consistent with the truth. The IMU reads the true specific force and rate
plus a constant bias and seeded white noise (eqs 4.16-4.17); the orientation it reports is the
truth. A foot may be scripted to swing (its position in B given) and land again.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from nabi_model.names import LEG_NAMES

GRAVITY = 9.81


def rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quat_z_xyzw(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


@dataclass
class SyntheticRun:
    """n samples at dt_s: t_s (n,), q_rad / dq_rad_s (n, 6), gyro_rad_s / accel_m_s2 (n, 3),
    orientation_xyzw (n, 4), truth r_m / v_m_s (n, 3), R (n, 3, 3), contact (n, 2) bool,
    foot_W_m (n, 2, 3) true foot positions; gyro_bias / accel_bias (3,)."""
    t_s: np.ndarray
    q_rad: np.ndarray
    dq_rad_s: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    orientation_xyzw: np.ndarray
    r_m: np.ndarray
    v_m_s: np.ndarray
    R: np.ndarray
    contact: np.ndarray
    foot_W_m: np.ndarray
    gyro_bias: np.ndarray
    accel_bias: np.ndarray


def make_run(kinematics, q_start, *, duration_s: float, dt_s: float = 0.0025,
             trajectory: Callable | None = None, yaw0_rad: float = 0.0,
             yaw_rate_rad_s: float = 0.0, seed: int = 0, gyro_bias=(0.0, 0.0, 0.0),
             accel_bias=(0.0, 0.0, 0.0), gyro_noise_std: float = 0.0,
             accel_noise_std: float = 0.0, swing: Callable | None = None) -> SyntheticRun:
    """Build a run.

    trajectory(t) -> (r (3,), v (3,), a (3,)) of the base in W; default: at rest at 0.72 m.
    swing(t, leg_index) -> None while the foot stands, else its position in B (m); the foot
    lands where it is when swing returns None again.
    """
    rng = np.random.default_rng(seed)
    if trajectory is None:
        def trajectory(t):
            return np.array([0.0, 0.0, 0.72]), np.zeros(3), np.zeros(3)
    n = int(round(duration_s / dt_s)) + 1
    t = np.arange(n) * dt_s
    q = np.zeros((n, 6))
    r = np.zeros((n, 3))
    v = np.zeros((n, 3))
    a = np.zeros((n, 3))
    R = np.zeros((n, 3, 3))
    contact = np.zeros((n, 2), dtype=bool)
    foot_W = np.zeros((n, 2, 3))
    q_now = np.array(q_start, dtype=float)
    r0, _, _ = trajectory(0.0)
    s0 = kinematics.p_foot_B(q_now)
    feet = r0 + s0 @ rot_z(yaw0_rad).T
    for k in range(n):
        r[k], v[k], a[k] = trajectory(t[k])
        R[k] = rot_z(yaw0_rad + yaw_rate_rad_s * t[k])
        for i, leg in enumerate(LEG_NAMES):
            target = None if swing is None else swing(t[k], i)
            if target is None:
                contact[k, i] = True
                target = R[k].T @ (feet[i] - r[k])
            sl = kinematics.leg_slice(leg)
            q_now[sl] = kinematics.inverse_kinematics_B(leg, target, q_now[sl], tol_m=1e-11)
            if not contact[k, i]:
                feet[i] = r[k] + R[k] @ target   # where it lands when the swing ends
            foot_W[k, i] = feet[i]
        q[k] = q_now
    dq = np.gradient(q, dt_s, axis=0)
    omega_B = np.array([0.0, 0.0, yaw_rate_rad_s])
    gyro = omega_B + np.asarray(gyro_bias) + gyro_noise_std * rng.standard_normal((n, 3))
    f = np.einsum("nji,nj->ni", R, a + np.array([0.0, 0.0, GRAVITY]))
    accel = f + np.asarray(accel_bias) + accel_noise_std * rng.standard_normal((n, 3))
    quats = np.array([quat_z_xyzw(yaw0_rad + yaw_rate_rad_s * tk) for tk in t])
    return SyntheticRun(t, q, dq, gyro, accel, quats, r, v, R, contact, foot_W,
                        np.asarray(gyro_bias, dtype=float), np.asarray(accel_bias, dtype=float))


def constant_velocity(v_m_s, r0=(0.0, 0.0, 0.72)):
    v = np.asarray(v_m_s, dtype=float)
    r0 = np.asarray(r0, dtype=float)
    return lambda t: (r0 + v * t, v.copy(), np.zeros(3))


def sway(amplitude_m, freq_hz, r0=(0.0, 0.0, 0.72)):
    """r = r0 + A sin(2 pi f t) (per axis amplitudes A (3,))."""
    A = np.asarray(amplitude_m, dtype=float)
    r0 = np.asarray(r0, dtype=float)
    w = 2 * math.pi * freq_hz
    return lambda t: (r0 + A * math.sin(w * t), A * w * math.cos(w * t),
                      -A * w * w * math.sin(w * t))
