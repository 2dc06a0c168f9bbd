"""Parameters of the walking gaits (dissertation section 5.3 and chapter 2). No ROS.

Same conventions as `nabi_control.core.config`: frozen dataclasses validated on construction,
SI units in the names, stances as (x_m, z_m) of the front foot in H (the back foot mirrors x).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from nabi_model.config_schema import param
from nabi_model.errors import ConfigError

from nabi_control.core.validation import Validated, check_gain3, check_number, check_stance


@dataclass(frozen=True)
class VcosConfig(Validated):
    """VCOS walking, eqs 5.6-5.51 (gait ``walk``).

    stance: nominal double-support stance (x_m, z_m) of the front foot in H; None = the
    balance stance. The cycle (Fig 5.3): from the nominal stance the leading leg (front when
    walking forward) steps out, widening the stance by the step length; from the wide stance
    the trailing leg steps in, narrowing it back. 0.15 m (0.30 m between the feet, half the
    balance stance's) lets the swing foot reach the wide stance with the body over its stance
    foot; z -0.66 m lowers the body 7 cm for reach; both found by search in
    benchmarks/bench_walk.py (a narrower stance loses the pitch authority of double support).
    Double support (eqs 5.6-5.12): end-effector PD kp/kd_ds_ee (eq 5.8) about where the feet
    landed, both setpoints shifted by the same Delta r_x toward the next stance foot (eq 5.11,
    which moves the body toward it), so far that the body's rest point would be
    ds_overshoot_m past where liftoff is due; gravity split (eq 5.9), pitch kp/kd_ds_pitch
    (eq 5.10). Liftoff (eq 5.12) after at least min_double_support_s, once the body is within
    liftoff_distance_m of the next stance foot while moving toward it, "the body" being its
    capture point (position + velocity / omega, omega = sqrt(g / height), the inverted
    pendulum on the stance foot). ds_timeout_s bounds the phase (then the walk finishes).
    Single support (eqs 5.13-5.49): task PD gains on body height (kp/kd_z, 1/s^2, 1/s), body
    pitch (kp/kd_pitch) and the swing foot in B (kp/kd_swing, x and z) around the cycloid of
    step length and step_height_m over single_support_s (eqs 5.47-5.49).
    Step length: |cmd_vel| * step_period_s, at most max_step_length_m; the body covers one
    step length per widen-narrow pair of steps, which takes about 1.6 s, so with
    step_period_s = 1.6 the mean speed follows the command (0.047, 0.091, 0.107 m/s at 0.05,
    0.1, 0.12 m/s) up to about max_step_length_m / 1.6 s, and saturates above. Below
    min_speed_m_s the walk finishes its step, steps back to the balance stance and stands.
    Touchdown (eq 5.50): the swing foot off its reference by more than touchdown_deviation_m
    once touchdown_arm_fraction of the cycloid has passed (the foot is on its way down);
    timeout (eq 5.51) at single_support_s. touchdown_depth_m: the cycloid ends this far below
    where the swing foot lifted off, so it is pressed onto the ground at the end.
    kp/kd_yaw: joint impedance holding the hip yaw joints at zero (planar walking; with the
    turning on, at their landing angles in double support and along the swing's turn).
    Turning (with "walk" in GaitControllerConfig.turning_gaits, the default;
    `nabi_control.core.vcos`, "Turning"): the yaw rate followed is at most max_yaw_rate_rad_s
    (what the steps turn: 0.15 rad/s in place); steps go on while
    |cmd_vel.angular.z| >= min_yaw_rate_rad_s or the commanded heading is more
    than heading_tolerance_rad from the stance leg's (the commanded heading stays within
    max_heading_lead_rad of it); each step turns the new stance leg's heading by at most
    max_turn_step_rad, the hip yaw joints within +/-max_turn_hip_yaw_rad; the stance's sweep
    takes turn_stance_fraction of single_support_s (joint impedance kp/kd_turn_stance plus the
    feed-forward that turns the body), limited so that the planted foot is asked for at most
    max_turn_foot_torque_nm of torsion; the swing leg reaches its landing angle in
    turn_swing_fraction of single_support_s. 0.1 rad/s is followed in place and along an arc;
    at 0.15 rad/s in place the steps turn slightly less than asked (docs/BENCHMARKS.md,
    "Turning").
    """
    _prefix = "walk"
    stance: tuple | None = param((0.15, -0.66),
                                 "nominal double-support stance (x_m, z_m) of the front foot in H, "
                                 "x in (0, 0.7], z in [-0.8, -0.1]; [0, 0]: the balance stance",
                                 "m", none=(0.0, 0.0), length=2)
    kp_ds_ee_n_per_m: tuple = param((50.0, 3000.0, 2500.0),
                                    "double support: end-effector stiffness x, y, z (eq 5.8)",
                                    "N/m", (0.0, math.inf), tunable=True)
    kd_ds_ee_n_s_per_m: tuple = param((30.0, 230.0, 80.0),
                                      "double support: end-effector damping x, y, z (eq 5.8)",
                                      "N s/m", (0.0, math.inf), tunable=True)
    kp_ds_pitch_n_per_rad: float = param(1500.0, "double support: pitch stiffness (eq 5.10)",
                                         "N/rad", (0.0, math.inf), tunable=True)
    kd_ds_pitch_n_s_per_rad: float = param(100.0, "double support: pitch damping (eq 5.10)",
                                           "N s/rad", (0.0, math.inf), tunable=True)
    ds_overshoot_m: float = param(0.10,
                                  "double support: the body's rest point this far past where "
                                  "liftoff is due (eq 5.11)", "m", (0.0, 0.3), tunable=True)
    liftoff_distance_m: float = param(0.03,
                                      "liftoff once the capture point is this close to the next "
                                      "stance foot (eq 5.12)", "m", (0.0, 0.3), tunable=True)
    min_double_support_s: float = param(0.05, "no liftoff before this much double support", "s",
                                        (0.0, 1.0), tunable=True)
    ds_timeout_s: float = param(2.0, "double support at most this long (then the walk finishes)",
                                "s", (0.0, 10.0), lo_open=True, tunable=True)
    kp_z_s2: float = param(200.0, "single support: body height stiffness", "1/s^2", (0.0, math.inf),
                           tunable=True)
    kd_z_s: float = param(30.0, "single support: body height damping", "1/s", (0.0, math.inf),
                          tunable=True)
    kp_pitch_s2: float = param(200.0, "single support: body pitch stiffness", "1/s^2",
                               (0.0, math.inf), tunable=True)
    kd_pitch_s: float = param(30.0, "single support: body pitch damping", "1/s", (0.0, math.inf),
                              tunable=True)
    kp_swing_s2: tuple = param((400.0, 0.0, 400.0),
                               "single support: swing foot stiffness x, y, z in B", "1/s^2",
                               (0.0, math.inf), tunable=True)
    kd_swing_s: tuple = param((40.0, 0.0, 40.0), "single support: swing foot damping x, y, z in B",
                              "1/s", (0.0, math.inf), tunable=True)
    step_height_m: float = param(0.05, "height of the swing cycloid (eqs 5.47-5.49)", "m",
                                 (0.0, 0.2), lo_open=True, tunable=True)
    single_support_s: float = param(0.4, "duration of the swing cycloid", "s", (0.05, 2.0),
                                    tunable=True)
    step_period_s: float = param(1.6, "step length = |cmd_vel| x this", "s", (0.1, 5.0),
                                 tunable=True)
    max_step_length_m: float = param(0.20, "longest step", "m", (0.0, 0.3), tunable=True)
    min_speed_m_s: float = param(0.02, "below this speed the walk finishes its step and stands",
                                 "m/s", (0.0, 0.5), tunable=True)
    touchdown_deviation_m: float = param(0.02,
                                         "touchdown: the swing foot this far off its reference (eq "
                                         "5.50)", "m", (0.0, 0.2), lo_open=True, tunable=True)
    touchdown_arm_fraction: float = param(0.5,
                                          "touchdown armed once this share of the cycloid has "
                                          "passed", "", (0.0, 1.0), tunable=True)
    touchdown_depth_m: float = param(0.01,
                                     "the cycloid ends this far below where the swing foot lifted "
                                     "off", "m", (0.0, 0.05), tunable=True)
    kp_yaw_nm_per_rad: float = param(20.0, "hip yaw joint stiffness", "N m/rad", (0.0, math.inf),
                                     tunable=True)
    kd_yaw_nm_s_per_rad: float = param(0.5, "hip yaw joint damping", "N m s/rad", (0.0, math.inf),
                                       tunable=True)
    joint_damping_nm_s_per_rad: float = param(0.3, "viscous damping on every joint", "N m s/rad",
                                              (0.0, math.inf), tunable=True)
    max_yaw_rate_rad_s: float = param(0.15, "turning: the largest yaw rate the walk follows",
                                      "rad/s", (0.0, 1.0), tunable=True)
    min_yaw_rate_rad_s: float = param(0.02,
                                      "turning: steps go on while the yaw command is at least this",
                                      "rad/s", (0.0, 1.0), tunable=True)
    heading_tolerance_rad: float = param(0.03,
                                         "turning: steps go on while the heading is further than "
                                         "this off", "rad", (0.0, 0.5), lo_open=True, tunable=True)
    max_heading_lead_rad: float = param(0.3,
                                        "turning: the commanded heading leads the stance leg's by "
                                        "at most this", "rad", (0.0, 3.2), tunable=True)
    max_turn_step_rad: float = param(0.12, "turning: largest heading change of one step", "rad",
                                     (0.0, 0.4), tunable=True)
    max_turn_hip_yaw_rad: float = param(0.3, "turning: hip yaw joints within +/- this", "rad",
                                        (0.0, 0.45), tunable=True)
    turn_stance_fraction: float = param(0.8,
                                        "turning: the stance's sweep takes this share of "
                                        "single_support_s", "", (0.1, 1.0), tunable=True)
    turn_swing_fraction: float = param(0.7,
                                       "turning: the swing leg reaches its landing angle in this "
                                       "share of single_support_s", "", (0.1, 1.0), tunable=True)
    kp_turn_stance_nm_per_rad: float = param(40.0, "turning: stance hip yaw stiffness of the sweep",
                                             "N m/rad", (0.0, math.inf), tunable=True)
    kd_turn_stance_nm_s_per_rad: float = param(3.0, "turning: stance hip yaw damping of the sweep",
                                               "N m s/rad", (0.0, math.inf), tunable=True)
    max_turn_foot_torque_nm: float = param(2.0,
                                           "turning: largest torsion asked of the planted foot",
                                           "N m", (0.0, 10.0), tunable=True)

    def _validate(self, p):
        check_stance(p, "stance", self.stance)
        for key in ("kp_ds_ee_n_per_m", "kd_ds_ee_n_s_per_m", "kp_swing_s2", "kd_swing_s"):
            check_gain3(p, key, getattr(self, key))
        for key in ("kp_ds_pitch_n_per_rad", "kd_ds_pitch_n_s_per_rad", "kp_z_s2", "kd_z_s",
                    "kp_pitch_s2", "kd_pitch_s", "kp_yaw_nm_per_rad", "kd_yaw_nm_s_per_rad",
                    "joint_damping_nm_s_per_rad", "kp_turn_stance_nm_per_rad",
                    "kd_turn_stance_nm_s_per_rad"):
            check_number(p, key, getattr(self, key), 0.0)
        check_number(p, "max_yaw_rate_rad_s", self.max_yaw_rate_rad_s, 0.0, 1.0)
        check_number(p, "min_yaw_rate_rad_s", self.min_yaw_rate_rad_s, 0.0, 1.0)
        check_number(p, "heading_tolerance_rad", self.heading_tolerance_rad, 0.0, 0.5,
                     lo_open=True)
        check_number(p, "max_heading_lead_rad", self.max_heading_lead_rad, 0.0, 3.2)
        check_number(p, "max_turn_step_rad", self.max_turn_step_rad, 0.0, 0.4)
        check_number(p, "max_turn_hip_yaw_rad", self.max_turn_hip_yaw_rad, 0.0, 0.45)
        check_number(p, "max_turn_foot_torque_nm", self.max_turn_foot_torque_nm, 0.0, 10.0)
        for key in ("turn_stance_fraction", "turn_swing_fraction"):
            check_number(p, key, getattr(self, key), 0.1, 1.0)
        check_number(p, "ds_overshoot_m", self.ds_overshoot_m, 0.0, 0.3)
        check_number(p, "liftoff_distance_m", self.liftoff_distance_m, 0.0, 0.3)
        check_number(p, "min_double_support_s", self.min_double_support_s, 0.0, 1.0)
        check_number(p, "touchdown_depth_m", self.touchdown_depth_m, 0.0, 0.05)
        check_number(p, "ds_timeout_s", self.ds_timeout_s, 0.0, 10.0, lo_open=True)
        check_number(p, "step_height_m", self.step_height_m, 0.0, 0.2, lo_open=True)
        check_number(p, "single_support_s", self.single_support_s, 0.05, 2.0)
        check_number(p, "step_period_s", self.step_period_s, 0.1, 5.0)
        check_number(p, "max_step_length_m", self.max_step_length_m, 0.0, 0.3)
        check_number(p, "min_speed_m_s", self.min_speed_m_s, 0.0, 0.5)
        check_number(p, "touchdown_deviation_m", self.touchdown_deviation_m, 0.0, 0.2,
                     lo_open=True)
        check_number(p, "touchdown_arm_fraction", self.touchdown_arm_fraction, 0.0, 1.0)


@dataclass(frozen=True)
class DualImpedanceConfig(Validated):
    """Dual-impedance walking, eqs 5.1-5.5 (gait ``walk_dual_impedance``). Experimental: the
    dissertation reports that it never walked on NABi-2 (section 5.3.1).

    Each leg is a virtual spring-damper from its hip to its foot in B (eq 5.1), the nominal leg
    vector l0 of length l0 and angle gamma from B's -z axis toward +x (eq 5.2), embedded through
    the foot Jacobian (eq 5.3). kp/kd_leg: the spring and damper, diagonal (x, y, z) in B (y holds
    the foot in the leg plane); kp/kd_swing: the same for the swing leg. A stance leg's angle
    setpoint is its own measured angle (a radial spring: the leg pivots freely about its foot,
    the SLIP of Fig 5.1); gravity_feedforward: fraction of the stance leg's share of m g pushed
    along the leg on top of the spring (0 = the pure spring of eq 5.1).
    l0_minus_m: the nominal length l0-; delta_l_m: the impulse extension, l0+ = l0- + Delta l;
    extend_tolerance_m: the extension counts as reached this close to l0+; extend_timeout_s.
    Swing: the leg retracts by step_height_m below l0- on a half sine and swings to the
    touchdown angle over swing_duration_s, then reaches down to l0- + touchdown_reach_m.
    Touchdown angle (eq 5.4): gamma_TD = gamma*(v) + k_gamma (v - v_d) about the standing
    stance's leg angle (mirrored per leg), gamma*(v) = asin(v neutral_stance_s / (2 l0-)) (the
    Raibert neutral point), clamped to +/-max_gamma_offset_rad about the stance angle.
    Touchdown detection (joint measurements only): past touchdown_arm_fraction of the swing,
    the leg shorter than its setpoint by td_compression_m while lengthening slower than
    td_length_rate_m_s (the ground stopped it), or after swing_timeout_s.
    Pitch (eq 5.5): tau = kp_pitch (phi - 0) + kd_pitch phi_dot at the stance leg's hip pitch
    joint (the reaction on the body is -tau). settle_s: double support at l0- before the first
    impulse. joint_damping_nm_s_per_rad: viscous damping added on every joint.
    """
    _prefix = "walk_dual_impedance"
    l0_minus_m: float = param(0.665, "nominal leg length l0-", "m", (0.3, 0.69), tunable=True)
    delta_l_m: float = param(0.03, "impulse extension: l0+ = l0- + this (l0+ at most 0.699 m)", "m",
                             (0.0, 0.2), lo_open=True, tunable=True)
    kp_leg_n_per_m: tuple = param((2500.0, 3000.0, 4000.0), "leg spring x, y, z in B (eq 5.1)",
                                  "N/m", (0.0, math.inf), tunable=True)
    kd_leg_n_s_per_m: tuple = param((60.0, 60.0, 100.0), "leg damper x, y, z in B (eq 5.1)",
                                    "N s/m", (0.0, math.inf), tunable=True)
    kp_swing_n_per_m: tuple = param((3000.0, 3000.0, 3000.0), "swing leg spring x, y, z", "N/m",
                                    (0.0, math.inf), tunable=True)
    kd_swing_n_s_per_m: tuple = param((40.0, 60.0, 40.0), "swing leg damper x, y, z", "N s/m",
                                      (0.0, math.inf), tunable=True)
    gravity_feedforward: float = param(0.0, "share of the stance leg's weight pushed along the leg",
                                       "", (0.0, 1.5), tunable=True)
    extend_tolerance_m: float = param(0.005, "the extension counts as reached this close to l0+",
                                      "m", (0.0, 0.1), tunable=True)
    extend_timeout_s: float = param(0.25, "extension at most this long", "s", (0.0, 5.0),
                                    lo_open=True, tunable=True)
    step_height_m: float = param(0.05, "swing retraction below l0-", "m", (0.0, 0.2), tunable=True)
    swing_duration_s: float = param(0.35, "swing to the touchdown angle", "s", (0.0, 5.0),
                                    lo_open=True, tunable=True)
    touchdown_reach_m: float = param(0.02, "the swing leg reaches down to l0- + this", "m",
                                     (0.0, 0.1), tunable=True)
    touchdown_arm_fraction: float = param(0.6, "touchdown armed past this share of the swing", "",
                                          (0.0, 1.0), tunable=True)
    td_compression_m: float = param(0.01, "touchdown: the leg this much shorter than its setpoint",
                                    "m", (0.0, 0.1), lo_open=True, tunable=True)
    td_length_rate_m_s: float = param(0.05, "touchdown: ... while lengthening slower than this",
                                      "m/s", (-1.0, 1.0), tunable=True)
    swing_timeout_s: float = param(0.8,
                                   "touchdown after this much swing at the latest (at least "
                                   "swing_duration_s)", "s", (0.0, 5.0), lo_open=True, tunable=True)
    neutral_stance_s: float = param(0.4, "stance time of the Raibert neutral point (eq 5.4)", "s",
                                    (0.0, 5.0), lo_open=True, tunable=True)
    k_gamma_rad_s_per_m: float = param(0.15, "touchdown angle per velocity error (eq 5.4)",
                                       "rad s/m", (-2.0, 2.0), tunable=True)
    max_gamma_offset_rad: float = param(0.3, "touchdown angle within +/- this of the stance angle",
                                        "rad", (0.0, 0.8), tunable=True)
    kp_pitch_nm_per_rad: float = param(200.0, "pitch stiffness at the stance hip (eq 5.5)",
                                       "N m/rad", (0.0, math.inf), tunable=True)
    kd_pitch_nm_s_per_rad: float = param(15.0, "pitch damping at the stance hip (eq 5.5)",
                                         "N m s/rad", (0.0, math.inf), tunable=True)
    settle_s: float = param(0.3, "double support at l0- before the first impulse", "s", (0.0, 5.0),
                            tunable=True)
    joint_damping_nm_s_per_rad: float = param(0.3, "viscous damping on every joint", "N m s/rad",
                                              (0.0, math.inf), tunable=True)

    def _validate(self, p):
        for key in ("kp_leg_n_per_m", "kd_leg_n_s_per_m", "kp_swing_n_per_m",
                    "kd_swing_n_s_per_m"):
            check_gain3(p, key, getattr(self, key))
        check_number(p, "l0_minus_m", self.l0_minus_m, 0.3, 0.69)
        check_number(p, "delta_l_m", self.delta_l_m, 0.0, 0.2, lo_open=True)
        if self.l0_minus_m + self.delta_l_m > 0.699:
            raise ConfigError(f"{p}.delta_l_m",
                              f"l0+ = l0_minus_m + delta_l_m must stay inside the leg's 0.70 m "
                              f"reach, got {self.l0_minus_m + self.delta_l_m!r}")
        check_number(p, "gravity_feedforward", self.gravity_feedforward, 0.0, 1.5)
        check_number(p, "extend_tolerance_m", self.extend_tolerance_m, 0.0, 0.1)
        check_number(p, "step_height_m", self.step_height_m, 0.0, 0.2)
        check_number(p, "touchdown_reach_m", self.touchdown_reach_m, 0.0, 0.1)
        check_number(p, "touchdown_arm_fraction", self.touchdown_arm_fraction, 0.0, 1.0)
        check_number(p, "td_compression_m", self.td_compression_m, 0.0, 0.1, lo_open=True)
        check_number(p, "td_length_rate_m_s", self.td_length_rate_m_s, -1.0, 1.0)
        for key in ("extend_timeout_s", "swing_duration_s", "swing_timeout_s",
                    "neutral_stance_s"):
            check_number(p, key, getattr(self, key), 0.0, 5.0, lo_open=True)
        if self.swing_timeout_s < self.swing_duration_s:
            raise ConfigError(f"{p}.swing_timeout_s",
                              f"must be at least swing_duration_s ({self.swing_duration_s}), "
                              f"got {self.swing_timeout_s!r}")
        check_number(p, "k_gamma_rad_s_per_m", self.k_gamma_rad_s_per_m, -2.0, 2.0)
        check_number(p, "max_gamma_offset_rad", self.max_gamma_offset_rad, 0.0, 0.8)
        for key in ("kp_pitch_nm_per_rad", "kd_pitch_nm_s_per_rad", "joint_damping_nm_s_per_rad"):
            check_number(p, key, getattr(self, key), 0.0)
        check_number(p, "settle_s", self.settle_s, 0.0, 5.0)


@dataclass(frozen=True)
class WalkZmpConfig(Validated):
    """The NABi-1 ZMP preview gait played back in position mode (gait ``walk_zmp``).

    Experimental. The cart-table preview planner of chapter 2 (`zmp_preview`, eqs 2.1-2.16)
    plans the centre of mass over a footstep plan; the trajectory is played back open loop
    through inverse kinematics and stiff joint servos, as NABi-1 did.
    The walk happens at body height -stance_z_m above the foot centres; lower_s: the min-jerk
    move from the standing stance down to it. In single support the support foot is under the
    centre of mass, 0.15 m inboard of its own hip whatever the stance: the straighter that leg,
    the lower its knee torque (about 24 N m at the default height, 32 N m peak), so the walk is
    as high as the first step allows: from the standing stance the trailing foot steps in to
    the walking stance width_m (reaching 0.33 m from its hip), and the last step widens it back.
    Footsteps: then the front foot steps forward by L, then the back foot by L (a step-to gait:
    the feet are in one plane and cannot pass each other), L = |cmd_vel| * 2 (single_support_s
    + double_support_s), at most max_step_length_m; below
    min_speed_m_s no new steps are planned (the walk ends with both feet down). The swing foot
    follows a cycloid of step_height_m over single_support_s. zmp_inset_m: the single-support
    ZMP reference sits this far from the support foot toward the swing foot's side (0: on the
    foot, as chapter 2; > 0 plans the centre of mass to turn back before it reaches the point
    foot, toward the foot that lands next, instead of stopping on an unstable equilibrium).
    Planner: preview_dt_s (T of eqs 2.4-2.9), preview_horizon_s, q_e, r_jerk (eq 2.12),
    com_height_m (z_c; None = the walking body height plus com_offset_z_m, the legs' mass
    lowering the centre of mass below the base). leg_mass_fraction: the legs' share of the mass
    (model header: 20 %), each leg's taken at the midpoint of its hip and foot, so the body is
    placed to put the whole robot's centre of mass on the plan (0: the body is the cart).
    Servos: joint impedance kp_joint / kd_joint about the inverse-kinematics angles with their
    rate as the velocity goal (see `zmp_walk` on why not MODE_POSITION); the hip yaw joints
    held at zero with the same gains. The foot targets are played back in B for a level body
    (their shape with the feet on the ground is what holds the body's pitch).
    weight_feedforward: fraction of m g added as a foot force, split between the feet as the
    planned ZMP is (all on the support foot in single support), so the servos need not sag to
    carry the weight (0: pure position servos). hold_s: the plan's hold at its start and end.
    """
    _prefix = "walk_zmp"
    stance_z_m: float = param(-0.69, "walking body height: the feet this far below the base", "m",
                              (-0.72, -0.3))
    width_m: float = param(0.26, "walking stance width", "m", (0.1, 0.6))
    zmp_inset_m: float = param(0.065, "single-support ZMP reference this far toward the swing foot",
                               "m", (-0.1, 0.1))
    lower_s: float = param(1.0, "lowering to the walking height", "s", (0.0, 10.0), lo_open=True)
    single_support_s: float = param(0.25, "single support", "s", (0.05, 5.0))
    double_support_s: float = param(0.5, "double support", "s", (0.01, 5.0))
    max_step_length_m: float = param(0.1, "longest step", "m", (0.0, 0.3))
    min_speed_m_s: float = param(0.02, "no new steps below this speed", "m/s", (0.0, 0.5))
    step_height_m: float = param(0.04, "swing cycloid height", "m", (0.0, 0.2), lo_open=True)
    preview_dt_s: float = param(0.005, "preview controller period T (eqs 2.4-2.9)", "s",
                                (0.001, 0.05))
    preview_horizon_s: float = param(1.6, "preview horizon", "s", (0.05, 5.0))
    q_e: float = param(1.0, "ZMP error weight (eq 2.12)", "", (0.0, math.inf), lo_open=True)
    r_jerk: float = param(1e-6, "jerk weight (eq 2.12)", "", (0.0, math.inf), lo_open=True)
    com_height_m: float | None = param(None,
                                       "z_c of the planner (0: the walking height plus "
                                       "com_offset_z_m)", "m", (0.1, 1.0), none=0.0)
    com_offset_z_m: float = param(-0.06, "centre of mass below the base", "m", (-0.3, 0.3))
    leg_mass_fraction: float = param(0.2, "the legs' share of the mass", "", (0.0, 0.5))
    kp_joint_nm_per_rad: float = param(300.0, "joint servo stiffness", "N m/rad", (0.0, 500.0),
                                       lo_open=True)
    kd_joint_nm_s_per_rad: float = param(3.0, "joint servo damping", "N m s/rad", (0.0, 20.0))
    weight_feedforward: float = param(1.0, "share of m g added as a foot force", "", (0.0, 1.5))
    hold_s: float = param(0.3, "the plan's hold at its start and end", "s", (0.0, 5.0))
    def _validate(self, p):
        check_number(p, "stance_z_m", self.stance_z_m, -0.72, -0.3)
        check_number(p, "width_m", self.width_m, 0.1, 0.6)
        check_number(p, "zmp_inset_m", self.zmp_inset_m, -0.1, 0.1)
        check_number(p, "lower_s", self.lower_s, 0.0, 10.0, lo_open=True)
        check_number(p, "single_support_s", self.single_support_s, 0.05, 5.0)
        check_number(p, "double_support_s", self.double_support_s, 0.01, 5.0)
        check_number(p, "max_step_length_m", self.max_step_length_m, 0.0, 0.3)
        check_number(p, "min_speed_m_s", self.min_speed_m_s, 0.0, 0.5)
        check_number(p, "step_height_m", self.step_height_m, 0.0, 0.2, lo_open=True)
        check_number(p, "preview_dt_s", self.preview_dt_s, 0.001, 0.05)
        check_number(p, "preview_horizon_s", self.preview_horizon_s, 0.05, 5.0)
        check_number(p, "q_e", self.q_e, 0.0, lo_open=True)
        check_number(p, "r_jerk", self.r_jerk, 0.0, lo_open=True)
        if self.com_height_m is not None:
            check_number(p, "com_height_m", self.com_height_m, 0.1, 1.0)
        check_number(p, "com_offset_z_m", self.com_offset_z_m, -0.3, 0.3)
        check_number(p, "leg_mass_fraction", self.leg_mass_fraction, 0.0, 0.5)
        check_number(p, "kp_joint_nm_per_rad", self.kp_joint_nm_per_rad, 0.0, 500.0,
                     lo_open=True)
        check_number(p, "kd_joint_nm_s_per_rad", self.kd_joint_nm_s_per_rad, 0.0, 20.0)
        check_number(p, "hold_s", self.hold_s, 0.0, 5.0)
        check_number(p, "weight_feedforward", self.weight_feedforward, 0.0, 1.5)
