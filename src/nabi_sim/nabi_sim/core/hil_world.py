"""The hardware-in-the-loop world: the simulated NABi-2 behind its own buses, at the byte level.

The robot's graph (`scripts/nabi robot`: two bear_manager processes, imu_manager, estimator,
gait controller) talks to serial ports. This world serves those ports on pseudo-terminals --
both BEAR chains (nabi_hw.emulators.bear: the real byte protocol and register banks) and the
VN-100 (nabi_hw.emulators.vn100) -- and behind them steps the one MJCF model on the wall clock
with the simulator's own actuator law (nabi_sim.core.actuator.BearActuatorBank: one BEAR model
for `sim` and `hil`) and IMU model (nabi_sim.core.imu):

* every physics step (0.5 ms) each actuator evaluates the law its registers say -- mode,
  goal_position/velocity/iq, p/d_gain_force in the configured unit, limit_i_max, torque_enable
  (ON, DAMPING, OFF) -- on its own encoder reading and filtered velocity, exactly as `sim_node`
  evaluates a JointCommand (:func:`resolve_law`);
* a bulk request is answered from the actuators' measurements at the instant it arrives, after
  the wire time of the exchange (nabi_hw.emulators.bear.WireModel: 10 bit times per byte at
  8 Mbps plus the actuator's turnaround), so that the managers block on the bus as they do on
  the robot instead of spinning;
* the VN-100 sends, at the rate the imu_manager configured, the newest sample of the
  simulator's IMU model, converted to the device's NED/FRD frames.

The world runs on the wall clock: the physics is caught up to the wall clock (0.5 ms steps)
before every request is answered, and at least every ``physics_batch_s`` (2 ms) between
requests; when it is more than ``max_behind_s`` behind (the process was held up), the world's
clock slips (counted) rather than racing to catch up. Everything here is plain Python over
nabi_hw's emulators and nabi_sim's physics, no ROS: :func:`main` runs it as a process of its own
(`scripts/nabi hil`'s default), the node `nabi_sim.hil_world_node` is a thin layer over the same
world that also publishes the ground truth.

Faults are scripted at the byte level (:class:`FaultEvent`, ``KIND[:TARGET]@START[+DURATION]``;
nabi_sim.core.hil_faults holds it and :class:`FaultRecord`, both exported here too) and each is
measured from the actuators' registers, which are the truth of what the robot did:
when every actuator of the affected chain was in damping, whether an actuator was driven
(torque_enable ON) after that before the operator re-armed, and when it was driven again.
"""
from __future__ import annotations

import math
import select
import time
from dataclasses import dataclass
from typing import Callable, Sequence

from nabi_hw.core.bear_registers import Mode, TorqueEnable, force_gain_scale
from nabi_hw.emulators.bear import BearBusModel, BearEmulator, MotorParameters, PlantActuator, WireModel
from nabi_hw.emulators.vn100 import SampledVn100Model, Vn100Emulator
from nabi_model.errors import ConfigError
from nabi_model.names import JOINT_NAMES
from nabi_model.robot_interface import (MODE_DAMPING, MODE_IMPEDANCE, MODE_POSITION, MODE_TORQUE,
                                        MODE_VELOCITY)

from nabi_sim.core.actuator import TORQUE_DAMPING, TORQUE_OFF, TORQUE_ON, ActuatorConfig
from nabi_sim.core.hil_faults import FAULT_KINDS, FaultEvent, FaultRecord  # noqa: F401 (FAULT_KINDS exported)
from nabi_sim.core.simulation import Simulation, SimulationError

_ON, _DAMPING = int(TorqueEnable.ON), int(TorqueEnable.DAMPING)
_JOINT_MODE = {int(Mode.TORQUE): MODE_TORQUE, int(Mode.VELOCITY): MODE_VELOCITY,
               int(Mode.POSITION): MODE_POSITION, int(Mode.FORCE): MODE_IMPEDANCE}


@dataclass(frozen=True)
class ChainWiring:
    """What the world needs of one limb chain: where its port appears, its actuators, and the
    joint <-> actuator map the robot is built with (as in hardware.yaml)."""

    name: str
    link_path: str
    actuator_ids: tuple[int, ...]
    joint_names: tuple[str, ...]
    polarity: tuple[int, ...]
    offsets_rad: tuple[float, ...]


