"""NABi-1's ZMP preview walking played back on NABi-2 in position mode (dissertation chapter 2,
section 2.3.2, eqs 2.1-2.16). No ROS.

Experimental. NABi-1 walked with this at 0.21 m/s (chapter 2); it is here to measure what the
same open-loop recipe does on NABi-2, whose feet are points in the sagittal plane (no ankle, no
support polygon to move the ZMP in: in single support the robot is an inverted pendulum on its
foot, and nothing in a played-back trajectory corrects a deviation).

The recipe, per section 2.3.2 (Fig 2.7):

1. Footsteps from cmd_vel: the feet are in one plane and cannot pass each other, so the gait is
   a step-to gait: the leading foot steps out by L, the trailing foot follows by L (the stance
   widens by L and narrows back), L = v * 2 (T_ss + T_ds) clamped to the maximum step
   (`footstep_length`, `FootstepSchedule`).
2. The ZMP reference: at the support foot in single support, linear between the feet in double
   support (as `zmp_preview.zmp_reference_from_footsteps`, built here as knots so that footsteps
   can be appended while walking).
3. The cart-table preview controller (`zmp_preview.ZmpPreviewController`, eqs 2.1-2.16, Kajita's
   servo form) is stepped online at its own sample time with the reference over its preview
   horizon; its state is the planned centre of mass.
4. Playback: the body is placed so that the whole robot's centre of mass (the legs' share taken
   at each leg's mid-point) is on the plan at the walking height; the stance feet stay where
   they were put in the walk frame (fixed to the ground, open loop: no estimate is used), the
   swing foot follows a cycloid (`cycloid`); per tick the feet relative to the body go through
   the analytic two-link inverse kinematics (`leg_ik_B`) to joint goals.

Why joint impedance and not MODE_POSITION: the BEAR's position mode runs the actuator's own
fixed gains (the simulator's 150 N m/rad and 3 N m s/rad on the absolute joint rate) and takes
no velocity goal, so a swinging leg lags its trajectory by the damping alone. The actuator's
impedance mode runs the same linear law on the actuator at its own rate, with gains the
configuration chooses and the planned joint rate as the velocity goal; with ``kp = 150, kd = 3``
and no rate goal it is the position mode exactly. So no change to `VirtualRobot` was needed.
The hip yaw joints are held at zero (planar walking). Optionally (``weight_feedforward``) the
planned weight share of each foot is added as a foot force (eq 3.1), so the servos only correct
the tracking error instead of first sagging under the load.

The events "liftoff" and "touchdown" are the schedule's (as in NABi-1's time-based playback),
not detections.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nabi_control.core.states import FALLS_ALL, BalanceState, Context, State, min_jerk
from nabi_control.core.virtual_robot import N_LEGS, VirtualRobot
from nabi_control.core.walking import TWO_PI
from nabi_control.core.walking import cycloid as unit_cycloid
from nabi_control.core.zmp_preview import ZmpPreviewConfig, ZmpPreviewController

_MAX_REACH_FRACTION = 0.995  # of femur + tibia: stay off the straight-leg singularity


def cycloid(s: float, x0_m: float, x1_m: float, height_m: float) -> tuple[float, float, float,
                                                                           float]:
    """The swing foot's cycloid for s in [0, 1] from x0 to x1 with apex height_m.

    x = x0 + (x1 - x0) (theta - sin theta) / (2 pi), z = h (1 - cos theta) / 2, theta = 2 pi s:
    zero velocity at both ends, the apex at s = 1/2. Returns (x, z, dx/ds, dz/ds).
    """
    sx, dsx, _, sz, dsz, _ = unit_cycloid(TWO_PI * s)  # eqs 5.47-5.48, one shape for all gaits
    d = x1_m - x0_m
    return x0_m + d * sx, height_m * sz, TWO_PI * d * dsx, TWO_PI * height_m * dsz


def leg_fk_B(q_hip_rad: float, q_knee_rad: float, hip_x_m: float, hip_z_m: float,
             femur_m: float, tibia_m: float) -> tuple[float, float]:
    """Foot centre (x, z) in B of a leg in its plane (hip yaw zero): positive hip pitch or knee
    swings the foot toward -x (the model's convention)."""
    a = q_hip_rad + q_knee_rad
    return (hip_x_m - femur_m * math.sin(q_hip_rad) - tibia_m * math.sin(a),
            hip_z_m - femur_m * math.cos(q_hip_rad) - tibia_m * math.cos(a))


def leg_ik_B(x_m: float, z_m: float, hip_x_m: float, hip_z_m: float, femur_m: float,
             tibia_m: float, knee_sign: float) -> tuple[float, float]:
    """Analytic two-link inverse kinematics in the leg plane (hip yaw zero): (hip pitch, knee),
    rad, that put the foot centre at (x, z) in B. knee_sign: +1 for the knee bent toward +x
    with a positive knee angle (the front leg's branch), -1 for the back leg's. A target out of
    reach is pulled in to just inside it along the hip-foot line."""
    rx, rz = x_m - hip_x_m, z_m - hip_z_m
    d = math.hypot(rx, rz)
    d_max = _MAX_REACH_FRACTION * (femur_m + tibia_m)
    d_min = abs(femur_m - tibia_m) + 1e-3
    d = min(d_max, max(d_min, d))
    c = (d * d - femur_m * femur_m - tibia_m * tibia_m) / (2.0 * femur_m * tibia_m)
    q_knee = knee_sign * math.acos(max(-1.0, min(1.0, c)))
    phi = math.atan2(-rx, -rz)
    q_hip = phi - math.atan2(tibia_m * math.sin(q_knee), femur_m + tibia_m * math.cos(q_knee))
    return q_hip, q_knee


def footstep_length(v_m_s: float, single_support_s: float, double_support_s: float,
                    max_step_length_m: float, min_speed_m_s: float) -> float:
    """Signed step length for a commanded speed: two steps (leading, then trailing foot) per
    body advance of L, L = v * 2 (T_ss + T_ds), clamped; 0 below min_speed_m_s."""
    if abs(v_m_s) < min_speed_m_s:
        return 0.0
    length = 2.0 * v_m_s * (single_support_s + double_support_s)
    return max(-max_step_length_m, min(max_step_length_m, length))


@dataclass
class Step:
    """One footstep: leg ``swing`` (0 front, 1 back) moves from x_from_m to x_to_m (walk frame)
    in single support [t_ss0_s, t_ss1_s], after the double support [t_ds0_s, t_ss0_s] in which
    the ZMP moves onto the support foot at support_x_m."""
    swing: int
    x_from_m: float
    x_to_m: float
    support_x_m: float
    t_ds0_s: float
    t_ss0_s: float
    t_ss1_s: float


class FootstepSchedule:
    """The footstep plan and its ZMP reference knots, in the walk frame (x along the heading,
    origin where the walk began), extendable while walking (section 2.3.2 steps 1-2).

    feet_x_m: the feet's x (front, back) at the start; zmp0_m: the ZMP (the centre of mass at
    rest) at the start, held for hold_s. Times from the start of the walk.
    """

    def __init__(self, feet_x_m, zmp0_m: float, single_support_s: float,
                 double_support_s: float, hold_s: float, min_width_m: float = 0.2,
                 max_width_m: float = 0.62, zmp_inset_m: float = 0.0):
        self.ss, self.ds = float(single_support_s), float(double_support_s)
        self.feet_x0 = [float(x) for x in feet_x_m]
        self.feet_x = list(self.feet_x0)  # where the feet are after the planned steps
        self.min_width, self.max_width = min_width_m, max_width_m
        self.inset = zmp_inset_m
        self.steps: list[Step] = []
        self.hold_s = hold_s
        self.t_done = 0.0  # end of the last step forgotten (forget_done)
        self.knot_t = [0.0, hold_s]
        self.knot_x = [zmp0_m, zmp0_m]
        self.stopped = False
        self.last_swing: int | None = None

    @property
    def end_s(self) -> float:
        return self.knot_t[-1]

    def append_step(self, length_m: float, swing: int | None = None,
                    width_m: float | None = None) -> Step:
        """Plan the next step of signed length: the legs alternate, starting with the leading
        one for the sign (or leg ``swing``); width_m: land the swing foot at that stance width
        instead (narrowing or widening the stance); the stance width stays within
        [min_width, max_width]."""
        if swing is None:
            if self.last_swing is None:
                swing = 0 if length_m >= 0.0 else 1
            else:
                swing = 1 - self.last_swing
        support = 1 - swing
        x_from = self.feet_x[swing]
        other = self.feet_x[support]
        if width_m is not None:
            x_to = other + (width_m if swing == 0 else -width_m)
        else:
            x_to = x_from + length_m
        if swing == 0:
            x_to = min(other + self.max_width, max(other + self.min_width, x_to))
        else:
            x_to = max(other - self.max_width, min(other - self.min_width, x_to))
        t0 = self.end_s
        step = Step(swing, x_from, x_to, other, t0, t0 + self.ds, t0 + self.ds + self.ss)
        self.steps.append(step)
        # the single-support ZMP at the support foot, or inset toward the swing foot's side
        zmp = other + (self.inset if swing == 0 else -self.inset)
        self.knot_t += [step.t_ss0_s, step.t_ss1_s]
        self.knot_x += [zmp, zmp]
        self.feet_x[swing] = x_to
        self.last_swing = swing
        return step

    def append_stop(self, hold_s: float, width_m: float | None = None) -> None:
        """End the plan: if width_m is given and the stance is narrower, one more step of the
        leg that did not move last widens it to width_m; then the ZMP to the middle of the feet
        over one double support, held."""
        if self.stopped:
            return
        if width_m is not None and self.feet_x[0] - self.feet_x[1] < width_m - 1e-3:
            swing = 0 if self.last_swing is None else 1 - self.last_swing
            self.append_step(0.0, swing=swing, width_m=width_m)
        mid = 0.5 * (self.feet_x[0] + self.feet_x[1])
        t0 = self.end_s
        self.knot_t += [t0 + self.ds, t0 + self.ds + hold_s]
        self.knot_x += [mid, mid]
        self.stopped = True

    def truncate_after(self, t_s: float) -> None:
        """Drop the steps that have not begun by t_s (the current one, if any, is finished)."""
        keep = [s for s in self.steps if s.t_ds0_s <= t_s]
        if len(keep) == len(self.steps):
            return
        self.steps = keep
        t_cut = keep[-1].t_ss1_s if keep else max(self.hold_s, self.t_done)
        n = sum(1 for t in self.knot_t if t <= t_cut + 1e-9)
        self.knot_t, self.knot_x = self.knot_t[:n], self.knot_x[:n]
        self.feet_x = list(self.feet_x0)
        for step in keep:
            self.feet_x[step.swing] = step.x_to_m
        self.last_swing = keep[-1].swing if keep else None

    def forget_done(self, t_s: float) -> None:
        """Drop the steps finished by t_s (their feet stay where they landed, in feet_x0), so
        the per-tick look-ups do not grow with the walk."""
        while self.steps and self.steps[0].t_ss1_s <= t_s:
            done = self.steps.pop(0)
            self.feet_x0[done.swing] = done.x_to_m
            self.t_done = done.t_ss1_s

    def zmp_ref(self, t_s: np.ndarray) -> np.ndarray:
        """The ZMP reference at times t_s (array), m: piecewise linear through the knots, held
        after the last."""
        return np.interp(t_s, self.knot_t, self.knot_x)

    def step_at(self, t_s: float) -> Step | None:
        """The step whose double or single support contains t_s."""
        for s in self.steps:
            if s.t_ds0_s <= t_s < s.t_ss1_s:
                return s
        return None


def preview_controller(ctx: Context) -> ZmpPreviewController:
    """The preview controller of ``ctx.config.walk_zmp``, built once per controller and kept in
    ``ctx.cache``: solving its Riccati equation (eq 2.16) takes about a thousand iterations,
    30-50 ms on a slow machine, far more than a control tick. `prepare` builds it when the gait
    is requested (the gait/set service, outside the control loop), so no tick pays for it."""
    cfg = ctx.config.walk_zmp
    z_c = cfg.com_height_m if cfg.com_height_m is not None else \
        -cfg.stance_z_m + cfg.com_offset_z_m
    preview_cfg = ZmpPreviewConfig(dt_s=cfg.preview_dt_s, com_height_m=z_c,
                                   gravity_m_per_s2=ctx.config.robot.gravity_m_s2,
                                   preview_horizon_s=cfg.preview_horizon_s,
                                   q_e=cfg.q_e, r_jerk=cfg.r_jerk)
    key = ("zmp_preview", preview_cfg)
    preview = ctx.cache.get(key)
    if preview is None:
        preview = ctx.cache[key] = ZmpPreviewController(preview_cfg)
    return preview


def prepare(ctx: Context) -> None:
    """Build what the gait needs before it is entered (see `walking.prepare`)."""
    preview_controller(ctx)


class ZmpWalkState(State):
    """ZMP preview walking in position mode (see the module docstring).

    ``phase``: "lower" (down to the walking height), "double_support", "single_support",
    "stopping" (the plan's final hold), "idle" (standing at the walking height while the
    command is below min_speed_m_s; a request away hands over to balance). ``steps``: completed
    footsteps.
    """
    gait = "walk_zmp"
    falls = FALLS_ALL

    def __init__(self, robot: VirtualRobot, ctx: Context):
        self.phase = "lower"
        self.t0 = ctx.now_s
        self.steps = 0
        self.z0 = -robot.base_height_above_feet_m()
        self.feet_x0 = [p[0] for p in robot.p_H_list]     # walk frame origin: the body now
        self.width0 = self.feet_x0[0] - self.feet_x0[1]
        self.femur, self.tibia = robot.link_lengths_m
        self.hips = [(float(h[0]), float(h[2])) for h in robot.hip_B]
        self.q_prev = [None] * N_LEGS
        self.preview = preview_controller(ctx)
        self.schedule: FootstepSchedule | None = None
        self.k_plan = 0
        self.leaving = False
        self._current: Step | None = None

    @property
    def swing_leg(self) -> int | None:
        """The leg in the air by the plan (0 front, 1 back), None in double support."""
        return self._current.swing if self.phase == "single_support" and self._current else None

    # --- helpers ---------------------------------------------------------------------------
    def _com_offset_m(self, feet_rel_x) -> float:
        """x of the whole robot's CoM relative to the body: each leg's share at the mid-point
        of its hip and its foot (the hips are symmetric about the body centre)."""
        f = self._cfg.leg_mass_fraction
        return 0.25 * f * sum(feet_rel_x) + 0.25 * f * sum(h[0] for h in self.hips)

    def _body_for_com(self, com_x: float, feet_x) -> float:
        """Body x (walk frame) that puts the CoM at com_x: com = b + f/4 (sum(feet - b) +
        sum(hips))."""
        f = self._cfg.leg_mass_fraction
        hips = sum(h[0] for h in self.hips)
        return (com_x - 0.25 * f * (sum(feet_x) + hips)) / (1.0 - 0.5 * f)

    def _command_feet(self, robot: VirtualRobot, ctx: Context, feet_H) -> None:
        """Joint impedance toward the inverse kinematics of the feet (x, z) relative to the
        body, with the finite-difference rate as the velocity goal. Played back for a level
        body (B = H): with the feet on the ground, that shape is what holds the body's pitch
        (turning the targets by the measured pitch would make every pitch consistent with them
        and leave the pitch free)."""
        cfg = self._cfg
        dt = max(ctx.dt_s, 1e-4)
        for i in range(N_LEGS):
            xb, zb = feet_H[i]
            hx, hz = self.hips[i]
            q_hip, q_knee = leg_ik_B(xb, zb, hx, hz, self.femur, self.tibia, robot.mirror[i])
            q_hip = max(-3.0, min(3.0, q_hip))
            prev = self.q_prev[i]
            if prev is None:
                dq = (0.0, 0.0)
            else:
                dq = ((q_hip - prev[0]) / dt, (q_knee - prev[1]) / dt)
            self.q_prev[i] = (q_hip, q_knee)
            robot.joint_impedance(i, (0.0, q_hip, q_knee), cfg.kp_joint_nm_per_rad,
                                  cfg.kd_joint_nm_s_per_rad, (0.0, dq[0], dq[1]))

    def _feed_weight(self, robot: VirtualRobot, shares) -> None:
        w = self._cfg.weight_feedforward * robot.mass_kg * robot.g_m_s2
        if w == 0.0:
            return
        for i in range(N_LEGS):
            if shares[i] > 0.0:
                robot.add_foot_force(i, 0.0, 0.0, -w * shares[i])

    def _start_walk(self, ctx: Context, feet=None, com0: float | None = None) -> None:
        """A new plan from the feet (walk frame; default where the walk began) with the CoM
        at rest at com0 (default: the body at the walk frame's origin)."""
        cfg = self._cfg
        if feet is None:
            feet = self.feet_x0
            com0 = self._com_offset_m(feet)
        self.width0 = feet[0] - feet[1]
        self.schedule = FootstepSchedule(feet, com0, cfg.single_support_s, cfg.double_support_s,
                                         cfg.hold_s, zmp_inset_m=cfg.zmp_inset_m)
        x0 = np.zeros(3)
        x0[0] = com0
        self.preview.reset(x0)
        self.k_plan = 0
        self.t_walk0 = ctx.now_s

    def _extend_plan(self, t: float, ctx: Context) -> None:
        cfg, sch = self._cfg, self.schedule
        horizon = cfg.preview_horizon_s + cfg.preview_dt_s
        while not sch.stopped and sch.end_s < t + horizon:
            length = footstep_length(ctx.cmd_vx_m_s, cfg.single_support_s,
                                     cfg.double_support_s, cfg.max_step_length_m,
                                     cfg.min_speed_m_s)
            if length == 0.0 or self.leaving:
                sch.append_stop(cfg.hold_s, self.width0)
            elif not sch.steps:
                # first, the trailing foot steps in to the walking width (the body cannot
                # travel over a foot of the standing stance at a height where the support knee
                # stays inside its torque limit)
                sch.append_step(length, swing=1 if length > 0.0 else 0, width_m=cfg.width_m)
            else:
                sch.append_step(length)

    def _advance_planner(self, t: float) -> tuple[float, float]:
        """Step the preview controller up to time t; the CoM (x, xd) at t."""
        dt = self.preview.config.dt_s
        n = self.preview.preview_steps
        while (self.k_plan + 1) * dt <= t:
            k = self.k_plan
            ref = self.schedule.zmp_ref((k + np.arange(n + 1)) * dt)
            self.preview.step(ref)
            self.k_plan += 1
        x, xd, xdd = self.preview.com_state.tolist()
        tau = t - self.k_plan * dt
        return x + xd * tau + 0.5 * xdd * tau * tau, xd + xdd * tau

    # --- the state -------------------------------------------------------------------------
    def step(self, robot, ctx):
        cfg = self._cfg = ctx.config.walk_zmp
        if ctx.target is not None and ctx.target != self.gait and not self.leaving:
            self.leaving = True
            if self.schedule is not None:
                self.schedule.truncate_after(ctx.now_s - self.t_walk0)
        z_walk = cfg.stance_z_m
        if self.phase == "lower":
            t = ctx.now_s - self.t0
            s, _ = min_jerk(t / cfg.lower_s)
            z = self.z0 + s * (z_walk - self.z0)
            self._command_feet(robot, ctx, [(x, z) for x in self.feet_x0])
            self._feed_weight(robot, (0.5, 0.5))
            if self.leaving:
                return BalanceState(robot, ctx)
            if t >= cfg.lower_s:
                self._start_walk(ctx)
                self.phase = "double_support"
            return self

        t = ctx.now_s - self.t_walk0
        self._extend_plan(t, ctx)
        sch = self.schedule
        com_x, _ = self._advance_planner(t)
        step = sch.step_at(t)
        if step is not self._current:
            if self._current is not None:
                ctx.event("touchdown")
                self.steps += 1
            self._current = step
            sch.forget_done(t)
        # the feet in the walk frame: where they stand, the swing foot on its cycloid
        feet = [self._foot_x(i, t) for i in range(N_LEGS)]
        dz = [0.0, 0.0]
        shares = [0.5, 0.5]
        if step is not None and t >= step.t_ss0_s:
            if self.phase != "single_support":
                ctx.event("liftoff")
            self.phase = "single_support"
            sw = step.swing
            s = (t - step.t_ss0_s) / cfg.single_support_s
            feet[sw], dz[sw], _, _ = cycloid(s, step.x_from_m, step.x_to_m, cfg.step_height_m)
            shares = [0.0, 0.0]
            shares[1 - sw] = 1.0
        else:
            self.phase = "stopping" if (sch.stopped and step is None) else "double_support"
            # the weight follows the ZMP between the feet (eqs 3.2-3.3's split)
            zmp = float(sch.zmp_ref(np.array([t]))[0])
            spread = feet[0] - feet[1]
            w_front = min(1.0, max(0.0, (zmp - feet[1]) / spread)) if spread > 0.05 else 0.5
            shares = [w_front, 1.0 - w_front]
        body = self._body_for_com(com_x, feet)
        self._command_feet(robot, ctx, [(feet[i] - body, z_walk + dz[i]) for i in range(N_LEGS)])
        self._feed_weight(robot, shares)
        if sch.stopped and step is None and t >= sch.end_s:
            if self.leaving:
                return BalanceState(robot, ctx)
            # the command fell below min_speed_m_s: stand in the walking stance until it
            # rises again, then plan a new walk from here
            self.phase = "idle"
            if abs(ctx.cmd_vx_m_s) >= cfg.min_speed_m_s:
                self._start_walk(ctx, sch.feet_x, com_x)
        return self

    def _foot_x(self, i: int, t: float) -> float:
        """Where foot i stands at time t (the landing point of its last step done by then)."""
        x = self.schedule.feet_x0[i]
        for s in self.schedule.steps:
            if s.swing == i and s.t_ss1_s <= t:
                x = s.x_to_m
            elif s.swing == i and s.t_ss0_s <= t:
                x = s.x_from_m
        return x
