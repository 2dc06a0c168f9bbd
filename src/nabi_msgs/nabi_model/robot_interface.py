"""The one driver interface that the MuJoCo backend and the BEAR/VN-100 backend both implement.

STYLE.md rule 2: start, read measurements, apply a command and return what was actually applied,
idle/damping command, error, stop. Arrays are in `names.JOINT_NAMES` order, SI units.
Also the validation of incoming joint commands, shared by every node that takes them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, Sequence

import numpy as np

from nabi_model.errors import NabiError
from nabi_model.names import JOINT_NAMES

MODE_TORQUE = 0
MODE_VELOCITY = 1
MODE_POSITION = 2
MODE_IMPEDANCE = 3
MODE_DAMPING = 4
MODES = (MODE_TORQUE, MODE_VELOCITY, MODE_POSITION, MODE_IMPEDANCE, MODE_DAMPING)
"""Same values as nabi_msgs/JointCommand.MODE_* (a test checks they agree)."""
_MODE_SET = frozenset(MODES)


class CommandError(NabiError, ValueError):
    """A joint command was rejected; nothing of it is applied."""


@dataclass
class JointCommandArrays:
    """A command for all six joints (JOINT_NAMES order); see JointCommand.msg for the modes.

    mode: (6,) uint8; position_rad, velocity_rad_s, effort_nm, kp_nm_per_rad, kd_nm_s_per_rad:
    (6,) float64.
    """
    mode: np.ndarray
    position_rad: np.ndarray
    velocity_rad_s: np.ndarray
    effort_nm: np.ndarray
    kp_nm_per_rad: np.ndarray
    kd_nm_s_per_rad: np.ndarray

    @classmethod
    def damping(cls, n: int = len(JOINT_NAMES)) -> "JointCommandArrays":
        """The passive/damping command every moving node starts in and falls back to."""
        zeros = np.zeros(n)
        return cls(np.full(n, MODE_DAMPING, dtype=np.uint8), zeros.copy(), zeros.copy(),
                   zeros.copy(), zeros.copy(), zeros.copy())

    def copy(self) -> "JointCommandArrays":
        return JointCommandArrays(self.mode.copy(), self.position_rad.copy(),
                                  self.velocity_rad_s.copy(), self.effort_nm.copy(),
                                  self.kp_nm_per_rad.copy(), self.kd_nm_s_per_rad.copy())


@dataclass
class JointMeasurements:
    """What the actuators report. (6,) arrays in JOINT_NAMES order."""
    stamp_s: float
    position_rad: np.ndarray
    velocity_rad_s: np.ndarray
    torque_nm: np.ndarray          # torque the actuator applies (iq * K_T after limits)
    current_a: np.ndarray          # q-axis current
    torque_enable: np.ndarray      # uint8, ActuatorStatus.TORQUE_* values
    mode: np.ndarray               # uint8, MODE_* being executed
    bus_voltage_v: np.ndarray
    winding_temperature_c: np.ndarray
    powerstage_temperature_c: np.ndarray
    ic_temperature_c: np.ndarray
    error_bits: np.ndarray         # uint32, ActuatorStatus.ERR_* | WARN_* (bit 7 stripped)
    warning_bits: np.ndarray


@dataclass
class ImuSample:
    """One IMU sample in REP-103 frames: the sensor frame is base_link (FLU), world is ENU.

    orientation_xyzw: (4,) attitude of base_link in the world frame (the onboard filter's
    output); angular_velocity_rad_s: (3,) in base_link; linear_acceleration_m_s2: (3,) specific
    force in base_link (reads +9.81 on z at rest).
    """
    stamp_s: float
    orientation_xyzw: np.ndarray
    angular_velocity_rad_s: np.ndarray
    linear_acceleration_m_s2: np.ndarray
    orientation_covariance: np.ndarray = field(default_factory=lambda: np.zeros(9))
    angular_velocity_covariance: np.ndarray = field(default_factory=lambda: np.zeros(9))
    linear_acceleration_covariance: np.ndarray = field(default_factory=lambda: np.zeros(9))


class RobotDriver(Protocol):
    """What a backend offers its node; implemented by the simulator and by the hardware."""

    def start(self) -> None: ...

    def read(self) -> JointMeasurements: ...

    def apply(self, command: JointCommandArrays) -> JointCommandArrays:
        """Apply a command; return what was actually applied (after the backend's own limits)."""

    def damp(self) -> None:
        """Go to passive damping now."""

    def error(self) -> str | None:
        """The current fault, or None."""

    def stop(self) -> None: ...


def command_from_fields(name: Sequence[str], mode: Sequence[int], position_rad: Sequence[float],
                        velocity_rad_s: Sequence[float], effort_nm: Sequence[float],
                        kp_nm_per_rad: Sequence[float], kd_nm_s_per_rad: Sequence[float],
                        base: JointCommandArrays,
                        joint_names: Sequence[str] = JOINT_NAMES) -> JointCommandArrays:
    """Validate the fields of a JointCommand message and merge them into a copy of `base`.

    Raises CommandError (and leaves `base` untouched) on: arrays of different lengths, unknown or
    duplicated joint names, unknown modes, NaN/inf in a value the mode uses, negative gains.
    Joints the message does not name keep their entry from `base`.
    """
    n = len(name)
    lengths = {"mode": len(mode), "position_rad": len(position_rad),
               "velocity_rad_s": len(velocity_rad_s), "effort_nm": len(effort_nm),
               "kp_nm_per_rad": len(kp_nm_per_rad), "kd_nm_s_per_rad": len(kd_nm_s_per_rad)}
    wrong = {k: v for k, v in lengths.items() if v != n}
    if n == 0:
        raise CommandError("joint command names no joint")
    if wrong:
        raise CommandError(f"joint command arrays must all have len(name) = {n}; got {wrong}")
    if n == len(joint_names) and list(name) == list(joint_names):
        # the usual message, every joint in order: check whole columns, build the arrays at once
        # (this runs at the control rate in every node that takes commands); a message that
        # fails any check goes the per-joint way below, which names the culprit
        columns = (position_rad, velocity_rad_s, effort_nm, kp_nm_per_rad, kd_nm_s_per_rad)
        isfinite = math.isfinite
        if (all(m in _MODE_SET for m in mode) and all(isfinite(x) for c in columns for x in c)
                and min(kp_nm_per_rad) >= 0 and min(kd_nm_s_per_rad) >= 0):
            return JointCommandArrays(np.array(mode, dtype=np.uint8),
                                      *(np.array(c, dtype=float) for c in columns))
    index = {j: i for i, j in enumerate(joint_names)}
    out = base.copy()
    seen = set()
    for k, joint in enumerate(name):
        i = index.get(joint)
        if i is None:
            raise CommandError(f"unknown joint {joint!r}; joints are {tuple(joint_names)}")
        if joint in seen:
            raise CommandError(f"joint {joint!r} named twice")
        seen.add(joint)
        m = int(mode[k])
        if m not in MODES:
            raise CommandError(f"joint {joint}: unknown mode {m}")
        values = {"position_rad": position_rad[k], "velocity_rad_s": velocity_rad_s[k],
                  "effort_nm": effort_nm[k], "kp_nm_per_rad": kp_nm_per_rad[k],
                  "kd_nm_s_per_rad": kd_nm_s_per_rad[k]}
        for key, value in values.items():
            if not math.isfinite(value):
                raise CommandError(f"joint {joint}: {key} is {value}")
        if values["kp_nm_per_rad"] < 0 or values["kd_nm_s_per_rad"] < 0:
            raise CommandError(f"joint {joint}: gains must be >= 0")
        out.mode[i] = m
        out.position_rad[i] = values["position_rad"]
        out.velocity_rad_s[i] = values["velocity_rad_s"]
        out.effort_nm[i] = values["effort_nm"]
        out.kp_nm_per_rad[i] = values["kp_nm_per_rad"]
        out.kd_nm_s_per_rad[i] = values["kd_nm_s_per_rad"]
    return out


@dataclass
class StateEstimate:
    """The floating-base state as an estimator (or, in tests, the simulator's truth) gives it.

    position_odom_m (3,) and orientation_odom_xyzw (4,): base_link in the odom (world-fixed)
    frame; linear_velocity_odom_m_s (3,) in odom; angular_velocity_base_rad_s (3,) in base_link;
    foot_position_odom_m (2, 3) in LEG_NAMES order; foot_contact (2,) bool.
    """
    stamp_s: float
    position_odom_m: np.ndarray
    orientation_odom_xyzw: np.ndarray
    linear_velocity_odom_m_s: np.ndarray
    angular_velocity_base_rad_s: np.ndarray
    foot_position_odom_m: np.ndarray
    foot_contact: np.ndarray
    healthy: bool = True
