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

Split by concern: this module holds the whole (`GaitControllerConfig`, with the shipped
pronking defaults), the virtual robot's limits (`RobotConfig`) and the fall detection
(`FallConfig`); the standing gaits' dataclasses are in `balance_config` (`BalanceConfig`,
`StandUpConfig`), the pronking gaits' in `hop_config` (`HopConfig`, `RaibertConfig`), the walking
gaits' in `walk_config`. Every one of them is importable from here as before.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping

from nabi_model.config_schema import param
from nabi_model.errors import ConfigError

from nabi_control.core.balance_config import BalanceConfig, StandUpConfig
from nabi_control.core.hop_config import HopConfig, RaibertConfig
from nabi_control.core.validation import Stance, Validated, check_number
from nabi_control.core.walk_config import DualImpedanceConfig, VcosConfig, WalkZmpConfig

__all__ = [
    "BalanceConfig", "DualImpedanceConfig", "FallConfig", "GaitControllerConfig", "HopConfig",
    "RaibertConfig", "RobotConfig", "Stance", "StandUpConfig", "TURNABLE_GAITS", "VcosConfig",
    "WalkZmpConfig",
]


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
