"""VCOS walking: virtually constrained operational-space control (dissertation 5.3.2). No ROS.

Gait ``walk``, one state with two phases tied by events (Fig 5.6), and a third to stand in:

  double_support  eqs 5.6-5.12: the whole-body force controller of balance (end-effector PD,
                  gravity split, pitch regulation) with both foot setpoints shifted the same way
                  (eq 5.11), which moves the body toward the next stance foot; liftoff (eq 5.12)
                  once the body's capture point (position + velocity / omega of the inverted
                  pendulum on that foot) is within liftoff_distance_m of it while the body
                  moves toward it, so single support starts with the body in motion but short
                  of the energy to pass the foot: it turns back during the step.
  single_support  eqs 5.13-5.49: the stance leg holds body height and pitch and the swing leg
                  follows a cycloid in the body frame, all through the operational-space
                  inversion of the full rigid-body dynamics (`nabi_control.core.osc`); the
                  body's horizontal position is left free (an inverted pendulum over the
                  stance foot). Touchdown (eq 5.50: the swing foot pushed off its reference)
                  or timeout (eq 5.51) -> double support, with the feet stored where they are.
  standing        double support centred on the balance stance after a zero command, until
                  the next command (or a request for another gait, which goes to balance).

Stance bookkeeping (Fig 5.3). The legs never pass each other, so walking alternates a step of
the leading leg (front when walking forward) that *widens* the stance by the step length and a
step of the trailing leg that *narrows* it back to the nominal width (``walk.stance``, narrower
than the balance stance: with the body over its stance foot, the swing foot must still reach
the wide stance). Walking starts with a narrowing step from the balance stance and ends with a
widening step back to it. Widths are kept as targets, not increments: each step aims the swing
foot at ``stance foot +/- target width`` in the body frame, so an early or late touchdown does
not accumulate. The body rocks toward each stance foot in turn (the gait is conservative,
section 5.3.3) and covers one step length per pair of steps.

Direction and step length come from ``cmd_vel``: the step length is ``|v| step_period_s``
(at most max_step_length_m) and the direction its sign; both are taken at the start of each
widening step. Below min_speed_m_s, or when another gait is requested, the walk finishes: a
wide stance is narrowed by one more step, the leading leg steps out to the balance stance,
the body is centred, and the state stands ("standing") or returns to balance.

Turning (issue 15; an addition: the dissertation's walking is planar, its hip yaw joints held at
zero). With "walk" in GaitControllerConfig.turning_gaits (the default), ``cmd_vel.angular.z``
(at most walk.max_yaw_rate_rad_s) turns the walk, in place (no
speed: steps on the spot) or along an arc. A planted leg cannot turn (its foot holds it), so its
plane's heading, the body's yaw plus its hip yaw ``psi + q_i``, stays put while the hip yaw
joint turns the rest of the robot about the hip: the single support's stance hip yaw turns the
body by ``-Delta q``. Each step aims the *new* stance leg's heading at the commanded heading
``psi_d`` (the commanded yaw rate integrated, kept within max_heading_lead_rad of the stance
leg's heading, so that a command beyond what the steps can turn does not wind up), half a step
period ahead: with ``h = psi + q_stance`` at liftoff,

    G = sat(psi_d + omega_d T_step / 2 - h, max_turn_step_rad),
    stance hip yaw  q_s -> -G / 2,      swing hip yaw  q_w -> +G / 2   (landing angle),

so the new leg's heading is ``h + (q_w - q_s) = h + G`` and, step after step, the stance sweeps
from ``+G / 2`` to ``-G / 2`` (minimum jerk over turn_stance_fraction of the single support) and
the body turns G a step; the swing leg brings its foot round in the air (turn_swing_fraction).
The heading feedback is ``h`` itself, from the gyro's yaw rate integrated and the joint angles:
what the feet slip is made up by the next steps. In double support both hip yaw joints hold the
angles they landed with (the lateral spring of eq 5.8 about the landed offsets; with the feet
under the hips its lever is too short to hold the joints, so a joint impedance does).

What the foot can hold bounds the sweep. Turning the rest of the robot (mass m, centre c, yaw
inertia I_c: `VirtualRobot.yaw_inertia_without_leg`) about the stance hip P at yaw acceleration
alpha takes, from the hip yaw joint, ``alpha (I_c + m |c - P|^2)`` (fed forward along the
profile), and from the planted foot F a torsion ``alpha (I_c + m (c - P).(c - F))`` (moments about
F of the force that swings c round P), which the capsule's friction (two contacts 6 cm apart)
must hold (a foot that twists turns its leg with the body instead of under it). The sweep of
each step is limited so that the minimum-jerk profile's peak acceleration keeps that torsion
within max_turn_foot_torque_nm; the rest of G is left to the next steps (the derivation and
the figures: nabi_control's README, "Turning while walking"). A step that ends the walk (no
speed, no yaw rate, the heading reached within heading_tolerance_rad) lands square: both hip
yaws go back to zero (the stance's within the same torsion limit).

Cycloid (eqs 5.47-5.49). As printed, ``p_x(t) = Delta x_l / 2 (t - sin t)`` reaches
``pi Delta x_l`` at ``t = 2 pi``; the step length is meant, so here ``Delta x_l / (2 pi)``.
Eqs 5.45-5.46 print ``K_d (p_r - pdot)``; the velocity error ``K_d (pdot_r - pdot)`` is meant,
and the reference's own acceleration is fed forward (exact tracking of the cycloid when the
inversion is exact). The cycloid's z also descends linearly (in the cycloid's x shape) to
touchdown_depth_m below where the foot started, so that the foot is pressed onto the ground at
the end of the step. On flat ground the step usually ends by timeout (eq 5.51); on ground higher
than expected (a slope, a bump) the foot meets it early and the deviation of eq 5.50 ends it.
"""
from __future__ import annotations

