"""Parameters of the standing gaits: double-support balance with its roll recovery step
(`BalanceConfig`, eqs 3.2-3.9) and standing up and sitting down (`StandUpConfig`). No ROS.

Same conventions as `nabi_control.core.config` (which re-exports these): frozen dataclasses
validated on construction, SI units in the names, stances as (x_m, z_m) of the front foot in H.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from nabi_model.config_schema import param

from nabi_control.core.validation import Stance, Validated, check_gain3, check_number, check_stance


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
    settled_*: balance leaves for pronking or a walk only from a settled stance: the height
    setpoint at the stance, the base within settled_height_tolerance_m of it, and for pronking
    its vertical speed within settled_max_vertical_speed_m_s, for a walk its pitch and pitch rate
    within settled_max_pitch_rad and settled_max_pitch_rate_rad_s.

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
    settled_height_tolerance_m: float = param(0.015,
                                              "leaving for pronking or a walk: the base height "
                                              "over the feet within this of the stance's", "m",
                                              (0.0, 0.1), lo_open=True, tunable=True)
    settled_max_vertical_speed_m_s: float = param(0.05,
                                                  "leaving for pronking: the base's vertical "
                                                  "speed within this", "m/s", (0.0, 1.0),
                                                  lo_open=True, tunable=True)
    settled_max_pitch_rad: float = param(0.05, "leaving for a walk: the pitch within this", "rad",
                                         (0.0, 0.5), lo_open=True, tunable=True)
    settled_max_pitch_rate_rad_s: float = param(0.2,
                                                "leaving for a walk: the pitch rate within this",
                                                "rad/s", (0.0, 5.0), lo_open=True, tunable=True)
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
        check_number(p, "settled_height_tolerance_m", self.settled_height_tolerance_m, 0.0, 0.1,
                     lo_open=True)
        check_number(p, "settled_max_vertical_speed_m_s", self.settled_max_vertical_speed_m_s,
                     0.0, 1.0, lo_open=True)
        check_number(p, "settled_max_pitch_rad", self.settled_max_pitch_rad, 0.0, 0.5,
                     lo_open=True)
        check_number(p, "settled_max_pitch_rate_rad_s", self.settled_max_pitch_rate_rad_s, 0.0,
                     5.0, lo_open=True)


@dataclass(frozen=True)
class StandUpConfig(Validated):
    """Stand up from rest or a collapsed pose, and sit down (the reverse).

    fold_duration_s: joint-space move to the "rest" keyframe's joints with the body on the floor
    (skipped when already there within fold_tolerance_rad). rise_duration_s: feet moved in H from
    where they are to the balance stance, minimum-jerk, under task-space PD with the weight
    ramped in (eq 3.4 with a moving setpoint). kp/kd_joint: the fold's joint impedance.
    max_tilt_rad: refuse to stand up when lying beyond this roll or pitch.
    body_up_height_m: above this base height over the feet the body counts as up: no fold, and
    the rise carries the full weight from its start. The rise's carried weight (eq 3.2's m g
    share) ramps in over the first rise_weight_ramp_share of it and balance starts rise_settle_s
    after it ends; sitting down, the weight ramps out over the last sit_weight_ramp_share of the
    lowering, the fold starts sit_settle_s after it ends and the robot is "seated" (damping)
    fold_settle_s after the fold's end.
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
    body_up_height_m: float = param(0.3,
                                    "the body counts as up (no fold, the full weight from the "
                                    "rise's start) above this base height over the feet", "m",
                                    (0.0, 0.7), tunable=True)
    rise_weight_ramp_share: float = param(0.3,
                                          "share of the rise over which the carried weight ramps "
                                          "in", "", (0.0, 1.0), lo_open=True, tunable=True)
    rise_settle_s: float = param(0.3, "balance starts this long after the rise ends", "s",
                                 (0.0, 5.0), tunable=True)
    sit_weight_ramp_share: float = param(0.15,
                                         "share of the lowering at its end over which the carried "
                                         "weight ramps out", "", (0.0, 1.0), lo_open=True,
                                         tunable=True)
    sit_settle_s: float = param(0.2, "the fold starts this long after the lowering ends", "s",
                                (0.0, 5.0), tunable=True)
    fold_settle_s: float = param(0.1, "sitting down: seated (damping) this long after the fold "
                                 "ends", "s", (0.0, 5.0), tunable=True)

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
        check_number(p, "body_up_height_m", self.body_up_height_m, 0.0, 0.7)
        for key in ("rise_weight_ramp_share", "sit_weight_ramp_share"):
            check_number(p, key, getattr(self, key), 0.0, 1.0, lo_open=True)
        for key in ("rise_settle_s", "sit_settle_s", "fold_settle_s"):
            check_number(p, key, getattr(self, key), 0.0, 5.0)

