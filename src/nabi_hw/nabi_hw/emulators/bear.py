"""BEAR bus emulator: several actuators with register tables and simple motor dynamics,
answering the real byte protocol (PING, READ/WRITE status and config, SAVE_CFG, BULK_COMM)
on a pseudo-terminal.

Run it in a thread (:class:`BearEmulator`, a context manager) or as a process::

    python -m nabi_hw.emulators.bear --link /tmp/nabi_front --ids 1 2 3 \\
        [--corrupt-probability 0.01] [--drop-probability 0.01] [--late-probability 0.01] \\
        [--vanish-rate-hz 0.1] [--seed 0] [--state-file /tmp/front.json]

(SIGUSR1 unplugs the port, SIGUSR2 replugs it, SIGTERM ends.)

Motor model, per actuator (output side of the 10:1 gearbox)::

    di_q/dt   = (i_cmd - i_q) / tau_i                 first-order current loop
    J dw/dt   = K_T i_q - b w                         rotor + load inertia, viscous friction
    dtheta/dt = w

integrated semi-implicitly in steps of at most ``max_step_s``, lazily up to the time of each
packet. ``i_cmd`` by mode and ``torque_enable`` (protocols.md, "Modes"): mode 0 ``goal_iq``;
mode 1 ``k_v (goal_velocity - w)``; mode 2 ``k_p (goal_position - theta) - k_d w``; mode 3
``goal_iq + P_force (goal_position - theta) - D_force w``; damping (torque_enable 3)
``-k_damp w``; off 0; all clamped to ``limit_i_max``. The emulator's own k_v, k_p, k_d stand in
for the BEAR's cascaded PIDs, whose gains are in firmware units we do not model.

Watchdog: in mode 0 with torque enabled, no write within ``watchdog_timeout`` us sets error bit
3 and switches to damping (torque_enable reads 3). E-stop: torque_enable := 3 does the same;
torque_enable := 0 clears it; torque_enable := 1 is refused while it is latched. A corrupt packet
sets the communication warning (bit 0), reported once.
"""
from __future__ import annotations

import argparse
import math
import struct
import sys
import time
from dataclasses import dataclass
from typing import Sequence

from ..core.bear_protocol import (BROADCAST_ID, ERROR_BYTE_MARKER, BearFrame,
                                  BearProtocolError, BearStreamParser, ErrorFlags, Instruction,
                                  decode_bulk_request, encode_packet)
from ..core.bear_registers import Mode, RegisterTable, TorqueEnable, default_register_table
from .pty_server import FaultConfig, PtyEmulator, add_fault_arguments, faults_from_args, run_cli

FIRMWARE_VERSION = 0x0206
HARDWARE_VERSION = 0x0004

CONFIG_DEFAULTS = {
    "id": 1, "mode": 0, "baudrate": 8, "homing_offset": 0.0,
    "p_gain_id": 0.001, "i_gain_id": 0.0001, "d_gain_id": 0.0,
    "p_gain_iq": 0.001, "i_gain_iq": 0.0001, "d_gain_iq": 0.0,
    "p_gain_velocity": 0.2, "i_gain_velocity": 0.001, "d_gain_velocity": 0.0,
    "p_gain_position": 0.01, "i_gain_position": 2e-5, "d_gain_position": 0.0,
    "p_gain_force": 0.0, "i_gain_force": 0.0, "d_gain_force": 0.0,
    "limit_acc_max": 5.0, "limit_i_max": 5.0, "limit_velocity_max": 100.0,
    "limit_position_min": -8 * math.pi, "limit_position_max": 8 * math.pi,
    "min_voltage": 6.0, "max_voltage": 40.0, "watchdog_timeout": 0,
    "temp_limit_low": 80.0, "temp_limit_high": 100.0,
}
"""Factory configuration (protocols.md defaults)."""