def resolve_law(registers: tuple, polarity: int, offset_rad: float, gain_nm_per_unit: float,
                torque_constant_nm_per_a: float, actuator: ActuatorConfig) -> tuple:
    """One actuator's registers (PlantActuator.registers(), actuator frame) as the joint-frame
    law of BearActuatorBank.set_law: (kp, kd, q_goal, qd_goal, ff, torque_limit, torque_enable,
    mode). The modes of protocols.md: 0 current (tau = K_T goal_iq), 1 velocity, 2 position (the
    inner loops as the simulator models them, ActuatorConfig), 3 direct force
    (tau = K_T goal_iq + g P (goal_position - q) - g D qd, g = N m per register unit of the
    configured force-gain unit); damping (torque_enable 3) the simulator's damping; off (0) or a
    critical error no torque. The current limit bounds every mode: |tau| <= K_T limit_i_max.

    Joint frame: q = p (q_act - o), so goal_position maps to p (goal - o) and torques,
    velocities and currents by p; the gains are polarity-free (p^2 = 1)."""
    te, mode, giq, gvel, gpos, p_gain, d_gain, imax = registers
    k_t = torque_constant_nm_per_a
    limit = k_t * imax
    p = polarity
    if te == _ON:
        if mode == Mode.TORQUE:
            return 0.0, 0.0, 0.0, 0.0, p * k_t * giq, limit, TORQUE_ON, MODE_TORQUE
        if mode == Mode.VELOCITY:
            return (0.0, actuator.velocity_kp_nm_s_per_rad, 0.0, p * gvel, 0.0, limit, TORQUE_ON,
                    MODE_VELOCITY)
        if mode == Mode.POSITION:
            return (actuator.position_kp_nm_per_rad, actuator.position_kd_nm_s_per_rad,
                    p * (gpos - offset_rad), 0.0, 0.0, limit, TORQUE_ON, MODE_POSITION)
        return (gain_nm_per_unit * p_gain, gain_nm_per_unit * d_gain, p * (gpos - offset_rad), 0.0,
                p * k_t * giq, limit, TORQUE_ON, MODE_IMPEDANCE)
    if te == _DAMPING:
        return 0.0, actuator.damping_nm_s_per_rad, 0.0, 0.0, 0.0, limit, TORQUE_DAMPING, MODE_DAMPING
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, TORQUE_OFF, MODE_DAMPING


@dataclass
class WorldStatistics:
    physics_steps: int = 0
    clock_slips: int = 0
    slipped_s: float = 0.0
    simulation_resets: int = 0
    late_wakes: int = 0
    """Turns that began more than 2 ms after the wait's end (the thread was held up: CPU
    starvation, the kernel's real-time throttling or the interpreter lock)."""
    longest_late_wake_s: float = 0.0
    longest_turn_s: float = 0.0
    """Longest processing of one turn (physics, ports, hooks), s."""


