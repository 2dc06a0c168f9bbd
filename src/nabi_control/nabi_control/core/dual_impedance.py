"""Dual-impedance walking (dissertation section 5.3.1, eqs 5.1-5.5, Fig 5.2). No ROS.

Experimental: on NABi-2 this approach "was never able to achieve successful walking"; the swing
foot dragged on the ground and the stance knee saturated. It is here so that failure can be
reproduced and measured (benchmarks/bench_walk_experimental.py).

Each leg is a virtual spring-damper between its hip and its foot, in the body frame B (eq 5.1)::

    m a_HP,i = K_p,s (l0 - r_HP,i) + K_d,s (0 - v_HP,i)        (eq 5.1, as a force on the foot)

with the nominal leg vector parameterised by a length and an angle gamma from B's -z axis
toward +x (eq 5.2, planar)::

    l0 = l0 (sin gamma, -cos gamma)

and embedded with the foot Jacobian, massless legs (eq 5.3): ``tau_i = J_c,i^T f_i``, through
`VirtualRobot.add_foot_force` (the force turned from B into H, where that method works).

The walking cycle (Fig 5.2), one leg at a time::

    settle --(settle_s)--> extend(i) --liftoff--> swing(i) --touchdown--> extend(j) -> ...

* settle: both legs at l0-.
* extend(i): leg i's nominal length goes to l0+ = l0- + Delta l (the impulse); the other leg
  stays at l0- and holds the pitch (eq 5.5). Once leg i reaches l0+ (its measured length):
  event "liftoff".
* swing(i): leg i retracts to l0- - step height (on a half sine) while its angle moves to the
  Raibert touchdown angle (eq 5.4)::

      gamma_TD = gamma*(v) + K_p,gamma (v - v_d),   gamma*(v) = asin(v T_st / (2 l0-))

  about the standing stance's leg angle, v the estimated forward velocity
  (``robot.base_velocity_H``) and v_d the command; then it reaches down to l0- until touchdown,
  detected from the joint measurements only (the leg shorter than its setpoint: the ground
  stopped it), never from contact sensing. The planted leg applies the pitch torque of eq 5.5 at
  its hip::

      tau_phi = -K_p,phi (phi - phi_d) - K_d,phi (phi_dot - phi_dot_d)   (on the body)

  i.e. ``-tau_phi`` on the hip pitch joint (the joint torque acts on the femur, its reaction on
  the body).
* touchdown: leg i keeps its nominal length, and the other leg extends next.

A stance leg's angle setpoint is its own measured angle: a radial spring, the leg pivoting
freely about its foot as in the spring-mass model of Fig 5.1 (a fixed angle would hold the body
back). On a request away from the gait the current step is finished (touchdown, both feet
down) and the state hands over to double-support balance.
"""
from __future__ import annotations

import math

from nabi_control.core.states import FALLS_ALL, BalanceState, Context, State
from nabi_control.core.virtual_robot import N_LEGS, VirtualRobot


def leg_polar(r_x_m: float, r_z_m: float) -> tuple[float, float]:
    """(length m, angle rad) of the leg vector hip -> foot in the x-z plane of B; the angle is
    measured from -z toward +x (eq 5.2's gamma)."""
    return math.hypot(r_x_m, r_z_m), math.atan2(r_x_m, -r_z_m)


def leg_vector(length_m: float, gamma_rad: float) -> tuple[float, float]:
    """Eq 5.2: the nominal leg vector (x, z) in B of a length and an angle from -z toward +x."""
    return length_m * math.sin(gamma_rad), -length_m * math.cos(gamma_rad)


def spring_force_B(r_B, v_B, l0_B, kp, kd) -> tuple[float, float, float]:
    """Eq 5.1: the virtual spring-damper's force on the foot in B, N.

    r_B: foot relative to its hip (x, y, z), m; v_B: its rate as the joints move it (J dq), m/s;
    l0_B: the nominal leg vector (x, y, z), m; kp, kd: diagonal gains (N/m, N s/m). A foot
    beyond l0 (a stretched leg) is pulled in; a compressed leg pushes the foot out, into the
    ground.
    """
    return tuple(kp[k] * (l0_B[k] - r_B[k]) - kd[k] * v_B[k] for k in range(3))