@dataclass(frozen=True)
class MotorParameters:
    """Emulated actuator physics (output side)."""

    torque_constant_nm_per_a: float = 0.53
    """32 N m peak at 60 A (Table 3.2)."""
    inertia_kg_m2: float = 0.01
    viscous_damping_nm_s_per_rad: float = 0.02
    current_time_constant_s: float = 0.0003
    velocity_gain_a_s_per_rad: float = 1.0
    position_gain_a_per_rad: float = 20.0
    position_damping_a_s_per_rad: float = 1.0
    estop_damping_a_s_per_rad: float = 2.0
    max_step_s: float = 0.0005
    max_integration_s: float = 0.1
    """Longest stretch integrated at once; beyond it the state just waits (bounded CPU)."""
    supply_voltage_v: float = 30.0
    ambient_temperature_c: float = 25.0
    heating_c_per_a2: float = 0.01


class EmulatedActuator:
    """One BEAR: register banks, error flags, and the motor model."""

    def __init__(self, actuator_id: int, table: RegisterTable, params: MotorParameters,
                 now_s: float, position_rad: float = 0.0):
        self.id = actuator_id
        self.table = table
        self.params = params
        self.config: dict[int, float | int] = {}
        for reg in table.bank("config"):
            self.config[reg.address] = CONFIG_DEFAULTS.get(reg.name, 0)
        self.config[table.config("id").address] = actuator_id
        self.flash = dict(self.config)
        self.status: dict[int, float | int] = {r.address: (0 if r.type == "u32" else 0.0)
                                               for r in table.bank("status")}
        self.theta = position_rad
        self.omega = 0.0
        self.iq = 0.0
        self.flags = 0
        self.comm_warning = False
        self.saves = 0
        self.last_update_s = now_s
        self.last_command_s = now_s
        self.writes_received = 0
        a = table.config
        s = table.status
        self._a_mode = a("mode").address
        self._a_wd = a("watchdog_timeout").address
        self._a_imax = a("limit_i_max").address
        self._a_pmin = a("limit_position_min").address
        self._a_pmax = a("limit_position_max").address
        self._a_pf = a("p_gain_force").address
        self._a_df = a("d_gain_force").address
        self._a_tlow = a("temp_limit_low").address
        self._a_te = s("torque_enable").address
        self._a_giq = s("goal_iq").address
        self._a_gvel = s("goal_velocity").address
        self._a_gpos = s("goal_position").address
        self._present = (s("present_id").address, s("present_iq").address,
                         s("present_velocity").address, s("present_position").address)
        self._a_volt = s("input_voltage").address
        self._a_temps = (s("winding_temperature").address, s("powerstage_temperature").address,
                         s("ic_temperature").address)
        self._a_err = s("error_status").address
        self._a_warn = s("warning_status").address
        self._struct = {}
        self._publish()

    # -------------------------------------------------------------- registers

    def _code(self, bank: str, address: int) -> str:
        reg = self.table.at(bank, address)  # type: ignore[arg-type]
        return "I" if reg is None or reg.type == "u32" else "f"

    def read_raw(self, bank: str, address: int) -> bytes:
        regs = self.status if bank == "status" else self.config
        value = regs.get(address, 0)
        code = self._code(bank, address)
        try:
            return struct.pack("<" + code, value)
        except struct.error:
            return b"\x00\x00\x00\x00"

    def write_raw(self, bank: str, address: int, raw: bytes, now_s: float) -> None:
        reg = self.table.at(bank, address)  # type: ignore[arg-type]
        if reg is None or reg.read_only:
            return
        (value,) = struct.unpack("<" + reg.struct_code, raw)
        if reg.type == "f32" and not math.isfinite(value):
            self.comm_warning = True
            return
        if bank == "config":
            if reg.address == self._a_wd:
                value = min(int(value), 10_000_000)
            self.config[address] = value
            return
        self.writes_received += 1
        self.last_command_s = now_s
        if address == self._a_te:
            self._set_torque_enable(int(value))
        else:
            self.status[address] = value

    def _set_torque_enable(self, value: int) -> None:
        current = self.status[self._a_te]
        if value == TorqueEnable.DAMPING:
            self.status[self._a_te] = int(TorqueEnable.DAMPING)
            self.flags |= ErrorFlags.WATCHDOG
        elif value == TorqueEnable.OFF:
            self.status[self._a_te] = int(TorqueEnable.OFF)
            self.flags &= ~ErrorFlags.WATCHDOG
        elif value == TorqueEnable.ON:
            if current != TorqueEnable.DAMPING and current != TorqueEnable.CRITICAL_ERROR:
                self.status[self._a_te] = int(TorqueEnable.ON)

    def save(self) -> bool:
        if self.status[self._a_te] != TorqueEnable.OFF:
            return False
        self.flash = dict(self.config)
        self.saves += 1
        return True

    def error_byte(self) -> int:
        b = ERROR_BYTE_MARKER | (self.flags & 0x7E)
        if self.comm_warning:
            b |= ErrorFlags.COMMUNICATION
            self.comm_warning = False
        return b

    # -------------------------------------------------------------- dynamics

    def advance(self, now_s: float) -> None:
        """Integrate the motor up to ``now_s`` and apply the watchdog."""
        p = self.params
        cfg, st = self.config, self.status
        te = st[self._a_te]
        wd_us = cfg[self._a_wd]
        if (wd_us and te == TorqueEnable.ON and cfg[self._a_mode] == Mode.TORQUE
                and now_s - self.last_command_s > wd_us * 1e-6):
            trip_s = self.last_command_s + wd_us * 1e-6
            self._integrate(max(self.last_update_s, trip_s))
            st[self._a_te] = int(TorqueEnable.DAMPING)
            self.flags |= ErrorFlags.WATCHDOG
        self._integrate(now_s)
        self._publish()

    def _current_command(self) -> float:
        p = self.params
        cfg, st = self.config, self.status
        te = st[self._a_te]
        if te == TorqueEnable.ON:
            mode = cfg[self._a_mode]
            if mode == Mode.TORQUE:
                i = st[self._a_giq]
            elif mode == Mode.VELOCITY:
                i = p.velocity_gain_a_s_per_rad * (st[self._a_gvel] - self.omega)
            elif mode == Mode.POSITION:
                i = (p.position_gain_a_per_rad * (st[self._a_gpos] - self.theta)
                     - p.position_damping_a_s_per_rad * self.omega)
            else:
                i = (st[self._a_giq] + cfg[self._a_pf] * (st[self._a_gpos] - self.theta)
                     - cfg[self._a_df] * self.omega)
        elif te == TorqueEnable.DAMPING:
            i = -p.estop_damping_a_s_per_rad * self.omega
        else:
            i = 0.0
        imax = cfg[self._a_imax]
        return max(-imax, min(imax, i))

    def _integrate(self, until_s: float) -> None:
        p = self.params
        dt_total = until_s - self.last_update_s
        if dt_total <= 0:
            return
        self.last_update_s = until_s
        dt_total = min(dt_total, p.max_integration_s)
        steps = max(1, math.ceil(dt_total / p.max_step_s))
        dt = dt_total / steps
        a_i = min(1.0, dt / p.current_time_constant_s)
        inv_j = 1.0 / p.inertia_kg_m2
        for _ in range(steps):
            self.iq += (self._current_command() - self.iq) * a_i
            torque = p.torque_constant_nm_per_a * self.iq - p.viscous_damping_nm_s_per_rad \
                * self.omega
            self.omega += torque * inv_j * dt
            self.theta += self.omega * dt

    def _publish(self) -> None:
        st, cfg, p = self.status, self.config, self.params
        a_id, a_iq, a_vel, a_pos = self._present
        st[a_id] = 0.0
        st[a_iq] = self.iq
        st[a_vel] = self.omega
        st[a_pos] = self.theta
        st[self._a_volt] = p.supply_voltage_v
        heat = p.heating_c_per_a2 * self.iq * self.iq
        t_w = p.ambient_temperature_c + heat
        st[self._a_temps[0]] = t_w
        st[self._a_temps[1]] = p.ambient_temperature_c + 0.5 * heat
        st[self._a_temps[2]] = p.ambient_temperature_c + 5.0
        if t_w > cfg[self._a_tlow]:
            self.flags |= ErrorFlags.OVERHEAT
        else:
            self.flags &= ~ErrorFlags.OVERHEAT
        if cfg[self._a_mode] in (Mode.VELOCITY, Mode.POSITION) and \
                not cfg[self._a_pmin] <= self.theta <= cfg[self._a_pmax]:
            self.flags |= ErrorFlags.JOINT_LIMIT
        else:
            self.flags &= ~ErrorFlags.JOINT_LIMIT
        st[self._a_err] = self.flags & 0x7C
        st[self._a_warn] = self.flags & 0x03

    def snapshot(self) -> dict:
        t = self.table
        return {"id": self.id,
                "status": {r.name: self.status.get(r.address) for r in t.bank("status")},
                "config": {r.name: self.config.get(r.address) for r in t.bank("config")},
                "error_flags": self.flags, "saves": self.saves,
                "writes_received": self.writes_received}


