"""The command limits of the BEAR chains: the make_safe limits of one chain and of the whole
robot, and joint position limits in actuator coordinates. No ROS, no I/O.

Limits: torques and gains are clamped by :func:`nabi_model.safety.make_safe` (the node's last
step); here goal_iq is clamped to ``max_current_a``, which is also programmed as the actuators'
``limit_i_max`` (it bounds the current of every mode, the impedance spring's too), and the
joint position limits are programmed (in actuator coordinates) as ``limit_position_min/max``
(the actuator enforces them in modes 1 and 2; make_safe damps outside them in every mode).
"""
from __future__ import annotations

import math

import numpy as np

from nabi_model.safety import SafetyLimits

from .config import ChainConfig

_REGISTER_LIMIT_RAD = 8 * math.pi  # range of limit_position_min/max


def actuator_position_limits(polarity: int, offset_rad: float, lo_rad: float, hi_rad: float
                             ) -> tuple[float, float]:
    """Joint-frame limits in actuator coordinates, clipped to the registers' +-8 pi range."""
    a, b = polarity * lo_rad + offset_rad, polarity * hi_rad + offset_rad
    lo, hi = min(a, b), max(a, b)
    clip = _REGISTER_LIMIT_RAD
    lo = -clip if not math.isfinite(lo) else max(-clip, min(clip, lo))
    hi = clip if not math.isfinite(hi) else max(-clip, min(clip, hi))
    return lo, hi


def safety_limits(config: ChainConfig) -> SafetyLimits:
    """The make_safe limits of one chain ((3,) position limits in joint order)."""
    return SafetyLimits(max_torque_nm=config.max_torque_nm,
                        max_kp_nm_per_rad=config.max_kp_nm_per_rad,
                        max_kd_nm_s_per_rad=config.max_kd_nm_s_per_rad,
                        max_velocity_rad_s=config.max_velocity_rad_s,
                        position_min_rad=np.array([j.position_min_rad for j in config.joints]),
                        position_max_rad=np.array([j.position_max_rad for j in config.joints]),
                        command_timeout_s=config.command_timeout_s)


def robot_safety_limits(hardware) -> SafetyLimits:
    """The make_safe limits of the whole robot (both chains, JOINT_NAMES order), as the hardware
    managers apply them: what the simulator applies too, so that a command the robot would
    refuse or clamp is refused or clamped in simulation the same way. hardware: a
    nabi_hw.config.HardwareConfig. The scalar limits must agree between the chains (they do in
    the shipped file; a ValueError names the one that does not)."""
    from nabi_model.names import JOINT_NAMES
    chains = list(hardware.chains.values())
    per_chain = [safety_limits(c) for c in chains]
    for key in ("max_torque_nm", "max_kp_nm_per_rad", "max_kd_nm_s_per_rad",
                "max_velocity_rad_s", "command_timeout_s"):
        values = {getattr(limits, key) for limits in per_chain}
        if len(values) != 1:
            raise ValueError(f"{key} differs between the chains ({sorted(values)}); the "
                             "simulator needs one value")
    lo, hi = {}, {}
    for chain in chains:
        for j in chain.joints:
            lo[j.name], hi[j.name] = j.position_min_rad, j.position_max_rad
    missing = [n for n in JOINT_NAMES if n not in lo]
    if missing:
        raise ValueError(f"joints {missing} are on no chain")
    first = per_chain[0]
    return SafetyLimits(max_torque_nm=first.max_torque_nm, max_kp_nm_per_rad=first.max_kp_nm_per_rad,
                        max_kd_nm_s_per_rad=first.max_kd_nm_s_per_rad,
                        max_velocity_rad_s=first.max_velocity_rad_s,
                        position_min_rad=np.array([lo[n] for n in JOINT_NAMES]),
                        position_max_rad=np.array([hi[n] for n in JOINT_NAMES]),
                        command_timeout_s=first.command_timeout_s)
