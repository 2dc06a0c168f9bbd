"""Closed-loop harness: the gait controller core driving the simulation core, no ROS.

Used by the closed-loop tests here and by ``benchmarks/bench_control.py``. Each control period:
the simulator's joint measurements and newest IMU sample go to the controller together with a
StateEstimate built from the simulator's truth (`estimate_from_ground_truth`, the stand-in for
the EKF); the returned command is latched and the physics advances one period.

The robot does not answer at once: on NABi-2 a state reaches the actuators as a command only
after the bus exchange, the middleware and the controller (state-to-command latency of
milliseconds, docs/BENCHMARKS.md). ``latency_periods`` delays every command by that many of the
simulator's control periods (the actuators keep the previous one meanwhile, as the BEAR keeps its
last goal), and ``control_every`` lets the controller see a new state only every that many
periods (a slower bus: 2 = the 500 Hz of `scripts/nabi hil` on two cores). Both default to the
ideal 0 and 1.
"""
from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from nabi_model.rotation import quat_xyzw_to_roll_pitch_yaw

from nabi_control.core.config import GaitControllerConfig
from nabi_control.core.estimate import estimate_from_ground_truth
from nabi_control.core.gait_controller import GaitController
from nabi_sim.core.simulation import SimConfig, Simulation


def pitch_roll_of(q_xyzw) -> tuple[float, float]:
    x, y, z, w = q_xyzw
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return pitch, roll


@dataclass
class Trace:
    """Ground truth and controller state, one row per control period."""
    t: list = field(default_factory=list)
    x: list = field(default_factory=list)
    y: list = field(default_factory=list)
    z: list = field(default_factory=list)
    vx: list = field(default_factory=list)
    pitch: list = field(default_factory=list)
    roll: list = field(default_factory=list)
    yaw: list = field(default_factory=list)   # wrapped to (-pi, pi]; np.unwrap to follow turns
    gait: list = field(default_factory=list)
    phase: list = field(default_factory=list)
    tick_s: list = field(default_factory=list)

    def arrays(self):
        return {k: np.asarray(v) for k, v in self.__dict__.items()}


class ClosedLoop:
    def __init__(self, keyframe: str = "stand", seed: int = 0,
                 config: GaitControllerConfig | None = None, controller=None,
                 latency_periods: int = 0, control_every: int = 1, imu_delay_s: float = 0.0):
        """latency_periods: each command reaches the simulator that many periods late;
        imu_delay_s: each IMU sample reaches the controller that long after its stamp (the
        graph's controller acts on a sample about 1 ms older than this loop's: the IMU's age
        on its diagnostics, imu_age_ms_*)."""
        if latency_periods < 0 or control_every < 1 or not imu_delay_s >= 0.0:
            raise ValueError(f"latency_periods >= 0, control_every >= 1 and imu_delay_s >= 0, got "
                             f"{latency_periods}, {control_every}, {imu_delay_s}")
        self.sim = Simulation(SimConfig(keyframe=keyframe, seed=seed))
        self.latency_periods = latency_periods
        self.control_every = control_every
        self._in_flight = deque()
        self.imu_delay_s = imu_delay_s
        self._imu_queue = deque()   # samples taken, not yet delivered (imu_delay_s)
        self._period = 0
        self._imu_new = False
        self.ctrl = controller if controller is not None else GaitController(config)
        self.imu = None
        self.trace = Trace()
        self.cmd_vel = None
        self.estimate_healthy = True   # False: the estimate is passed on marked unhealthy

    def step(self, record: bool = True) -> None:
        sim, ctrl = self.sim, self.ctrl
        samples = sim.take_imu_samples()
        if self.imu_delay_s > 0.0:
            self._imu_queue.extend(samples)
            samples = []
            while self._imu_queue and self._imu_queue[0].stamp_s <= sim.time_s - self.imu_delay_s + 1e-9:
                samples.append(self._imu_queue.popleft())
        if samples:
            self.imu = samples[-1]
            self._imu_new = True
        gt = sim.ground_truth()
        dt = 0.0
        if self._period % self.control_every == 0:
            meas = sim.joint_measurements()
            est = estimate_from_ground_truth(gt, self.imu)
            if not self.estimate_healthy:
                est = dataclasses.replace(est, healthy=False)
            t0 = time.perf_counter()
            # a sample that arrived since the last tick is new to the controller
            cmd = ctrl.tick(meas, self.imu if self._imu_new else None, est, self.cmd_vel,
                            meas.stamp_s)
            dt = time.perf_counter() - t0
            self._imu_new = False
            self._in_flight.append((self._period + self.latency_periods, cmd))
        while self._in_flight and self._in_flight[0][0] <= self._period:
            sim.set_command(self._in_flight.popleft()[1])
        self._period += 1
        sim.step()
        if record:
            tr = self.trace
            pitch, roll = pitch_roll_of(gt.orientation_world_xyzw)
            tr.t.append(gt.stamp_s)
            tr.x.append(float(gt.position_world_m[0]))
            tr.y.append(float(gt.position_world_m[1]))
            tr.z.append(float(gt.position_world_m[2]))
            tr.vx.append(float(gt.linear_velocity_world_m_s[0]))
            tr.pitch.append(pitch)
            tr.roll.append(roll)
            tr.yaw.append(quat_xyzw_to_roll_pitch_yaw(gt.orientation_world_xyzw)[2])
            st = ctrl._state
            tr.gait.append(st.gait)
            tr.phase.append(st.phase)
            tr.tick_s.append(dt)

    def run(self, duration_s: float, record: bool = True, until=None) -> None:
        """Step for duration_s of simulated time (or until until(self) is true)."""
        n = int(round(duration_s / self.sim.config.control_period_s))
        for _ in range(n):
            self.step(record)
            if until is not None and until(self):
                break

    def stand_up(self, timeout_s: float = 6.0) -> None:
        ok, msg = self.ctrl.request_gait("stand")
        assert ok, msg
        self.run(timeout_s, until=lambda cl: cl.ctrl.state().phase == "balance")


def apexes(trace, start=0):
    """Highest base z of each flight phase from index start on."""
    z = np.asarray(trace.z[start:])
    flight = np.asarray(trace.phase[start:]) == "flight"
    out, i = [], 0
    while i < len(z):
        if flight[i]:
            j = i
            while j < len(z) and flight[j]:
                j += 1
            out.append(z[i:j].max())
            i = j
        else:
            i += 1
    return np.asarray(out)


def jump_heights(trace, start, nominal_base_z_m, skip=2):
    """Apex heights above nominal_base_z_m of the flights from index start on, less the first
    ``skip`` (the pronking is still building up) and less a last flight the trace stops in
    (its apex may not have been reached)."""
    h = apexes(trace, start)
    if len(trace.phase) and trace.phase[-1] == "flight":
        h = h[:-1]
    return h[skip:] - nominal_base_z_m
