"""Sitting down: lower to the rest stance, fold to the rest angles, then damping. No ROS."""
from __future__ import annotations

from nabi_control.core.states import stand_up
from nabi_control.core.states.base import FALLS_TILT, Context, State, min_jerk
from nabi_control.core.states.double_support import DoubleSupport
from nabi_control.core.virtual_robot import N_LEGS, VirtualRobot


class SitState(State):
    """Sit down: the feet move in H to the rest stance (the body lowers onto the floor) with the
    carried weight ramped out at the end, a joint-space fold to the rest angles, then damping."""
    gait = "sit"
    falls = FALLS_TILT

    def __init__(self, robot: VirtualRobot, ctx: Context):
        self.phase = "lower"
        self.t0 = ctx.now_s
        self.p0 = [list(p) for p in robot.p_H_list]
        self.ds = DoubleSupport(0.0)

    def step(self, robot, ctx):
        cfg = ctx.config.stand_up
        t = ctx.now_s - self.t0
        if ctx.target == "stand":
            return stand_up.StandUpState(robot, ctx)
        if self.phase == "seated":
            robot.damp()
            return self
        if self.phase == "fold":
            s, _ = min_jerk(t / cfg.fold_duration_s)
            rest_q = ctx.stances.rest_q_rad
            q0 = self.q0
            q_goal = [a + s * (b - a) for a, b in zip(q0, rest_q)]
            for i in range(N_LEGS):
                robot.joint_impedance(i, q_goal[3 * i:3 * i + 3], cfg.kp_joint_nm_per_rad,
                                      cfg.kd_joint_nm_s_per_rad)
            if t >= cfg.fold_duration_s + cfg.fold_settle_s:
                self.phase = "seated"
                ctx.event("seated")
            return self
        T = cfg.sit_duration_s
        s, ds = min_jerk(t / T)
        rest = ctx.stances.rest
        z0 = 0.5 * (self.p0[0][2] + self.p0[1][2])
        z_d = z0 + s * (rest[1] - z0)
        vz_d = ds / T * (rest[1] - z0)
        for i in range(N_LEGS):
            x1 = robot.mirror[i] * rest[0]
            x_d = self.p0[i][0] + s * (x1 - self.p0[i][0])
            vx_d = ds / T * (x1 - self.p0[i][0])
            robot.ee_pd(i, (x_d, 0.0, z_d), cfg.kp_ee_n_per_m, cfg.kd_ee_n_s_per_m,
                        (vx_d, 0.0, vz_d))
        weight = min(1.0, max(0.0, (1.0 - s) / cfg.sit_weight_ramp_share))
        balance = ctx.config.balance
        self.ds.command(
            robot, ctx, x_m=rest[0], z_target_m=z_d, kp_ee=(0.0, 0.0, 0.0),
            kd_ee=(0.0, 0.0, 0.0), kp_pitch=cfg.kp_pitch_n_per_rad * weight,
            kd_pitch=cfg.kd_pitch_n_s_per_rad * weight, kp_roll=0.0, kd_roll=0.0,
            roll_threshold_rad=balance.roll_threshold_rad,
            max_roll_force_n=balance.max_roll_force_n, pivot=False, weight=weight)
        robot.joint_damping(balance.joint_damping_nm_s_per_rad)
        if t >= T + cfg.sit_settle_s:
            self.phase = "fold"
            self.t0 = ctx.now_s
            self.q0 = robot.q.tolist()
        return self

