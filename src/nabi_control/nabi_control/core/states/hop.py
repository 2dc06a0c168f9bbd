"""Pronking, in place and directional (sections 3.4.2 and 5.4): `HopState` and its phases. No ROS.

The phases (Fig 3.8) are methods of `HopState`: `_flight` (with the touchdown detection,
`_touchdown`), `_stance` (to the nadir), `_thrust` (to liftoff, `_liftoff`); `_ground_lateral`
is the sideways setpoint stance and thrust share. The turning is `hop_turning.HopTurning`'s.
"""
from __future__ import annotations

from dataclasses import fields, replace

from nabi_control.core.config import HopConfig
from nabi_control.core.states import balance
from nabi_control.core.states.base import FALLS_ALL, Context, State, _clamp
from nabi_control.core.states.double_support import DoubleSupport
from nabi_control.core.states.hop_turning import HOP_FLIGHT_GUESS_S, HOP_PERIOD_GUESS_S, HopTurning
from nabi_control.core.virtual_robot import N_LEGS, VirtualRobot

MAX_FEET_Z_SUM_M = -0.1
"""The turning's roll compensation (`HopState._cancel_roll_of_spread`) acts only with the feet
below the body, their z in H (m) summing to less than this (a guard for the division by that
sum, not a tuning value)."""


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



