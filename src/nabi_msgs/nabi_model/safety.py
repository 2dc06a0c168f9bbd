"""The last step before any actuator: a pure function that makes a command safe (STYLE.md rule 3).

Both the simulator node and the hardware managers pass every command through `make_safe`:
a stale command, a non-finite value, a command that drives a joint further outside its position
limits or a backend fault turns the whole command into damping, with the reason; torques and
gains are clamped to the limits.

A joint found outside its limits (a robot that collapsed onto a hard stop, a joint limit hit in a
fall) may still be commanded back in: only a command whose torque on that joint, evaluated at
the present state, points further out is refused. Damping a joint as long as it lies outside
would leave a collapsed robot unable to stand up -- found in hardware-in-the-loop runs, where
after a collapse both hip pitches lay 0.01-0.03 rad beyond the +-3.05 rad limits.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nabi_model.errors import ConfigError
from nabi_model.robot_interface import (MODE_IMPEDANCE, MODE_TORQUE, MODE_VELOCITY, MODES,
                                        JointCommandArrays)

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
        # derived once: make_safe runs every control period and must not redo numpy work
        object.__setattr__(self, "_has_position_limits", bool(
            np.any(np.isfinite(self.position_min_rad)) or np.any(np.isfinite(self.position_max_rad))))
        object.__setattr__(self, "_bounds_cache", {})

    @property
    def has_position_limits(self) -> bool:
        return self._has_position_limits

    def position_bounds_lists(self, n: int) -> tuple[list, list]:
        """(lower, upper) position limits as n-element lists of floats [rad] (shared, do not
        modify)."""
        bounds = self._bounds_cache.get(n)
        if bounds is None:
            bounds = (np.broadcast_to(self.position_min_rad, (n,)).astype(float).tolist(),
                      np.broadcast_to(self.position_max_rad, (n,)).astype(float).tolist())
            self._bounds_cache[n] = bounds
        return bounds


@dataclass
class SafeCommand:
    command: JointCommandArrays
    fault: str | None       # why the command became damping; None when it passed
    clamped: bool           # some torque or gain was clamped


def _drives_outward(command: JointCommandArrays, i: int, q: float, qd: float, lo: float,
                    hi: float) -> bool:
    """Whether the command on joint i (outside [lo, hi]) pushes it further out: the sign of its
    torque at the present state (impedance with its goal clamped into the range; torque mode;
    velocity mode by its goal velocity). Position mode (goal clamped) and damping never do."""
    m = int(command.mode[i])
    inward = 1.0 if q < lo else -1.0
    if m == MODE_IMPEDANCE:
        goal = min(hi, max(lo, float(command.position_rad[i])))
        tau = (float(command.kp_nm_per_rad[i]) * (goal - q)
               + float(command.kd_nm_s_per_rad[i]) * (float(command.velocity_rad_s[i]) - qd)
               + float(command.effort_nm[i]))
        return inward * tau < 0.0
    if m == MODE_TORQUE:
        return inward * float(command.effort_nm[i]) < 0.0
    if m == MODE_VELOCITY:
        return inward * float(command.velocity_rad_s[i]) < 0.0
    return False


def make_safe(command: JointCommandArrays | None, command_age_s: float, position_rad: np.ndarray,
              velocity_rad_s: np.ndarray, limits: SafetyLimits,
              backend_fault: str | None = None) -> SafeCommand:
    """Return the command to apply now.

    command: the latest valid command (None before the first one); command_age_s: how old it is;
    position_rad, velocity_rad_s: (6,) present joint state; backend_fault: the driver's own fault.

    This runs every control period in the simulator and every bus cycle in the hardware
    managers, on six joints: the checks run on one list of floats (numpy's per-call cost on
    6-element arrays would dominate), and output arrays are only built when something was
    clamped; otherwise the command passes through as the same object (read-only for callers).
    """
    n = len(position_rad)

    def damp(reason):
        return SafeCommand(JointCommandArrays.damping(n), reason, False)

    if backend_fault is not None:
        return damp(f"backend fault: {backend_fault}")
    if command is None:
        return damp(None)  # passive until the first command: not a fault
    if not (command_age_s <= limits.command_timeout_s):  # also catches NaN
        return damp(f"stale command: {command_age_s:.3f} s old (limit {limits.command_timeout_s:.3f} s)")
    q = position_rad.tolist() if isinstance(position_rad, np.ndarray) else list(position_rad)
    qd = velocity_rad_s.tolist() if isinstance(velocity_rad_s, np.ndarray) else list(velocity_rad_s)
    isfinite = math.isfinite
    if not all(map(isfinite, q)) or not all(map(isfinite, qd)):
        return damp("non-finite joint measurement")
    limited = limits.has_position_limits
    if limited:
        lo, hi = limits.position_bounds_lists(n)
        outside = [i for i in range(n) if not lo[i] <= q[i] <= hi[i]]
        if outside:
            outward = [i for i in outside if _drives_outward(command, i, q[i], qd[i], lo[i], hi[i])]
            if outward:
                return damp(f"joint position limit violated at joint indices {outside} and the "
                            f"command drives {outward} further out")
    v_trip = 1.5 * limits.max_velocity_rad_s
    overspeed = [i for i in range(n) if abs(qd[i]) > v_trip]
    if overspeed:
        return damp(f"joint overspeed at joint indices {overspeed}")
    goal = command.position_rad.tolist()
    vel = command.velocity_rad_s.tolist()
    tau = command.effort_nm.tolist()
    kp = command.kp_nm_per_rad.tolist()
    kd = command.kd_nm_s_per_rad.tolist()
    if not all(isfinite(x) for column in (goal, vel, tau, kp, kd) for x in column):
        return damp("non-finite value in command")
    if max(command.mode.tolist()) > MAX_MODE:
        return damp("unknown mode in command")
    t_max, v_max = limits.max_torque_nm, limits.max_velocity_rad_s
    kp_max, kd_max = limits.max_kp_nm_per_rad, limits.max_kd_nm_s_per_rad

    def clip(values, low, high):
        return [low if x < low else (high if x > high else x) for x in values]

    out_tau, out_kp, out_kd, out_vel = (clip(tau, -t_max, t_max), clip(kp, 0.0, kp_max),
                                        clip(kd, 0.0, kd_max), clip(vel, -v_max, v_max))
    out_goal = goal
    if limited:
        out_goal = [lo[i] if x < lo[i] else (hi[i] if x > hi[i] else x) for i, x in enumerate(goal)]
    clamped = (out_tau != tau or out_kp != kp or out_kd != kd or out_vel != vel or out_goal != goal)
    if not clamped:  # the usual case: the command itself (callers treat it as read-only)
        return SafeCommand(command, None, False)
    out = JointCommandArrays(command.mode.copy(), np.array(out_goal), np.array(out_vel),
                             np.array(out_tau), np.array(out_kp), np.array(out_kd))
    return SafeCommand(out, None, clamped)


def fault_kind(fault: str | None) -> str | None:
    """What a fault is, without its changing numbers ("stale command" for "stale command:
    0.061 s old"): nodes log and publish a fault once per kind, not once per cycle."""
    return None if fault is None else fault.split(":", 1)[0]