class HilWorld:
    """The simulated robot behind pty serial ports (see the module docstring).

    Args:
        sim: a Simulation whose control period is one physics step.
        chains: the limb chains' wiring.
        imu_link: where the VN-100's port appears.
        force_gain_unit: how the emulated BEARs read the direct-force gains.
        wire: the bus's wire-time model.
        faults: scripted faults.
        max_behind_s: further behind the wall clock than this, the world's clock slips.
        physics_batch_s: longest the physics waits, between requests, before it catches up.
        clock: monotonic seconds.
    """

    def __init__(self, sim: Simulation, chains: Sequence[ChainWiring], imu_link: str, *,
                 force_gain_unit: str = "a_per_rad", wire: WireModel | None = None,
                 faults: Sequence[FaultEvent] = (), max_behind_s: float = 0.005,
                 physics_batch_s: float = 0.002, clock: Callable[[], float] = time.monotonic):
        if abs(sim.config.control_period_s - sim.physics_dt_s) > 1e-12:
            raise ConfigError("control_period_s", "the world steps one physics step at a time")
        self.sim = sim
        self.force_gain_unit = force_gain_unit
        self.clock = clock
        self.wire = wire or WireModel()
        self.max_behind_s = max_behind_s
        self.physics_batch_s = physics_batch_s
        self.stats = WorldStatistics()
        act_cfg = sim.config.actuator
        self._actuator_config = act_cfg
        self._k_t = act_cfg.torque_constant_nm_per_a
        self._gain = 1.0 / force_gain_scale(force_gain_unit, self._k_t)  # N m per register unit
        index = {name: i for i, name in enumerate(JOINT_NAMES)}
        now = clock()
        bank = sim.actuators
        params = MotorParameters(torque_constant_nm_per_a=self._k_t)
        self.chains: dict[str, BearEmulator] = {}
        self._actuators: list[tuple[PlantActuator, int, int, float]] = []  # (a, joint, p, o)
        self._chain_actuators: dict[str, list[PlantActuator]] = {}
        for chain in chains:
            joints = [index[j] for j in chain.joint_names]
            measure = {}
            for aid, j, p, o in zip(chain.actuator_ids, joints, chain.polarity, chain.offsets_rad):
                measure[aid] = self._measurement(bank, j, p, o)

            def factory(aid, table, params, now_s, q0, measure=measure):
                return PlantActuator(aid, table, params, now_s, measure[aid], force_gain_unit)

            model = BearBusModel(chain.actuator_ids, now_s=now, params=params,
                                 force_gain_unit=force_gain_unit, actuator_factory=factory)
            emulator = BearEmulator(chain.link_path, chain.actuator_ids, model=model, wire=self.wire)
            emulator.on_frame = self._registers_changed
            self.chains[chain.name] = emulator
            self._chain_actuators[chain.name] = [model.actuators[aid] for aid in chain.actuator_ids]
            for aid, j, p, o in zip(chain.actuator_ids, joints, chain.polarity, chain.offsets_rad):
                self._actuators.append((model.actuators[aid], j, p, o))
        if sorted(j for _, j, _, _ in self._actuators) != list(range(len(JOINT_NAMES))):
            raise ConfigError("chains", f"the chains must drive each of {JOINT_NAMES} once")
        self.imu_model = SampledVn100Model(now)
        self.imu = Vn100Emulator(imu_link, model=self.imu_model)
        self.emulators = [*self.chains.values(), self.imu]
        self._dirty = True
        self._records = [FaultRecord(e) for e in sorted(faults, key=lambda e: e.start_s)]
        self._t0 = now
        self._steps = 0
        self._observed_s = 0.0
        self._started = False

    @staticmethod
    def _measurement(bank, j: int, p: int, o: float):
        k_t = bank.config.torque_constant_nm_per_a

        def measure() -> tuple[float, float, float]:
            q = bank._last_list[j]
            return p * q + o, p * bank._qd_list[j], p * bank._tau_list[j] / k_t
        return measure

    # ------------------------------------------------------------------ life cycle

    def open(self) -> None:
        """Make the ports appear (the world's time starts now)."""
        for em in self.emulators:
            em.open_driven()
        self._t0 = self.clock()
        self._steps = 0
        self._started = True

    def close(self) -> None:
        for em in self.emulators:
            em.close_driven()
        self._started = False

    @property
    def time_s(self) -> float:
        """World time: the physics' time (s since open, less the slips)."""
        return self._steps * self.sim.physics_dt_s

    # ------------------------------------------------------------------ the loop

    def _registers_changed(self, now: float) -> None:
        self._dirty = True

    def _update_laws(self) -> None:
        cfg, gain, k_t = self._actuator_config, self._gain, self._k_t
        n = len(JOINT_NAMES)
        law = [None] * n
        for a, j, p, o in self._actuators:
            law[j] = resolve_law(a.registers(), p, o, gain, k_t, cfg)
        self.sim.actuators.set_law(*(list(column) for column in zip(*law)))
        self._dirty = False

    def run(self, should_stop: Callable[[], bool], on_step: Callable[["HilWorld"], None] | None = None,
            on_idle: Callable[[float], None] | None = None) -> None:
        """Serve the ports and step the physics on the wall clock until ``should_stop()``.
        ``on_step(world)`` runs after every physics step, ``on_idle(slack_s)`` before each
        wait (the garbage collector's chance: nabi_model.realtime.IdleCollector)."""
        if not self._started:
            self.open()
        dt = self.sim.physics_dt_s
        batch = max(1, round(self.physics_batch_s / dt))
        clock = self.clock
        due = {id(em): 0.0 for em in self.emulators}
        sim = self.sim
        while not should_stop():
            now = clock()
            # physics is caught up to the instant of every request before it is answered, so
            # between requests it may run in batches: a wake-up every physics_batch_s, not every
            # step (each wake-up of a Python loop costs what several physics steps cost)
            wake = self._t0 + (self._steps + batch) * dt
            for em in self.emulators:
                t = due[id(em)]
                if t < wake:
                    wake = t
            fds = [em.link.master_fd for em in self.emulators if em.link.master_fd is not None]
            if on_idle is not None and wake - now > 0:
                on_idle(wake - now)
                now = clock()
            timeout = max(0.0, wake - now)
            try:  # a zero timeout still polls: input waiting is taken in every turn
                readable, _, _ = select.select(fds, [], [], timeout)
            except (OSError, ValueError):
                readable = []
            turn_start = clock()
            late = turn_start - (now + timeout)  # beyond the whole wait: the thread was held up
            if late > 0.002:
                self.stats.late_wakes += 1
                if late > self.stats.longest_late_wake_s:
                    self.stats.longest_late_wake_s = late
            now = turn_start
            # physics first, so that a request is answered from the state of its instant
            behind = now - self._t0 - self._steps * dt
            if behind > self.max_behind_s:
                slip = behind - dt
                self._t0 += slip
                self.stats.clock_slips += 1
                self.stats.slipped_s += slip
            while self._t0 + (self._steps + 1) * dt <= now:
                if self._dirty:
                    self._update_laws()
                try:
                    sim.step()
                except SimulationError:
                    self.stats.simulation_resets += 1
                    sim.reset(sim.keyframe, sim.seed)
                self._steps += 1
                self.stats.physics_steps += 1
                samples = sim.take_imu_samples()
                if samples:
                    s = samples[-1]
                    self.imu_model.set_sample(s.orientation_xyzw, s.angular_velocity_rad_s,
                                              s.linear_acceleration_m_s2)
                if on_step is not None:
                    on_step(self)
            self._run_faults()
            for em in self.emulators:
                master = em.link.master_fd
                if (master is not None and master in readable) or now >= due[id(em)]:
                    with em.lock:
                        due[id(em)] = em.service(readable, now)
            if self._dirty:
                self._update_laws()
            self._observe()
            turn = clock() - turn_start
            if turn > self.stats.longest_turn_s:
                self.stats.longest_turn_s = turn

    # ------------------------------------------------------------------ faults

    def _apply(self, event: FaultEvent, on: bool) -> None:
        if event.kind == "silent":
            ids = self.chains[event.chain].model.silent_ids
            (ids.add if on else ids.discard)(event.actuator_id)
        elif event.kind == "stray":
            self.chains[event.chain].stray_prefix = b"\x5a" if on else b""
        elif event.kind == "corrupt":
            self.chains[event.chain].corrupt_until_s = math.inf if on else -math.inf
        elif event.kind == "unplug":
            em = self.chains[event.chain]
            with em.lock:
                em._do_unplug() if on else em._do_replug()
        elif event.kind == "imu_unplug":
            with self.imu.lock:
                self.imu._do_unplug() if on else self.imu._do_replug()
        elif event.kind == "imu_crc":
            self.imu.corrupt_until_s = math.inf if on else -math.inf

    def _run_faults(self) -> None:
        if not self._records:
            return
        t = self.time_s
        for rec in self._records:
            e = rec.event
            if rec.began_s is None and t >= e.start_s:
                rec.began_s = t
                if e.chain:
                    rec.armed = any(int(a.status[a._a_te]) == _ON
                                    for a in self._chain_actuators[e.chain])
                self._apply(e, True)
            elif rec.began_s is not None and rec.ended_s is None and e.duration_s \
                    and t >= e.start_s + e.duration_s:
                rec.ended_s = t
                self._apply(e, False)

    def _reachable(self, rec: FaultRecord, a: PlantActuator) -> bool:
        e = rec.event
        cut = rec.ended_s is None
        if e.kind == "silent":
            return not (cut and a.id == e.actuator_id)
        if e.kind == "unplug":
            return not cut
        return True

    def _observe(self) -> None:
        """Judge each fault of a chain from its actuators' torque_enable registers."""
        if not self._records:
            return
        t = self.time_s
        elapsed = t - self._observed_s
        self._observed_s = t
        for rec in self._records:
            e = rec.event
            if rec.began_s is None or not e.chain or not rec.armed:
                continue
            actuators = self._chain_actuators[e.chain]
            active = rec.ended_s is None
            on = [int(a.status[a._a_te]) == _ON for a in actuators]
            reachable = [self._reachable(rec, a) for a in actuators]
            if active and any(d and not ok for d, ok in zip(on, reachable)):
                rec.unreachable_driven_s += elapsed
            if rec.reachable_damped_s is None:
                if active and not any(d for d, ok in zip(on, reachable) if ok):
                    rec.reachable_damped_s = t
            elif active and any(d for d, ok in zip(on, reachable) if ok):
                rec.driven_after_damping = True
            if rec.all_damped_s is None:
                if not any(on):
                    rec.all_damped_s = t
            elif any(on):
                if active:
                    rec.driven_after_damping = True
                elif rec.rearmed_s is None:
                    rec.rearmed_s = t

    @property
    def fault_events(self) -> list[FaultEvent]:
        """The scripted faults, in the order they begin."""
        return [rec.event for rec in self._records]

    def fault_report(self) -> list[dict]:
        return [rec.as_dict() for rec in self._records]


