"""The double-support force controller of section 3.4.1, eqs 3.2-3.9, shared by the states that
stand on both feet (balance, stand-up, sit-down, the pronking ground phases, the walk's double
support). No ROS."""
from __future__ import annotations

import math

from nabi_control.core.states.base import Context, _clamp
from nabi_control.core.virtual_robot import N_LEGS, VirtualRobot

MIN_SPLIT_SPREAD_M = 0.05
"""Feet closer than this in x (m, front minus back) carry half the weight each: eqs 3.2-3.3's
split by their normalised x is ill-conditioned there (a guard, not a tuning value)."""


class DoubleSupport:
    """The double-support force controller of section 3.4.1, eqs 3.2-3.9, for both legs.

    Keeps the two bits of memory it needs: whether the roll controller is engaged (beyond its
    threshold) and the rate-limited height setpoint.
    """

    def __init__(self, z_start_m: float):
        self.roll_active = False
        self.z_cmd_m = z_start_m
        self.z_d_m = z_start_m  # the height setpoint last used, after the reach limit

    def command(self, robot: VirtualRobot, ctx: Context, *, x_m: float, z_target_m: float,
                kp_ee, kd_ee, kp_pitch: float, kd_pitch: float, kp_roll: float, kd_roll: float,
                roll_threshold_rad: float, max_roll_force_n: float, pivot: bool,
                weight: float = 1.0, height_rate_m_s: float | None = None,
                max_reach_m: float | None = None, x_d=None, vx_d=(0.0, 0.0),
                dz=(0.0, 0.0), y_d=(0.0, 0.0), vy_d=(0.0, 0.0)) -> None:
        """Command both legs.

        x_m, z_target_m: stance of the front foot in H (eqs 3.4-3.5's p_d); x_d: per-leg x
        setpoints instead of ``mirror * x_m``; vx_d: per-leg x velocity setpoints; dz: per-leg
        offsets of the z setpoint; y_d, vy_d: per-leg sideways setpoints (the foot's offset from
        its leg plane, see VirtualRobot.ee_pd) and their rates.
        pivot: the z_avg pivot of section 3.4.1 for unknown terrain.
        weight: fraction of m g to carry (eqs 3.2-3.3). height_rate_m_s: slew of the height
        setpoint toward z_target_m (None: jump to it). max_reach_m: never ask a leg to reach
        farther than this from its hip (the height setpoint rises instead). max_roll_force_n:
        the cap of eq 3.7's sideways force.
        """
        p, v = robot.p_H_list, robot.v_H_list
        pf, pb = p[0], p[1]
        # eqs 3.2-3.3: the weight split by the normalised x of the feet, so it makes no moment
        spread = pf[0] - pb[0]
        w_front = min(1.0, max(0.0, -pb[0] / spread)) if spread > MIN_SPLIT_SPREAD_M else 0.5
        mg = weight * robot.mass_kg * robot.g_m_s2
        grav = (w_front * mg, (1.0 - w_front) * mg)

        if height_rate_m_s is None:
            self.z_cmd_m = z_target_m
        else:
            step = height_rate_m_s * ctx.dt_s
            self.z_cmd_m += _clamp(z_target_m - self.z_cmd_m, step)
        z_d = self.z_cmd_m
        z_avg = 0.5 * (pf[2] + pb[2])
        vz_avg = 0.5 * (v[0][2] + v[1][2])
        if max_reach_m is not None:
            for i in range(N_LEGS):
                hip = robot.hip_H[i]
                dx = p[i][0] - hip[0]
                if abs(dx) < max_reach_m:
                    # foot i sits at z_d + (p_z - z_avg) + dz once the average reaches z_d
                    z_min = hip[2] - (p[i][2] - z_avg) - dz[i] - math.sqrt(max_reach_m ** 2 - dx * dx)
                    z_d = max(z_d, z_min)
        self.z_d_m = z_d

        # eq 3.6: pitch, an equal and opposite z force (front +, back -; eqs 3.8-3.9)
        f_pitch = -kp_pitch * robot.pitch - kd_pitch * robot.pitch_rate
        # eq 3.7: roll, a sideways force through the hip yaw joints, only past the threshold.
        # The roll error is measured from the threshold (a dead band, so the force starts from
        # zero instead of stepping): a step would throw the body sideways, and its reaction
        # tips the robot further before the shifted weight can help.
        roll = robot.roll
        excess = abs(roll) - roll_threshold_rad
        self.roll_active = excess > 0.0
        f_roll = 0.0
        if self.roll_active:
            err = -excess if roll > 0.0 else excess
            f_roll = _clamp(kp_roll * err - kd_roll * robot.roll_rate, max_roll_force_n)

        for i in range(N_LEGS):
            m = robot.mirror[i]
            xd = m * x_m if x_d is None else x_d[i]
            p_d = (xd, y_d[i], z_d + dz[i])
            v_d = (vx_d[i], vy_d[i], 0.0)
            p_used = (p[i][0], p[i][1], z_avg) if pivot else p[i]
            if pivot:
                vi = v[i]
                robot.ee_pd(i, p_d, kp_ee, kd_ee, v_d, p_used, (vi[0], vi[1], vz_avg))
            else:
                robot.ee_pd(i, p_d, kp_ee, kd_ee, v_d)
            # the foot pushes down on the ground with its share of the weight
            robot.add_foot_force(i, 0.0, f_roll, -grav[i] + m * f_pitch)

