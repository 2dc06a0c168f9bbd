"""The last step before any actuator: a pure function that makes a command safe (STYLE.md rule 3).

Both the simulator node and the hardware managers pass every command through `make_safe`:
a stale command, a non-finite value, a joint outside its position limits or a backend fault turns
the whole command into damping, with the reason; torques and gains are clamped to the limits.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nabi_model.errors import ConfigError
from nabi_model.robot_interface import MODES, JointCommandArrays

MAX_MODE = max(MODES)
assert tuple(MODES) == tuple(range(MAX_MODE + 1)), "modes must be 0..N for the fast range check"


@dataclass(frozen=True)
class SafetyLimits:
    """Limits applied to every command (scalars apply to every joint, or (6,) arrays)."""
    max_torque_nm: float = 32.0            # BEAR peak torque
    max_kp_nm_per_rad: float = 500.0
    max_kd_nm_s_per_rad: float = 20.0
    max_velocity_rad_s: float = 31.4       # BEAR no-load speed (300 rpm)
    position_min_rad: np.ndarray | float = -np.inf
    position_max_rad: np.ndarray | float = np.inf
    command_timeout_s: float = 0.05

    def __post_init__(self):
        for key in ("max_torque_nm", "max_kp_nm_per_rad", "max_kd_nm_s_per_rad",
                    "max_velocity_rad_s", "command_timeout_s"):
            value = getattr(self, key)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(key, f"must be a positive finite number, got {value!r}")
        if np.any(np.asarray(self.position_min_rad) >= np.asarray(self.position_max_rad)):
            raise ConfigError("position_min_rad", "must be below position_max_rad for every joint")

    @property
    def has_position_limits(self) -> bool:
        return bool(np.any(np.isfinite(self.position_min_rad)) or np.any(np.isfinite(self.position_max_rad)))


@dataclass
class SafeCommand:
    command: JointCommandArrays
    fault: str | None       # why the command became damping; None when it passed
    clamped: bool           # some torque or gain was clamped


def make_safe(command: JointCommandArrays | None, command_age_s: float, position_rad: np.ndarray,
              velocity_rad_s: np.ndarray, limits: SafetyLimits,
              backend_fault: str | None = None) -> SafeCommand:
    """Return the command to apply now.

    command: the latest valid command (None before the first one); command_age_s: how old it is;
    position_rad, velocity_rad_s: (6,) present joint state; backend_fault: the driver's own fault.
    """
    damping = JointCommandArrays.damping(len(position_rad))
    if backend_fault is not None:
        return SafeCommand(damping, f"backend fault: {backend_fault}", False)
    if command is None:
        return SafeCommand(damping, None, False)  # passive until the first command: not a fault
    if not (command_age_s <= limits.command_timeout_s):  # also catches NaN
        return SafeCommand(damping, f"stale command: {command_age_s:.3f} s old "
                                    f"(limit {limits.command_timeout_s:.3f} s)", False)
    # This runs every control period: few, whole-array numpy calls.
    if not np.isfinite(np.concatenate((position_rad, velocity_rad_s))).all():
        return SafeCommand(damping, "non-finite joint measurement", False)
    if limits.has_position_limits:
        outside = (position_rad < limits.position_min_rad) | (position_rad > limits.position_max_rad)
        if outside.any():
            return SafeCommand(damping, f"joint position limit violated at joint indices "
                                        f"{np.flatnonzero(outside).tolist()}", False)
    if np.abs(velocity_rad_s).max() > 1.5 * limits.max_velocity_rad_s:
        overspeed = np.abs(velocity_rad_s) > 1.5 * limits.max_velocity_rad_s
        return SafeCommand(damping, f"joint overspeed at joint indices "
                                    f"{np.flatnonzero(overspeed).tolist()}", False)
    if not np.isfinite(np.concatenate((command.position_rad, command.velocity_rad_s, command.effort_nm,
                                       command.kp_nm_per_rad, command.kd_nm_s_per_rad))).all():
        return SafeCommand(damping, "non-finite value in command", False)
    if command.mode.max() > MAX_MODE:
        return SafeCommand(damping, "unknown mode in command", False)
    out = command.copy()
    t_max, v_max = limits.max_torque_nm, limits.max_velocity_rad_s
    clamped = bool(np.abs(out.effort_nm).max() > t_max or np.abs(out.velocity_rad_s).max() > v_max
                   or out.kp_nm_per_rad.max() > limits.max_kp_nm_per_rad
                   or out.kd_nm_s_per_rad.max() > limits.max_kd_nm_s_per_rad
                   or min(out.kp_nm_per_rad.min(), out.kd_nm_s_per_rad.min()) < 0.0)
    if clamped:
        np.clip(out.effort_nm, -t_max, t_max, out=out.effort_nm)
        np.clip(out.kp_nm_per_rad, 0.0, limits.max_kp_nm_per_rad, out=out.kp_nm_per_rad)
        np.clip(out.kd_nm_s_per_rad, 0.0, limits.max_kd_nm_s_per_rad, out=out.kd_nm_s_per_rad)
        np.clip(out.velocity_rad_s, -v_max, v_max, out=out.velocity_rad_s)
    if limits.has_position_limits:
        goal = np.clip(out.position_rad, limits.position_min_rad, limits.position_max_rad)
        clamped = clamped or not np.array_equal(goal, out.position_rad)
        out.position_rad[:] = goal
    return SafeCommand(out, None, clamped)
