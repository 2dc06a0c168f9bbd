"""States of the trampoline finite state machine (dissertation section 3.3.3). No ROS.

Each state is an object whose `step(robot, ctx)` commands the `VirtualRobot` through its standard
methods and returns the state for the next tick: itself, or a new state (the trampoline bounces
to it within the same tick). Which gait to go to next is in ``ctx.target``; every state decides
for itself when it is safe to leave. All forces are the foot forces of eq 3.1 in the heading
frame H (see `virtual_robot`); leg i's stance x is ``robot.mirror[i] * x`` (eqs 5.52-5.53).

States and their phases:

  PassiveState   "passive"  damping            start, after a fault, on request
  StandUpState   "stand"    fold, rise         from rest or a collapsed pose to the stance
  BalanceState   "stand"    balance            double support, eqs 3.2-3.9
  RollRecoveryState "stand" roll_recovery      a sideways recovery step (section 3.4.1)
  HopState       "pronk"    thrust, flight,    in-place pronking (section 3.4.2, Fig 3.8), and
                 "jump"     stance             directional pronking (section 5.4, eqs 5.52-5.60)
  SitState       "sit"      lower, fold,       down to rest, then damping
                            seated

Discrete events (Fig 3.9): liftoff, touchdown, nadir are detected from joint angle, rate and
torque only (through the leg kinematics), never from contact sensing or the simulator's truth.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from nabi_control.core.config import GaitControllerConfig, HopConfig
from nabi_control.core.virtual_robot import N_LEGS, VirtualRobot
from nabi_control.core.walking import WALK_GAITS, enter_walk

FALLS_NONE, FALLS_TILT, FALLS_ALL = 0, 1, 2
# the hip yaw joints' reach the turning and the flight's roll levelling share (the joints'
# range is +-0.5 rad in nabi2.xml; a margin keeps the lateral spring off the limit stops)
TURN_HIP_YAW_LIMIT_RAD = 0.45
HOP_PERIOD_GUESS_S = 0.5   # a hop's period before the first one is measured
HOP_FLIGHT_GUESS_S = 0.25  # ... and its flight's
HOP_STOP_RETURN_S = 0.05   # a stop asked for late in a turning flight: the feet's shortest return
TURN_ROOM_RATE_M_S = 0.5   # how fast the turning's feet give way to the roll levelling
MIN_ADAPT_YAW_RATE_RAD_S = 0.05   # the turning gain adapts only on hops planned for more


@dataclass
class Stances:
    """Foot stances resolved from the model's keyframes and the configuration.

    Each is (x_m, z_m) of the front foot in H at a level body; rest_q_rad the six joint angles
    of the "rest" keyframe (JOINT_NAMES order).
    """
    stand: tuple
    pronk: tuple
    jump: tuple
    rest: tuple
    rest_q_rad: tuple


@dataclass
class Context:
    """What the controller passes to the states besides the robot, refreshed every tick."""
    config: GaitControllerConfig
    stances: Stances
    now_s: float = 0.0
    dt_s: float = 0.001
    cmd_vx_m_s: float = 0.0
    cmd_wz_rad_s: float = 0.0   # the commanded yaw rate (followed by the hopping gaits)
    target: str | None = None
    events: list = field(default_factory=list)  # (name, stamp_s) detected this tick
    cache: dict = field(default_factory=dict)  # per-controller objects states build once

    def event(self, name: str) -> None:
        self.events.append((name, self.now_s))


def min_jerk(s: float) -> tuple[float, float]:
    """Minimum-jerk profile and its derivative (per unit of s) for s in [0, 1]."""
    if s <= 0.0:
        return 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0
    s2 = s * s
    return s2 * s * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (1.0 - 2.0 * s + s2)


def _clamp(x: float, bound: float) -> float:
    return bound if x > bound else (-bound if x < -bound else x)


def ground_sweep(t_s: float, d0_m: float, r0_m_s: float, r1_m_s: float,
                 ramp_s: float) -> tuple[float, float]:
    """A turning ground phase's offset delta and rate t_s after touchdown (HopState;
    nabi_control's README, "Turning while pronking"): from the landing's offset d0 and rate r0
    to the planned rate r1 over ramp_s (constant acceleration), then on at r1. A ground phase
    longer than the one its stroke was planned for (the thrust waiting for the rocking to
    settle) sweeps on past the planned stroke, within the hip yaw's room (HopState._set_turn:
    its joint limit). An end at max_turn_dy_m was tried (session 26), the feet held there or
    braked to it over ramp_s: with the commands 3 periods late the core loop then fell in 2 of
    the 2 runs (seeds 1 and 4 at -0.5 rad/s) that the sweep going on keeps up, the body's yaw
    stopped in the stance that waits for the rocking."""
    if t_s < ramp_s:
        return (d0_m + r0_m_s * t_s + 0.5 * (r1_m_s - r0_m_s) * t_s * t_s / ramp_s,
                r0_m_s + (r1_m_s - r0_m_s) * t_s / ramp_s)
    return d0_m + 0.5 * (r0_m_s + r1_m_s) * ramp_s + r1_m_s * (t_s - ramp_s), r1_m_s


def limit_turn(current_m: float, delta_m: float, rate_m_s: float, room_m: float,
               dt_s: float) -> tuple[float, float, bool]:
    """This tick's turning offset and rate from the plan's (delta, rate) and the offset set last
    tick (current), within the room the hip yaw joints leave the turning (|offset| <= room),
    and whether the plan was cut. The room moves with the flight's roll levelling, which reads
    the roll rate: where it cuts the plan, a step in it is not passed on as a step of the feet,
    which approach the room's edge at TURN_ROOM_RATE_M_S. Where the plan is within the room it
    is taken as it is, also just after a cut: returning to the plan at that rate instead (tried,
    session 26) left the feet behind the sweep they turn the body with, and with the commands 3
    periods late the core loop fell in 3 of 3 runs that the step back keeps up (seeds 3-5)."""
    if abs(delta_m) > room_m:
        target = _clamp(delta_m, room_m)
        return current_m + _clamp(target - current_m, TURN_ROOM_RATE_M_S * dt_s), 0.0, True
    return delta_m, rate_m_s, False


class State:
    """Base of every state. ``gait`` and ``phase`` are reported in the GaitState message."""
    gait = "passive"
    phase = ""
    falls = FALLS_ALL
    fault: str | None = None

    def step(self, robot: VirtualRobot, ctx: Context) -> "State":  # pragma: no cover
        raise NotImplementedError


class PassiveState(State):
    """Passive damping (the BEAR damping state): on start, after a fault, when asked."""
    gait = "passive"
    phase = "damping"
    falls = FALLS_NONE

    def __init__(self, fault: str | None = None):
        self.fault = fault

    def step(self, robot, ctx):
        if ctx.target == "stand":
            return StandUpState(robot, ctx)
        robot.damp()
        return self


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
                roll_threshold_rad: float, pivot: bool,
                weight: float = 1.0, height_rate_m_s: float | None = None,
                max_reach_m: float | None = None, x_d=None, vx_d=(0.0, 0.0),
                dz=(0.0, 0.0), y_d=(0.0, 0.0), max_roll_force_n: float = 150.0,
                vy_d=(0.0, 0.0)) -> None:
        """Command both legs.

        x_m, z_target_m: stance of the front foot in H (eqs 3.4-3.5's p_d); x_d: per-leg x
        setpoints instead of ``mirror * x_m``; vx_d: per-leg x velocity setpoints; dz: per-leg
        offsets of the z setpoint; y_d, vy_d: per-leg sideways setpoints (the foot's offset from
        its leg plane, see VirtualRobot.ee_pd) and their rates. pivot: the z_avg pivot of section 3.4.1 for unknown terrain.
        weight: fraction of m g to carry (eqs 3.2-3.3). height_rate_m_s: slew of the height
        setpoint toward z_target_m (None: jump to it). max_reach_m: never ask a leg to reach
        farther than this from its hip (the height setpoint rises instead).
        """
        p, v = robot.p_H_list, robot.v_H_list
        pf, pb = p[0], p[1]
        # eqs 3.2-3.3: the weight split by the normalised x of the feet, so it makes no moment
        spread = pf[0] - pb[0]
        w_front = min(1.0, max(0.0, -pb[0] / spread)) if spread > 0.05 else 0.5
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

    def step(self, robot, ctx):
        cfg = ctx.config.balance
        stand = ctx.stances.stand
        z_target = stand[1]
        if ctx.target in ("pronk", "jump"):
            z_target = ctx.stances.pronk[1]
            if abs(self.ds.z_cmd_m - z_target) < 1e-6 and \
                    abs(robot.base_height_above_feet_m() + z_target) < 0.015 and \
                    abs(robot.base_velocity_H[2]) < 0.05:
                return HopState(robot, ctx, "pronk", phase="thrust")
        elif ctx.target == "sit":
            return SitState(robot, ctx)
        elif ctx.target in WALK_GAITS:
            # walk from a settled stance: the height setpoint at the standing stance, the body
            # still
            if abs(self.ds.z_cmd_m - z_target) < 1e-6 and \
                    abs(robot.base_height_above_feet_m() + z_target) < 0.015 and \
                    abs(robot.pitch) < 0.05 and abs(robot.pitch_rate) < 0.2:
                return enter_walk(ctx.target, robot, ctx)
        if abs(robot.roll - self.roll_ref_rad) < cfg.roll_threshold_rad:
            self.roll_ref_rad += min(1.0, ctx.dt_s / cfg.recovery_roll_reference_time_constant_s) \
                * (robot.roll - self.roll_ref_rad)
        if cfg.roll_controller and cfg.roll_recovery and ctx.now_s >= self.t_step_ok_s and \
                tipping_over(robot, cfg.recovery_capture_roll_rad, self.roll_ref_rad):
            return RollRecoveryState(robot, ctx, self.roll_ref_rad)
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
    h = max(robot.base_height_above_feet_m(), 0.1)
    roll = robot.roll - roll_ref_rad
    capture = roll + robot.roll_rate / math.sqrt(robot.g_m_s2 / h)
    return abs(capture) > capture_roll_rad and roll * robot.roll_rate > 0.0 and \
        roll * capture > 0.0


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
            return BalanceState(robot, ctx, y0_m=(self.dy_m, self.dy_m),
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
        body_up = robot.base_height_above_feet_m() > 0.3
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
            return PassiveState(self.fault)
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
        weight = max(self.weight0, min(1.0, s / 0.3))
        balance = ctx.config.balance
        for i in range(N_LEGS):
            robot.ee_pd(i, (x_d[i], 0.0, z_d), cfg.kp_ee_n_per_m, cfg.kd_ee_n_s_per_m,
                        (vx_d[i], 0.0, vz_d))
        self.ds.command(
            robot, ctx, x_m=stand[0], z_target_m=z_d, kp_ee=(0.0, 0.0, 0.0),
            kd_ee=(0.0, 0.0, 0.0), kp_pitch=cfg.kp_pitch_n_per_rad * weight,
            kd_pitch=cfg.kd_pitch_n_s_per_rad * weight, kp_roll=0.0, kd_roll=0.0,
            roll_threshold_rad=balance.roll_threshold_rad, pivot=False, weight=weight)
        robot.joint_damping(balance.joint_damping_nm_s_per_rad)
        if t >= T + 0.3:
            ctx.event("stood_up")
            return BalanceState(robot, ctx)
        return self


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
            return StandUpState(robot, ctx)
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
            if t >= cfg.fold_duration_s + 0.1:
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
        weight = min(1.0, max(0.0, (1.0 - s) / 0.15))
        balance = ctx.config.balance
        self.ds.command(
            robot, ctx, x_m=rest[0], z_target_m=z_d, kp_ee=(0.0, 0.0, 0.0),
            kd_ee=(0.0, 0.0, 0.0), kp_pitch=cfg.kp_pitch_n_per_rad * weight,
            kd_pitch=cfg.kd_pitch_n_s_per_rad * weight, kp_roll=0.0, kd_roll=0.0,
            roll_threshold_rad=balance.roll_threshold_rad, pivot=False, weight=weight)
        robot.joint_damping(balance.joint_damping_nm_s_per_rad)
        if t >= T + 0.2:
            self.phase = "fold"
            self.t0 = ctx.now_s
            self.q0 = robot.q.tolist()
        return self


def blend_hop(a: HopConfig, b: HopConfig, alpha: float) -> HopConfig:
    """The hop parameters a fraction alpha of the way from a to b (numbers and tuples of
    numbers interpolated, anything else taken from b once alpha >= 0.5)."""
    if alpha <= 0.0:
        return a
    if alpha >= 1.0:
        return b
    values = {}
    for f in fields(HopConfig):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, bool) or va is None or vb is None:
            values[f.name] = vb if alpha >= 0.5 else va
        elif isinstance(va, (int, float)):
            values[f.name] = va + alpha * (vb - va)
        else:
            values[f.name] = tuple(x + alpha * (y - x) for x, y in zip(va, vb))
    return replace(b, **values)


class HopState(State):
    """Pronking: flight, stance and thrust phases tied by liftoff, touchdown and nadir events.

    In-place (gait "pronk", section 3.4.2, Fig 3.8): in flight only the end-effector PD holds
    the feet at the nominal setpoint (eqs 3.4-3.5); at touchdown the soft stance spring with the
    weight, pitch and roll terms takes over (eqs 3.8-3.9) and lets the body sink; at the nadir
    the setpoint is extended by Delta L (thrust) with a stiff spring, until liftoff.

    Directional (gait "jump", section 5.4.2): the same cycle on the lowered, spread stance
    (eqs 5.52-5.53) with the multi-leg Raibert foot placement on the estimated velocity: the
    feet are placed ahead in flight (eq 5.60) and pushed back in thrust (eqs 5.54-5.57), both
    saturated to the leg's reach. In stance and thrust the x setpoint of each foot is where it
    touched down, moving back at the commanded speed (a velocity servo through the stance
    damping), plus Delta x_th in thrust. Eq 5.60 needs K_capt,fl > K_step,fl for the feet to land
    behind the neutral point while slower than commanded; eq 5.56's feedback term as printed
    would push harder when already too fast, so K_capt,th defaults to 0.

    Flight attitude (both gaits): roll and pitch are corrected through the reaction of the
    legs' swing (the legs are a fifth of the mass), see HopConfig. Thrust waits at the nadir
    until the body stops rocking sideways on its narrow feet.

    Roll over the hops (an addition to eq 3.7 for the flight): a landing with the body rolled
    comes down on one end of each capsule; the stance rolls it back level, and the thrust
    launches the next flight with that roll rate, so the next landing is rolled the other way.
    When the levelling in flight overshoots, the landing rolls alternate in sign and grow from
    hop to hop (a period-2 divergence). It overshot on the IMU's attitude error: the VN-100's
    filter roll wanders by about half a degree, and levelling the body to it tips every landing
    by a share of that error. So the flight levels roll relative to ``roll_ref``, the IMU's roll
    while the capsules stood on the ground (low-passed over a few hops), its roll term is soft,
    and thrust waits for the rocking to settle (HopConfig, _default_pronk). Its roll-rate term is
    small too: the body answers the legs' swing at once, so that term closes a loop as fast as the
    legs, which a state some ms old made oscillate (~45 Hz at 3 ms / 3 ms, session 12).

    Between the two, the stance parameters blend over ``jump_transition_hops`` hops (the feet can
    only spread or close in flight); alpha = 0 is pronk, alpha = 1 is jump.
    """
    falls = FALLS_ALL

    def __init__(self, robot: VirtualRobot, ctx: Context, gait: str, phase: str = "thrust",
                 alpha: float = 0.0):
        self.alpha = alpha
        self.alpha_target = 1.0 if gait == "jump" else 0.0
        self.gait = gait
        self.params = self._blend(ctx)
        self.ds = DoubleSupport(self.params_z)
        self.stopping = False
        self.y_td = [p[1] for p in robot.p_B_list]
        self.x_td = [p[0] for p in robot.p_H_list]
        self.t_td = ctx.now_s
        self.vd = 0.0
        self.hops = 0
        # the IMU's roll while the capsule feet stand flat on the ground (see step)
        self.roll_ref = robot.roll
        # turning (HopConfig, "Turning"; nabi_control's README, "Turning while pronking"): the
        # front foot's antisymmetric sideways offset delta and its rate (the back foot's are
        # their opposites) as set this tick; the ground phase's planned rate and the flight's
        # plan (made at liftoff), the landing's offset and rate, the measured times of the last
        # ground phase and flight, the slewed yaw rate the hops are planned for, and the
        # adapted gain from it to the yaw rate the ground phase turns at
        self.turn_delta = 0.0
        self.turn_delta_rate = 0.0
        self.turn_rate_ground = 0.0
        self.turn_flight = (0.0, 0.0, 0.0, 0.0, HOP_FLIGHT_GUESS_S)
        self.turn_flight_t0 = 0.0   # the flight plan's start after liftoff (a stop re-plans it)
        self.turn_td = (0.0, 0.0)
        self.turn_td_t = 0.0        # the ground plan's start after touchdown (a stop re-plans it)
        self.t_ground = HOP_PERIOD_GUESS_S - HOP_FLIGHT_GUESS_S
        self.t_flight = HOP_FLIGHT_GUESS_S
        self.t_lo = ctx.now_s
        self.wz_plan = 0.0
        self.turn_gain = 1.0 / self.params.turn_efficiency
        self.turn_engaged = False  # a turn under way (this ground phase's damping, compensation)
        self.yaw_hop = 0.0
        self.t_hop = HOP_PERIOD_GUESS_S
        self.wz_td = None          # the planned yaw rate at the last touchdown (None: none yet)
        self.hop_yaw_rate = 0.0    # the last hop's yaw turned over its period
        self._enter(phase, robot, ctx)

    def _blend(self, ctx) -> HopConfig:
        cfg = ctx.config
        params = blend_hop(cfg.pronk, cfg.jump, self.alpha)
        if self.alpha > 0.0 or self.alpha_target > 0.0:
            # between the stances the hops are the directional ones' (lower) from the first
            # transition hop on: the half-spread legs could not catch the in-place hops
            params = replace(params, thrust_extension_m=min(params.thrust_extension_m,
                                                            cfg.jump.thrust_extension_m))
        st = ctx.stances
        self.params_x = st.pronk[0] + self.alpha * (st.jump[0] - st.pronk[0])
        self.params_z = st.pronk[1] + self.alpha * (st.jump[1] - st.pronk[1])
        return params

    def _enter(self, phase: str, robot, ctx) -> None:
        self.phase = phase
        self.t_phase = ctx.now_s
        if phase == "flight":
            self.dy_lo = 0.5 * (robot.p_B_list[0][1] + robot.p_B_list[1][1])
            self.down = [False] * N_LEGS
            self.armed = False
            self.t_first_down = None
            self.t_lo = ctx.now_s
        elif phase == "stance":
            self._hop_turned(ctx)
            self.t_flight = min(1.0, max(0.02, ctx.now_s - self.t_lo))
            self.t_td = ctx.now_s
            # the ground phase starts from the offset the feet landed with (measured while
            # turning: no tracking error of the flight left on the stiff stance spring) at the
            # rate the flight ended with, which matches the body's yaw rate (README)
            _, _, d_land, r_land, _ = self.turn_flight
            delta = self.turn_delta
            if ctx.config.turns(self.gait) and (d_land != 0.0 or r_land != 0.0):
                delta = 0.5 * (robot.p_B_list[0][1] - robot.p_B_list[1][1])
            self.turn_td, self.turn_td_t = (delta, self.turn_delta_rate), 0.0
            self.turn_delta = delta
            # the turning's ground terms act while a turn is under way (planned, or the feet
            # still off the leg planes or sweeping): a pronk that is not turning is the plain one
            self.turn_engaged = ctx.config.turns(self.gait) and (
                self.wz_plan != 0.0 or delta != 0.0 or self.turn_delta_rate != 0.0
                or self.turn_rate_ground != 0.0)
            self.bottomed = False
            self.x_td = [p[0] for p in robot.p_H_list]
            self.y_td = [p[1] for p in robot.p_B_list]
            self.ds.z_cmd_m = self.params_z

    def _leading(self) -> int:
        return 0 if self.vd >= 0.0 else 1

    def _hop_turned(self, ctx) -> None:
        """At touchdown: the hop that ends here (touchdown to touchdown) turned the body by
        yaw_hop over t_hop; the gain from the planned yaw rate to the ground phase's adapts to
        the shortfall (HopConfig, k_turn_gain), while a yaw rate is planned."""
        hop = self.params
        if self.wz_td is not None:
            self.t_hop = min(2.0, max(0.1, ctx.now_s - self.t_td))
            self.hop_yaw_rate = self.yaw_hop / self.t_hop
            if ctx.config.turns(self.gait) and not self.stopping and abs(self.wz_td) >= MIN_ADAPT_YAW_RATE_RAD_S:
                gain = self.turn_gain + hop.k_turn_gain * (self.wz_td - self.hop_yaw_rate) / self.wz_td
                # (it grows on a hop whose stroke was cut to max_turn_dy_m too, up to
                # max_turn_gain: holding it there was tried, session 26, and the core loop's
                # turning sequence, seed 3, fell in the right turn that this one holds)
                self.turn_gain = min(hop.max_turn_gain, max(1.0, gain))
        self.wz_td = self.wz_plan
        self.yaw_hop = 0.0

    def _plan_turn(self, robot, ctx) -> None:
        """At liftoff: the coming ground phase's sweep rate and the flight that leads to it.

        The planned yaw rate omega_p follows cmd_vel.angular.z within max_yaw_accel_rad_s2 (zero
        when stopping or when the gait does not turn); the ground phase turns the body at
        omega_s = g omega_p (g the adapted gain: the flight's reaction gives some of it back), so
        its planted feet sweep at ``delta_dot = -omega_s L / 2`` (L the feet's distance apart)
        for the ground phase's time T_g (the last one's), a stroke ``S = omega_s L T_g / 2``
        (within max_turn_dy_m either side): the flight lands them turn_landing_share of S out
        (near the leg planes: unequal front and back impacts with the feet apart sideways roll
        the body), and the sweep lifts them off the rest of S out the other side. The flight
        goes there from where the ground phase left the feet by a cubic
        (Hermite) curve over the last flight's time, starting and ending at the rate the
        ground phase left with: by the angular momentum the flight keeps, the body turns at the
        same rate at the landing as at the liftoff once the legs move as they did then, so the
        feet land with no yaw slip against the ground. Landing for a stop (stand, sit) is square
        and still."""
        hop = self.params
        self.t_ground = min(1.0, max(0.02, ctx.now_s - self.t_td))
        turning = ctx.config.turns(self.gait) and not self.stopping
        cmd = ctx.cmd_wz_rad_s if turning else 0.0
        self.wz_plan += _clamp(cmd - self.wz_plan, hop.max_yaw_accel_rad_s2 * self.t_hop)
        spread = robot.p_H_list[0][0] - robot.p_H_list[1][0]   # L, the feet's distance apart
        rate = -0.5 * spread * self.turn_gain * self.wz_plan
        # the stroke within max_turn_dy_m on either side of the leg planes
        share = hop.turn_landing_share
        stroke = min(abs(rate) * self.t_ground, hop.max_turn_dy_m / max(share, 1.0 - share))
        rate = math.copysign(stroke / self.t_ground, rate)
        land = -math.copysign(share * stroke, rate)
        r_land = self.turn_delta_rate
        if not turning:
            rate, land, r_land = 0.0, 0.0, 0.0
        self.turn_rate_ground = rate
        self.turn_flight = (self.turn_delta, self.turn_delta_rate, land, r_land, self.t_flight)
        self.turn_flight_t0 = 0.0

    def _land_for_stop(self, t: float) -> None:
        """A stop (stand, sit) asked for in flight: the rest of the flight goes from where the
        feet are now to square and still (the standing stance's feet are in the leg planes), over
        what is left of the planned flight time (at least HOP_STOP_RETURN_S)."""
        d0, r0, d1, r1, duration = self.turn_flight
        if d1 == 0.0 and r1 == 0.0:
            return
        left = max(HOP_STOP_RETURN_S, self.turn_flight_t0 + duration - t)
        self.turn_flight = (self.turn_delta, self.turn_delta_rate, 0.0, 0.0, left)
        self.turn_flight_t0 = t
        self.turn_rate_ground = 0.0

    def _flight_turn(self, t: float) -> tuple[float, float]:
        """The flight's offset and rate t s after liftoff (the plan of _plan_turn; past the
        planned time, on at the landing rate)."""
        d0, r0, d1, r1, duration = self.turn_flight
        t -= self.turn_flight_t0
        if t >= duration:
            return d1 + r1 * (t - duration), r1
        s = t / duration
        s2, s3 = s * s, s * s * s
        delta = (2.0 * s3 - 3.0 * s2 + 1.0) * d0 + (s3 - 2.0 * s2 + s) * duration * r0 \
            + (3.0 * s2 - 2.0 * s3) * d1 + (s3 - s2) * duration * r1
        rate = (6.0 * s2 - 6.0 * s) * (d0 - d1) / duration + (3.0 * s2 - 4.0 * s + 1.0) * r0 \
            + (3.0 * s2 - 2.0 * s) * r1
        return delta, rate

    def _ground_turn(self, t: float) -> tuple[float, float]:
        """The ground phase's offset and rate t s after touchdown (ground_sweep)."""
        d0, r0 = self.turn_td
        return ground_sweep(t - self.turn_td_t, d0, r0, self.turn_rate_ground, self.params.turn_ramp_s)

    def _set_turn(self, delta: float, rate: float, room: float, dt_s: float) -> None:
        """This tick's offset and rate: the plan's within the hip yaw's room (limit_turn)."""
        self.turn_delta, self.turn_delta_rate, _ = limit_turn(self.turn_delta, delta, rate, room, dt_s)

    def _turn_room(self, robot, dy_common: float) -> float:
        """How far each foot may move sideways to turn, given the common sideways offset (the
        roll levelling's, which has priority): within the hip yaw's reach d sin(limit)."""
        d = min(abs(robot.p_B_list[i][0] - robot.hip_B[i][0]) for i in range(N_LEGS))
        return max(0.0, d * math.sin(TURN_HIP_YAW_LIMIT_RAD) - abs(dy_common))

    def step(self, robot, ctx):
        cfg = ctx.config
        hop = self.params
        t = ctx.now_s - self.t_phase
        self.yaw_hop += robot.yaw_rate * ctx.dt_s   # the yaw turned since the last touchdown
        # gait requests: to jump, back to pronk, or land for stand (via pronk)
        target = self.alpha_target
        if ctx.target == "jump":
            target, self.gait = 1.0, "jump"
        elif ctx.target in ("pronk", "stand", "sit"):
            target, self.gait = 0.0, "pronk"
        if target != self.alpha_target:
            self.alpha_target = target
            self.params = self._blend(ctx)
            hop = self.params
        self.stopping = ctx.target in ("stand", "sit") and self.alpha == 0.0
        if self.stopping and ctx.config.turns(self.gait):
            # a stop mid-turn: the flight lands square and still, the stance's sweep stops where
            # the feet are (the balance that follows takes them back to the leg planes slowly)
            if self.phase == "flight":
                self._land_for_stop(t)
            elif self.turn_rate_ground != 0.0:  # (ramped down over turn_ramp_s from now)
                self.turn_td = (self.turn_delta, self.turn_delta_rate)
                self.turn_td_t = ctx.now_s - self.t_td
                self.turn_rate_ground = 0.0
        # directional command, slewed; only once fully in the spread stance
        vd_cmd = ctx.cmd_vx_m_s if (self.alpha >= 1.0 and self.alpha_target >= 1.0) else 0.0
        step = cfg.raibert.accel_limit_m_s2 * ctx.dt_s
        self.vd += _clamp(vd_cmd - self.vd, step)
        vd = self.vd
        rb = cfg.raibert
        v = float(robot.base_velocity_H[0])
        directional = self.alpha >= 1.0
        p = robot.p_H_list
        x0, z0 = self.params_x, self.params_z
        if self.stopping and self.phase == "flight":
            x0 = ctx.stances.stand[0]  # land on the standing feet

        if self.phase == "flight":
            dx = 0.0
            if directional:
                # eq 5.60
                dx = _clamp(rb.k_step_flight_s * vd + rb.k_capt_flight_s * (v - vd),
                            rb.max_dx_flight_m)
            # roll in flight: the legs have no roll joint, but swinging both feet sideways with
            # the hip yaw joints turns the body the other way about x (the reaction of the legs'
            # swing), so the body is levelled before the capsule feet land (a rolled landing
            # comes down on one end of each capsule and rocks the robot sideways). The
            # correction adds to the sideways offset the feet lifted off with, which the stance
            # only fades slowly (lateral_recenter_s): over the hops it integrates. The roll is
            # taken from the ground the feet last stood on (roll_ref), not the IMU's absolute.
            dy = _clamp(self.dy_lo + hop.k_roll_flight_m_per_rad * (robot.roll - self.roll_ref)
                        + hop.kd_roll_flight_m_s_per_rad * robot.roll_rate, hop.max_dy_m)
            # pitch in flight: swing the legs as a pair the way the body is pitching (front
            # foot down when nose-down), whose reaction slows the body (the leg swing of the
            # foot placement pitches it, section 5.4.1)
            dzp = _clamp(hop.kp_pitch_flight_m_per_rad * robot.pitch
                         + hop.kd_pitch_flight_m_s_per_rad * robot.pitch_rate,
                         hop.max_dz_pitch_flight_m)
            # each foot's height setpoint: the nominal one, moved by the pitch levelling
            z_set = [z0 - robot.mirror[i] * dzp for i in range(N_LEGS)]
            # turning: the foot pair turned against the body about z, front foot sideways by
            # +delta, back foot by -delta, within what the roll levelling leaves of the hip yaw
            self._set_turn(*self._flight_turn(t), self._turn_room(robot, dy), ctx.dt_s)
            turn, turn_rate = self.turn_delta, self.turn_delta_rate
            for i in range(N_LEGS):
                robot.ee_pd_at_actuator(i, (robot.mirror[i] * x0 + dx, dy + robot.mirror[i] * turn,
                                            z_set[i]),
                                        hop.kp_flight_n_per_m, hop.kd_flight_n_s_per_m,
                                        (0.0, robot.mirror[i] * turn_rate, 0.0))
            robot.joint_damping(hop.joint_damping_nm_s_per_rad)
            # touchdown: the feet pushed up off their setpoint, moving up fast, or a knee torque
            # spike (Fig 3.9), on both legs
            if t >= hop.min_flight_s:
                if not self.armed:
                    # the legs have finished retracting to the nominal setpoint and are still
                    vz = robot.v_H_list
                    self.armed = all(abs(p[i][2] - z_set[i]) < 0.5 * hop.td_compression_m
                                     and abs(vz[i][2]) < 0.5 * hop.td_velocity_m_s
                                     for i in range(N_LEGS)) or t > 4.0 * hop.min_flight_s
                if self.armed:
                    for i in range(N_LEGS):
                        if not self.down[i]:
                            comp = p[i][2] - z_set[i]  # pushed up off its own setpoint
                            knee_tau = abs(float(robot.tau_meas[3 * i + 2]))
                            if comp > hop.td_compression_m or \
                                    robot.v_H_list[i][2] > hop.td_velocity_m_s or \
                                    knee_tau > hop.td_torque_nm:
                                self.down[i] = True
                                if self.t_first_down is None:
                                    self.t_first_down = ctx.now_s
                    both = all(self.down)
                    late = self.t_first_down is not None and ctx.now_s - self.t_first_down > 0.04
                    if both or late or t > hop.flight_timeout_s:
                        ctx.event("touchdown")
                        self._enter("stance", robot, ctx)
            return self

        # on the ground the feet drift back only slowly toward the leg planes from where they
        # landed sideways: sliding the body quickly over its narrow feet (hip yaw) would tip it,
        # its reaction acting like the roll push of eq 3.7
        t_st = ctx.now_s - self.t_td
        # the roll reference of the flight levelling: the IMU's roll while the capsules stand on
        # the ground, low-passed over a few hops (the rocking of one stance averages out)
        self.roll_ref += min(1.0, ctx.dt_s / hop.roll_reference_time_constant_s) * \
            (robot.roll - self.roll_ref)
        fade = max(0.0, 1.0 - t_st / hop.lateral_recenter_s)
        # turning: the planted feet sweep from +delta toward -delta against the body (front;
        # the back foot the opposite) at the planned rate, which turns the body at
        # omega_s = -2 delta_dot / L; the rest of the landing's sideways offset fades slowly
        d_td = self.turn_td[0]
        common = [self.y_td[i] - robot.mirror[i] * d_td for i in range(N_LEGS)]
        self._set_turn(*self._ground_turn(t_st),
                       self._turn_room(robot, fade * 0.5 * (common[0] + common[1])), ctx.dt_s)
        turn, turn_rate = self.turn_delta, self.turn_delta_rate
        y_d = [fade * common[i] + robot.mirror[i] * turn for i in range(N_LEGS)]
        vy_d = [robot.mirror[i] * turn_rate for i in range(N_LEGS)]
        if self.phase == "stance":
            x_d = [self.x_td[i] - vd * t_st for i in range(N_LEGS)]
            self._double_support(robot, ctx, hop.kp_stance_n_per_m, hop.kd_stance_n_s_per_m,
                                 x_d, (-vd, -vd), (0.0, 0.0), z0, y_d, vy_d)
            vz = 0.5 * (robot.v_H_list[0][2] + robot.v_H_list[1][2])
            if t >= hop.min_stance_s and vz <= hop.nadir_velocity_m_s:
                self.bottomed = True
            # thrust from the nadir, but not while the body still rocks on the edges of its
            # narrow feet: a thrust through one edge would throw it into a roll
            settled = abs(robot.roll_rate) <= hop.thrust_max_roll_rate_rad_s
            if (self.bottomed and settled) or t > hop.stance_timeout_s:
                ctx.event("nadir")
                if self.stopping:
                    # from where the feet stand (a turn's sweep leaves them apart sideways)
                    return BalanceState(robot, ctx, y0_m=tuple(y_d) if self.turn_engaged else (0.0, 0.0),
                                        recovery_cooldown=False)
                self._enter("thrust", robot, ctx)
            return self

        # thrust: eqs 5.54-5.57 (in place: Delta x = 0)
        dx = 0.0
        dz = [-hop.thrust_extension_m, -hop.thrust_extension_m]
        if directional:
            dx = _clamp(-rb.k_step_thrust_s * vd - rb.k_capt_thrust_s * (v - vd),
                        rb.max_dx_thrust_m)
            speed = min(1.0, abs(vd) / max(cfg.max_forward_speed_m_s, 1e-6))
            dz[self._leading()] -= rb.pitch_extension_m * speed
        # the feet keep riding back at the commanded speed from where they touched down, and
        # the thrust pushes them back by Delta x_th more (eqs 5.54-5.55 about the stance)
        x_d = [self.x_td[i] - vd * t_st + dx for i in range(N_LEGS)]
        self._double_support(robot, ctx, hop.kp_thrust_n_per_m, hop.kd_thrust_n_s_per_m,
                             x_d, (-vd, -vd), dz, z0, y_d, vy_d)
        # the extended setpoint as commanded: within the legs' reach (max_leg_reach_m)
        z_ext = self.ds.z_d_m - hop.thrust_extension_m
        z_avg = 0.5 * (p[0][2] + p[1][2])
        if z_avg <= z_ext + hop.liftoff_tolerance_m or t > hop.thrust_timeout_s:
            ctx.event("liftoff")
            self.hops += 1
            self._plan_turn(robot, ctx)
            if self.alpha != self.alpha_target:
                step = 1.0 / cfg.jump_transition_hops
                self.alpha = min(self.alpha_target, self.alpha + step) if \
                    self.alpha_target > self.alpha else max(self.alpha_target, self.alpha - step)
                self.params = self._blend(ctx)
            self._enter("flight", robot, ctx)
        return self

    def _double_support(self, robot, ctx, kp, kd, x_d, vx_d, dz, z0, y_d, vy_d=(0.0, 0.0)):
        hop = self.params
        bal = ctx.config.balance
        if self.turn_engaged:
            # turning: the body's velocity over the ground damped through the planted feet
            # (HopConfig, kd_turn_stance_x/y), against the sideways and fore-aft push the sweeps
            # leave. The velocity is the legs' own (a planted foot's velocity seen from the base
            # is minus the base's: v_H includes omega x p), this tick's, not the estimate's
            vf, vb = robot.v_H_list
            cap = hop.max_turn_stance_force_n
            fx = _clamp(-0.25 * hop.kd_turn_stance_x_n_s_per_m * (vf[0] + vb[0] + 2.0 * self.vd), cap)
            fy = _clamp(-0.25 * hop.kd_turn_stance_y_n_s_per_m * (vf[1] + vb[1]), cap)
            for i in range(N_LEGS):
                robot.add_foot_force(i, fx, fy, 0.0)
        self.ds.command(
            robot, ctx, x_m=0.0, z_target_m=z0, kp_ee=kp, kd_ee=kd,
            kp_pitch=hop.kp_pitch_n_per_rad, kd_pitch=hop.kd_pitch_n_s_per_rad,
            kp_roll=hop.kp_roll_n_per_rad if bal.roll_controller else 0.0,
            kd_roll=hop.kd_roll_n_s_per_rad if bal.roll_controller else 0.0,
            roll_threshold_rad=hop.roll_threshold_rad,
            pivot=True, x_d=x_d, vx_d=vx_d, dz=dz, y_d=y_d, vy_d=vy_d, max_reach_m=hop.max_leg_reach_m)
        if self.turn_engaged and hop.turn_roll_compensation:
            self._cancel_roll_of_spread(robot)
        robot.joint_damping(hop.joint_damping_nm_s_per_rad)

    @staticmethod
    def _cancel_roll_of_spread(robot) -> None:
        """While turning the planted feet stand apart sideways (+delta front, -delta back), so
        the pitch law's unequal vertical forces (eq 3.6: +-f_pitch) also roll the body:
        about the x axis through the centre of mass the ground's forces -f_i at the feet p_i
        make ``M_x = -sum((y_i - y_mean) f_z,i - z_i f_y,i)``. An equal sideways force on both
        feet, ``Delta f_y = sum((y_i - y_mean) f_z,i) / (z_front + z_back)``, cancels the
        spread's part (a fraction of a newton at the roll law's scale: the feet are ~0.6 m
        below the body), so the turning's stance rolls the body no more than the square one's."""
        p = robot.p_H_list
        y_mean = 0.5 * (p[0][1] + p[1][1])
        z_sum = p[0][2] + p[1][2]
        if z_sum > -0.1:
            return
        moment = sum((p[i][1] - y_mean) * robot.foot_force(i)[2] for i in range(N_LEGS))
        dfy = moment / z_sum
        for i in range(N_LEGS):
            robot.add_foot_force(i, 0.0, dfy, 0.0)