# ------------------------------------------------------------------------------ the process

def world_from_hardware(config_file: str, *, seed: int = 0, keyframe: str = "stand",
                        force_gain_unit: str = "", turnaround_us: float = 20.0,
                        faults: Sequence[str] = ()) -> tuple[HilWorld, object]:
    """The world that serves the ports of a hardware YAML (nabi_hw.config), and that config.
    ``force_gain_unit`` '' = what the configuration says (the robot's truth may differ: name it).
    Raises ConfigError naming what is wrong."""
    from nabi_hw.config import load_hardware_config
    from nabi_hw.core.bear_registers import FORCE_GAIN_UNITS

    from nabi_sim.core.simulation import SimConfig
    hw = load_hardware_config(config_file)
    units = {c.force_gain_unit for c in hw.chains.values()}
    if force_gain_unit and force_gain_unit not in FORCE_GAIN_UNITS:
        raise ConfigError("force_gain_unit", f"{force_gain_unit!r} is not one of {FORCE_GAIN_UNITS}")
    if not force_gain_unit and len(units) > 1:
        raise ConfigError("force_gain_unit", f"the chains of {config_file} disagree ({units}): "
                                             f"name the robot's unit")
    unit = force_gain_unit or units.pop()
    chains = [ChainWiring(leg, c.port, c.actuator_ids, c.joint_names,
                          tuple(j.polarity for j in c.joints), tuple(j.offset_rad for j in c.joints))
              for leg, c in hw.chains.items()]
    events = [FaultEvent.parse(f, list(hw.chains)) for f in faults]
    sim = Simulation(SimConfig(control_period_s=0.0005, keyframe=keyframe, seed=seed))
    baud = next(iter(hw.chains.values())).baudrate
    if not 0 <= turnaround_us < 10_000:
        raise ConfigError("turnaround_us", f"must be in [0, 10000) us, got {turnaround_us}")
    world = HilWorld(sim, chains, hw.imu.port, force_gain_unit=unit,
                     wire=WireModel(baud, turnaround_us * 1e-6), faults=events)
    return world, hw


