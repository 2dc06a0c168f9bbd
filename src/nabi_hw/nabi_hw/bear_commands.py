"""Joint commands to BEAR register values for one limb chain (the conversion the BEAR backend,
:mod:`nabi_hw.bear_backend`, runs every cycle). No ROS, no I/O.

Joint <-> actuator (config ``chains.<leg>``: ``polarity`` p = +-1, ``offsets_rad`` o, and
K_T = ``torque_constant_nm_per_a``)::

    q_act = p q + o        qd_act = p qd        iq = p tau / K_T        tau = p K_T iq

Commands (nabi_msgs/JointCommand modes) to BEAR registers, per joint:

==============  ====  =====================================================================
MODE_TORQUE      0    goal_iq = p tau / K_T
MODE_VELOCITY    1    goal_velocity = p qd_d
MODE_POSITION    2    goal_position = p q_d + o
MODE_IMPEDANCE   3    direct force: goal_position = p q_d + o,
                      goal_iq = p (tau_ff + kd qd_d) / K_T, p_gain_force = kp / K_T,
                      d_gain_force = kd / K_T
MODE_DAMPING     --   torque_enable = 3 (the BEAR's hardware damping, the e-stop state)
==============  ====  =====================================================================

Force-gain unit (the BEAR manual gives none), configuration key ``force_gain_unit``:
``a_per_rad`` (default) -- the direct-force law is evaluated on the actuator in amperes,
``iq = goal_iq + P (goal_position - q_act) - D qd_act``, P in A/rad and D in A s/rad, so the
joint-space law ``tau = kp (q_d - q) + kd (qd_d - qd) + tau_ff`` (JointCommand.msg) maps to
P = kp / K_T, D = kd / K_T; ``nm_per_rad`` -- the spring is in output torque, P = kp, D = kd.
The goal velocity is folded into the feed-forward since mode 3 has no velocity goal; the
polarity cancels in the gains (p^2 = 1). The emulators implement both.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from nabi_model.robot_interface import (MODE_DAMPING, MODE_IMPEDANCE, MODE_POSITION,
                                        MODE_TORQUE, MODE_VELOCITY, JointCommandArrays)

from .core.bear_registers import Mode, TorqueEnable

BEAR_MODE = {MODE_TORQUE: int(Mode.TORQUE), MODE_VELOCITY: int(Mode.VELOCITY),
             MODE_POSITION: int(Mode.POSITION), MODE_IMPEDANCE: int(Mode.FORCE)}
_ON = int(TorqueEnable.ON)
_DAMPING = int(TorqueEnable.DAMPING)


@dataclass(frozen=True)
class ActuatorGoals:
    """What one command puts on the bus, per actuator (actuator frame, chain order)."""

    torque_enable: tuple[int, ...]
    """TorqueEnable.ON, or DAMPING for a damped joint."""
    bear_mode: tuple[int, ...]
    goal_position_rad: list[float]
    goal_velocity_rad_s: list[float]
    goal_iq_a: list[float]
    p_gain_force_a_per_rad: tuple[float, ...]
    d_gain_force_a_s_per_rad: tuple[float, ...]


def command_to_goals(command: JointCommandArrays, polarity: Sequence[float],
                     offset_rad: Sequence[float], torque_constant_nm_per_a: float,
                     max_current_a: float, present_position_act_rad: Sequence[float],
                     previous_bear_mode: tuple[int, ...], force_gain_per_nm: float | None = None
                     ) -> tuple[ActuatorGoals, JointCommandArrays]:
    """Convert a (3,) joint command into BEAR register values (table in the module docstring).

    ``force_gain_per_nm``: direct-force register value per N m/rad of stiffness
    (``core.bear_registers.force_gain_scale``): 1 / K_T when the actuator reads the gains in
    A/rad (the default, None), 1 when it reads them in N m/rad.

    A damped joint keeps its previous BEAR mode (no needless config write) and gets harmless
    goals: zero current and velocity, its present position. Returns the goals and the command
    actually applied, in joint units: damped joints as MODE_DAMPING with zero values, torques
    after the current clamp. Runs every bus cycle: plain Python over three joints is several
    times faster than numpy on arrays this small.
    """
    modes = command.mode.tolist()
    q_d = command.position_rad.tolist()
    qd_d = command.velocity_rad_s.tolist()
    tau = command.effort_nm.tolist()
    kp = command.kp_nm_per_rad.tolist()
    kd = command.kd_nm_s_per_rad.tolist()
    k_t = torque_constant_nm_per_a
    g = 1.0 / k_t if force_gain_per_nm is None else force_gain_per_nm
    i_max = max_current_a
    n = len(modes)
    te, bear_mode = [0] * n, [0] * n
    goal_q, goal_qd, goal_iq = [0.0] * n, [0.0] * n, [0.0] * n
    p_gain, d_gain = [0.0] * n, [0.0] * n
    sent_tau = list(tau)
    for i in range(n):
        m = modes[i]
        p = polarity[i]
        goal_q[i] = present_position_act_rad[i]
        if m == MODE_DAMPING:
            te[i] = _DAMPING
            bear_mode[i] = previous_bear_mode[i]
            q_d[i] = qd_d[i] = sent_tau[i] = kp[i] = kd[i] = 0.0
            continue
        te[i] = _ON
        bear_mode[i] = BEAR_MODE[m]
        if m == MODE_POSITION:
            goal_q[i] = p * q_d[i] + offset_rad[i]
        elif m == MODE_VELOCITY:
            goal_qd[i] = p * qd_d[i]
        elif m == MODE_TORQUE:
            iq = min(i_max, max(-i_max, p * tau[i] / k_t))
            goal_iq[i] = iq
            sent_tau[i] = p * iq * k_t
        else:  # MODE_IMPEDANCE: the goal velocity rides in the feed-forward (no velocity goal)
            goal_q[i] = p * q_d[i] + offset_rad[i]
            ff = kd[i] * qd_d[i]
            iq = min(i_max, max(-i_max, p * (tau[i] + ff) / k_t))
            goal_iq[i] = iq
            sent_tau[i] = p * iq * k_t - ff
            p_gain[i] = kp[i] * g
            d_gain[i] = kd[i] * g
    applied = JointCommandArrays(np.array([MODE_DAMPING if t == _DAMPING else m
                                           for t, m in zip(te, modes)], dtype=np.uint8),
                                 np.array(q_d), np.array(qd_d), np.array(sent_tau),
                                 np.array(kp), np.array(kd))
    goals = ActuatorGoals(tuple(te), tuple(bear_mode), goal_q, goal_qd, goal_iq,
                          tuple(p_gain), tuple(d_gain))
    return goals, applied
