"""The last step before any actuator: a pure function that makes a command safe (STYLE.md rule 3).

Both the simulator node and the hardware managers pass every command through `make_safe`:
a stale command, a non-finite value, a joint outside its position limits or a backend fault turns
the whole command into damping, with the reason; torques and gains are clamped to the limits.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nabi_model.errors import ConfigError
from nabi_model.robot_interface import (MODE_DAMPING, MODE_IMPEDANCE, MODE_POSITION, MODE_TORQUE,
                                        MODE_VELOCITY, JointCommandArrays)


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
    if not np.isfinite(command_age_s) or command_age_s > limits.command_timeout_s:
        return SafeCommand(damping, f"stale command: {command_age_s:.3f} s old "
                                    f"(limit {limits.command_timeout_s:.3f} s)", False)
    if not (np.all(np.isfinite(position_rad)) and np.all(np.isfinite(velocity_rad_s))):
        return SafeCommand(damping, "non-finite joint measurement", False)
    outside = (position_rad < limits.position_min_rad) | (position_rad > limits.position_max_rad)
    if np.any(outside):
        joints = np.flatnonzero(outside).tolist()
        return SafeCommand(damping, f"joint position limit violated at joint indices {joints}", False)
    overspeed = np.abs(velocity_rad_s) > 1.5 * limits.max_velocity_rad_s
    if np.any(overspeed):
        return SafeCommand(damping, f"joint overspeed at joint indices "
                                    f"{np.flatnonzero(overspeed).tolist()}", False)
    values = (command.position_rad, command.velocity_rad_s, command.effort_nm,
              command.kp_nm_per_rad, command.kd_nm_s_per_rad)
    if not all(np.all(np.isfinite(v)) for v in values):
        return SafeCommand(damping, "non-finite value in command", False)
    known = np.isin(command.mode, (MODE_TORQUE, MODE_VELOCITY, MODE_POSITION, MODE_IMPEDANCE,
                                   MODE_DAMPING))
    if not np.all(known):
        return SafeCommand(damping, "unknown mode in command", False)
    out = command.copy()
    np.clip(out.effort_nm, -limits.max_torque_nm, limits.max_torque_nm, out=out.effort_nm)
    np.clip(out.kp_nm_per_rad, 0.0, limits.max_kp_nm_per_rad, out=out.kp_nm_per_rad)
    np.clip(out.kd_nm_s_per_rad, 0.0, limits.max_kd_nm_s_per_rad, out=out.kd_nm_s_per_rad)
    np.clip(out.velocity_rad_s, -limits.max_velocity_rad_s, limits.max_velocity_rad_s,
            out=out.velocity_rad_s)
    goal_ok = np.isfinite(limits.position_min_rad) | np.isfinite(limits.position_max_rad)
    if np.any(goal_ok):
        np.clip(out.position_rad, limits.position_min_rad, limits.position_max_rad, out=out.position_rad)
    clamped = not all(np.array_equal(a, b) for a, b in zip(
        (out.effort_nm, out.kp_nm_per_rad, out.kd_nm_s_per_rad, out.velocity_rad_s, out.position_rad),
        (command.effort_nm, command.kp_nm_per_rad, command.kd_nm_s_per_rad,
         command.velocity_rad_s, command.position_rad)))
    return SafeCommand(out, None, clamped)
