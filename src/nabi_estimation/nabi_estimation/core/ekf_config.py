"""The configuration of the EKF (`ekf.LegImuEkf`, `invariant_ekf.InvariantEkf`): its noise model
(dissertation Table 4.1, eqs 4.51, 4.55-4.61), gates and limits, and the named noise models
(`noise_model`: the robot's defaults, or the simulator's own figures). No ROS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from nabi_model.config_schema import check_fields, param
from nabi_model.errors import ConfigError


@dataclass(frozen=True)
class EkfConfig:
    """Noise model and limits of `LegImuEkf`. SI units; densities are one-sided, per sqrt(Hz).

    IMU figures (Table 4.1) default to twice the VN-100 datasheet values the simulator uses
    (the dissertation advises "slightly larger values" than the stationary sensor model).

    accel_noise_density_m_s2_rthz, gyro_noise_density_rad_s_rthz: white noise R_f, R_w.
    accel_bias_random_walk_m_s3_rthz, gyro_bias_random_walk_rad_s2_rthz: R_bf, R_bw.
    foot_stance_noise_density_m_rts: Q_p of a foot on the ground, m/sqrt(s): slip, the rolling
        of the foot capsule and the contact compliance, none of which the point-foot model has.
    foot_swing_noise_density_m_rts: Q_p while the foot is in the air (inflated).
    foot_accel_noise_gain: k_a, a stance foot's Q_p density grows by k_a |a_W| [m/sqrt(s) per
        m/s^2], a_W = R (f - b_f) - g the base's acceleration in W from this sample: a foot on
        the ground creeps and slides while the ground pushes the robot hard (a push, a hop's
        stance), and stands still while nothing does. 0 (the default) turns it off.
    kinematics_accel_noise_gain: k_k, the kinematic model error R_s grows to
        R_s + k_k^2 |a_W|^2 [m per m/s^2]: under load the foot's contact compresses and rolls
        away from the point foot of the model; at rest the model is as good as its geometry.
        0 (the default) turns it off.
    kinematics_noise_std_m: R_s, kinematic model error of the foot position (4.55).
    encoder_noise_std_rad: R_alpha, joint-angle noise (4.57), mapped through J (4.61).
    initial_*_std: the prior covariance P0 at `initialize` and after a reset; the attitude
        prior is (roll, pitch, yaw) about the base axes.
    nis_gate: a foot whose normalised innovation squared (3 dof) exceeds this is not used.
    max_rejected_steps: consecutive gated steps after which a foot is re-anchored (one foot)
        or the filter reset (every stance foot gated).
    max_velocity_std_m_s, max_tilt_std_rad: covariance blow-up limits that reset the filter.
    max_imu_gap_s: an IMU interval longer than this resets the filter.
    foot_radius_m: radius of the foot capsule (model/nabi2.xml; a test checks they agree) for
        the rolling compensation; 0 treats the foot as a point that stays put.
    flat_ground: the stance feet stand on the horizontal plane the filter started on (the
        ground-height measurement of the module docstring); False for terrain that is not flat.
    ground_height_noise_std_m: how far a stance foot's contact point may be from that plane
        (unevenness, the contact's compliance), m.
    ground_height_gate_m: a stance foot further than this from the plane is not used, m.
    ground_relevel_s: every stance foot beyond the gate for this long (stance time): the
        estimate is put back on the plane (`_relevel_if_lost`), s.
    accel_vibration_gain: kappa of the adaptive accelerometer noise (`_accel_variance_density`:
        the change of the specific force from one sample to the next, beyond the sensor's noise,
        counts as white noise over the interval); 0 turns it off.
    max_sample_interval_s: a step over a longer interval is a catch-up step of merged samples
        (the estimator node's, when it runs behind): no adaptive accelerometer noise and no
        part in the consistency check (a merged sample's errors are the merge's), s.
    nis_window_s: the time constant of the running mean NIS per degree of freedom, s.
    max_mean_nis_per_dof: above it the estimate is unhealthy (its covariance is too small for
        its errors; 1 when the covariance is honest).
    joseph_form: the Joseph covariance update P = (I - KH) P (I - KH)^T + K R K^T (default,
        as filterpy's `update`: stays positive definite under rounding), or the short form
        P - PH^T S^-1 H P, equal in exact arithmetic (the tests check both against filterpy)
        and about 5 us cheaper. Either way P is re-symmetrised every 8 steps and a negative
        variance resets the filter.
    """
    gravity_m_s2: float = param(9.81, "gravity", "m/s^2", (0.0, math.inf), lo_open=True)
    accel_noise_density_m_s2_rthz: float = param(2.8e-3,
                                                 "accelerometer white noise R_f (Table 4.1)",
                                                 "m/s^2/sqrt(Hz)", (0.0, math.inf), lo_open=True,
                                                 tunable=True)
    gyro_noise_density_rad_s_rthz: float = param(1.2e-4, "gyro white noise R_w (Table 4.1)",
                                                 "rad/s/sqrt(Hz)", (0.0, math.inf), lo_open=True,
                                                 tunable=True)
    accel_bias_random_walk_m_s3_rthz: float = param(8.0e-4, "accelerometer bias random walk R_bf",
                                                    "m/s^3/sqrt(Hz)", (0.0, math.inf), lo_open=True,
                                                    tunable=True)
    gyro_bias_random_walk_rad_s2_rthz: float = param(4.0e-5, "gyro bias random walk R_bw",
                                                     "rad/s^2/sqrt(Hz)", (0.0, math.inf),
                                                     lo_open=True, tunable=True)
    foot_stance_noise_density_m_rts: float = param(2.0e-3,
                                                   "Q_p of a foot on the ground: slip, rolling, "
                                                   "compliance", "m/sqrt(s)", (0.0, math.inf),
                                                   lo_open=True, tunable=True)
    foot_swing_noise_density_m_rts: float = param(1.0,
                                                  "Q_p of a foot in the air (at least the stance "
                                                  "one)", "m/sqrt(s)", (0.0, math.inf),
                                                  lo_open=True, tunable=True)
    foot_accel_noise_gain: float = param(0.0,
                                         "k_a: a stance foot's Q_p density grows by k_a |a_W| (0: "
                                         "off)", "m/sqrt(s) per m/s^2", (0.0, math.inf),
                                         tunable=True)
    kinematics_accel_noise_gain: float = param(0.0,
                                               "k_k: R_s grows to R_s + k_k^2 |a_W|^2 (0: off)",
                                               "m per m/s^2", (0.0, math.inf), tunable=True)
    accel_vibration_gain: float = param(0.5, "kappa of the adaptive accelerometer noise (0: off)",
                                        "", (0.0, math.inf), tunable=True)
    max_sample_interval_s: float = param(0.005,
                                         "a longer step is a catch-up step of merged samples", "s",
                                         (0.0, math.inf), lo_open=True, tunable=True)
    kinematics_noise_std_m: float = param(2.0e-3,
                                          "R_s: kinematic model error of the foot position (4.55)",
                                          "m", (0.0, math.inf), lo_open=True, tunable=True)
    encoder_noise_std_rad: float = param(1.0e-3, "R_alpha: joint-angle noise (4.57)", "rad",
                                         (0.0, math.inf), lo_open=True, tunable=True)
    initial_position_std_m: float = param(1.0e-3, "prior position std at start and after a reset",
                                          "m", (0.0, math.inf), lo_open=True, tunable=True)
    initial_velocity_std_m_s: float = param(0.1, "prior velocity std at start and after a reset",
                                            "m/s", (0.0, math.inf), lo_open=True, tunable=True)
    initial_attitude_std_rad: tuple = param((0.01, 0.01, 0.01),
                                            "prior attitude std (roll, pitch, yaw) at start and "
                                            "after a reset", "rad", (0.0, math.inf), lo_open=True,
                                            tunable=True)
    initial_accel_bias_std_m_s2: float = param(0.02,
                                               "prior accelerometer bias std at start and after a "
                                               "reset", "m/s^2", (0.0, math.inf), lo_open=True,
                                               tunable=True)
    initial_gyro_bias_std_rad_s: float = param(2.0e-3,
                                               "prior gyro bias std at start and after a reset",
                                               "rad/s", (0.0, math.inf), lo_open=True, tunable=True)
    initial_swing_foot_std_m: float = param(1.0, "prior std of a foot in the air", "m",
                                            (0.0, math.inf), lo_open=True, tunable=True)
    nis_gate: float = param(100.0, "a foot whose NIS (3 dof) exceeds this is not used", "",
                            (0.0, math.inf), lo_open=True, tunable=True)
    max_rejected_steps: int = param(40,
                                    "consecutive gated steps before a foot is re-anchored or the "
                                    "filter reset", "", (1, 1000000), tunable=True)
    max_velocity_std_m_s: float = param(5.0, "a velocity std beyond this resets the filter", "m/s",
                                        (0.0, math.inf), lo_open=True, tunable=True)
    max_tilt_std_rad: float = param(0.5, "a tilt std beyond this resets the filter", "rad",
                                    (0.0, math.inf), lo_open=True, tunable=True)
    max_imu_gap_s: float = param(0.05, "an IMU interval longer than this resets the filter", "s",
                                 (0.0, math.inf), lo_open=True, tunable=True)
    foot_radius_m: float = param(0.02,
                                 "foot capsule radius of the rolling compensation "
                                 "(model/nabi2.xml); 0: a point foot", "m", (0.0, math.inf))
    joseph_form: bool = param(True, "the Joseph covariance update (false: the short form)")
    flat_ground: bool = param(True,
                              "the stance feet stand on the horizontal plane the filter started on "
                              "(false: terrain that is not flat)")
    ground_height_noise_std_m: float = param(5.0e-3,
                                             "how far a stance foot's contact point may be from "
                                             "that plane", "m", (0.0, math.inf), lo_open=True,
                                             tunable=True)
    ground_height_gate_m: float = param(0.05,
                                        "a stance foot further than this from the plane is not "
                                        "used", "m", (0.0, math.inf), lo_open=True, tunable=True)
    ground_relevel_s: float = param(0.1,
                                    "every stance foot beyond the gate this long: the estimate is "
                                    "put back on the plane", "s", (0.0, math.inf), lo_open=True,
                                    tunable=True)
    nis_window_s: float = param(1.0, "time constant of the running mean NIS per degree of freedom",
                                "s", (0.0, math.inf), lo_open=True, tunable=True)
    max_mean_nis_per_dof: float = param(4.0, "above it the estimate is unhealthy", "",
                                        (0.0, math.inf), lo_open=True, tunable=True)

    def __post_init__(self):
        check_fields(self)  # each field against its schema (the param(...) above)
        if self.foot_swing_noise_density_m_rts < self.foot_stance_noise_density_m_rts:
            raise ConfigError("foot_swing_noise_density_m_rts",
                              "must not be below foot_stance_noise_density_m_rts")


SIMULATOR_NOISE = {
    # the simulator's IMU (nabi_sim.core.imu.ImuConfig; a test checks they agree)
    "accel_noise_density_m_s2_rthz": 1.4e-3, "gyro_noise_density_rad_s_rthz": 6.1e-5,
    "accel_bias_random_walk_m_s3_rthz": 4.0e-4, "gyro_bias_random_walk_rad_s2_rthz": 2.0e-5,
    "initial_accel_bias_std_m_s2": 5.0e-3, "initial_gyro_bias_std_rad_s": 5.0e-4,
    # its kinematics are the model's own (model/nabi2.xml) and its encoders 18-bit: the point
    # foot's error is what the contact does under load, the load-driven terms
    "kinematics_noise_std_m": 1.0e-4, "encoder_noise_std_rad": 2.0e-5,
    "kinematics_accel_noise_gain": 1.0e-4,
    "foot_stance_noise_density_m_rts": 1.0e-4, "foot_accel_noise_gain": 2.0e-4,
}
"""EkfConfig fields of the filter that describes the simulator (`noise_model("simulator")`): a
covariance is honest only where the filter's noise model is the data's. Measured offline
(docs/BENCHMARKS.md, State estimation, session 21): position and velocity NEES inside the 95 %
bounds in 90-100 % of the 1 s windows standing with pushes, pronking, directional pronking
and walking, both filters, 3 seeds. The robot's defaults (EkfConfig()) keep margins for what
the simulator does not have (link lengths, calibration, a rubber foot).

A foot on the ground stands still in the simulator until the ground pushes the robot hard;
then it creeps (a soft contact under tangential force) and its contact point moves under
the point foot of the model. Both follow the base's acceleration |a_W|, which the filter has
from every sample: Q_p density q_s + k_a |a_W| in quadrature, R_s + k_k^2 |a_W|^2. With the
stance noise and kinematic error fixed instead, no one figure fitted both quiet standing
(where any noise large enough for the landings made the covariance ten times too wide) and
hopping (where one small enough for standing let directional pronking drift 13 times further
and claim more than it knew)."""

NOISE_MODELS = ("robot", "simulator")


def noise_model(name: str, **overrides) -> "EkfConfig":
    """The EkfConfig of a named noise model ("robot": the defaults; "simulator":
    SIMULATOR_NOISE), with `overrides` on top. An unknown name raises ConfigError."""
    if name not in NOISE_MODELS:
        raise ConfigError("noise_model", f"{name!r} is not one of {NOISE_MODELS}")
    fields = dict(SIMULATOR_NOISE) if name == "simulator" else {}
    fields.update(overrides)
    return EkfConfig(**fields)
