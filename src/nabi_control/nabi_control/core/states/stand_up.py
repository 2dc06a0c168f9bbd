"""Standing up from rest or a collapsed pose: fold, then rise to the standing stance. No ROS."""
from __future__ import annotations

from nabi_control.core.states import balance, passive
from nabi_control.core.states.base import FALLS_TILT, Context, State, min_jerk
from nabi_control.core.states.double_support import DoubleSupport
from nabi_control.core.virtual_robot import N_LEGS, VirtualRobot


class StandUpState(State):
    """Stand up from rest (the "rest" keyframe) or from a collapsed pose.

    fold: if the body is down and the legs are not folded, a minimum-jerk joint-impedance move to
    the rest joint angles (the body stays on the floor). rise: the feet move in H from where they
    are to the standing stance along a minimum-jerk path under the end-effector PD of eq 3.4, with
    the weight (eq 3.2-3.3) ramped in and the pitch controller on; then balance.
    """
    gait = "stand"
    falls = FALLS_TILT

    def __init__(self, robot: VirtualRobot, ctx: Context):
        cfg = ctx.config.stand_up
        self.t0 = ctx.now_s
        self.q0 = robot.q.copy()
        rest_q = ctx.stances.rest_q_rad
        folded = max(abs(a - b) for a, b in zip(self.q0.tolist(), rest_q)) < cfg.fold_tolerance_rad
        body_up = robot.base_height_above_feet_m() > cfg.body_up_height_m
        if max(abs(robot.roll), abs(robot.pitch)) > cfg.max_tilt_rad:
            self.phase = "refused"
            self.fault = (f"cannot stand up: lying at roll {robot.roll:.2f} rad, "
                          f"pitch {robot.pitch:.2f} rad")
        elif folded or body_up:
            self._start_rise(robot, ctx)
        else:
            self.phase = "fold"
        # already up (e.g. passive for a moment): carry the full weight from the start
        self.weight0 = 1.0 if body_up else 0.0

    def _start_rise(self, robot, ctx):
        self.phase = "rise"
        self.t0 = ctx.now_s
        self.p0 = [list(p) for p in robot.p_H_list]
        self.ds = DoubleSupport(0.0)

    def step(self, robot, ctx):
        cfg = ctx.config.stand_up
        t = ctx.now_s - self.t0
        if self.phase == "refused":
            return passive.PassiveState(self.fault)
        if self.phase == "fold":
            s, ds = min_jerk(t / cfg.fold_duration_s)
            rest_q = ctx.stances.rest_q_rad
            q0 = self.q0.tolist()
            q_goal = [a + s * (b - a) for a, b in zip(q0, rest_q)]
            qd_goal = [ds / cfg.fold_duration_s * (b - a) for a, b in zip(q0, rest_q)]
            for i in range(N_LEGS):
                robot.joint_impedance(i, q_goal[3 * i:3 * i + 3], cfg.kp_joint_nm_per_rad,
                                      cfg.kd_joint_nm_s_per_rad, qd_goal[3 * i:3 * i + 3])
            if t >= cfg.fold_duration_s:
                self._start_rise(robot, ctx)
            return self
        # rise
        T = cfg.rise_duration_s
        s, ds = min_jerk(t / T)
        stand = ctx.stances.stand
        x_d, vx_d = [], []
        z_goal = stand[1]
        for i in range(N_LEGS):
            x1 = robot.mirror[i] * stand[0]
            x_d.append(self.p0[i][0] + s * (x1 - self.p0[i][0]))
            vx_d.append(ds / T * (x1 - self.p0[i][0]))
        z0 = 0.5 * (self.p0[0][2] + self.p0[1][2])
        z_d = z0 + s * (z_goal - z0)
        vz_d = ds / T * (z_goal - z0)
        weight = max(self.weight0, min(1.0, s / cfg.rise_weight_ramp_share))
        bal = ctx.config.balance
        for i in range(N_LEGS):
            robot.ee_pd(i, (x_d[i], 0.0, z_d), cfg.kp_ee_n_per_m, cfg.kd_ee_n_s_per_m,
                        (vx_d[i], 0.0, vz_d))
        self.ds.command(
            robot, ctx, x_m=stand[0], z_target_m=z_d, kp_ee=(0.0, 0.0, 0.0),
            kd_ee=(0.0, 0.0, 0.0), kp_pitch=cfg.kp_pitch_n_per_rad * weight,
            kd_pitch=cfg.kd_pitch_n_s_per_rad * weight, kp_roll=0.0, kd_roll=0.0,
            roll_threshold_rad=bal.roll_threshold_rad, max_roll_force_n=bal.max_roll_force_n,
            pivot=False, weight=weight)
        robot.joint_damping(bal.joint_damping_nm_s_per_rad)
        if t >= T + cfg.rise_settle_s:
            ctx.event("stood_up")
            return balance.BalanceState(robot, ctx)
        return self