import math

from nabi_control.core.states import (FALLS_ALL, BalanceState, Context, DoubleSupport, State,
                                      min_jerk)
from nabi_control.core.states.base import _clamp
from nabi_control.core.virtual_robot import N_LEGS, VirtualRobot
from nabi_control.core.walking import TWO_PI, cycloid

HIP_YAW_JOINTS = (0, 3)
MIN_JERK_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)
"""The peak of `min_jerk_acceleration` (at s = (3 -/+ sqrt 3) / 6)."""


def min_jerk_acceleration(s: float) -> float:
    """Second derivative of `min_jerk`'s profile per unit of s squared, s in [0, 1]."""
    if s <= 0.0 or s >= 1.0:
        return 0.0
    return 60.0 * s * (1.0 - 3.0 * s + 2.0 * s * s)



def _osc(ctx: Context):
    osc = ctx.cache.get("osc")
    if osc is None:
        from nabi_control.core.osc import SingleSupportOsc
        osc = ctx.cache["osc"] = SingleSupportOsc()
    return osc


def prepare(ctx: Context) -> None:
    """Build what the gait needs before it is entered (see `walking.prepare`)."""
    _osc(ctx)


class VcosWalkState(State):
    """VCOS walking (gait ``walk``); see the module docstring."""
    gait = "walk"
    falls = FALLS_ALL

    def __init__(self, robot: VirtualRobot, ctx: Context):
        cfg = ctx.config.walk
        self.osc = _osc(ctx)
        stance = cfg.stance or ctx.stances.stand
        self.nominal_width_m = 2.0 * stance[0]
        self.balance_width_m = 2.0 * ctx.stances.stand[0]
        self.z_stance_m = stance[1]
        self.ds = DoubleSupport(-robot.base_height_above_feet_m())
        self.direction = 1.0 if ctx.cmd_vx_m_s >= 0.0 else -1.0
        self.step_length_m = 0.0
        self.width = "balance"  # the stance now: "balance", "nominal" or "wide" (Fig 5.3)
        self.steps = 0
        self.finishing = False
        # turning (module docstring, "Turning"): the yaw the gyro has measured since the walk
        # began, the heading the command has asked for (None until the first stance is known),
        # and the hip yaw plan of the step (stance from, to; swing from, to)
        self.heading_rad = 0.0
        self.heading_d_rad = None
        self.turn_step = False
        self.yaw_plan = (0.0, 0.0, 0.0, 0.0)
        self.turn_inertia = 0.0
        self._begin_double_support(robot, ctx)
        self.heading_d_rad = self._leg_heading(robot)

    # --- bookkeeping ---------------------------------------------------------------------------
    def _leading(self) -> int:
        """The leg in front in the walking direction (0 front, 1 back)."""
        return 0 if self.direction > 0.0 else 1

    def _leg_heading(self, robot) -> float:
        """The heading of the (next) stance leg's plane, rad: the body's yaw plus that leg's hip
        yaw. A planted leg does not turn, so this is the heading the body will have once that
        hip yaw is back at zero, whatever the body does meanwhile."""
        return self.heading_rad + float(robot.q[HIP_YAW_JOINTS[self.stance]])

    @staticmethod
    def _yaw_rate(ctx) -> float:
        """The commanded yaw rate, within what the walk turns (yaw_rate_limit_rad_s)."""
        return _clamp(ctx.cmd_wz_rad_s, ctx.config.yaw_rate_limit_rad_s("walk"))

    def _track_heading(self, robot, ctx) -> None:
        """Integrate the gyro's yaw rate and the commanded yaw rate (one tick), the command's
        heading kept within max_heading_lead_rad of the stance leg's."""
        cfg = ctx.config.walk
        self.heading_rad += robot.yaw_rate * ctx.dt_s
        if self.heading_d_rad is None:
            return
        h = self._leg_heading(robot)
        if not ctx.config.turns("walk"):
            self.heading_d_rad = h
            return
        wz = self._yaw_rate(ctx) if ctx.target in (None, "walk") else 0.0
        error = _clamp(self.heading_d_rad + wz * ctx.dt_s - h, cfg.max_heading_lead_rad)
        if self.phase == "standing" and abs(wz) < cfg.min_yaw_rate_rad_s and \
                abs(error) <= cfg.heading_tolerance_rad:
            # standing, no yaw command, the heading reached: the target follows the stance
            # leg, so that the gyro's bias, integrated while the walk stands, cannot start it
            # again (while it steps, the target stays put until a step ends within tolerance)
            error = 0.0
        self.heading_d_rad = h + error

    def _wants_steps(self, robot, ctx) -> bool:
        """Whether the command asks for steps: a speed, a yaw rate, or a heading not reached."""
        cfg = ctx.config.walk
        if ctx.target not in (None, "walk"):
            return False
        if abs(ctx.cmd_vx_m_s) >= cfg.min_speed_m_s:
            return True
        if not ctx.config.turns("walk") or self.heading_d_rad is None:
            return False
        return abs(self._yaw_rate(ctx)) >= cfg.min_yaw_rate_rad_s or \
            abs(self.heading_d_rad - self._leg_heading(robot)) > cfg.heading_tolerance_rad

    def _plan_next_step(self, robot, ctx: Context) -> None:
        """Which leg swings next, to which stance width, and which foot stands (Fig 5.3).

        From the balance stance the trailing leg steps in to the nominal width; from the
        nominal width the leading leg steps out by the step length (widening), and from the wide
        stance the trailing leg steps in again (narrowing). Finishing from the nominal width,
        the leading leg steps out to the balance stance; from the balance stance the body is
        centred and the walk stands ("standing") until the next command or gait request.
        """
        cfg = ctx.config.walk
        v = ctx.cmd_vx_m_s
        walking = self._wants_steps(robot, ctx)
        if self.width in ("balance", "nominal") and walking:
            if abs(v) >= cfg.min_speed_m_s:
                self.direction = 1.0 if v > 0.0 else -1.0  # direction changes only here
                self.step_length_m = min(cfg.max_step_length_m, abs(v) * cfg.step_period_s)
            else:
                self.step_length_m = 0.0  # turning in place: steps on the spot
        self.turn_step = walking
        self.finishing = self.width == "balance" and not walking
        if self.width == "nominal":
            self.swing = self._leading()  # widening: the leading leg steps out
            if walking:
                self.next_width, self.target_width_m = "wide", \
                    self.nominal_width_m + self.step_length_m
            else:
                self.next_width, self.target_width_m = "balance", self.balance_width_m
        else:  # from the balance or the wide stance: the trailing leg steps in
            self.swing = 1 - self._leading()
            self.next_width, self.target_width_m = "nominal", self.nominal_width_m
        self.stance = 1 - self.swing

    def _begin_double_support(self, robot: VirtualRobot, ctx: Context) -> None:
        self.phase = "double_support"
        self.t_phase = ctx.now_s
        self.x0 = [p[0] for p in robot.p_H_list]  # eq 5.11's r_BP,0: where the feet landed
        # the feet's offsets from their leg planes as they landed: turned hip yaw joints are
        # held where they are, not pulled square against the ground
        self.y0 = tuple(p[1] for p in robot.p_B_list) if ctx.config.turns("walk") else (0.0, 0.0)
        self.q_yaw0 = tuple(float(robot.q[j]) for j in HIP_YAW_JOINTS)
        self._plan_next_step(robot, ctx)
        self.ds.z_cmd_m = -robot.base_height_above_feet_m()

    # --- the loop ------------------------------------------------------------------------------
    def step(self, robot, ctx):
        self._track_heading(robot, ctx)
        if self.phase == "single_support":
            return self._single_support(robot, ctx)
        return self._double_support(robot, ctx)  # double_support, standing

    def _double_support(self, robot, ctx):
        cfg = ctx.config.walk
        bal = ctx.config.balance
        t = ctx.now_s - self.t_phase
        x0 = self.x0
        if self.finishing:
            # centre the body between the feet, then stand (or hand over to balance)
            mid = 0.5 * (x0[0] + x0[1])
            x_d = [x - mid for x in x0]
        else:
            # eq 5.11: both setpoints shifted by the same Delta r_x toward the next stance
            # foot, which moves the body toward it; Delta r_x puts the body's rest point
            # ds_overshoot_m past where liftoff is due, so it never settles (section 5.3.2.1)
            s = self.stance
            toward = 1.0 if x0[s] > 0.0 else -1.0
            shift = x0[s] - toward * (cfg.liftoff_distance_m - cfg.ds_overshoot_m)
            x_d = [x - shift for x in x0]
        self.ds.command(
            robot, ctx, x_m=0.0, z_target_m=self.z_stance_m, kp_ee=cfg.kp_ds_ee_n_per_m,
            kd_ee=cfg.kd_ds_ee_n_s_per_m, kp_pitch=cfg.kp_ds_pitch_n_per_rad,
            kd_pitch=cfg.kd_ds_pitch_n_s_per_rad,
            kp_roll=bal.kp_roll_n_per_rad if bal.roll_controller else 0.0,
            kd_roll=bal.kd_roll_n_s_per_rad if bal.roll_controller else 0.0,
            roll_threshold_rad=bal.roll_threshold_rad, pivot=False, x_d=x_d,
            height_rate_m_s=bal.height_rate_m_s, max_reach_m=bal.max_leg_reach_m,
            max_roll_force_n=bal.max_roll_force_n, y_d=self.y0)
        if ctx.config.turns("walk"):
            # with the feet under the hips the lateral spring hardly reaches the hip yaw (its
            # lever is short): the joints are held at the angles they landed with
            for j, q in zip(HIP_YAW_JOINTS, self.q_yaw0):
                robot.add_joint_impedance(j, q, cfg.kp_yaw_nm_per_rad, cfg.kd_yaw_nm_s_per_rad)
        robot.joint_damping(cfg.joint_damping_nm_s_per_rad)

        if self.finishing:
            if self.phase == "standing":
                if ctx.target not in (None, "walk"):
                    return BalanceState(robot, ctx)
                if self._wants_steps(robot, ctx):
                    self._begin_double_support(robot, ctx)  # walk again
            elif abs(robot.p_H_list[0][0] + robot.p_H_list[1][0]) < 0.02 and \
                    abs(robot.base_velocity_H[0]) < 0.05:
                ctx.event("stopped")
                if ctx.target not in (None, "walk"):
                    return BalanceState(robot, ctx)
                self.phase = "standing"  # stand in the walk until the next command
            return self
        # eq 5.12: liftoff once the body is within liftoff_distance_m of the next stance foot
        # while moving toward it, the distance measured to the body's capture point (position
        # + velocity / omega of the inverted pendulum on that foot) rather than the body: single
        # support then starts with the body swinging toward its stance foot without the energy
        # to pass it, so it turns back during the step (the rocking of Fig 5.7)
        s = self.stance
        p_s, v_s = robot.p_H_list[s], robot.v_H_list[s]
        toward = 1.0 if self.x0[s] > 0.0 else -1.0
        omega = math.sqrt(robot.g_m_s2 / max(0.2, -p_s[2]))
        to_foot_m = toward * p_s[0]     # body to the stance foot
        speed_m_s = -toward * v_s[0]    # body speed toward it
        if t >= cfg.min_double_support_s and speed_m_s > 0.0 and \
                to_foot_m - speed_m_s / omega <= cfg.liftoff_distance_m:
            ctx.event("liftoff")
            self._begin_single_support(robot, ctx)
            return self
        if t > cfg.ds_timeout_s:
            ctx.event("double_support_timeout")
            self.finishing = True
        return self

    def _begin_single_support(self, robot, ctx):
        cfg = ctx.config.walk
        self.phase = "single_support"
        self.t_phase = ctx.now_s
        sw, st = self.swing, self.stance
        p_sw, p_st = robot.p_B_list[sw], robot.p_B_list[st]
        self.swing_start_B = (p_sw[0], p_sw[2])
        self.swing_side = 1.0 if sw == 0 else -1.0  # the front foot is ahead of the back foot
        self.swing_dz_B = p_st[2] - cfg.touchdown_depth_m - p_sw[2]
        # eqs 5.43-5.44's constants: the height and pitch the body has at liftoff (a step in
        # the setpoint would ask the stance knee for more than it has)
        theta, _ = self.osc.state_from_joints(st, robot.q, robot.dq, robot.pitch,
                                              robot.pitch_rate)
        self.z0_m = float(theta[1])
        self._plan_turn(robot, ctx)

    def _plan_turn(self, robot, ctx) -> None:
        """The hip yaw joints' goals for this step (module docstring, "Turning")."""
        cfg = ctx.config.walk
        st = self.stance
        q_st0 = float(robot.q[HIP_YAW_JOINTS[st]])
        q_sw0 = float(robot.q[HIP_YAW_JOINTS[self.swing]])
        gain = 0.0
        if self.turn_step:
            lead = self.heading_d_rad + self._yaw_rate(ctx) * 0.5 * cfg.step_period_s
            gain = _clamp(lead - self._leg_heading(robot), cfg.max_turn_step_rad)
        # what the planted foot must hold: turning the rest of the robot (mass m, centre c,
        # inertia I_c) about the stance hip P at yaw acceleration alpha asks of the foot F a
        # torsion alpha (I_c + m (c - P).(c - F)) and of the hip yaw joint alpha (I_c + m |c - P|^2)
        m, c, i_c = robot.yaw_inertia_without_leg(st)
        cp = c - robot.hip_H[st][:2]
        cf = c - robot.p_H[st][:2]
        i_foot = max(i_c, i_c + m * float(cp @ cf))
        self.turn_inertia = i_c + m * float(cp @ cp)
        ts = cfg.turn_stance_fraction * cfg.single_support_s
        sweep_max = cfg.max_turn_foot_torque_nm * ts * ts / (MIN_JERK_PEAK_ACCELERATION * i_foot)
        lim = cfg.max_turn_hip_yaw_rad
        q_st1 = _clamp(q_st0 + _clamp(-0.5 * gain - q_st0, sweep_max), lim)
        self.yaw_plan = (q_st0, q_st1, q_sw0, _clamp(0.5 * gain, lim))

    def _single_support(self, robot, ctx):
        cfg = ctx.config.walk
        T = cfg.single_support_s
        t = ctx.now_s - self.t_phase
        tau = TWO_PI * t / T  # eq 5.49
        w = TWO_PI / T
        sx, dsx, ddsx, sz, dsz, ddsz = cycloid(tau)
        x0, z0 = self.swing_start_B
        # the swing foot's goal in B: the target stance width away from the stance foot, which
        # moves in B as the body moves over it (its rate enters the reference's rate)
        st = self.stance
        dx = robot.p_B_list[st][0] + self.swing_side * self.target_width_m - x0
        vdx = robot.v_B_list[st][0]
        dz = self.swing_dz_B
        h = cfg.step_height_m
        # eqs 5.47-5.48 (see the module docstring), and their time derivatives
        if tau < TWO_PI:
            ref = (x0 + dx * sx, z0 + dz * sx + h * sz)
            dref = (dx * dsx * w + vdx * sx, (dz * dsx + h * dsz) * w)
            ddref = (dx * ddsx * w * w, (dz * ddsx + h * ddsz) * w * w)
        else:
            ref, dref, ddref = (x0 + dx, z0 + dz), (vdx, 0.0), (0.0, 0.0)

        osc = self.osc
        theta, u = osc.state_from_joints(self.stance, robot.q, robot.dq, robot.pitch,
                                         robot.pitch_rate)
        z_task_m = self.z0_m  # base height above the stance foot centre
        xt, vt = osc.task_position(self.stance, theta), osc.task_velocity(self.stance, theta, u)
        kp_sw, kd_sw = cfg.kp_swing_s2, cfg.kd_swing_s
        udot_d = (
            cfg.kp_z_s2 * (z_task_m - xt[0]) - cfg.kd_z_s * vt[0],             # eq 5.43
            cfg.kp_pitch_s2 * (0.0 - xt[1]) - cfg.kd_pitch_s * vt[1],          # eq 5.44
            ddref[0] + kp_sw[0] * (ref[0] - xt[2]) + kd_sw[0] * (dref[0] - vt[2]),  # eq 5.45
            ddref[1] + kp_sw[2] * (ref[1] - xt[3]) + kd_sw[2] * (dref[1] - vt[3]),  # eq 5.46
        )
        result = osc.torques(self.stance, theta, u, udot_d)
        tau_nm = result.tau_nm
        for i in range(N_LEGS):
            robot.add_joint_torque(i, (0.0, float(tau_nm[2 * i]), float(tau_nm[2 * i + 1])))
        if ctx.config.turns("walk"):
            self._turn(robot, ctx, t)
        else:
            for j in HIP_YAW_JOINTS:
                robot.hold_joint(j, 0.0, cfg.kp_yaw_nm_per_rad, cfg.kd_yaw_nm_s_per_rad)

        # eq 5.50: touchdown, the swing foot pushed off its reference (armed on the way down)
        dev = math.hypot(xt[2] - ref[0], xt[3] - ref[1])
        armed = t >= cfg.touchdown_arm_fraction * T
        if armed and dev > cfg.touchdown_deviation_m:
            ctx.event("touchdown")
            return self._end_step(robot, ctx)
        if t >= T:  # eq 5.51
            ctx.event("timeout")
            return self._end_step(robot, ctx)
        return self

    def _turn(self, robot, ctx, t: float) -> None:
        """Single support's hip yaw joints along the step's plan: the stance one turns the
        body over the planted foot, the swing one brings its foot to the landing angle."""
        cfg = ctx.config.walk
        T = cfg.single_support_s
        q_st0, q_st1, q_sw0, q_sw1 = self.yaw_plan
        for leg, q0, q1, duration, kp, kd, inertia in (
                (self.stance, q_st0, q_st1, cfg.turn_stance_fraction * T,
                 cfg.kp_turn_stance_nm_per_rad, cfg.kd_turn_stance_nm_s_per_rad,
                 self.turn_inertia),
                (self.swing, q_sw0, q_sw1, cfg.turn_swing_fraction * T,
                 cfg.kp_yaw_nm_per_rad, cfg.kd_yaw_nm_s_per_rad, 0.0)):
            s = t / duration
            p, dp = min_jerk(s)
            dq_goal = (q1 - q0) * dp / duration if s < 1.0 else 0.0
            robot.hold_joint(HIP_YAW_JOINTS[leg], q0 + (q1 - q0) * p, kp, kd, dq_goal)
            if inertia:
                # the torque that turns the rest of the robot along the profile (the body
                # turns by -q: tau = I qddot)
                tau = inertia * (q1 - q0) * min_jerk_acceleration(s) / (duration * duration)
                robot.add_joint_torque(leg, (tau, 0.0, 0.0))

    def _end_step(self, robot, ctx):
        self.steps += 1
        self.width = self.next_width
        self._begin_double_support(robot, ctx)
        return self