class BearBusModel:
    """The actuators of one chain answering instruction packets (no I/O, explicit time)."""

    def __init__(self, actuator_ids: Sequence[int], now_s: float = 0.0,
                 table: RegisterTable | None = None, params: MotorParameters | None = None,
                 initial_positions_rad: Sequence[float] | None = None):
        table = table or default_register_table()
        params = params or MotorParameters()
        if initial_positions_rad is None:
            initial_positions_rad = [0.0] * len(actuator_ids)
        if len(initial_positions_rad) != len(actuator_ids):
            raise ValueError("one initial position per actuator")
        if len(set(actuator_ids)) != len(actuator_ids):
            raise ValueError(f"duplicate actuator IDs {actuator_ids}")
        self.table = table
        self.actuators = {i: EmulatedActuator(i, table, params, now_s, q)
                          for i, q in zip(actuator_ids, initial_positions_rad)}
        self.requests = 0
        self.bulk_requests = 0
        self.corrupt_received = 0
        self.ignored = 0

    def corrupt_packet(self) -> None:
        """A packet failed its checksum: every actuator flags a communication warning."""
        self.corrupt_received += 1
        for a in self.actuators.values():
            a.comm_warning = True

    def tick(self, now_s: float) -> None:
        for a in self.actuators.values():
            a.advance(now_s)

    def handle(self, frame: BearFrame, now_s: float) -> list[bytes]:
        """Status packets answering one instruction (empty for writes)."""
        self.requests += 1
        inst = frame.code
        if inst == Instruction.BULK_COMM:
            return self._bulk(frame, now_s)
        if frame.id == BROADCAST_ID:
            targets = list(self.actuators.values())
        elif frame.id in self.actuators:
            targets = [self.actuators[frame.id]]
        else:
            return []
        p = frame.data
        replies = []
        for a in targets:
            a.advance(now_s)
            if inst == Instruction.PING:
                replies.append(encode_packet(a.id, a.error_byte(),
                                             struct.pack("<II", FIRMWARE_VERSION,
                                                         HARDWARE_VERSION)))
            elif inst in (Instruction.READ_STAT, Instruction.READ_CFG):
                bank = "status" if inst == Instruction.READ_STAT else "config"
                if not p or len(p) > 60:
                    a.comm_warning = True
                    continue
                data = b"".join(a.read_raw(bank, addr) for addr in p)
                replies.append(encode_packet(a.id, a.error_byte(), data))
            elif inst in (Instruction.WRITE_STAT, Instruction.WRITE_CFG):
                bank = "status" if inst == Instruction.WRITE_STAT else "config"
                if not p or len(p) % 5:
                    a.comm_warning = True
                    continue
                for off in range(0, len(p), 5):
                    a.write_raw(bank, p[off], p[off + 1:off + 5], now_s)
                a.advance(now_s)
            elif inst == Instruction.SAVE_CFG:
                a.save()
            elif inst == Instruction.SET_POSI and len(p) == 8:
                a.theta = struct.unpack("<ff", p)[0]
            else:
                self.ignored += 1
                a.comm_warning = True
        return replies if frame.id != BROADCAST_ID else []

    def _bulk(self, frame: BearFrame, now_s: float) -> list[bytes]:
        self.bulk_requests += 1
        try:
            req = decode_bulk_request(frame)
        except BearProtocolError:
            self.corrupt_packet()
            return []
        replies = []
        for aid, values in zip(req.ids, req.writes):
            a = self.actuators.get(aid)
            if a is None:
                continue
            a.advance(now_s)
            for addr, raw in zip(req.write_addresses, values):
                a.write_raw("status", addr, raw, now_s)
            if req.read_addresses:
                data = b"".join(a.read_raw("status", addr) for addr in req.read_addresses)
                replies.append(encode_packet(aid, a.error_byte(), data))
        return replies

    def snapshot(self) -> dict:
        return {"actuators": {str(i): a.snapshot() for i, a in self.actuators.items()},
                "requests": self.requests, "bulk_requests": self.bulk_requests,
                "corrupt_received": self.corrupt_received}