class TruthLog:
    """The base's true state every ``every_s`` of world time, kept in memory by the world's own
    loop (no middleware in it) and written as .npz at the end: MuJoCo's free joint -- position
    and world-frame linear velocity, orientation w x y z, angular velocity in the base frame --
    and the feet's true contacts (1/0, LEG_NAMES order), with the wall and world clocks."""

    COLUMNS = ("wall_time_s", "world_time_s", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz",
               "vx_world_m_s", "vy_world_m_s", "vz_world_m_s", "wx_rad_s", "wy_rad_s",
               "wz_rad_s", "front_contact", "back_contact")

    def __init__(self, physics_dt_s: float, every_s: float = 0.002):
        self._every = max(1, round(every_s / physics_dt_s))
        self.rows: list[tuple] = []

    def on_step(self, world: HilWorld) -> None:
        if world.stats.physics_steps % self._every:
            return
        d = world.sim.data
        q, v = d.qpos, d.qvel
        front, back = world.sim.foot_contacts().in_contact.tolist()
        self.rows.append((time.time(), world.time_s, q[0], q[1], q[2], q[3], q[4], q[5], q[6],
                          v[0], v[1], v[2], v[3], v[4], v[5], front, back))

    def write(self, path: str) -> None:
        import numpy as np
        table = np.array(self.rows, dtype=float).reshape(-1, len(self.COLUMNS))
        np.savez(path, **{name: table[:, k] for k, name in enumerate(self.COLUMNS)})