class HopState(HopTurning, State):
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

    def step(self, robot, ctx):
        t = ctx.now_s - self.t_phase
        self.yaw_hop += robot.yaw_rate * ctx.dt_s   # the yaw turned since the last touchdown
        self._follow_request(ctx, t)
        # directional command, slewed; only once fully in the spread stance
        vd_cmd = ctx.cmd_vx_m_s if (self.alpha >= 1.0 and self.alpha_target >= 1.0) else 0.0
        step = ctx.config.raibert.accel_limit_m_s2 * ctx.dt_s
        self.vd += _clamp(vd_cmd - self.vd, step)
        if self.phase == "flight":
            return self._flight(robot, ctx, t)
        # on the ground the feet drift back only slowly toward the leg planes from where they
        # landed sideways: sliding the body quickly over its narrow feet (hip yaw) would tip it,
        # its reaction acting like the roll push of eq 3.7
        t_st = ctx.now_s - self.t_td
        y_d, vy_d = self._ground_lateral(robot, ctx, t_st)
        if self.phase == "stance":
            return self._stance(robot, ctx, t, t_st, y_d, vy_d)
        return self._thrust(robot, ctx, t, t_st, y_d, vy_d)

    def _follow_request(self, ctx, t: float) -> None:
        """The gait requests: to jump, back to pronk, or land for stand (via pronk); a stop
        asked for mid-turn lands the flight square and still and ends the ground phase's
        sweep where the feet are."""
        target = self.alpha_target
        if ctx.target == "jump":
            target, self.gait = 1.0, "jump"
        elif ctx.target in ("pronk", "stand", "sit"):
            target, self.gait = 0.0, "pronk"
        if target != self.alpha_target:
            self.alpha_target = target
            self.params = self._blend(ctx)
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

    def _flight(self, robot, ctx, t: float) -> "State":
        """Flight (Fig 3.8): only the end-effector PD holds the feet (eqs 3.4-3.5), placed ahead
        by eq 5.60 when directional, levelling roll and pitch through the legs' swing, and
        turning; until touchdown."""
        hop = self.params
        rb = ctx.config.raibert
        vd = self.vd
        x0, z0 = self.params_x, self.params_z
        if self.stopping:
            x0 = ctx.stances.stand[0]  # land on the standing feet
        dx = 0.0
        if self.alpha >= 1.0:  # directional
            # eq 5.60
            v = float(robot.base_velocity_H[0])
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
        if self._touchdown(robot, ctx, t, z_set):
            ctx.event("touchdown")
            self._enter("stance", robot, ctx)
        return self

    def _touchdown(self, robot, ctx, t: float, z_set: list) -> bool:
        """Whether the flight ends this tick (Fig 3.9): the feet pushed up off their setpoints
        z_set (m, per leg), moving up fast, or a knee torque spike, on both legs (or
        td_late_window_s after the first), or the flight timed out."""
        hop = self.params
        if t < hop.min_flight_s:
            return False
        p = robot.p_H_list
        if not self.armed:
            # the legs have finished retracting to the nominal setpoint and are still
            vz = robot.v_H_list
            self.armed = all(abs(p[i][2] - z_set[i]) < hop.td_arm_share * hop.td_compression_m
                             and abs(vz[i][2]) < hop.td_arm_share * hop.td_velocity_m_s
                             for i in range(N_LEGS)) or t > hop.td_arm_timeout_flights * hop.min_flight_s
        if not self.armed:
            return False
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
        late = self.t_first_down is not None and \
            ctx.now_s - self.t_first_down > hop.td_late_window_s
        return both or late or t > hop.flight_timeout_s

    def _ground_lateral(self, robot, ctx, t_st: float) -> tuple[list, list]:
        """The ground phases' sideways setpoints y_d (m) and their rates vy_d (m/s) per leg,
        t_st s after touchdown: the landing's offset fading to the leg planes, plus the turning's
        sweep; also low-passes the flight levelling's roll reference."""
        hop = self.params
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
        return y_d, vy_d

    def _stance(self, robot, ctx, t: float, t_st: float, y_d: list, vy_d: list) -> "State":
        """Stance (Fig 3.8): the soft leg spring lets the body sink, the feet riding back at the
        commanded speed; until the nadir, then thrust (or balance, when stopping)."""
        hop = self.params
        vd = self.vd
        x_d = [self.x_td[i] - vd * t_st for i in range(N_LEGS)]
        self._double_support(robot, ctx, hop.kp_stance_n_per_m, hop.kd_stance_n_s_per_m,
                             x_d, (-vd, -vd), (0.0, 0.0), self.params_z, y_d, vy_d)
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
                y0 = tuple(y_d) if self.turn_engaged else (0.0, 0.0)
                return balance.BalanceState(robot, ctx, y0_m=y0, recovery_cooldown=False)
            self._enter("thrust", robot, ctx)
        return self

    def _thrust(self, robot, ctx, t: float, t_st: float, y_d: list, vy_d: list) -> "State":
        """Thrust: eqs 5.54-5.57 (in place: Delta x = 0), the setpoint extended by Delta L under
        the stiff thrust spring; until liftoff, then flight."""
        cfg = ctx.config
        hop = self.params
        rb = cfg.raibert
        vd = self.vd
        dx = 0.0
        dz = [-hop.thrust_extension_m, -hop.thrust_extension_m]
        if self.alpha >= 1.0:  # directional
            v = float(robot.base_velocity_H[0])
            dx = _clamp(-rb.k_step_thrust_s * vd - rb.k_capt_thrust_s * (v - vd),
                        rb.max_dx_thrust_m)
            speed = min(1.0, abs(vd) / max(cfg.max_forward_speed_m_s, 1e-6))
            dz[self._leading()] -= rb.pitch_extension_m * speed
        # the feet keep riding back at the commanded speed from where they touched down, and
        # the thrust pushes them back by Delta x_th more (eqs 5.54-5.55 about the stance)
        x_d = [self.x_td[i] - vd * t_st + dx for i in range(N_LEGS)]
        self._double_support(robot, ctx, hop.kp_thrust_n_per_m, hop.kd_thrust_n_s_per_m,
                             x_d, (-vd, -vd), dz, self.params_z, y_d, vy_d)
        # the extended setpoint as commanded: within the legs' reach (max_leg_reach_m)
        z_ext = self.ds.z_d_m - hop.thrust_extension_m
        p = robot.p_H_list
        z_avg = 0.5 * (p[0][2] + p[1][2])
        if z_avg <= z_ext + hop.liftoff_tolerance_m or t > hop.thrust_timeout_s:
            self._liftoff(robot, ctx)
        return self

    def _liftoff(self, robot, ctx) -> None:
        """At liftoff: count the hop, plan the turn, take the next step of the blend between
        the stances (jump_transition_hops), and enter the flight."""
        cfg = ctx.config
        ctx.event("liftoff")
        self.hops += 1
        self._plan_turn(robot, ctx)
        if self.alpha != self.alpha_target:
            step = 1.0 / cfg.jump_transition_hops
            self.alpha = min(self.alpha_target, self.alpha + step) if \
                self.alpha_target > self.alpha else max(self.alpha_target, self.alpha - step)
            self.params = self._blend(ctx)
        self._enter("flight", robot, ctx)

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
            pivot=True, x_d=x_d, vx_d=vx_d, dz=dz, y_d=y_d, vy_d=vy_d, max_reach_m=hop.max_leg_reach_m,
            max_roll_force_n=hop.max_roll_force_n)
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
        if z_sum > MAX_FEET_Z_SUM_M:
            return
        moment = sum((p[i][1] - y_mean) * robot.foot_force(i)[2] for i in range(N_LEGS))
        dfy = moment / z_sum
        for i in range(N_LEGS):
            robot.add_foot_force(i, 0.0, dfy, 0.0)