class BearEmulator(PtyEmulator):
    """A BEAR chain on a pty at ``link_path``.

    Args:
        link_path: where the port appears (a symlink).
        actuator_ids: the emulated actuators.
        faults: fault injection on replies (per status packet) and port vanishing.
        model: an existing :class:`BearBusModel` (default: a fresh one for the IDs).
    """

    tick_s = 0.002

    def __init__(self, link_path: str, actuator_ids: Sequence[int] = (1, 2, 3),
                 faults: FaultConfig | None = None, model: BearBusModel | None = None,
                 state_file: str | None = None, state_period_s: float = 0.1):
        super().__init__(link_path, faults, state_file, state_period_s)
        self.model = model or BearBusModel(actuator_ids, now_s=time.monotonic())
        self._parser = BearStreamParser()

    def on_plug(self, now: float) -> None:
        self._parser.reset()

    def on_bytes(self, data: bytes, now: float) -> None:
        out = []
        for ev in self._parser.feed(data):
            if isinstance(ev, BearFrame):
                for reply in self.model.handle(ev, now):
                    reply, delay = self.faults.outgoing(reply)
                    if reply is None:
                        continue
                    if delay:
                        self.schedule(reply, now + delay)
                    else:
                        out.append(reply)
            elif ev.kind != "garbage":
                self.model.corrupt_packet()
        if out:  # all replies of one request in one write, as they follow each other on the bus
            self._write(b"".join(out))

    def on_tick(self, now: float) -> float | None:
        self.model.tick(now)
        return now + self.tick_s

    def snapshot(self) -> dict:
        snap = self.model.snapshot()
        snap["faults"] = self.fault_counts()
        return snap

    def actuator(self, actuator_id: int) -> EmulatedActuator:
        return self.model.actuators[actuator_id]

    def status(self, actuator_id: int, name: str):
        """A status register's current value (read under the emulator's lock)."""
        with self.lock:
            a = self.model.actuators[actuator_id]
            return a.status[a.table.status(name).address]

    def config(self, actuator_id: int, name: str):
        with self.lock:
            a = self.model.actuators[actuator_id]
            return a.config[a.table.config(name).address]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m nabi_hw.emulators.bear",
                                     description="Emulated BEAR actuator chain on a pty.")
    add_fault_arguments(parser)
    parser.add_argument("--ids", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--initial-positions-rad", type=float, nargs="+", default=None)
    args = parser.parse_args(argv)
    try:
        model = BearBusModel(args.ids, now_s=time.monotonic(),
                             initial_positions_rad=args.initial_positions_rad)
        emulator = BearEmulator(args.link, args.ids, faults_from_args(args), model,
                                args.state_file, args.state_period_s)
    except ValueError as exc:
        parser.error(str(exc))
    return run_cli(emulator)


if __name__ == "__main__":
    sys.exit(main())