def touchdown_angle(v_m_s: float, v_d_m_s: float, gamma_stance_rad: float, l0_m: float,
                    neutral_stance_s: float, k_gamma: float, max_offset_rad: float) -> float:
    """Eq 5.4: the Raibert touchdown angle of a leg whose standing angle is gamma_stance_rad.

    gamma*(v) = asin(v T_st / (2 l0)) puts the foot at the neutral point v T_st / 2 ahead of
    the hip; K_p,gamma (v - v_d) places it farther ahead (to brake) when faster than commanded.
    The offset from the stance angle is clamped to +/- max_offset_rad.
    """
    s = max(-1.0, min(1.0, v_m_s * neutral_stance_s / (2.0 * l0_m)))
    offset = math.asin(s) + k_gamma * (v_m_s - v_d_m_s)
    offset = max(-max_offset_rad, min(max_offset_rad, offset))
    return gamma_stance_rad + offset


class DualImpedanceWalkState(State):
    """The dual-impedance walking cycle (Fig 5.2); see the module docstring.

    ``phase``: "settle", "extend" or "swing"; ``leg``: the leg extending or swinging (0 front,
    1 back); ``steps``: touchdowns so far. Events: "liftoff" (the extension reached l0+),
    "touchdown" (detected from the joints), "touchdown_timeout" (the swing timed out: counted as
    a touchdown, the foot most likely dragging).
    """
    gait = "walk_dual_impedance"
    falls = FALLS_ALL

    def __init__(self, robot: VirtualRobot, ctx: Context):
        cfg = ctx.config.walk_dual_impedance
        stand = ctx.stances.stand
        hip = robot.hip_B[0]
        _, gamma_front = leg_polar(stand[0] - float(hip[0]), stand[1] - float(hip[2]))
        self.gamma_stance = [robot.mirror[i] * gamma_front for i in range(N_LEGS)]
        self.phase = "settle"
        self.t_phase = ctx.now_s
        self.steps = 0
        # forward: the back leg pushes first (its impulse points forward and up)
        self.leg = 1 if ctx.cmd_vx_m_s >= 0.0 else 0
        self.l_set = [cfg.l0_minus_m] * N_LEGS
        self.gamma_set = list(self.gamma_stance)
        self.gamma_lo = 0.0
        self.gamma_td = 0.0

    @property
    def swing_leg(self) -> int | None:
        """The leg swinging (0 front, 1 back), None outside the swing phase."""
        return self.leg if self.phase == "swing" else None

    def _enter(self, phase: str, robot: VirtualRobot, ctx: Context) -> None:
        self.phase = phase
        self.t_phase = ctx.now_s
        if phase == "swing":
            cfg = ctx.config.walk_dual_impedance
            i = self.leg
            r = self._leg_r(robot, i)
            _, self.gamma_lo = leg_polar(r[0], r[2])
            v = float(robot.base_velocity_H[0])
            self.gamma_td = touchdown_angle(v, ctx.cmd_vx_m_s, self.gamma_stance[i],
                                            cfg.l0_minus_m, cfg.neutral_stance_s,
                                            cfg.k_gamma_rad_s_per_m, cfg.max_gamma_offset_rad)

    @staticmethod
    def _leg_r(robot: VirtualRobot, i: int):
        p, h = robot.p_B_list[i], robot.hip_B[i]
        return (p[0] - float(h[0]), p[1] - float(h[1]), p[2] - float(h[2]))

    def _spring(self, robot: VirtualRobot, i: int, length_m: float, gamma_rad: float | None,
                kp, kd, weight_n: float = 0.0) -> float:
        """Command leg i's virtual spring (eqs 5.1-5.3); gamma None = its measured angle (a
        radial spring). weight_n: feed-forward push along the leg carrying that much of the
        weight. Returns the leg's measured length."""
        r = self._leg_r(robot, i)
        length, gamma = leg_polar(r[0], r[2])
        if gamma_rad is None:
            gamma_rad = gamma
        lx, lz = leg_vector(length_m, gamma_rad)
        fx, fy, fz = spring_force_B(r, robot.v_B_list[i], (lx, 0.0, lz), kp, kd)
        if weight_n != 0.0 and length > 1e-6:
            ux, uz = r[0] / length, r[2] / length
            scale = weight_n / max(0.5, -uz)
            fx += scale * ux
            fz += scale * uz
        R = robot.R_HB  # eq 5.1 lives in B; add_foot_force takes H
        robot.add_foot_force(i, R[0, 0] * fx + R[0, 1] * fy + R[0, 2] * fz,
                             R[1, 0] * fx + R[1, 1] * fy + R[1, 2] * fz,
                             R[2, 0] * fx + R[2, 1] * fy + R[2, 2] * fz)
        return length

    @staticmethod
    def _pitch_torque(robot: VirtualRobot, i: int, kp: float, kd: float) -> None:
        # eq 5.5 on the body (phi_d = 0, phi_dot_d = 0); the hip joint applies its opposite
        tau_body = -kp * robot.pitch - kd * robot.pitch_rate
        robot.joint_impedance(i, (0.0, 0.0, 0.0), 0.0, 0.0, tau_ff=(0.0, -tau_body, 0.0))

    def step(self, robot, ctx):
        cfg = ctx.config.walk_dual_impedance
        t = ctx.now_s - self.t_phase
        leaving = ctx.target is not None and ctx.target != self.gait  # None: stay
        mg = robot.mass_kg * robot.g_m_s2
        ff = cfg.gravity_feedforward * mg
        l0m = cfg.l0_minus_m

        if self.phase == "settle":
            if leaving:
                return BalanceState(robot, ctx)
            for i in range(N_LEGS):
                self._spring(robot, i, l0m, None, cfg.kp_leg_n_per_m, cfg.kd_leg_n_s_per_m,
                             0.5 * ff)
                self._pitch_torque(robot, i, 0.5 * cfg.kp_pitch_nm_per_rad,
                                   0.5 * cfg.kd_pitch_nm_s_per_rad)
            robot.joint_damping(cfg.joint_damping_nm_s_per_rad)
            if t >= cfg.settle_s:
                self._enter("extend", robot, ctx)
            return self

        i = self.leg
        j = 1 - i
        if self.phase == "extend":
            # the impulse: leg i's nominal length to l0+ along its own direction
            l0p = l0m + cfg.delta_l_m
            self.l_set = [l0m, l0m]
            self.l_set[i] = l0p
            length = self._spring(robot, i, l0p, None, cfg.kp_leg_n_per_m,
                                  cfg.kd_leg_n_s_per_m, 0.5 * ff)
            self._spring(robot, j, l0m, None, cfg.kp_leg_n_per_m, cfg.kd_leg_n_s_per_m,
                         0.5 * ff)
            self._pitch_torque(robot, j, cfg.kp_pitch_nm_per_rad, cfg.kd_pitch_nm_s_per_rad)
            robot.joint_damping(cfg.joint_damping_nm_s_per_rad)
            if length >= l0p - cfg.extend_tolerance_m or t >= cfg.extend_timeout_s:
                ctx.event("liftoff")
                self._enter("swing", robot, ctx)
            return self

        # swing: leg i retracts and swings to gamma_TD, then reaches down; leg j is the stance
        T = cfg.swing_duration_s
        s = min(1.0, t / T)
        if s < 1.0:
            l_sw = l0m - cfg.step_height_m * math.sin(math.pi * s)
        else:
            l_sw = l0m + cfg.touchdown_reach_m
        blend = s * s * (3.0 - 2.0 * s)
        g_sw = self.gamma_lo + blend * (self.gamma_td - self.gamma_lo)
        self.l_set = [l0m, l0m]
        self.l_set[i] = l_sw
        self.gamma_set[i] = g_sw
        length = self._spring(robot, i, l_sw, g_sw, cfg.kp_swing_n_per_m, cfg.kd_swing_n_s_per_m)
        self._spring(robot, j, l0m, None, cfg.kp_leg_n_per_m, cfg.kd_leg_n_s_per_m, ff)
        self._pitch_torque(robot, j, cfg.kp_pitch_nm_per_rad, cfg.kd_pitch_nm_s_per_rad)
        robot.joint_damping(cfg.joint_damping_nm_s_per_rad)
        # touchdown: the leg short of its setpoint and no longer lengthening toward it (the
        # ground stopped it; a foot still in the air lags its setpoint while moving out)
        r = self._leg_r(robot, i)
        v = robot.v_B_list[i]
        rate = (r[0] * v[0] + r[2] * v[2]) / max(length, 1e-6)
        touched = (s >= cfg.touchdown_arm_fraction and l_sw - length > cfg.td_compression_m
                   and rate < cfg.td_length_rate_m_s)
        timeout = t >= cfg.swing_timeout_s
        if touched or timeout:
            ctx.event("touchdown" if touched else "touchdown_timeout")
            self.steps += 1
            if leaving:
                return BalanceState(robot, ctx)
            self.leg = j
            self._enter("extend", robot, ctx)
        return self
