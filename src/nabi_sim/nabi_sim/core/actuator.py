"""The BEAR actuator as the simulator sees it: its modes evaluated at the physics rate.

On the robot the actuator's MCU closes its current, velocity, position and direct-force loops at
several kHz (dissertation 3.3.2, Table 3.2); the host only writes goals. The simulator therefore
evaluates the mode law here at every physics step, on the actuator's own measurements (18-bit
encoder position, differentiated and low-pass filtered velocity), then applies the actuator's
limits: peak torque, and a speed-dependent torque limit from the motor's torque-speed line.
Reported current is torque / K_T (the BEAR measures current and has no torque sensor).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nabi_model.errors import ConfigError
from nabi_model.robot_interface import (MODE_DAMPING, MODE_IMPEDANCE, MODE_POSITION, MODE_TORQUE,
                                        MODE_VELOCITY, JointCommandArrays)

TORQUE_OFF, TORQUE_ON, TORQUE_CRITICAL, TORQUE_DAMPING = 0, 1, 2, 3


@dataclass(frozen=True)
class ActuatorConfig:
    """BEAR figures (Table 3.2) and the inner-loop gains the simulator assumes.

    peak_torque_nm: 32 N m; max_speed_rad_s: 31.4 rad/s (300 rpm, no load), where the motoring
    torque limit reaches zero; torque_constant_nm_per_a: output torque per q-axis ampere
    (32 N m at the 60 A limit, through the 10:1 gearing); encoder_bits: 18;
    velocity_filter_hz: cut-off of the first-order filter on the differentiated encoder;
    position_kp/kd: the position-mode cascade seen as a stiff PD; velocity_kp: velocity mode;
    damping_nm_s_per_rad: the e-stop/damping state (shorted phases).
    """
    peak_torque_nm: float = 32.0
    max_speed_rad_s: float = 31.4
    torque_constant_nm_per_a: float = 32.0 / 60.0
    encoder_bits: int = 18
    velocity_filter_hz: float = 400.0
    position_kp_nm_per_rad: float = 150.0
    position_kd_nm_s_per_rad: float = 3.0
    velocity_kp_nm_s_per_rad: float = 3.0
    damping_nm_s_per_rad: float = 1.0
    bus_voltage_v: float = 30.0

    def __post_init__(self):
        for key, value in self.__dict__.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"actuator.{key}", f"must be a positive number, got {value!r}")
        if not 8 <= self.encoder_bits <= 24:
            raise ConfigError("actuator.encoder_bits", "must be 8..24")

    @property
    def encoder_resolution_rad(self) -> float:
        return 2.0 * math.pi / (1 << self.encoder_bits)


class BearActuatorBank:
    """All six actuators, vectorised. Call `sense` then `torque` once per physics step."""

    def __init__(self, config: ActuatorConfig, n_joints: int, physics_dt_s: float):
        if not physics_dt_s > 0:
            raise ConfigError("physics_dt_s", "must be > 0")
        self.config = config
        self.n = n_joints
        self.dt_s = physics_dt_s
        # first-order low-pass: alpha = dt / (dt + 1/(2 pi fc))
        tau_s = 1.0 / (2.0 * math.pi * config.velocity_filter_hz)
        self._alpha = physics_dt_s / (physics_dt_s + tau_s)
        self.set_command(JointCommandArrays.damping(n_joints))
        self._res = config.encoder_resolution_rad
        self._inv_res = 1.0 / self._res
        self._inv_dt = 1.0 / physics_dt_s
        self._peak = config.peak_torque_nm
        self._slope = config.peak_torque_nm / config.max_speed_rad_s
        self._tmax_list = [config.peak_torque_nm] * n_joints  # per-joint torque bound [N m]
        self._last_list = None              # encoder reading [rad]
        self._qd_list = [0.0] * n_joints    # filtered velocity [rad/s]
        self._tau_list = [0.0] * n_joints   # applied torque after limits [N m]

    def reset(self, q_rad: np.ndarray) -> None:
        self.set_command(JointCommandArrays.damping(self.n))
        self._last_list = self.quantise(q_rad).tolist()
        self._qd_list = [0.0] * self.n
        self._tau_list = [0.0] * self.n

    def quantise(self, q_rad: np.ndarray) -> np.ndarray:
        res = self.config.encoder_resolution_rad
        return np.round(np.asarray(q_rad) / res) * res

    def set_command(self, command: JointCommandArrays) -> None:
        """Latch a (validated, safe) command; damping entries put that actuator in damping.

        Every mode is a linear law tau = kp (q_goal - q) + kd (qd_goal - qd) + ff, so the mode is
        resolved into those five vectors once here, not at every physics step.
        """
        cfg = self.config
        self.mode = command.mode.copy()
        modes = command.mode.tolist()
        self._tmax_list = [cfg.peak_torque_nm] * self.n
        if all(m == MODE_IMPEDANCE for m in modes):
            # the gait controller's usual command: the law's five vectors as they come
            self._kp_list = command.kp_nm_per_rad.tolist()
            self._kd_list = command.kd_nm_s_per_rad.tolist()
            self._qg_list = command.position_rad.tolist()
            self._qdg_list = command.velocity_rad_s.tolist()
            self._ff_list = command.effort_nm.tolist()
            self.torque_enable = np.full(self.n, TORQUE_ON, dtype=np.uint8)
            return
        kp, kd, qg, qdg, ff, enable = [], [], [], [], [], []
        for m, q, qd, tau, k_p, k_d in zip(modes, command.position_rad.tolist(),
                                           command.velocity_rad_s.tolist(), command.effort_nm.tolist(),
                                           command.kp_nm_per_rad.tolist(), command.kd_nm_s_per_rad.tolist()):
            if m == MODE_IMPEDANCE:
                row = (k_p, k_d, q, qd, tau)
            elif m == MODE_POSITION:
                row = (cfg.position_kp_nm_per_rad, cfg.position_kd_nm_s_per_rad, q, 0.0, 0.0)
            elif m == MODE_VELOCITY:
                row = (0.0, cfg.velocity_kp_nm_s_per_rad, 0.0, qd, 0.0)
            elif m == MODE_TORQUE:
                row = (0.0, 0.0, 0.0, 0.0, tau)
            else:  # damping
                row = (0.0, cfg.damping_nm_s_per_rad, 0.0, 0.0, 0.0)
            for column, value in zip((kp, kd, qg, qdg, ff), row):
                column.append(value)
            enable.append(TORQUE_DAMPING if m == MODE_DAMPING else TORQUE_ON)
        self._kp_list, self._kd_list, self._qg_list, self._qdg_list, self._ff_list = kp, kd, qg, qdg, ff
        self.torque_enable = np.array(enable, dtype=np.uint8)

    def set_law(self, kp_nm_per_rad, kd_nm_s_per_rad, position_goal_rad, velocity_goal_rad_s,
                feedforward_nm, torque_limit_nm, torque_enable, mode) -> None:
        """Latch the linear law each actuator evaluates, as given (joint frame, n floats each):
        tau = kp (q_goal - q) + kd (qd_goal - qd) + ff, bounded by torque_limit_nm (the current
        limit times K_T) besides the peak and the torque-speed line. For a caller that holds
        BEAR registers rather than a JointCommand (the hardware-in-the-loop world, which
        resolves each actuator's mode and registers into these five numbers); `torque_enable`
        and `mode` are what `torque_enable` / `mode` then report."""
        peak = self.config.peak_torque_nm
        self._kp_list = [float(v) for v in kp_nm_per_rad]
        self._kd_list = [float(v) for v in kd_nm_s_per_rad]
        self._qg_list = [float(v) for v in position_goal_rad]
        self._qdg_list = [float(v) for v in velocity_goal_rad_s]
        self._ff_list = [float(v) for v in feedforward_nm]
        self._tmax_list = [min(peak, max(0.0, float(v))) for v in torque_limit_nm]
        self.torque_enable = np.array(torque_enable, dtype=np.uint8)
        self.mode = np.array(mode, dtype=np.uint8)

    def step(self, q_true_rad) -> list[float]:
        """One physics step of the actuator MCU: encoder read, velocity estimate, then the torque
        each actuator applies this step [N m], a list of n floats.

        Hot path (every physics step, six joints): plain floats in one pass, which on small
        vectors beat numpy's per-call overhead several times over.
        """
        res, inv_res = self._res, self._inv_res
        q_meas = [round(q * inv_res) * res for q in q_true_rad.tolist()]
        last = self._last_list if self._last_list is not None else q_meas
        alpha, inv_dt = self._alpha, self._inv_dt
        peak, slope = self._peak, self._slope
        qd_list, out = [], []
        for q, q0, v, kp, kd, qg, qdg, ff, tmax in zip(q_meas, last, self._qd_list, self._kp_list,
                                                       self._kd_list, self._qg_list, self._qdg_list,
                                                       self._ff_list, self._tmax_list):
            qd = v + alpha * ((q - q0) * inv_dt - v)
            qd_list.append(qd)
            tau = kp * (qg - q) + kd * (qdg - qd) + ff
            # peak torque (or the current limit), then the torque-speed line when motoring
            # (see `limit`)
            hi = lo = tmax
            if qd > 0.0:
                hi = min(tmax, max(0.0, peak - slope * qd))
            elif qd < 0.0:
                lo = min(tmax, max(0.0, peak + slope * qd))
            out.append(hi if tau > hi else (-lo if tau < -lo else tau))
        self._last_list, self._qd_list, self._tau_list = q_meas, qd_list, out
        return out

    @property
    def position_rad(self) -> np.ndarray:
        """Encoder reading [rad], (n,)."""
        return np.array(self._last_list)

    @property
    def velocity_rad_s(self) -> np.ndarray:
        """Filtered velocity [rad/s], (n,)."""
        return np.array(self._qd_list)

    @property
    def torque_nm(self) -> np.ndarray:
        """Torque applied in the last physics step [N m], (n,)."""
        return np.array(self._tau_list)

    def limit(self, tau_nm: np.ndarray, qd_rad_s: np.ndarray) -> np.ndarray:
        """Peak torque, then the speed-dependent limit of the torque-speed line (vectorised form
        of what `torque` does per joint; for analysis and tests).

        Motoring (torque and speed of the same sign) is limited to
        tau_peak * (1 - |qd| / qd_max), reaching zero at the no-load speed; braking keeps the
        full peak torque.
        """
        peak = self.config.peak_torque_nm
        speed_limit = np.maximum(peak * (1.0 - np.abs(qd_rad_s) / self.config.max_speed_rad_s), 0.0)
        hi = np.where(qd_rad_s > 0.0, speed_limit, peak)
        lo = np.where(qd_rad_s < 0.0, -speed_limit, -peak)
        return np.minimum(np.maximum(tau_nm, lo), hi)

    @property
    def current_a(self) -> np.ndarray:
        return self.torque_nm / self.config.torque_constant_nm_per_a
