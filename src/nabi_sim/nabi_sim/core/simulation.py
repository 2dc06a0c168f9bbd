"""The NABi-2 physics core: MuJoCo stepping the one MJCF model, with the BEAR actuator bank and
the VN-100-like IMU in the loop. No ROS (the node is a thin layer over this).

Dissertation sections 3.3 and 4.4: the hardware manager reads joint states and writes goals at
the control rate while the actuators close their loops at kHz rates; here the physics runs at the
model's timestep (0.5 ms, 2 kHz), the actuator law is evaluated at every physics step, and the
host-facing command and measurements change once per control period.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from nabi_model import model as nabi_model
from nabi_model.errors import ConfigError, NabiError
from nabi_model.names import BASE_BODY_NAME, IMU_SITE_NAME, JOINT_NAMES, LEG_NAMES
from nabi_model.robot_interface import ImuSample, JointCommandArrays, JointMeasurements
from nabi_model.rotation import quat_wxyz_from_roll_pitch, quat_wxyz_to_xyzw

from nabi_sim.core.actuator import ActuatorConfig, BearActuatorBank
from nabi_sim.core.imu import ImuConfig, ImuModel


@dataclass(frozen=True)
class SimConfig:
    """control_period_s: how often the host sees new measurements and may change the command;
    must be a whole number of physics steps. tilt_ramp_s: the "sudden" ground tilt is applied
    over this time so the contact solver sees a fast but finite ground motion."""
    control_period_s: float = 0.001
    keyframe: str = "stand"
    seed: int = 0
    tilt_ramp_s: float = 0.05
    actuator: ActuatorConfig = field(default_factory=ActuatorConfig)
    imu: ImuConfig = field(default_factory=ImuConfig)

    def __post_init__(self):
        if not (isinstance(self.control_period_s, float) and 0.0 < self.control_period_s <= 0.02):
            raise ConfigError("control_period_s", f"must be in (0, 0.02] s, got {self.control_period_s!r}")
        if not 0.0 <= self.tilt_ramp_s <= 1.0:
            raise ConfigError("tilt_ramp_s", f"must be in [0, 1] s, got {self.tilt_ramp_s!r}")


@dataclass
class GroundTruth:
    """True base state. position_world_m (3,), orientation_world_xyzw (4,); the twist is in the
    base (child) frame as nav_msgs/Odometry wants it: linear_velocity_base_m_s (3,),
    angular_velocity_base_rad_s (3,). Also the world-frame linear velocity for convenience."""
    stamp_s: float
    position_world_m: np.ndarray
    orientation_world_xyzw: np.ndarray
    linear_velocity_base_m_s: np.ndarray
    angular_velocity_base_rad_s: np.ndarray
    linear_velocity_world_m_s: np.ndarray


@dataclass
class FootContacts:
    """True contacts: in_contact (2,) bool and normal_force_n (2,), LEG_NAMES order."""
    stamp_s: float
    in_contact: np.ndarray
    normal_force_n: np.ndarray


MAX_PUSH_N = 500.0
"""Largest push sim/push accepts: about 5x the robot's weight (11 kg); the pushes of the
balance experiments are 4-30 N."""


class SimulationError(NabiError):
    """The physics became invalid (MuJoCo warning such as a bad qacc or NaN state)."""


class Simulation:
    def __init__(self, config: SimConfig = SimConfig(), model_path=None):
        self.config = config
        self.model = nabi_model.load_mujoco(model_path)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.physics_dt_s = float(m.opt.timestep)
        substeps = config.control_period_s / self.physics_dt_s
        if abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            raise ConfigError("control_period_s", f"{config.control_period_s} s is not a whole number "
                                                  f"of {self.physics_dt_s} s physics steps")
        self.substeps = int(round(substeps))
        imu_every = config.imu.period_s / self.physics_dt_s
        if abs(imu_every - round(imu_every)) > 1e-9:
            raise ConfigError("imu.rate_hz", "IMU period must be a whole number of physics steps")
        self._imu_every = int(round(imu_every))
        self._qadr = self._as_slice(nabi_model.joint_qpos_adr(m))
        self._dadr = self._as_slice(nabi_model.joint_dof_adr(m))
        self._act = self._as_slice(nabi_model.actuator_ids(m))
        if not (isinstance(self._qadr, slice) and isinstance(self._act, slice)):
            raise ConfigError("model", "joint qpos and actuators must be contiguous, in JOINT_NAMES order")
        self._qpos_joints = self.data.qpos[self._qadr]  # views into MjData's fixed buffers
        self._ctrl = self.data.ctrl[self._act]
        self._base_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY_NAME)
        self._floor_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self._foot_geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot")
                            for leg in LEG_NAMES]
        if min(self._foot_geoms + [self._floor_geom]) < 0:
            raise ConfigError("model", "model needs geoms 'floor', 'front_foot' and 'back_foot'")
        self._leg_of_foot_geom = {geom: k for k, geom in enumerate(self._foot_geoms)}
        self._elliptic = m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        self._imu_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, IMU_SITE_NAME)
        self._sensor = {name: slice(m.sensor_adr[i], m.sensor_adr[i] + m.sensor_dim[i])
                        for name in ("imu_quat", "imu_gyro", "imu_accel")
                        for i in [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)]}
        ground = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "ground")
        self._ground_mocap = int(m.body_mocapid[ground]) if ground >= 0 else -1
        if self._ground_mocap < 0:
            raise ConfigError("model", "model needs a mocap body 'ground' holding the floor")
        self._divergence_warnings = tuple(
            self.data.warning[w] for w in (mujoco.mjtWarning.mjWARN_BADQPOS,
                                           mujoco.mjtWarning.mjWARN_BADQVEL,
                                           mujoco.mjtWarning.mjWARN_BADQACC))
        self._flags_sensing = int(m.opt.disableflags)
        self._flags_quiet = self._flags_sensing | int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        m.opt.disableflags = self._flags_quiet
        self.actuators = BearActuatorBank(config.actuator, len(JOINT_NAMES), self.physics_dt_s)
        self.imu = ImuModel(config.imu, config.seed)
        self._force6 = np.zeros(6)
        self.reset(config.keyframe, config.seed)

    @staticmethod
    def _as_slice(idx: np.ndarray):
        idx = np.asarray(idx)
        if len(idx) and np.all(np.diff(idx) == 1):
            return slice(int(idx[0]), int(idx[-1]) + 1)
        return idx

    # --- experiment control ---------------------------------------------------------------
    def reset(self, keyframe: str | None = None, seed: int | None = None) -> None:
        """Back to a keyframe, flat ground, no push, damping command, every noise source re-seeded."""
        keyframe = keyframe or self.config.keyframe
        m, d = self.model, self.data
        # validate first, then reset: a refused reset leaves the running simulation untouched
        qpos = nabi_model.keyframe_qpos(m, keyframe)  # raises ModelError on an unknown name
        self.seed = self.config.seed if seed is None else int(seed)
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos
        self.keyframe = keyframe
        self._tilt_from = self._tilt_to = np.zeros(2)
        self._tilt_t0 = 0.0
        self._tilt_active = False
        self._push_until_s = -1.0
        self._force6[:] = 0.0
        d.xfrc_applied[:] = 0.0
        m.opt.disableflags = self._flags_sensing
        mujoco.mj_forward(m, d)
        m.opt.disableflags = self._flags_quiet
        self.actuators.reset(d.qpos[self._qadr])
        self.imu.reset(self.seed)
        self._imu_covariances = self.imu.covariances()
        self._step_count = 0
        self._imu_pending: list[ImuSample] = []
        self._sample_imu()

    def push(self, force_world_n: np.ndarray, duration_s: float) -> None:
        """Apply a force at the base centre of mass for duration_s (Fig 3.7b's lateral kick).
        At most MAX_PUSH_N (an experiment, not a crash test: 1e6 N was accepted and blew the
        physics up)."""
        force = np.asarray(force_world_n, dtype=float)
        if force.shape != (3,) or not np.all(np.isfinite(force)):
            raise ValueError(f"push force must be 3 finite numbers, got {force_world_n!r}")
        if np.linalg.norm(force) > MAX_PUSH_N:
            raise ValueError(f"push force must be at most {MAX_PUSH_N:.0f} N, got "
                             f"{np.linalg.norm(force):.3g} N")
        if not (np.isfinite(duration_s) and 0.0 < duration_s <= 5.0):
            raise ValueError(f"push duration must be in (0, 5] s, got {duration_s!r}")
        self._force6[:3] = force
        self._push_until_s = self.time_s + duration_s

    def set_ground_tilt(self, roll_rad: float, pitch_rad: float) -> None:
        """Tilt the ground about the point below the base, over config.tilt_ramp_s (Fig 3.7a).

        The floor is a mocap body: MuJoCo moves it kinematically between physics steps.
        """
        target = np.array([roll_rad, pitch_rad], dtype=float)
        if not np.all(np.isfinite(target)) or np.any(np.abs(target) > 0.8):
            raise ValueError(f"ground tilt must be finite and within 0.8 rad, got {target}")
        pivot = self.data.xpos[self._base_body]
        self.data.mocap_pos[self._ground_mocap] = [pivot[0], pivot[1], 0.0]
        self._tilt_from = self.ground_tilt_rad.copy()
        self._tilt_to = target
        self._tilt_t0 = self.time_s
        self._tilt_active = True

    @property
    def ground_tilt_rad(self) -> np.ndarray:
        if not self._tilt_active:
            return self._tilt_to.copy()
        frac = 1.0 if self.config.tilt_ramp_s == 0 else \
            min(1.0, (self.time_s - self._tilt_t0) / self.config.tilt_ramp_s)
        return self._tilt_from + frac * (self._tilt_to - self._tilt_from)

    # --- stepping ---------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def set_command(self, command: JointCommandArrays) -> None:
        """Latch the command the actuators execute from the next physics step on."""
        self.actuators.set_command(command)

    def step(self) -> None:
        """Advance one control period (config.control_period_s)."""
        m, d, act = self.model, self.data, self.actuators
        qpos_joints, ctrl, opt = self._qpos_joints, self._ctrl, m.opt
        t_start = d.time  # MuJoCo's own reset on divergence sets d.time back to 0
        for _ in range(self.substeps):
            ctrl[:] = act.step(qpos_joints)
            if self._push_until_s >= 0.0:
                if d.time < self._push_until_s - 1e-12:
                    d.xfrc_applied[self._base_body] = self._force6
                else:
                    d.xfrc_applied[self._base_body] = 0.0
                    self._push_until_s = -1.0
            if self._tilt_active:
                roll, pitch = self.ground_tilt_rad
                d.mocap_quat[self._ground_mocap] = quat_wxyz_from_roll_pitch(roll, pitch)
                if d.time - self._tilt_t0 >= self.config.tilt_ramp_s:
                    self._tilt_active = False
            # the sensors (the IMU's only) are evaluated only in the physics steps whose end the
            # IMU samples: the accelerometer needs MuJoCo's post-constraint pass, a few
            # microseconds a step; sensors do not change the dynamics
            sample = (self._step_count + 1) % self._imu_every == 0
            if sample:
                opt.disableflags = self._flags_sensing
            mujoco.mj_step(m, d)
            self._step_count += 1
            if sample:
                opt.disableflags = self._flags_quiet
                self._sample_imu()
        # MuJoCo resets the state itself on a NaN, infinite or huge position, velocity or
        # acceleration and counts a warning: the counters (live views) tell that it happened
        q_bad, v_bad, a_bad = self._divergence_warnings
        if q_bad.number or v_bad.number or a_bad.number:
            raise SimulationError(f"physics diverged in the control period from t = {t_start:.4f} s "
                                  f"(NaN, infinite or huge position, velocity or acceleration; "
                                  f"MuJoCo reset the state)")

    def _sample_imu(self) -> None:
        sd = self.data.sensordata
        w, x, y, z = sd[self._sensor["imu_quat"]].tolist()
        q, gyro, accel = self.imu.sample((x, y, z, w), sd[self._sensor["imu_gyro"]],
                                         sd[self._sensor["imu_accel"]])
        cov_q, cov_w, cov_a = self._imu_covariances
        self._imu_pending.append(ImuSample(self.time_s, q, gyro, accel, cov_q, cov_w, cov_a))

    def take_imu_samples(self) -> list[ImuSample]:
        """IMU samples produced since the last call (400 or 800 Hz), oldest first."""
        out, self._imu_pending = self._imu_pending, []
        return out

    # --- measurements -----------------------------------------------------------------------
    def joint_state(self) -> tuple[list, list, list]:
        """(position_rad, velocity_rad_s, torque_nm) as lists: the per-period part, cheaply."""
        act = self.actuators
        return act._last_list, act._qd_list, act._tau_list

    def joint_measurements(self) -> JointMeasurements:
        act = self.actuators
        n = len(JOINT_NAMES)
        zeros_u32 = np.zeros(n, dtype=np.uint32)
        return JointMeasurements(
            stamp_s=self.time_s, position_rad=act.position_rad.copy(),
            velocity_rad_s=act.velocity_rad_s.copy(), torque_nm=act.torque_nm.copy(),
            current_a=act.current_a, torque_enable=act.torque_enable.copy(),
            mode=act.mode.copy(), bus_voltage_v=np.full(n, act.config.bus_voltage_v),
            winding_temperature_c=np.full(n, 35.0), powerstage_temperature_c=np.full(n, 32.0),
            ic_temperature_c=np.full(n, 30.0), error_bits=zeros_u32, warning_bits=zeros_u32.copy())

    def ground_truth(self) -> GroundTruth:
        d = self.data
        quat_wxyz = d.qpos[3:7]
        rot_world_base = d.xmat[self._base_body].reshape(3, 3)
        v_world = d.qvel[0:3].copy()
        return GroundTruth(self.time_s, d.qpos[0:3].copy(), quat_wxyz_to_xyzw(quat_wxyz),
                           rot_world_base.T @ v_world, d.qvel[3:6].copy(), v_world)

    def foot_contacts(self) -> FootContacts:
        d, m = self.data, self.model
        n_con = d.ncon
        if n_con == 0:
            return FootContacts(self.time_s, np.zeros(len(LEG_NAMES), dtype=bool),
                                np.zeros(len(LEG_NAMES)))
        # a handful of contacts, read once as lists (numpy's per-call cost would dominate; this
        # runs every control period in the node)
        contact = d.contact
        geoms = contact.geom.tolist()
        if self._elliptic:
            # elliptic cones: the first constraint row of a contact is its normal force
            normal = d.efc_force[contact.efc_address].tolist()
        else:
            wrench = np.zeros(6)
            normal = []
            for i in range(n_con):
                mujoco.mj_contactForce(m, d, i, wrench)
                normal.append(float(wrench[0]))
        floor, leg_of = self._floor_geom, self._leg_of_foot_geom
        in_contact = [False] * len(LEG_NAMES)
        force_n = [0.0] * len(LEG_NAMES)
        for (g1, g2), f in zip(geoms, normal):
            k = leg_of.get(g2) if g1 == floor else (leg_of.get(g1) if g2 == floor else None)
            if k is not None:
                in_contact[k] = True
                force_n[k] += f
        return FootContacts(self.time_s, np.array(in_contact), np.array(force_n))
