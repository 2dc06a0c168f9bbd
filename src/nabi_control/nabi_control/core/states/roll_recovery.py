"""The roll controller's recovery step (an addition to eq 3.7, section 3.4.1). No ROS."""
from __future__ import annotations

from nabi_control.core.states import balance
from nabi_control.core.states.base import FALLS_TILT, Context, State, _clamp
from nabi_control.core.virtual_robot import N_LEGS, VirtualRobot


class RollRecoveryState(State):
    """A recovery step of the roll controller: an addition to eq 3.7 (section 3.4.1).

    The dissertation's roll controller "can also prevent the system from tipping over" (section
    3.4.1, Fig 3.7b) by a sideways foot force through the hip yaw joints. On NABi-2's capsule
    feet that only holds while the capsules stand flat: the legs have no roll joint, so once the
    robot tips onto the capsule ends the sideways push between two planted feet is an internal
    force, and the lateral motion of the centre of mass is fixed by the angular momentum about
    the capsule edge. Off the ground it is not: when `tipping_over` says the tip is past
    capture, the feet are unloaded (pulled up by ``recovery_lift_m``; with no ground force the
    body no longer speeds up over the edge) and, once clear (``recovery_swing_delay_s``), the
    hip yaw joints swing both feet sideways, front and back in opposite senses through the
    end-effector PD whose y axis is held in B (as the pronking flight's roll correction). The
    legs are a fifth of the mass and the body's own roll inertia is small, so the reaction of
    that swing rolls the body back level about the system's centre of mass: the feet go away
    from the fall, ``dy = k_roll (roll - roll_ref) + kd_roll roll_rate`` (at most
    ``recovery_step_m``), and the capsules land flat with the centre of mass inside them.
    After ``recovery_unload_s`` balance resumes (the weight back on the feet, eq 3.7 on again)
    and the feet drift back to the leg planes over ``recovery_recenter_s``. roll_ref is the
    IMU's roll while the capsules stood flat (the VN-100's roll is off by up to a degree).
    The stroke (+/-0.5 rad of hip yaw, ~4 cm at the stance) bounds what it can take: an
    impulse, not a sustained push (test/test_closed_loop_balance.py).
    """
    gait = "stand"
    phase = "roll_recovery"
    falls = FALLS_TILT  # the feet leave the ground: the base-height check does not apply

    def __init__(self, robot: VirtualRobot, ctx: Context, roll_ref_rad: float = 0.0):
        cfg = ctx.config.balance
        self.t0_s = ctx.now_s
        self.roll_ref_rad = roll_ref_rad
        self.dy_m = 0.0
        self.z_lift_m = 0.5 * (robot.p_H_list[0][2] + robot.p_H_list[1][2]) + cfg.recovery_lift_m
        ctx.event("roll_recovery")

    def step(self, robot, ctx):
        cfg = ctx.config.balance
        if ctx.now_s - self.t0_s >= cfg.recovery_unload_s:
            return balance.BalanceState(robot, ctx, y0_m=(self.dy_m, self.dy_m),
                                roll_ref_rad=self.roll_ref_rad)
        x = ctx.stances.stand[0]
        # the feet leave the ground first: swung while still planted, the yaw would only push
        # the body the other way (an internal force, the reason for this step)
        if ctx.now_s - self.t0_s >= cfg.recovery_swing_delay_s:
            self.dy_m = _clamp(cfg.recovery_k_roll_m_per_rad * (robot.roll - self.roll_ref_rad)
                               + cfg.recovery_kd_roll_m_s_per_rad * robot.roll_rate,
                               cfg.recovery_step_m)
        for i in range(N_LEGS):
            robot.ee_pd(i, (robot.mirror[i] * x, self.dy_m, self.z_lift_m),
                        cfg.recovery_kp_n_per_m, cfg.recovery_kd_n_s_per_m)
        robot.joint_damping(cfg.joint_damping_nm_s_per_rad)
        return self

