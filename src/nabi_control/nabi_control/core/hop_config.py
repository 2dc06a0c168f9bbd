"""Parameters of the pronking gaits: one hop cycle (`HopConfig`, sections 3.4.2 and 5.4.2; the
shipped in-place and directional values are `config`'s defaults) and the directional foot
placement (`RaibertConfig`, eqs 5.54-5.60). No ROS.

Same conventions as `nabi_control.core.config` (which re-exports these): frozen dataclasses
validated on construction, SI units in the names, stances as (x_m, z_m) of the front foot in H.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from nabi_model.config_schema import param

from nabi_control.core.validation import Stance, Validated, check_gain3, check_number, check_stance


@dataclass(frozen=True)
class HopConfig(Validated):
    """One pronking gait (section 3.4.2, Fig 3.8; section 5.4.2): stance, gains, events.

    nominal_stance: (x_m, z_m) of the front foot in H, the leg-spring rest length ("nom" of Fig
    3.8; eqs 5.52-5.53); None = the "pronk" keyframe's feet (the lowered, spread stance).
    thrust_extension_m: Delta L (Delta z_ext of eq 5.57): the extended ("ext") setpoint is the
    nominal one lowered by this much.
    kp/kd_flight: eqs 3.4-3.5 in flight (only they act, Fig 3.8); kp/kd_stance: the soft leg
    spring of stance that lets the body sink to the nadir; kp/kd_thrust: the thrust spring
    (x, y, z gains; y holds the hip yaw posture, see VirtualRobot.ee_pd).
    kp/kd_pitch: eq 3.6 in stance and thrust; kp/kd_roll: eq 3.7 in stance and thrust, beyond
    roll_threshold_rad (the roll term is off by default: on the ground a sideways push tips the
    hopping robot, it does not right it; in-place pronking damps the roll rate, see
    _default_pronk), the sideways force capped at max_roll_force_n.
    Flight attitude, through the legs' reaction (the legs are 20 % of the mass):
      k/kd_roll_flight: both feet swing sideways (hip yaw) by k (roll - roll_ref) + kd roll
        rate, at most max_dy_m, which turns the body back toward level about x before the
        capsule feet land; roll_ref is the IMU's roll while the capsules stand on the ground
        (stance and thrust), low-passed with roll_reference_time_constant_s: the body is levelled
        to the ground it last stood on, so the slow error of the IMU's attitude filter
        (VN-100, ~0.5 deg) does not tip every landing onto one end of the capsules;
      kp/kd_pitch_flight: the feet move up and down in opposite senses by kp pitch + kd pitch
        rate (at most max_dz_pitch_flight_m), which slows the pitching that the foot placement
        swing causes (section 5.4.1).
    lateral_recenter_s: on the ground, the sideways offset the feet landed with fades to zero
      linearly over this time (slow: a quick slide over the narrow feet tips the robot).
    Events, all from joint angle, rate and torque through the leg kinematics (Fig 3.9):
      touchdown  in flight after min_flight_s and once the legs have settled at the nominal
                 setpoint, per leg when the foot is pushed up off its setpoint by
                 td_compression_m, or moves up at td_velocity_m_s, or the knee torque jumps past
                 td_torque_nm; the event fires when both legs are down (or td_late_window_s
                 after the first), or after flight_timeout_s. The legs count as settled when
                 each foot is within td_arm_share of td_compression_m of its setpoint and moves
                 slower than td_arm_share of td_velocity_m_s, or td_arm_timeout_flights times
                 min_flight_s into the flight.
      nadir      in stance after min_stance_s, when the legs stop shortening (mean compression
                 rate <= nadir_velocity_m_s) and the body is not rocking on the edges of its
                 feet (|roll rate| <= thrust_max_roll_rate_rad_s), or after stance_timeout_s.
      liftoff    in thrust when the legs reach the extended setpoint within
                 liftoff_tolerance_m (eq 5.57's "the legs have reached the new setpoint"), or
                 after thrust_timeout_s.
    max_leg_reach_m: the height setpoint never asks a leg to reach farther from its hip.
    Turning (issue 15, beyond the dissertation; the derivation is in nabi_control's README,
    "Turning while pronking"): the hip yaw joints move the feet sideways in opposite senses,
    front foot by +delta and back foot by -delta (the feet's line turns by ~2 delta / L against
    the body, L the feet's distance apart). On the ground the planted feet sweep delta at a
    constant rate, delta_dot = -omega_s L / 2, which turns the body at omega_s; in flight a
    cubic curve brings them back for the next landing, starting and ending at the ground
    phase's rate, so the body carries its yaw rate through the flight and the feet land without
    yaw slip.
      turn_efficiency: the first guess of the yaw rate planned over the ground phase's
        (omega_s = g omega_p, g starting at 1 / turn_efficiency; the legs' return in flight turns
        the body back).
      k_turn_gain, max_turn_gain: at each touchdown g grows by k_turn_gain (omega_p -
        omega_hop) / omega_p, omega_hop the yaw turned over the hop (the gyro's yaw rate
        integrated) per its period, within [1, max_turn_gain].
      turn_ramp_s: the ground phase's sweep rate goes from the landing's to the planned one over
        this time.
      max_yaw_accel_rad_s2: the planned yaw rate omega_p follows the command within this.
      min_adapt_yaw_rate_rad_s: g adapts only on hops planned for at least this yaw rate (the
        shortfall's ratio is noise below it).
      stop_return_min_s: a stop asked for late in a turning flight brings the feet back square
        over what is left of the planned flight, but never faster than over this.
      turn_landing_share: the feet land this share of the stroke out (and lift off the rest of
        it out the other side): landing square keeps the touchdown's impact from rolling the
        body (with the feet apart sideways, the front and back feet's unequal impacts make a
        roll moment as well as a pitch one), and 0 would halve the reach of the hip yaw.
      max_turn_dy_m: at most this either side; the flight's roll levelling (the same hip yaw
        joints) has priority: delta gives way so that |dy_roll| + |delta| stays within the hip
        yaw's reach, d sin(TURN_HIP_YAW_LIMIT_RAD), d the foot's distance from its hip.
      turn_roll_compensation: on the ground an equal sideways force on both feet cancels the
        roll moment the pitch law's unequal vertical forces make with the feet apart sideways
        (HopState._cancel_roll_of_spread).
      kd_turn_stance_x/y_n_s_per_m, max_turn_stance_force_n: while turning is on, in stance
        and thrust each foot adds the ground force kd (v - v_d) / 2 (at most the cap), v the
        base's velocity over the ground from the planted legs: a sideways push damped as it
        builds up (the body cannot slide over its planted feet, so an unbalanced sideways force
        rolls the whole robot over its narrow feet; nabi_control's README).
    """
    _prefix = "hop"
    nominal_stance: Stance | None = param(None,
                                          "leg-spring rest stance (x_m, z_m) of the front foot in "
                                          "H (Fig 3.8 'nom'), x in (0, 0.7], z in [-0.8, -0.1]; "
                                          "[0, 0]: the 'pronk' keyframe's", "m", none=(0.0, 0.0),
                                          length=2)
    thrust_extension_m: float = param(0.10,
                                      "Delta L: the thrust setpoint lies this far below the "
                                      "nominal one (eq 5.57)", "m", (0.0, 0.25), tunable=True)
    kp_flight_n_per_m: tuple = param((1500.0, 1500.0, 1500.0),
                                     "end-effector stiffness x, y, z in flight", "N/m",
                                     (0.0, math.inf), tunable=True)
    kd_flight_n_s_per_m: tuple = param((40.0, 20.0, 40.0), "end-effector damping x, y, z in flight",
                                       "N s/m", (0.0, math.inf), tunable=True)
    kp_stance_n_per_m: tuple = param((800.0, 3000.0, 1500.0), "leg spring x, y, z of stance", "N/m",
                                     (0.0, math.inf), tunable=True)
    kd_stance_n_s_per_m: tuple = param((60.0, 150.0, 60.0), "leg damping x, y, z of stance",
                                       "N s/m", (0.0, math.inf), tunable=True)
    kp_thrust_n_per_m: tuple = param((800.0, 3000.0, 1500.0), "thrust spring x, y, z", "N/m",
                                     (0.0, math.inf), tunable=True)
    kd_thrust_n_s_per_m: tuple = param((60.0, 150.0, 60.0), "thrust damping x, y, z", "N s/m",
                                       (0.0, math.inf), tunable=True)
    kp_pitch_n_per_rad: float = param(600.0, "pitch stiffness in stance and thrust (eq 3.6)",
                                      "N/rad", (0.0, math.inf), tunable=True)
    kd_pitch_n_s_per_rad: float = param(100.0, "pitch damping in stance and thrust (eq 3.6)",
                                        "N s/rad", (0.0, math.inf), tunable=True)
    kp_roll_n_per_rad: float = param(0.0,
                                     "roll stiffness in stance and thrust beyond "
                                     "roll_threshold_rad (eq 3.7)", "N/rad", (0.0, math.inf),
                                     tunable=True)
    kd_roll_n_s_per_rad: float = param(0.0, "roll damping in stance and thrust (eq 3.7)", "N s/rad",
                                       (0.0, math.inf), tunable=True)
    roll_threshold_rad: float = param(math.radians(2.0),
                                      "roll beyond which the stance roll stiffness acts", "rad",
                                      (0.0, 0.5), tunable=True)
    max_roll_force_n: float = param(150.0,
                                    "largest sideways force of the roll terms in stance and "
                                    "thrust", "N", (0.0, 1000.0), tunable=True)
    k_roll_flight_m_per_rad: float = param(0.2,
                                           "flight: sideways foot swing per roll off the ground's "
                                           "reference", "m/rad", (-2.0, 2.0), tunable=True)
    kd_roll_flight_m_s_per_rad: float = param(0.1, "flight: sideways foot swing per roll rate",
                                              "m s/rad", (-1.0, 1.0), tunable=True)
    max_dy_m: float = param(0.035, "flight: largest sideways foot swing", "m", (0.0, 0.05),
                            tunable=True)
    roll_reference_time_constant_s: float = param(1.0,
                                                  "low-pass time constant of the roll reference on "
                                                  "the ground", "s", (0.001, 100.0), tunable=True)
    kp_pitch_flight_m_per_rad: float = param(0.0, "flight: opposite up-down foot offset per pitch",
                                             "m/rad", (-1.0, 1.0), tunable=True)
    kd_pitch_flight_m_s_per_rad: float = param(0.0,
                                               "flight: opposite up-down foot offset per pitch "
                                               "rate", "m s/rad", (-1.0, 1.0), tunable=True)
    max_dz_pitch_flight_m: float = param(0.04, "flight: largest up-down foot offset", "m",
                                         (0.0, 0.1), tunable=True)
    lateral_recenter_s: float = param(2.0,
                                      "on the ground the landing's sideways offset fades over this "
                                      "time", "s", (0.01, 100.0), tunable=True)
    min_flight_s: float = param(0.06, "no touchdown before this much flight", "s", (0.0, 1.0),
                                tunable=True)
    td_compression_m: float = param(0.02,
                                    "touchdown: the foot pushed up off its setpoint by this much",
                                    "m", (0.0, 0.2), lo_open=True, tunable=True)
    td_velocity_m_s: float = param(0.6, "touchdown: the foot moving up this fast", "m/s",
                                   (0.0, 10.0), lo_open=True, tunable=True)
    td_torque_nm: float = param(12.0, "touchdown: the knee torque jumping past this", "N m",
                                (0.0, math.inf), tunable=True)
    td_late_window_s: float = param(0.04,
                                    "touchdown: fires this long after the first leg is down even "
                                    "if the other is not", "s", (0.0, 1.0), tunable=True)
    td_arm_share: float = param(0.5,
                                "touchdown: detection arms once every foot is within this share "
                                "of td_compression_m and td_velocity_m_s", "", (0.0, 1.0),
                                lo_open=True, tunable=True)
    td_arm_timeout_flights: float = param(4.0,
                                          "touchdown: detection arms anyway this many "
                                          "min_flight_s into the flight", "", (1.0, 100.0),
                                          tunable=True)
    min_stance_s: float = param(0.02, "no nadir before this much stance", "s", (0.0, 1.0),
                                tunable=True)
    nadir_velocity_m_s: float = param(0.0,
                                      "nadir: the legs' mean compression rate at or below this",
                                      "m/s", (-1.0, 1.0), tunable=True)
    thrust_max_roll_rate_rad_s: float = param(0.2,
                                              "nadir: thrust waits until the roll rate is within "
                                              "this", "rad/s", (0.0, 10.0), tunable=True)
    stance_timeout_s: float = param(0.4, "nadir after this much stance at the latest", "s",
                                    (0.01, 5.0), tunable=True)
    liftoff_tolerance_m: float = param(0.01,
                                       "liftoff: the legs within this of the extended setpoint",
                                       "m", (0.0, 0.1), tunable=True)
    thrust_timeout_s: float = param(0.3, "liftoff after this much thrust at the latest", "s",
                                    (0.01, 5.0), tunable=True)
    flight_timeout_s: float = param(1.0, "touchdown after this much flight at the latest", "s",
                                    (0.01, 5.0), tunable=True)
    joint_damping_nm_s_per_rad: float = param(0.2,
                                              "viscous damping on every joint, on the actuators",
                                              "N m s/rad", (0.0, math.inf), tunable=True)
    max_leg_reach_m: float = param(0.69,
                                   "hip-to-foot distance the height setpoint never asks beyond",
                                   "m", (0.3, 0.699), tunable=True)
    turn_efficiency: float = param(0.7, "turning: first guess of the planned yaw rate's share "
                                   "the ground phase's turn keeps over a hop", "", (0.1, 1.0),
                                   tunable=True)
    k_turn_gain: float = param(0.3, "turning: adaptation of the gain to the hop's shortfall", "",
                               (0.0, 2.0), tunable=True)
    max_turn_gain: float = param(2.5, "turning: largest gain from the planned yaw rate to the "
                                 "ground phase's", "", (1.0, 10.0), tunable=True)
    turn_ramp_s: float = param(0.08, "turning: the ground phase's sweep rate reaches the planned "
                               "one over this", "s", (0.001, 0.5), tunable=True)
    max_yaw_accel_rad_s2: float = param(1.0, "turning: the planned yaw rate follows the command "
                                        "within this", "rad/s^2", (0.01, 20.0), tunable=True)
    min_adapt_yaw_rate_rad_s: float = param(0.05,
                                            "turning: the gain adapts only on hops planned for "
                                            "at least this yaw rate", "rad/s", (0.001, 3.0),
                                            tunable=True)
    stop_return_min_s: float = param(0.05,
                                     "turning: a stop late in a flight returns the feet square "
                                     "over at least this", "s", (0.001, 1.0), tunable=True)
    turn_roll_compensation: bool = param(True, "turning: cancel the roll moment of the pitch "
                                         "law's forces with the feet apart sideways",
                                         tunable=True)
    turn_landing_share: float = param(0.15, "turning: the feet land this share of the stroke out "
                                      "of the leg planes", "", (0.0, 1.0), tunable=True)
    max_turn_dy_m: float = param(0.07, "turning: largest sideways offset of each foot either "
                                 "side", "m", (0.0, 0.15), tunable=True)
    kd_turn_stance_x_n_s_per_m: float = param(300.0,
                                              "turning: fore-aft ground-force damping of the sweep "
                                              "in stance and thrust", "N s/m", (0.0, 5000.0),
                                              tunable=True)
    kd_turn_stance_y_n_s_per_m: float = param(1000.0,
                                              "turning: sideways ground-force damping of the sweep "
                                              "in stance and thrust", "N s/m", (0.0, 5000.0),
                                              tunable=True)
    max_turn_stance_force_n: float = param(15.0, "turning: largest damping force of each foot", "N",
                                           (0.0, 50.0), tunable=True)

    def _validate(self, p):
        check_stance(p, "nominal_stance", self.nominal_stance)
        check_number(p, "turn_efficiency", self.turn_efficiency, 0.1, 1.0)
        check_number(p, "k_turn_gain", self.k_turn_gain, 0.0, 2.0)
        check_number(p, "max_turn_gain", self.max_turn_gain, 1.0, 10.0)
        check_number(p, "turn_ramp_s", self.turn_ramp_s, 0.001, 0.5)
        check_number(p, "max_yaw_accel_rad_s2", self.max_yaw_accel_rad_s2, 0.01, 20.0)
        check_number(p, "min_adapt_yaw_rate_rad_s", self.min_adapt_yaw_rate_rad_s, 0.001, 3.0)
        check_number(p, "stop_return_min_s", self.stop_return_min_s, 0.001, 1.0)
        check_number(p, "turn_landing_share", self.turn_landing_share, 0.0, 1.0)
        check_number(p, "max_turn_dy_m", self.max_turn_dy_m, 0.0, 0.15)
        check_number(p, "kd_turn_stance_x_n_s_per_m", self.kd_turn_stance_x_n_s_per_m, 0.0, 5000.0)
        check_number(p, "kd_turn_stance_y_n_s_per_m", self.kd_turn_stance_y_n_s_per_m, 0.0, 5000.0)
        check_number(p, "max_turn_stance_force_n", self.max_turn_stance_force_n, 0.0, 50.0)
        check_number(p, "thrust_extension_m", self.thrust_extension_m, 0.0, 0.25)
        for key in ("kp_flight_n_per_m", "kd_flight_n_s_per_m", "kp_stance_n_per_m",
                    "kd_stance_n_s_per_m", "kp_thrust_n_per_m", "kd_thrust_n_s_per_m"):
            check_gain3(p, key, getattr(self, key))
        for key in ("kp_pitch_n_per_rad", "kd_pitch_n_s_per_rad", "kp_roll_n_per_rad",
                    "kd_roll_n_s_per_rad", "joint_damping_nm_s_per_rad", "td_torque_nm"):
            check_number(p, key, getattr(self, key), 0.0)
        for key in ("min_flight_s", "min_stance_s"):
            check_number(p, key, getattr(self, key), 0.0, 1.0)
        for key in ("stance_timeout_s", "thrust_timeout_s", "flight_timeout_s"):
            check_number(p, key, getattr(self, key), 0.01, 5.0)
        check_number(p, "td_compression_m", self.td_compression_m, 0.0, 0.2, lo_open=True)
        check_number(p, "td_velocity_m_s", self.td_velocity_m_s, 0.0, 10.0, lo_open=True)
        check_number(p, "nadir_velocity_m_s", self.nadir_velocity_m_s, -1.0, 1.0)
        check_number(p, "liftoff_tolerance_m", self.liftoff_tolerance_m, 0.0, 0.1)
        check_number(p, "max_leg_reach_m", self.max_leg_reach_m, 0.3, 0.699)
        check_number(p, "kp_pitch_flight_m_per_rad", self.kp_pitch_flight_m_per_rad, -1.0, 1.0)
        check_number(p, "kd_pitch_flight_m_s_per_rad", self.kd_pitch_flight_m_s_per_rad, -1.0, 1.0)
        check_number(p, "max_dz_pitch_flight_m", self.max_dz_pitch_flight_m, 0.0, 0.1)
        check_number(p, "k_roll_flight_m_per_rad", self.k_roll_flight_m_per_rad, -2.0, 2.0)
        check_number(p, "kd_roll_flight_m_s_per_rad", self.kd_roll_flight_m_s_per_rad, -1.0, 1.0)
        check_number(p, "max_dy_m", self.max_dy_m, 0.0, 0.05)
        check_number(p, "roll_threshold_rad", self.roll_threshold_rad, 0.0, 0.5)
        check_number(p, "max_roll_force_n", self.max_roll_force_n, 0.0, 1000.0)
        check_number(p, "td_late_window_s", self.td_late_window_s, 0.0, 1.0)
        check_number(p, "td_arm_share", self.td_arm_share, 0.0, 1.0, lo_open=True)
        check_number(p, "td_arm_timeout_flights", self.td_arm_timeout_flights, 1.0, 100.0)
        check_number(p, "roll_reference_time_constant_s", self.roll_reference_time_constant_s,
                     0.001, 100.0)
        check_number(p, "lateral_recenter_s", self.lateral_recenter_s, 0.01, 100.0)
        check_number(p, "thrust_max_roll_rate_rad_s", self.thrust_max_roll_rate_rad_s, 0.0, 10.0)


@dataclass(frozen=True)
class RaibertConfig(Validated):
    """The multi-leg Raibert foot placement of directional pronking, eqs 5.54-5.60.

    k_step/k_capt_thrust: eq 5.56 (s); k_step/k_capt_flight: eq 5.60 (s); max_dx_thrust_m and
    max_dx_flight_m: the sat() bounds, kept inside the leg's reach from the spread stance.
    pitch_extension_m: Delta z_pitch of eq 5.57, scaled by |v_d| / max_speed, on the leading leg.
    accel_limit_m_s2: the velocity command is slewed at this rate before it reaches the law.
    """
    _prefix = "raibert"
    k_step_thrust_s: float = param(0.0, "eq 5.56 k_step (thrust)", "s", (-1.0, 1.0), tunable=True)
    k_capt_thrust_s: float = param(0.0, "eq 5.56 k_capt (thrust)", "s", (-1.0, 1.0), tunable=True)
    k_step_flight_s: float = param(0.12, "eq 5.60 k_step (flight)", "s", (-1.0, 1.0), tunable=True)
    k_capt_flight_s: float = param(0.20, "eq 5.60 k_capt (flight)", "s", (-1.0, 1.0), tunable=True)
    max_dx_thrust_m: float = param(0.08, "sat() bound of the thrust foot placement", "m",
                                   (0.0, 0.3), tunable=True)
    max_dx_flight_m: float = param(0.08, "sat() bound of the flight foot placement", "m",
                                   (0.0, 0.3), tunable=True)
    pitch_extension_m: float = param(0.0,
                                     "Delta z_pitch of eq 5.57 at full speed, on the leading leg",
                                     "m", (-1.0, 1.0), tunable=True)
    accel_limit_m_s2: float = param(0.5, "slew rate of the velocity command", "m/s^2", (0.0, 20.0),
                                    lo_open=True, tunable=True)

    def _validate(self, p):
        for key in ("k_step_thrust_s", "k_capt_thrust_s", "k_step_flight_s", "k_capt_flight_s",
                    "pitch_extension_m"):
            check_number(p, key, getattr(self, key), -1.0, 1.0)
        check_number(p, "max_dx_thrust_m", self.max_dx_thrust_m, 0.0, 0.3)
        check_number(p, "max_dx_flight_m", self.max_dx_flight_m, 0.0, 0.3)
        check_number(p, "accel_limit_m_s2", self.accel_limit_m_s2, 0.0, 20.0, lo_open=True)

