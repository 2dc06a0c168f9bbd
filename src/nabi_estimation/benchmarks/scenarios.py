"""Simulator runs that feed the estimators, shared by `bench_estimator.py` and the consistency test.

A scenario drives the `nabi_sim` Simulation core (no ROS): it picks the keyframe, sends a joint
command every control period and may push the robot. `record` steps the physics and keeps every
IMU sample with the latest joint measurements, the true contacts and the ground truth at that
instant (the control period is one physics step, 0.5 ms, so the IMU samples fall on control
periods; the joints are read at 2 kHz, the hardware manager's rate on the robot). `replay` feeds
such a log to the estimators and records them against the truth; `run_scenario` does both.

Plugging in a gait: any object with the `Scenario` members works; `GaitScenario` wraps a gait
controller (``command(sim, t_s, joints, imu) -> JointCommandArrays``, optionally ``contacts()``
with the gait state's contacts and ``fault()``), which is how bench_estimator.py runs in-place
and directional pronking with nabi_control's controller.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from nabi_model import model as nabi_model
from nabi_model.kinematics import LegKinematics
from nabi_model.names import LEG_NAMES
from nabi_model.robot_interface import MODE_IMPEDANCE, JointCommandArrays
from nabi_sim.core.simulation import SimConfig, Simulation

from nabi_estimation.core.contact import ContactDetector, ContactDetectorConfig
from nabi_estimation.core.ekf import ERR_PHI, ERR_R, ERR_V, EkfConfig, LegImuEkf
from nabi_estimation.core.foot_kinematics import FootKinematics
from nabi_estimation.core.invariant_ekf import InvariantEkf
from nabi_estimation.core.kinematic_estimator import KinematicEstimator
from nabi_estimation.core.so3 import quat_xyzw_to_matrix

CONTROL_PERIOD_S = 0.0005
STAND_KP_NM_PER_RAD = 200.0
STAND_KD_NM_S_PER_RAD = 3.0


class Scenario(Protocol):
    name: str
    duration_s: float
    keyframe: str

    def start(self, sim: Simulation, kinematics: LegKinematics) -> None: ...

    def command(self, sim: Simulation, t_s: float, joints) -> JointCommandArrays | None: ...

    def gait_contacts(self) -> np.ndarray | None: ...


def impedance_command(q_goal_rad: np.ndarray, kp=STAND_KP_NM_PER_RAD,
                      kd=STAND_KD_NM_S_PER_RAD) -> JointCommandArrays:
    n = len(q_goal_rad)
    return JointCommandArrays(np.full(n, MODE_IMPEDANCE, dtype=np.uint8),
                              np.array(q_goal_rad, dtype=float), np.zeros(n), np.zeros(n),
                              np.full(n, kp), np.full(n, kd))


@dataclass
class StandScenario:
    """Hold the keyframe with joint impedance; optional pushes (t_s, force_world_n, duration_s)."""
    duration_s: float = 6.0
    pushes: tuple = ()
    keyframe: str = "stand"
    name: str = "stand"

    def start(self, sim, kinematics):
        self._q0 = nabi_model.keyframe_qpos(sim.model, self.keyframe)[7:]
        self._cmd = impedance_command(self._q0)
        self._pending = sorted(self.pushes, key=lambda p: p[0])
        sim.set_command(self._cmd)

    def command(self, sim, t_s, joints):
        while self._pending and t_s >= self._pending[0][0]:
            _, force, duration = self._pending.pop(0)
            sim.push(np.asarray(force, dtype=float), duration)
        return None

    def gait_contacts(self):
        return None


@dataclass
class SwaySquatScenario:
    """A scripted joint-space motion: both feet moved in B by IK so that the body sways fore-aft
    (amplitude sway_m) and squats (depth squat_m), amplitudes ramped in over ramp_s."""
    duration_s: float = 6.0
    sway_m: float = 0.02
    sway_hz: float = 0.5
    squat_m: float = 0.04
    squat_hz: float = 0.8
    ramp_s: float = 1.0
    ik_period_s: float = 0.002
    keyframe: str = "stand"
    name: str = "sway_squat"

    def start(self, sim, kinematics):
        self._kin = kinematics
        self._q0 = nabi_model.keyframe_qpos(sim.model, self.keyframe)[7:]
        self._p0 = kinematics.p_foot_B(self._q0)
        self._q = self._q0.copy()
        self._next_ik_s = 0.0
        sim.set_command(impedance_command(self._q0))

    def command(self, sim, t_s, joints):
        if t_s < self._next_ik_s - 1e-9:
            return None   # the goal is refreshed at 1 / ik_period_s; the actuators hold it
        self._next_ik_s = t_s + self.ik_period_s
        env = min(1.0, t_s / self.ramp_s) if self.ramp_s > 0 else 1.0
        env = env * env * (3.0 - 2.0 * env)   # smoothstep
        dx = env * self.sway_m * math.sin(2.0 * math.pi * self.sway_hz * t_s)
        dz = env * self.squat_m * 0.5 * (1.0 - math.cos(2.0 * math.pi * self.squat_hz * t_s))
        for i, leg in enumerate(LEG_NAMES):
            sl = self._kin.leg_slice(leg)
            target = self._p0[i] + np.array([-dx, 0.0, dz])
            self._q[sl] = self._kin.inverse_kinematics_B(leg, target, self._q[sl], tol_m=1e-7)
        return impedance_command(self._q)

    def gait_contacts(self):
        return None


@dataclass
class GaitScenario:
    """A gait controller as a scenario (in-place and directional pronking).

    controller_factory(sim, kinematics) returns an object with
    ``command(sim, t_s, joints, imu) -> JointCommandArrays | None`` (imu: the newest IMU sample
    or None), and optionally ``contacts() -> (N_LEGS,) bool`` (the gait state's contacts, used
    with contact source "gait") and ``fault() -> str`` (non-empty once the robot has fallen).
    """
    controller_factory: Callable
    duration_s: float = 10.0
    keyframe: str = "stand"
    name: str = "gait"

    def start(self, sim, kinematics):
        self._ctrl = self.controller_factory(sim, kinematics)
        self._imu = None

    def observe_imu(self, imu):
        self._imu = imu

    def command(self, sim, t_s, joints):
        return self._ctrl.command(sim, t_s, joints, self._imu)

    def gait_contacts(self):
        contacts = getattr(self._ctrl, "contacts", None)
        return None if contacts is None else np.asarray(contacts(), dtype=bool)

    def fault(self) -> str:
        fault = getattr(self._ctrl, "fault", None)
        return "" if fault is None else fault()


# --- estimator adapters ----------------------------------------------------------------------
_NEES_IDX = np.ix_(np.r_[ERR_R, ERR_V, ERR_PHI], np.r_[ERR_R, ERR_V, ERR_PHI])


class EkfAdapter:
    """LegImuEkf (or InvariantEkf, name "invariant_ekf") behind the runner's interface; records
    the r, v, phi covariance blocks (in the EKF's convention for both)."""

    def __init__(self, kinematics, config: EkfConfig = EkfConfig(), name: str = "ekf"):
        self.name = name
        self.filter = (InvariantEkf if name == "invariant_ekf" else LegImuEkf)(kinematics, config)

    def initialize(self, truth, imu, joints, contact):
        self.filter.initialize(imu.stamp_s, joints.position_rad, contact,
                               truth.orientation_world_xyzw, truth.position_world_m,
                               truth.linear_velocity_world_m_s)

    def step(self, imu, joints, contact):
        self.filter.step_sample(imu, joints.position_rad, contact)

    def output(self):
        f = self.filter
        return f.position_m, f.velocity_m_s, f.R_WB, f.covariance[_NEES_IDX]

    @property
    def velocity_for_contact(self):
        return self.filter.velocity_m_s, self.filter.R_WB


class BaselineAdapter:
    """KinematicEstimator (section 4.6) behind the runner's interface."""
    name = "baseline"

    def __init__(self, kinematics):
        self.estimator = KinematicEstimator(kinematics)

    def initialize(self, truth, imu, joints, contact):
        self.estimator.initialize(imu.stamp_s, joints.position_rad, contact,
                                  imu.orientation_xyzw, truth.position_world_m,
                                  truth.linear_velocity_world_m_s, truth.orientation_world_xyzw)

    def step(self, imu, joints, contact):
        self.estimator.step_sample(imu, joints, contact)

    def output(self):
        e = self.estimator
        return e.position_m, e.velocity_m_s, e.R_WB, None


@dataclass
class SensorLog:
    """What one simulator run produced, per IMU sample: the sample, the latest joint
    measurements, the true contacts and the ground truth at the same instant, plus the gait's
    contacts when the scenario has them."""
    scenario: str
    seed: int
    imu: list
    joints: list
    true_contact: list
    truth: list
    gait_contact: list
    fault: str = ""


@dataclass
class RunRecord:
    """Per IMU sample: t_s (n,), truth_position_m / truth_velocity_m_s (n, 3), truth_R (n, 3, 3),
    true_contact / used_contact (n, N_LEGS); per estimator name a dict: position_m,
    velocity_m_s (n, 3), R (n, 3, 3), step_time_s (n,) wall clock, step_cpu_time_s (n,) this
    thread's CPU time (what the step costs when the machine is shared), covariance (n, 9, 9) of
    (r, v, phi) or None, resets, reset_reason."""
    scenario: str
    seed: int
    t_s: np.ndarray
    truth_position_m: np.ndarray
    truth_velocity_m_s: np.ndarray
    truth_R: np.ndarray
    true_contact: np.ndarray
    used_contact: np.ndarray
    estimates: dict = field(default_factory=dict)


def record(scenario, *, seed: int = 0, kinematics: LegKinematics | None = None) -> SensorLog:
    """Run ``scenario`` in the simulator and keep the sensor streams and the truth."""
    sim = Simulation(SimConfig(control_period_s=CONTROL_PERIOD_S, keyframe=scenario.keyframe,
                               seed=seed))
    kin = kinematics or LegKinematics(nabi_model.load_pinocchio())
    scenario.start(sim, kin)
    log = SensorLog(scenario.name, seed, [], [], [], [], [])

    def keep(imu, joints):
        log.imu.append(imu)
        log.joints.append(joints)
        log.true_contact.append(sim.foot_contacts().in_contact.copy())
        log.truth.append(sim.ground_truth())
        gait = scenario.gait_contacts()
        log.gait_contact.append(None if gait is None else np.array(gait, dtype=bool))

    observe = getattr(scenario, "observe_imu", None)
    joints = sim.joint_measurements()
    imu0 = sim.take_imu_samples()[-1]
    keep(imu0, joints)
    if observe is not None:
        observe(imu0)
    for _ in range(int(round(scenario.duration_s / CONTROL_PERIOD_S))):
        cmd = scenario.command(sim, sim.time_s, joints)
        if cmd is not None:
            sim.set_command(cmd)
        sim.step()
        joints = sim.joint_measurements()
        for imu in sim.take_imu_samples():
            keep(imu, joints)
            if observe is not None:
                observe(imu)
    fault = getattr(scenario, "fault", None)
    log.fault = fault() if fault is not None else ""
    return log


def replay(log: SensorLog, *, estimators=("ekf", "baseline"), contact_source: str = "detector",
           ekf_config: EkfConfig = EkfConfig(),
           detector_config: ContactDetectorConfig = ContactDetectorConfig(),
           kinematics: LegKinematics | None = None) -> RunRecord:
    """Feed a recorded run to the estimators, initialised from the true pose at the first
    sample, and record them against the truth.

    contact_source: "detector" (proprioceptive ContactDetector; its foot-speed test uses the
    EKF's velocity when the EKF runs), "truth" (the simulator's contacts) or "gait" (the
    scenario's gait state).
    """
    if contact_source not in ("detector", "truth", "gait"):
        raise ValueError(f"unknown contact source {contact_source!r}")
    kin = kinematics or LegKinematics(nabi_model.load_pinocchio())
    adapters = [BaselineAdapter(kin) if name == "baseline" else EkfAdapter(kin, ekf_config, name)
                for name in estimators]
    # the detector and the baseline share one kinematics pass; the EKF keeps its own so that its
    # step time includes the kinematics of both legs
    shared = FootKinematics(kin)
    for a in adapters:
        if isinstance(a, BaselineAdapter):
            a.estimator = KinematicEstimator(kin, foot_kinematics=shared)
    detector = ContactDetector(kin, detector_config, log.true_contact[0], foot_kinematics=shared)
    for a in adapters:
        a.initialize(log.truth[0], log.imu[0], log.joints[0], log.true_contact[0])
    ekf = next((a for a in adapters if isinstance(a, EkfAdapter)), None)
    est = {a.name: {"p": [], "v": [], "R": [], "dt": [], "cpu": [], "P": []} for a in adapters}
    used = []
    n = len(log.imu)
    for k in range(1, n):
        imu, joints = log.imu[k], log.joints[k]
        if contact_source == "truth":
            contact = log.true_contact[k]
        elif contact_source == "gait":
            contact = log.gait_contact[k]
        else:
            kwargs = {"R_WB": quat_xyzw_to_matrix(imu.orientation_xyzw),
                      "omega_base_rad_s": imu.angular_velocity_rad_s}
            if ekf is not None:
                v, R = ekf.velocity_for_contact
                kwargs.update(v_base_world_m_s=v, R_WB=R)
            contact = detector.update_measurements(joints, **kwargs).in_contact
        used.append(np.array(contact, dtype=bool))
        for a in adapters:
            c0 = time.thread_time_ns()
            t0 = time.perf_counter_ns()
            a.step(imu, joints, contact)
            t1 = time.perf_counter_ns()
            est[a.name]["cpu"].append((time.thread_time_ns() - c0) * 1e-9)
            est[a.name]["dt"].append((t1 - t0) * 1e-9)
            p, v, R, P = a.output()
            e = est[a.name]
            e["p"].append(p)
            e["v"].append(v)
            e["R"].append(R)
            if P is not None:
                e["P"].append(P)
    truth = log.truth[1:]
    rec = RunRecord(log.scenario, log.seed, np.array([imu.stamp_s for imu in log.imu[1:]]),
                    np.array([g.position_world_m for g in truth]),
                    np.array([g.linear_velocity_world_m_s for g in truth]),
                    np.array([quat_xyzw_to_matrix(g.orientation_world_xyzw) for g in truth]),
                    np.array(log.true_contact[1:]), np.array(used))
    for a in adapters:
        e = est[a.name]
        is_ekf = isinstance(a, EkfAdapter)
        rec.estimates[a.name] = {
            "position_m": np.array(e["p"]), "velocity_m_s": np.array(e["v"]),
            "R": np.array(e["R"]), "step_time_s": np.array(e["dt"]),
            "step_cpu_time_s": np.array(e["cpu"]),
            "covariance": np.array(e["P"]) if e["P"] else None,
            "resets": a.filter.reset_count if is_ekf else 0,
            "reset_reason": a.filter.last_reset_reason if is_ekf else ""}
    return rec


def run_scenario(scenario, *, seed: int = 0, kinematics: LegKinematics | None = None,
                 **replay_kwargs) -> RunRecord:
    """`record` then `replay` (keyword arguments as for replay)."""
    kin = kinematics or LegKinematics(nabi_model.load_pinocchio())
    return replay(record(scenario, seed=seed, kinematics=kin), kinematics=kin, **replay_kwargs)