def statistics(world: HilWorld) -> dict:
    s = world.stats
    out = {"world_time_s": f"{world.time_s:.3f}", "physics_steps": s.physics_steps,
           "clock_slips": s.clock_slips, "slipped_s": f"{s.slipped_s:.3f}",
           "simulation_resets": s.simulation_resets, "late_wakes": s.late_wakes,
           "longest_late_wake_ms": f"{s.longest_late_wake_s * 1e3:.2f}",
           "longest_turn_ms": f"{s.longest_turn_s * 1e3:.2f}",
           "imu_packets_corrupted": world.imu.corrupted_scripted,
           "imu_bytes_out": world.imu.bytes_out}
    for name, em in world.chains.items():
        out[f"{name}_requests"] = em.model.requests
        out[f"{name}_bytes_in"] = em.bytes_in
        out[f"{name}_bytes_out"] = em.bytes_out
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """The world as a plain process (no middleware at all): ``python -m
    nabi_sim.core.hil_world --hardware-config YAML [--duration S] [--fault F ...] [--truth
    F.npz] [--report F.json]``. Real-time treatment from NABI_RT (nabi_model.realtime); SIGINT
    or SIGTERM end it cleanly (truth and report written). Exit 2 on a bad argument or
    configuration, naming it."""
    import argparse
    import json
    import os
    import signal
    import sys
    import threading

    from nabi_model import realtime
    parser = argparse.ArgumentParser(prog="python -m nabi_sim.core.hil_world",
                                     description="the hardware-in-the-loop world, no middleware")
    parser.add_argument("--hardware-config", required=True)
    parser.add_argument("--duration", type=float, default=0.0, help="wall seconds, 0 = until signalled")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--keyframe", default="stand")
    parser.add_argument("--force-gain-unit", default="")
    parser.add_argument("--turnaround-us", type=float, default=20.0)
    parser.add_argument("--fault", action="append", default=[])
    parser.add_argument("--truth", default="")
    parser.add_argument("--report", default="")
    args = parser.parse_args(argv)
    try:
        request = realtime.RealtimeRequest.from_environment()
        report = realtime.apply(request, 0)
        report = realtime.raise_loop_thread(report)
        world, _ = world_from_hardware(args.hardware_config, seed=args.seed, keyframe=args.keyframe,
                                       force_gain_unit=args.force_gain_unit,
                                       turnaround_us=args.turnaround_us, faults=args.fault)
    except (ConfigError, ValueError, OSError) as exc:
        print(f"hil_world: {exc}", file=sys.stderr)
        return 2
    print(f"hil_world: {report.line()}", file=sys.stderr, flush=True)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    truth = TruthLog(world.sim.physics_dt_s) if args.truth else None
    collector = realtime.IdleCollector()
    collector.start()
    start = time.monotonic()
    world.open()
    print(f"hil_world: serving {', '.join(f'{n} on {e.link_path}' for n, e in world.chains.items())}"
          f", VN-100 on {world.imu.link_path}; force gains read as {world.force_gain_unit}",
          file=sys.stderr, flush=True)
    try:
        world.run(lambda: stop.is_set() or (args.duration > 0
                                            and time.monotonic() - start >= args.duration),
                  truth.on_step if truth is not None else None, collector.maybe_collect)
    finally:
        collector.stop()
        world.close()
        if truth is not None:
            truth.write(args.truth)
        if args.report:
            out = {"statistics": {**statistics(world), "realtime": report.line(),
                                  "gc_collections": collector.collections,
                                  "gc_longest_ms": f"{collector.longest_s * 1e3:.3f}"},
                   "faults": world.fault_report()}
            with open(f"{args.report}.tmp", "w") as f:
                json.dump(out, f, indent=1)
            os.replace(f"{args.report}.tmp", args.report)
    return 0


if __name__ == "__main__":
    import sys
    sys.exit(main())
