"""Parameters of the gait controller, one frozen dataclass per state, validated on construction.

Every value is SI and carries its unit in its name (STYLE.md 6). A wrong value raises
`nabi_model.errors.ConfigError` naming the dotted key (``"pronk.thrust_extension_m"``), so a YAML
file or a ROS parameter that is out of range is rejected loudly at start-up (STYLE.md 5, 9).

Stances are foot positions of one leg, the *front* one, in the heading frame H (origin at the base,
x forward along the body's heading, z up; section 3.4.1's inertial frame with the yaw removed):
``(x_m, z_m)``. The back leg mirrors it in x (eqs 5.52-5.53), so a stance is written once for both
legs (STYLE.md 8). ``None`` for a stance means "take it from the model's keyframe"
(`GaitControllerConfig` documents which).

Defaults are tuned for ``nabi2.xml`` (11 kg, femur = tibia = 0.35 m, BEAR 32 N m peak) in the
simulator; the closed-loop tests in ``test/`` and ``benchmarks/bench_control.py`` are the evidence.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from nabi_model.config_schema import param
from nabi_model.errors import ConfigError

from nabi_control.core.validation import Validated, check_gain3, check_number, check_stance
from nabi_control.core.walk_config import DualImpedanceConfig, VcosConfig, WalkZmpConfig

Stance = tuple  # (x_m, z_m) of the front foot in H; the back foot is (-x_m, z_m)


@dataclass(frozen=True)
class RobotConfig(Validated):
    """The virtual robot: torque limits used to saturate force commands (BEAR, Table 3.2).

    Commands are scaled per leg so that every joint stays inside its torque-speed line
    ``|tau| <= peak (1 - |qd| / max_speed)`` when motoring and ``|tau| <= peak`` when braking,
    which keeps the direction of the foot force (a per-joint clip would turn it).
    mass_kg: None takes the total mass from the model (eq 3.2's m, massless legs).
    lateral_spring_at_actuator: the lateral axis of every end-effector PD (the foot's offset from
    its leg plane, held by the hip yaw joint) runs as a hip yaw joint impedance on the actuator
    instead of a foot force from the host (VirtualRobot._lateral_at_hip_yaw): latency-free.
    flight_pd_at_actuator: the sagittal axes (x, z) of the flight's end-effector PD run as hip
    pitch and knee joint impedances on the actuators as well (VirtualRobot.ee_pd_at_actuator).
    max_joint_kp_nm_per_rad, max_joint_kd_nm_s_per_rad: the largest joint gains a command may
    carry (nabi_hw/config/hardware.yaml's max_kp/kd, which make_safe clips to in the bus managers
    and the simulator): the actuator-side PDs stay within them and keep the tick's torque exact
    through their goals.
    """
    _prefix = "robot"
    peak_torque_nm: float = param(32.0, "the BEAR's peak torque the force commands saturate at",
                                  "N m", (0.0, 100.0), lo_open=True)
    max_speed_rad_s: float = param(31.4, "joint speed at which the torque-speed line reaches zero",
                                   "rad/s", (0.0, 200.0), lo_open=True)
    torque_margin: float = param(0.97, "share of the torque-speed line a command may use", "",
                                 (0.1, 1.0))
    mass_kg: float | None = param(None, "total mass of eq 3.2 (0: the model's)", "kg", (0.0, 100.0),
                                  none=0.0)
    gravity_m_s2: float = param(9.81, "gravity", "m/s^2", (0.0, 20.0))
    lateral_spring_at_actuator: bool = param(True,
                                             "the lateral axis of every end-effector PD as a hip "
                                             "yaw joint impedance on the actuator")
    flight_pd_at_actuator: bool = param(True,
                                        "the flight's sagittal end-effector PD as joint impedances "
                                        "on the actuators")
    max_joint_kp_nm_per_rad: float = param(500.0,
                                           "largest joint stiffness a command may carry "
                                           "(hardware.yaml's max_kp)", "N m/rad", (0.0, 1e4),
                                           lo_open=True)
    max_joint_kd_nm_s_per_rad: float = param(20.0,
                                             "largest joint damping a command may carry "
                                             "(hardware.yaml's max_kd)", "N m s/rad", (0.0, 1e3),
                                             lo_open=True)

    def _validate(self, p):
        check_number(p, "peak_torque_nm", self.peak_torque_nm, 0.0, 100.0, lo_open=True)
        check_number(p, "max_speed_rad_s", self.max_speed_rad_s, 0.0, 200.0, lo_open=True)
        check_number(p, "torque_margin", self.torque_margin, 0.1, 1.0)
        if self.mass_kg is not None:
            check_number(p, "mass_kg", self.mass_kg, 0.0, 100.0, lo_open=True)
        check_number(p, "gravity_m_s2", self.gravity_m_s2, 0.0, 20.0)
        check_number(p, "max_joint_kp_nm_per_rad", self.max_joint_kp_nm_per_rad, 0.0, 1e4,
                     lo_open=True)
        check_number(p, "max_joint_kd_nm_s_per_rad", self.max_joint_kd_nm_s_per_rad, 0.0, 1e3,
                     lo_open=True)
        for key in ("lateral_spring_at_actuator", "flight_pd_at_actuator"):
            if not isinstance(getattr(self, key), bool):
                raise ConfigError(f"{p}.{key}", f"must be true or false, got {getattr(self, key)!r}")


@dataclass(frozen=True)
class BalanceConfig(Validated):
    """Double-support balance, eqs 3.2-3.9.

    stance: None = the "stand" keyframe's feet. kp/kd_ee: eq 3.4-3.5 diagonal gains (x, y, z).
    kp/kd_pitch: eq 3.6 (N/rad, N s/rad of the equal and opposite z force). kp/kd_roll: eq 3.7
    (N/rad, N s/rad of the sideways force), active beyond roll_threshold_rad (2 deg, section
    3.4.1), measured from that threshold, and capped at max_roll_force_n (the hip yaw stroke of
    +/-0.5 rad is only ~4 cm sideways at the stance). unknown_terrain: the z_avg pivot of section
    3.4.1. max_leg_reach_m: distance hip to foot centre the height setpoint never asks beyond
    (the leg is 0.70 m long; this keeps it off the straight-knee singularity on a slope).
    height_rate_m_s: how fast the height setpoint moves when the stance changes.

    The roll recovery step (part of the roll controller, beyond eq 3.7; states.RollRecoveryState):
    when the capture roll ``roll + roll_rate / omega_0`` (omega_0 = sqrt(g / h), h the base
    height over the feet; roll from the IMU's level reading, low-passed over
    recovery_roll_reference_time_constant_s while within roll_threshold_rad of it) passes
    recovery_capture_roll_rad with the roll growing, the sideways push can no longer stop the
    tip over the capsule ends. The feet are then unloaded (pulled up recovery_lift_m for
    recovery_unload_s under the gains recovery_kp/kd, N/m and N s/m, x y z) and, from
    recovery_swing_delay_s on (once clear), swung sideways by
    ``k_roll (roll - roll_ref) + kd_roll roll_rate`` (recovery_k_roll_m_per_rad,
    recovery_kd_roll_m_s_per_rad; at most recovery_step_m) with the hip yaw joints, whose
    reaction rolls the body back level before the capsules land; balance resumes and the
    offset fades to the leg planes over recovery_recenter_s. No new step within
    recovery_cooldown_s of a landing. roll_recovery False: the sideways push only.
    """
    _prefix = "balance"
    stance: Stance | None = param(None,
                                  "stance (x_m, z_m) of the front foot in H, x in (0, 0.7], z in "
                                  "[-0.8, -0.1]; [0, 0]: the 'stand' keyframe's", "m",
                                  none=(0.0, 0.0), length=2)
    kp_ee_n_per_m: tuple = param((600.0, 3000.0, 2500.0), "end-effector stiffness x, y, z (eq 3.4)",
                                 "N/m", (0.0, math.inf), tunable=True)
    kd_ee_n_s_per_m: tuple = param((60.0, 230.0, 80.0), "end-effector damping x, y, z (eq 3.5)",
                                   "N s/m", (0.0, math.inf), tunable=True)
    kp_pitch_n_per_rad: float = param(500.0, "pitch stiffness (eq 3.6)", "N/rad", (0.0, math.inf),
                                      tunable=True)
    kd_pitch_n_s_per_rad: float = param(30.0, "pitch damping (eq 3.6)", "N s/rad", (0.0, math.inf),
                                        tunable=True)
    kp_roll_n_per_rad: float = param(1000.0, "roll stiffness beyond roll_threshold_rad (eq 3.7)",
                                     "N/rad", (0.0, math.inf), tunable=True)
    kd_roll_n_s_per_rad: float = param(50.0, "roll damping (eq 3.7)", "N s/rad", (0.0, math.inf),
                                       tunable=True)
    roll_threshold_rad: float = param(math.radians(2.0),
                                      "roll beyond which the roll controller acts (2 deg)", "rad",
                                      (0.0, 0.5), tunable=True)
    max_roll_force_n: float = param(120.0, "largest sideways force of the roll controller", "N",
                                    (0.0, 1000.0), tunable=True)
    roll_controller: bool = param(True,
                                  "the roll controller of section 3.4.1 (eq 3.7 and the recovery "
                                  "step); false only for experiments like Fig 3.7b's push without "
                                  "it")
    unknown_terrain: bool = param(True, "the z_avg pivot of section 3.4.1")
    max_leg_reach_m: float = param(0.665,
                                   "hip-to-foot distance the height setpoint never asks beyond",
                                   "m", (0.2, 0.699), tunable=True)
    height_rate_m_s: float = param(0.25, "speed of the height setpoint when the stance changes",
                                   "m/s", (0.0, 5.0), lo_open=True, tunable=True)
    joint_damping_nm_s_per_rad: float = param(0.3, "viscous damping on every joint", "N m s/rad",
                                              (0.0, math.inf), tunable=True)
    roll_recovery: bool = param(True,
                                "the roll recovery step (states.RollRecoveryState); false: the "
                                "sideways push only")
    recovery_capture_roll_rad: float = param(0.07,
                                             "capture roll beyond which the recovery step starts",
                                             "rad", (0.0, 0.5), lo_open=True, tunable=True)
    recovery_step_m: float = param(0.04, "largest sideways step of the recovery", "m", (0.0, 0.08),
                                   tunable=True)
    recovery_lift_m: float = param(0.03, "how far the recovery unloads (lifts) the feet", "m",
                                   (0.0, 0.1), tunable=True)
    recovery_unload_s: float = param(0.09, "duration of the recovery's unloading", "s", (0.0, 0.5),
                                     lo_open=True, tunable=True)
    recovery_swing_delay_s: float = param(0.025,
                                          "delay of the sideways swing after the unloading starts "
                                          "(at most recovery_unload_s)", "s", (0.0, 0.5),
                                          tunable=True)
    recovery_k_roll_m_per_rad: float = param(3.0, "sideways swing per roll off the reference",
                                             "m/rad", (0.0, 10.0), tunable=True)
    recovery_kd_roll_m_s_per_rad: float = param(0.05, "sideways swing per roll rate", "m s/rad",
                                                (0.0, 1.0), tunable=True)
    recovery_kp_n_per_m: tuple = param((1500.0, 3000.0, 3000.0),
                                       "end-effector stiffness x, y, z during the recovery", "N/m",
                                       (0.0, math.inf), tunable=True)
    recovery_kd_n_s_per_m: tuple = param((40.0, 100.0, 60.0),
                                         "end-effector damping x, y, z during the recovery",
                                         "N s/m", (0.0, math.inf), tunable=True)
    recovery_recenter_s: float = param(0.7,
                                       "time over which the offset fades back to the leg planes",
                                       "s", (0.0, 20.0), lo_open=True, tunable=True)
    recovery_cooldown_s: float = param(0.3, "no new recovery step this soon after a landing", "s",
                                       (0.0, 5.0), tunable=True)
    recovery_roll_reference_time_constant_s: float = param(2.0,
                                                           "low-pass time constant of the level "
                                                           "roll reference", "s", (0.0, 60.0),
                                                           lo_open=True, tunable=True)

    def _validate(self, p):
        check_stance(p, "stance", self.stance)
        check_number(p, "recovery_capture_roll_rad", self.recovery_capture_roll_rad, 0.0, 0.5,
                     lo_open=True)
        check_number(p, "recovery_step_m", self.recovery_step_m, 0.0, 0.08)
        check_number(p, "recovery_lift_m", self.recovery_lift_m, 0.0, 0.1)
        check_number(p, "recovery_unload_s", self.recovery_unload_s, 0.0, 0.5, lo_open=True)
        check_number(p, "recovery_swing_delay_s", self.recovery_swing_delay_s, 0.0,
                     self.recovery_unload_s)
        check_number(p, "recovery_k_roll_m_per_rad", self.recovery_k_roll_m_per_rad, 0.0, 10.0)
        check_number(p, "recovery_kd_roll_m_s_per_rad", self.recovery_kd_roll_m_s_per_rad, 0.0,
                     1.0)
        check_gain3(p, "recovery_kp_n_per_m", self.recovery_kp_n_per_m)
        check_gain3(p, "recovery_kd_n_s_per_m", self.recovery_kd_n_s_per_m)
        check_number(p, "recovery_recenter_s", self.recovery_recenter_s, 0.0, 20.0, lo_open=True)
        check_number(p, "recovery_cooldown_s", self.recovery_cooldown_s, 0.0, 5.0)
        check_number(p, "recovery_roll_reference_time_constant_s",
                     self.recovery_roll_reference_time_constant_s, 0.0, 60.0, lo_open=True)
        check_gain3(p, "kp_ee_n_per_m", self.kp_ee_n_per_m)
        check_gain3(p, "kd_ee_n_s_per_m", self.kd_ee_n_s_per_m)
        for key in ("kp_pitch_n_per_rad", "kd_pitch_n_s_per_rad", "kp_roll_n_per_rad",
                    "kd_roll_n_s_per_rad", "joint_damping_nm_s_per_rad"):
            check_number(p, key, getattr(self, key), 0.0)
        check_number(p, "roll_threshold_rad", self.roll_threshold_rad, 0.0, 0.5)
        check_number(p, "max_roll_force_n", self.max_roll_force_n, 0.0, 1000.0)
        check_number(p, "max_leg_reach_m", self.max_leg_reach_m, 0.2, 0.699)
        check_number(p, "height_rate_m_s", self.height_rate_m_s, 0.0, 5.0, lo_open=True)


@dataclass(frozen=True)
class StandUpConfig(Validated):
    """Stand up from rest or a collapsed pose, and sit down (the reverse).

    fold_duration_s: joint-space move to the "rest" keyframe's joints with the body on the floor
    (skipped when already there within fold_tolerance_rad). rise_duration_s: feet moved in H from
    where they are to the balance stance, minimum-jerk, under task-space PD with the weight
    ramped in (eq 3.4 with a moving setpoint). kp/kd_joint: the fold's joint impedance.
    max_tilt_rad: refuse to stand up when lying beyond this roll or pitch.
    """
    _prefix = "stand_up"
    fold_duration_s: float = param(1.0, "joint-space fold to the 'rest' keyframe", "s",
                                   (0.05, 20.0), tunable=True)
    fold_tolerance_rad: float = param(0.25,
                                      "no fold when every joint is this close to the 'rest' "
                                      "keyframe", "rad", (0.0, 3.0), tunable=True)
    rise_duration_s: float = param(1.5, "rise of the feet to the balance stance (minimum jerk)",
                                   "s", (0.05, 20.0), tunable=True)
    sit_duration_s: float = param(1.5, "sitting down, the rise reversed", "s", (0.05, 20.0),
                                  tunable=True)
    kp_joint_nm_per_rad: float = param(40.0, "joint stiffness of the fold", "N m/rad",
                                       (0.0, math.inf), tunable=True)
    kd_joint_nm_s_per_rad: float = param(1.5, "joint damping of the fold", "N m s/rad",
                                         (0.0, math.inf), tunable=True)
    kp_ee_n_per_m: tuple = param((1500.0, 600.0, 3000.0),
                                 "end-effector stiffness x, y, z of the rise", "N/m",
                                 (0.0, math.inf), tunable=True)
    kd_ee_n_s_per_m: tuple = param((80.0, 30.0, 150.0), "end-effector damping x, y, z of the rise",
                                   "N s/m", (0.0, math.inf), tunable=True)
    kp_pitch_n_per_rad: float = param(300.0, "pitch stiffness of the rise (eq 3.6)", "N/rad",
                                      (0.0, math.inf), tunable=True)
    kd_pitch_n_s_per_rad: float = param(20.0, "pitch damping of the rise (eq 3.6)", "N s/rad",
                                        (0.0, math.inf), tunable=True)
    max_tilt_rad: float = param(0.6, "refuse to stand up lying beyond this roll or pitch", "rad",
                                (0.0, 1.5), tunable=True)

    def _validate(self, p):
        for key in ("fold_duration_s", "rise_duration_s", "sit_duration_s"):
            check_number(p, key, getattr(self, key), 0.05, 20.0)
        check_number(p, "fold_tolerance_rad", self.fold_tolerance_rad, 0.0, 3.0)
        for key in ("kp_joint_nm_per_rad", "kd_joint_nm_s_per_rad", "kp_pitch_n_per_rad",
                    "kd_pitch_n_s_per_rad"):
            check_number(p, key, getattr(self, key), 0.0)
        check_gain3(p, "kp_ee_n_per_m", self.kp_ee_n_per_m)
        check_gain3(p, "kd_ee_n_s_per_m", self.kd_ee_n_s_per_m)
        check_number(p, "max_tilt_rad", self.max_tilt_rad, 0.0, 1.5)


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
    _default_pronk).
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
                 td_torque_nm; the event fires when both legs are down (or 40 ms after the
                 first), or after flight_timeout_s.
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


@dataclass(frozen=True)
class FallConfig(Validated):
    """Fall detection (balance and pronking gaits): beyond these -> damping with the reason.

    min_base_height_m is the height of the base above the feet from leg kinematics (the mean foot
    z in H, negated), so it needs no estimator and works on a slope.

    max_imu_age_s: the attitude every gait balances on is the IMU's; once the newest IMU sample
    is older than this against the joint state being answered (both on the sensors' clock), on
    IMU_SILENT_TICKS ticks in a row, the controller damps ("IMU silent"), in every gait but
    passive. (A machine-wide hold-up that stops both streams is not a silence: the IMU comes
    back within a tick of the joints.)
    """
    _prefix = "fall"
    max_roll_rad: float = param(0.6, "damping beyond this roll", "rad", (0.05, 1.5), tunable=True)
    max_pitch_rad: float = param(0.7, "damping beyond this pitch", "rad", (0.05, 1.5), tunable=True)
    min_base_height_m: float = param(0.22, "damping below this base height over the feet", "m",
                                     (0.0, 0.7), tunable=True)
    max_imu_age_s: float = param(0.1,
                                 "damping (IMU silent) once the newest IMU sample is this much "
                                 "older than the joint state", "s", (0.005, 1.0), tunable=True)

    def _validate(self, p):
        check_number(p, "max_roll_rad", self.max_roll_rad, 0.05, 1.5)
        check_number(p, "max_pitch_rad", self.max_pitch_rad, 0.05, 1.5)
        check_number(p, "min_base_height_m", self.min_base_height_m, 0.0, 0.7)
        check_number(p, "max_imu_age_s", self.max_imu_age_s, 0.005, 1.0)


def _default_pronk() -> HopConfig:
    # In-place pronking (chapter 3) with the body lowered and the feet 0.19 m outboard of the
    # hips: a vertical foot force loads the hip over 0.19 m, so the legs push ~3x the weight
    # within 32 N m; closer in (the standing 0.09 m) they push more, but the hip yaw joints,
    # whose sideways swing levels the body in flight, lose leverage and the hops roll over.
    # The flight roll levelling's roll term is soft (k_roll_flight 0.05, not 0.2): its roll
    # term sees the VN-100's wandering attitude error (about 0.5 deg), which a stiffer term turns
    # into rolled landings, each one rocking the capsules and launching the next flight with a
    # roll rate of the opposite sign (a period-2 divergence over the hops). Thrust waits until
    # that rocking has died down to 0.1 rad/s. Measured: benchmarks/bench_control.py.
    # On the ground, the roll is damped (eq 3.7's rate term alone, no dead band, kd 30 N s/rad):
    # a rolled landing rocks the capsules with a roll rate of 0.1-0.25 rad/s, and undamped, with
    # the state a few ms old, that rocking carried the body over the capsule ends (session 8:
    # 500 Hz controller, 2-4 ms latency, 5 of 12 runs fell in 20 s before, 0 of 12 after; a
    # stiffer roll term or kd >= 80 fell more).
    # The flight's roll-rate term is small (kd_roll_flight 0.03 m per rad/s, not 0.1): the legs'
    # reaction makes it a loop as fast as the legs, and with the state 3-6 ms old (a 333-400 Hz
    # controller, as in HIL on two cores) it oscillated at ~45 Hz, the body's roll rate swinging
    # by +-0.5 rad/s through every flight, so each landing came down rolling at whatever rate the
    # swing had then. The joints are damped on the actuators at 0.5 N m s/rad (not 0.2) in every
    # phase, which the host's latency does not reach, and the thrust extends 0.13 m (not 0.12)
    # for the height that damping costs. Session 12, lockstep harness, 3 ms period / 3 ms
    # latency, 10 seeds x 20 s: 6 falls before, 0 after; hops 0.18 m instead of 0.20 m at 1 kHz.
    return HopConfig(nominal_stance=(0.34, -0.60), thrust_extension_m=0.13,
                     kp_pitch_flight_m_per_rad=0.1, kd_pitch_flight_m_s_per_rad=0.03,
                     k_roll_flight_m_per_rad=0.05, kd_roll_flight_m_s_per_rad=0.03,
                     thrust_max_roll_rate_rad_s=0.1, joint_damping_nm_s_per_rad=0.5,
                     kd_roll_n_s_per_rad=30.0, roll_threshold_rad=0.0)


def _default_jump() -> HopConfig:
    # Directional pronking (section 5.4) on the lowered, spread stance of the "pronk" keyframe.
    # Its turning (issue 15) reaches farther than in-place pronking's: the flight is short
    # (~0.17 s against ~0.3 s), so the legs' return gives back ~0.1 rad a hop, and the spread
    # feet stand farther from their hips (more stroke for the same hip yaw). With the in-place
    # reach (0.07 m, gain <= 2.5, landing at 0.15 of the stroke) it turned at 0.24-0.25 rad/s
    # for 0.5 asked at 0.3 m/s; with these 0.47-0.51 (core loop, seeds 0-1), hip yaw <= 0.40 rad.
    # The femur is near horizontal, so a vertical foot force loads the hip over a 0.34 m lever:
    # ~95 N a leg at 32 N m, not even 2x the weight together; the hops are therefore shallower.
    # The flight's roll-rate term and the joint damping as in-place pronking's (_default_pronk):
    # with the state 2-3 ms old the flight's roll rate swung by std 0.55-0.70 rad/s before, 0.02
    # after, the tracking within 0.02 m/s of +-0.4 m/s in both (session 12, harness).
    return HopConfig(nominal_stance=None, thrust_extension_m=0.05,
                     kd_roll_flight_m_s_per_rad=0.03, joint_damping_nm_s_per_rad=0.5,
                     kd_stance_n_s_per_m=(30.0, 150.0, 60.0),
                     kd_thrust_n_s_per_m=(30.0, 150.0, 60.0),
                     kp_pitch_flight_m_per_rad=0.2, kd_pitch_flight_m_s_per_rad=0.04,
                     max_turn_dy_m=0.12, max_turn_gain=4.0, turn_landing_share=0.3)


TURNABLE_GAITS = ("walk", "pronk", "jump")
"""The gaits that can follow cmd_vel.angular.z (GaitControllerConfig.turning_gaits)."""


@dataclass(frozen=True)
class GaitControllerConfig(Validated):
    """Everything the gait controller needs. Nested dataclasses; `from_dict` builds it from a
    (YAML-like) mapping of the same shape.

    control_period_s: the nominal tick (for rate-dependent filters only; the controller uses the
    measured time between ticks). max_forward/backward_speed_m_s, max_yaw_rate_rad_s: cmd_vel is
    clamped to these. turning_gaits: the gaits that follow the yaw rate (of "walk", "pronk",
    "jump"; the others hold it at zero; max_yaw_rate_rad_s 0 turns every one off). By default
    only the walk turns (at up to walk.max_yaw_rate_rad_s: in place and along arcs, every run
    so far without a fall); the pronking gaits follow +-0.5 rad/s through the graph but fell in
    0 to 4 of 5 turning sequences a batch (five batches, both clocks), and on the simulation core with
    the graph's IMU age in 5 of 6 runs (+-0.3 rad/s: none of 6), so they are an experiment to
    switch on (issue 15, open; docs/BENCHMARKS.md, "Turning").
    jump_transition_hops: hops over which the stance blends between the
    in-place and the directional pronking stance (the feet can only move apart in flight).
    """
    _prefix = ""
    control_period_s: float = param(0.001, "the nominal tick (rate-dependent filters only)", "s",
                                    (1e-4, 0.02))
    max_forward_speed_m_s: float = param(0.5, "cmd_vel.linear.x is clamped to this forward", "m/s",
                                         (0.0, 2.0), tunable=True)
    max_backward_speed_m_s: float = param(0.5, "cmd_vel.linear.x is clamped to this backward",
                                          "m/s", (0.0, 2.0), tunable=True)
    max_yaw_rate_rad_s: float = param(0.5,
                                      "cmd_vel.angular.z is clamped to this; 0 turns every gait's "
                                      "turning off", "rad/s", (0.0, 3.0), tunable=True)
    turning_gaits: tuple = param(("walk",),
                                 "the gaits that follow cmd_vel.angular.z with the hip yaw joints, "
                                 "comma-separated ('' none); the pronking gaits' turning is an "
                                 "experiment (issue 15)", choices=TURNABLE_GAITS)
    jump_transition_hops: int = param(4,
                                      "hops over which the stance blends from in-place to "
                                      "directional pronking", "", (1, 20))
    robot: RobotConfig = field(default_factory=RobotConfig)
    balance: BalanceConfig = field(default_factory=BalanceConfig)
    stand_up: StandUpConfig = field(default_factory=StandUpConfig)
    pronk: HopConfig = field(default_factory=_default_pronk)
    jump: HopConfig = field(default_factory=_default_jump)
    raibert: RaibertConfig = field(default_factory=RaibertConfig)
    fall: FallConfig = field(default_factory=FallConfig)
    walk: VcosConfig = field(default_factory=VcosConfig)
    walk_dual_impedance: DualImpedanceConfig = field(default_factory=DualImpedanceConfig)
    walk_zmp: WalkZmpConfig = field(default_factory=WalkZmpConfig)

    def turns(self, gait: str) -> bool:
        """Whether gait follows cmd_vel.angular.z (in turning_gaits, max_yaw_rate_rad_s above 0)."""
        return self.max_yaw_rate_rad_s > 0.0 and gait in self.turning_gaits

    def yaw_rate_limit_rad_s(self, gait: str) -> float:
        """The largest yaw rate gait follows: 0 unless it turns, the walk's own limit for the
        walk (what its steps turn), else max_yaw_rate_rad_s."""
        if not self.turns(gait):
            return 0.0
        if gait == "walk":
            return min(self.walk.max_yaw_rate_rad_s, self.max_yaw_rate_rad_s)
        return self.max_yaw_rate_rad_s

    def _validate(self, p):
        check_number(p, "control_period_s", self.control_period_s, 1e-4, 0.02)
        check_number(p, "max_forward_speed_m_s", self.max_forward_speed_m_s, 0.0, 2.0)
        check_number(p, "max_backward_speed_m_s", self.max_backward_speed_m_s, 0.0, 2.0)
        check_number(p, "max_yaw_rate_rad_s", self.max_yaw_rate_rad_s, 0.0, 3.0)
        if not isinstance(self.turning_gaits, tuple) or \
                not set(self.turning_gaits) <= set(TURNABLE_GAITS):
            raise ConfigError("turning_gaits", f"must be a tuple of gaits from {TURNABLE_GAITS}, "
                                               f"got {self.turning_gaits!r}")
        if not isinstance(self.jump_transition_hops, int) or not 1 <= self.jump_transition_hops <= 20:
            raise ConfigError("jump_transition_hops",
                              f"must be an integer in [1, 20], got {self.jump_transition_hops!r}")
        for key, cls in (("robot", RobotConfig), ("balance", BalanceConfig),
                         ("stand_up", StandUpConfig), ("pronk", HopConfig), ("jump", HopConfig),
                         ("raibert", RaibertConfig), ("fall", FallConfig), ("walk", VcosConfig),
                         ("walk_dual_impedance", DualImpedanceConfig),
                         ("walk_zmp", WalkZmpConfig)):
            value = getattr(self, key)
            if not isinstance(value, cls):
                raise ConfigError(key, f"must be a {cls.__name__}, got {type(value).__name__}")
            value._validate(key)  # re-run under the key it sits at, for the error's name

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "GaitControllerConfig":
        """Build from a nested mapping (e.g. a YAML file's ``ros__parameters``) laid out like the
        dataclasses; what it leaves out keeps its default. Unknown keys raise ConfigError; lists
        become tuples."""
        return _replace_from_dict(cls(), values, "")


def _replace_from_dict(default, values: Mapping[str, Any], prefix: str):
    if not isinstance(values, Mapping):
        raise ConfigError(prefix or "config", f"must be a mapping, got {type(values).__name__}")
    names = {f.name for f in dataclasses.fields(default)}
    kwargs = {}
    for key, value in values.items():
        name = f"{prefix}.{key}" if prefix else key
        if key not in names:
            raise ConfigError(name, f"unknown key; known keys are {sorted(names)}")
        current = getattr(default, key)
        if dataclasses.is_dataclass(current):
            kwargs[key] = _replace_from_dict(current, value, name)
        else:
            kwargs[key] = tuple(value) if isinstance(value, list) else value
    try:
        return dataclasses.replace(default, **kwargs)
    except ConfigError as err:
        if not prefix:
            raise
        tail = err.key.split(".", 1)[1] if "." in err.key else err.key
        raise ConfigError(f"{prefix}.{tail}", str(err).split(": ", 1)[-1]) from None
    except TypeError as err:
        raise ConfigError(prefix or "config", str(err)) from None
