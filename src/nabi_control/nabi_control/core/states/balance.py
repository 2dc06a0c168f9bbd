"""Double-support balance at the standing stance (eqs 3.2-3.9, section 3.4.1), and the tip check
that hands over to the roll recovery step. No ROS."""
from __future__ import annotations

import math

from nabi_control.core.states import hop, roll_recovery, sit
from nabi_control.core.states.base import Context, State
from nabi_control.core.states.double_support import DoubleSupport
from nabi_control.core.virtual_robot import VirtualRobot
from nabi_control.core.walking import WALK_GAITS, enter_walk

MIN_PENDULUM_HEIGHT_M = 0.1
"""`tipping_over` takes the pendulum at least this high (m; a guard for the body on the floor,
not a tuning value)."""


class BalanceState(State):
    """Double-support balance, eqs 3.2-3.9 (section 3.4.1), at the standing stance.

    Also raises or lowers the body at ``balance.height_rate_m_s`` between the standing stance and
    the in-place pronking stance, and leaves for pronking (once lowered) or sitting down.

    With the roll controller on, a tip the sideways push of eq 3.7 cannot stop is handed to
    `RollRecoveryState` (a recovery step, an addition to eq 3.7; see there); the feet come back
    from it offset sideways and drift back to the leg planes over
    ``balance.recovery_recenter_s``.
    """
    gait = "stand"
    phase = "balance"

    def __init__(self, robot: VirtualRobot, ctx: Context, y0_m=(0.0, 0.0),
                 roll_ref_rad: float | None = None, recovery_cooldown: bool = True):
        self.ds = DoubleSupport(-robot.base_height_above_feet_m())
        # the IMU's roll while the capsules stand flat, low-passed: the level the recovery step
        # aims for (the VN-100's filter roll is off by up to a degree, a good share of the tip)
        self.roll_ref_rad = robot.roll if roll_ref_rad is None else roll_ref_rad
        # the sideways offset (in B) the feet landed with after a recovery step, fading to the
        # leg planes; no new step before t_step_ok_s
        self.y0_m = tuple(y0_m)
        self.t0_s = ctx.now_s
        recovered = recovery_cooldown and any(y != 0.0 for y in self.y0_m)
        self.t_step_ok_s = ctx.now_s + (ctx.config.balance.recovery_cooldown_s if recovered
                                        else 0.0)

    def _settled_at(self, robot, z_target: float, cfg) -> bool:
        """Whether the height setpoint has reached z_target (m, the front foot's z in H) and the
        base stands within cfg.settled_height_tolerance_m of it."""
        return abs(self.ds.z_cmd_m - z_target) < 1e-6 and \
            abs(robot.base_height_above_feet_m() + z_target) < cfg.settled_height_tolerance_m

    def step(self, robot, ctx):
        cfg = ctx.config.balance
        stand = ctx.stances.stand
        z_target = stand[1]
        if ctx.target in ("pronk", "jump"):
            z_target = ctx.stances.pronk[1]
            if self._settled_at(robot, z_target, cfg) and \
                    abs(robot.base_velocity_H[2]) < cfg.settled_max_vertical_speed_m_s:
                return hop.HopState(robot, ctx, "pronk", phase="thrust")
        elif ctx.target == "sit":
            return sit.SitState(robot, ctx)
        elif ctx.target in WALK_GAITS:
            # walk from a settled stance: the height setpoint at the standing stance, the body
            # still
            if self._settled_at(robot, z_target, cfg) and \
                    abs(robot.pitch) < cfg.settled_max_pitch_rad and \
                    abs(robot.pitch_rate) < cfg.settled_max_pitch_rate_rad_s:
                return enter_walk(ctx.target, robot, ctx)
        if abs(robot.roll - self.roll_ref_rad) < cfg.roll_threshold_rad:
            self.roll_ref_rad += min(1.0, ctx.dt_s / cfg.recovery_roll_reference_time_constant_s) \
                * (robot.roll - self.roll_ref_rad)
        if cfg.roll_controller and cfg.roll_recovery and ctx.now_s >= self.t_step_ok_s and \
                tipping_over(robot, cfg.recovery_capture_roll_rad, self.roll_ref_rad):
            return roll_recovery.RollRecoveryState(robot, ctx, self.roll_ref_rad)
        self.phase = "balance" if abs(self.ds.z_cmd_m - z_target) < 1e-6 else (
            "lowering" if self.ds.z_cmd_m > z_target else "raising")
        fade = max(0.0, 1.0 - (ctx.now_s - self.t0_s) / cfg.recovery_recenter_s)
        self.ds.command(
            robot, ctx, x_m=stand[0], z_target_m=z_target, kp_ee=cfg.kp_ee_n_per_m,
            kd_ee=cfg.kd_ee_n_s_per_m, kp_pitch=cfg.kp_pitch_n_per_rad,
            kd_pitch=cfg.kd_pitch_n_s_per_rad,
            kp_roll=cfg.kp_roll_n_per_rad if cfg.roll_controller else 0.0,
            kd_roll=cfg.kd_roll_n_s_per_rad if cfg.roll_controller else 0.0,
            roll_threshold_rad=cfg.roll_threshold_rad,
            pivot=cfg.unknown_terrain, height_rate_m_s=cfg.height_rate_m_s,
            max_reach_m=cfg.max_leg_reach_m, max_roll_force_n=cfg.max_roll_force_n,
            y_d=(fade * self.y0_m[0], fade * self.y0_m[1]))
        robot.joint_damping(cfg.joint_damping_nm_s_per_rad)
        return self


def tipping_over(robot: VirtualRobot, capture_roll_rad: float, roll_ref_rad: float = 0.0
                 ) -> bool:
    """Whether the robot is tipping over the ends of its capsule feet, from the IMU and the leg
    kinematics only: the capture roll of the inverted pendulum over the foot edge,
    ``roll + roll_rate / omega_0`` with ``omega_0 = sqrt(g / h)`` (h the base height over the
    feet, roll from roll_ref_rad, the IMU's roll when level), is beyond capture_roll_rad and the
    roll is growing that way."""
    h = max(robot.base_height_above_feet_m(), MIN_PENDULUM_HEIGHT_M)
    roll = robot.roll - roll_ref_rad
    capture = roll + robot.roll_rate / math.sqrt(robot.g_m_s2 / h)
    return abs(capture) > capture_roll_rad and roll * robot.roll_rate > 0.0 and \
        roll * capture > 0.0

