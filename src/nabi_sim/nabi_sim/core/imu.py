"""A VN-100-like IMU: accelerometer and gyro with white noise and bias random walk, and the
onboard attitude filter's output with a slowly wandering error.

Noise model of dissertation section 4.4.2 (eqs 4.34-4.37): measured = true + bias + white noise,
bias driven by white noise (random walk). With noise density N [unit/sqrt(Hz)] sampled at rate
f, the per-sample standard deviation is N sqrt(f); a random walk of density B [unit/s/sqrt(Hz)]
changes by B sqrt(dt) per sample. Defaults are typical VN-100 datasheet figures.
The attitude error is a first-order Gauss-Markov rotation vector (roll/pitch about 0.5 deg,
heading about 2 deg) plus white noise, which is how the onboard filter's output behaves.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nabi_model.errors import ConfigError
from nabi_model.rotation import quat_mul_xyzw, quat_xyzw_from_rotvec

VALID_RATES_HZ = (400.0, 800.0)


def _floats(v) -> list:
    """A list of floats from an array or a sequence (the hot path takes either)."""
    return v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]


@dataclass(frozen=True)
class ImuConfig:
    rate_hz: float = 400.0
    gyro_noise_density_rad_s_rthz: float = 6.1e-5       # 0.0035 deg/s/sqrt(Hz)
    accel_noise_density_m_s2_rthz: float = 1.4e-3       # 0.14 mg/sqrt(Hz)
    gyro_bias_random_walk_rad_s2_rthz: float = 2.0e-5
    accel_bias_random_walk_m_s3_rthz: float = 4.0e-4
    gyro_bias_initial_std_rad_s: float = 5.0e-4
    accel_bias_initial_std_m_s2: float = 5.0e-3
    attitude_error_std_rad: tuple = (0.0087, 0.0087, 0.035)  # roll, pitch, heading (1-sigma)
    attitude_error_time_constant_s: float = 5.0
    attitude_noise_std_rad: float = 0.0009

    def __post_init__(self):
        if self.rate_hz not in VALID_RATES_HZ:
            raise ConfigError("imu.rate_hz", f"must be one of {VALID_RATES_HZ} (800 Hz / divisor), "
                                             f"got {self.rate_hz!r}")
        for key, value in self.__dict__.items():
            values = value if isinstance(value, tuple) else (value,)
            if any(not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0) for v in values):
                raise ConfigError(f"imu.{key}", f"must be finite and >= 0, got {value!r}")
        if len(self.attitude_error_std_rad) != 3:
            raise ConfigError("imu.attitude_error_std_rad", "needs three values (roll, pitch, heading)")

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz


class ImuModel:
    """Turns true IMU-frame quantities into VN-100-like samples. Seeded; no global state."""

    def __init__(self, config: ImuConfig, seed: int):
        self.config = config
        self.reset(seed)

    def reset(self, seed: int) -> None:
        cfg = self.config
        self._rng = np.random.default_rng(seed)
        self._bg = self._rng.normal(0.0, cfg.gyro_bias_initial_std_rad_s, 3).tolist()
        self._ba = self._rng.normal(0.0, cfg.accel_bias_initial_std_m_s2, 3).tolist()
        self._attitude_std = np.asarray(cfg.attitude_error_std_rad, dtype=float)
        self._err = (self._rng.normal(0.0, 1.0, 3) * self._attitude_std).tolist()
        dt = cfg.period_s
        self._gm_decay = math.exp(-dt / cfg.attitude_error_time_constant_s)
        self._gm_drive_list = (self._attitude_std * math.sqrt(1.0 - self._gm_decay ** 2)).tolist()
        self._sigma_gyro = cfg.gyro_noise_density_rad_s_rthz * math.sqrt(cfg.rate_hz)
        self._sigma_accel = cfg.accel_noise_density_m_s2_rthz * math.sqrt(cfg.rate_hz)
        self._walk_gyro = cfg.gyro_bias_random_walk_rad_s2_rthz * math.sqrt(dt)
        self._walk_accel = cfg.accel_bias_random_walk_m_s3_rthz * math.sqrt(dt)

    def sample(self, quat_world_imu_xyzw, gyro_true_rad_s,
               specific_force_true_m_s2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One sample: (orientation_xyzw, angular_velocity_rad_s, linear_acceleration_m_s2).

        Inputs are in the IMU frame (= base_link, FLU) and the world frame (ENU). Runs at
        400-800 Hz inside the physics loop, so it works on floats rather than tiny arrays.
        """
        # one draw for the whole sample (the same stream as drawing 15 and then 3), unrolled:
        # this runs at 400-800 Hz inside the physics loop
        (n0, n1, n2, n3, n4, n5, n6, n7, n8, n9, n10, n11, n12, n13, n14, n15, n16,
         n17) = self._rng.standard_normal(18).tolist()
        wg, wa = self._walk_gyro, self._walk_accel
        sg, sa = self._sigma_gyro, self._sigma_accel
        bg, ba, err = self._bg, self._ba, self._err
        decay, (d0, d1, d2) = self._gm_decay, self._gm_drive_list
        bg[0] += wg * n0
        bg[1] += wg * n1
        bg[2] += wg * n2
        ba[0] += wa * n3
        ba[1] += wa * n4
        ba[2] += wa * n5
        err[0] = decay * err[0] + d0 * n6
        err[1] = decay * err[1] + d1 * n7
        err[2] = decay * err[2] + d2 * n8
        g0, g1, g2 = _floats(gyro_true_rad_s)
        a0, a1, a2 = _floats(specific_force_true_m_s2)
        gyro = np.array((g0 + bg[0] + sg * n9, g1 + bg[1] + sg * n10, g2 + bg[2] + sg * n11))
        accel = np.array((a0 + ba[0] + sa * n12, a1 + ba[1] + sa * n13, a2 + ba[2] + sa * n14))
        # attitude error as a small rotation in the world frame: q_meas = dq (x) q_true
        sn = self.config.attitude_noise_std_rad
        qx, qy, qz, qw = quat_mul_xyzw(
            quat_xyzw_from_rotvec((err[0] + sn * n15, err[1] + sn * n16, err[2] + sn * n17)),
            _floats(quat_world_imu_xyzw))
        norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        return np.array((qx / norm, qy / norm, qz / norm, qw / norm)), gyro, accel

    @property
    def gyro_bias_rad_s(self) -> np.ndarray:
        return np.array(self._bg)

    @property
    def accel_bias_m_s2(self) -> np.ndarray:
        return np.array(self._ba)

    @property
    def attitude_error_rad(self) -> np.ndarray:
        return np.array(self._err)

    def covariances(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row-major 3x3 covariances (as sensor_msgs/Imu wants them) of the three outputs."""
        att_var = self._attitude_std ** 2 + self.config.attitude_noise_std_rad ** 2
        return (np.diag(att_var).ravel(), np.diag(np.full(3, self._sigma_gyro ** 2)).ravel(),
                np.diag(np.full(3, self._sigma_accel ** 2)).ravel())
