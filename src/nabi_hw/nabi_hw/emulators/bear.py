r"""BEAR bus emulator: several actuators with register tables and simple motor dynamics,
answering the real byte protocol (PING, READ/WRITE status and config, SAVE_CFG, BULK_COMM)
on a pseudo-terminal.

Run it in a thread (:class:`BearEmulator`, a context manager) or as a process::

    python -m nabi_hw.emulators.bear --link /tmp/nabi_front --ids 1 2 3 \
        [--corrupt-probability 0.01] [--drop-probability 0.01] [--late-probability 0.01] \
        [--vanish-rate-hz 0.1] [--seed 0] [--state-file /tmp/front.json]

(SIGUSR1 unplugs the port, SIGUSR2 replugs it, SIGTERM ends.)

The actuators themselves (register banks, the motor model, the watchdog and the e-stop) are
in :mod:`nabi_hw.emulators.bear_actuator`; this module holds the chain that answers the
packets (:class:`BearBusModel`), the wire time (:class:`WireModel`), the pty server
(:class:`BearEmulator`) and the command line.
"""
from __future__ import annotations

import argparse
import math
import struct
import sys
import time
from dataclasses import dataclass
from typing import Sequence

from ..core.bear_bulk import decode_bulk_request
from ..core.bear_errors import BearProtocolError
from ..core.bear_packets import BROADCAST_ID, BearFrame, Instruction, encode_packet
from ..core.bear_registers import FORCE_GAIN_UNITS, RegisterTable, default_register_table
from ..core.bear_stream import BearStreamParser
from .bear_actuator import CONFIG_DEFAULTS, EmulatedActuator, MotorParameters, PlantActuator
from .pty_server import FaultConfig, PtyEmulator, add_fault_arguments, faults_from_args, run_cli

__all__ = ["BearBusModel", "WireModel", "BearEmulator", "main", "EmulatedActuator",
           "PlantActuator", "MotorParameters", "CONFIG_DEFAULTS", "FIRMWARE_VERSION",
           "HARDWARE_VERSION"]

FIRMWARE_VERSION = 0x0206
HARDWARE_VERSION = 0x0004


class BearBusModel:
    """The actuators of one chain answering instruction packets (no I/O, explicit time).

    ``actuator_factory(actuator_id, table, params, now_s, initial_position_rad)`` makes each
    actuator (default :class:`EmulatedActuator` with its own motor model). Actuators whose ID is
    in :attr:`silent_ids` neither hear nor answer (a broken daisy-chain cable; fault injection).
    """

    def __init__(self, actuator_ids: Sequence[int], now_s: float = 0.0,
                 table: RegisterTable | None = None, params: MotorParameters | None = None,
                 initial_positions_rad: Sequence[float] | None = None,
                 force_gain_unit: str = "a_per_rad", actuator_factory=None):
        table = table or default_register_table()
        params = params or MotorParameters()
        if initial_positions_rad is None:
            initial_positions_rad = [0.0] * len(actuator_ids)
        if len(initial_positions_rad) != len(actuator_ids):
            raise ValueError("one initial position per actuator")
        if len(set(actuator_ids)) != len(actuator_ids):
            raise ValueError(f"duplicate actuator IDs {actuator_ids}")
        if force_gain_unit not in FORCE_GAIN_UNITS:
            raise ValueError(f"force_gain_unit {force_gain_unit!r} not in {FORCE_GAIN_UNITS}")
        self.table = table
        if actuator_factory is None:
            def actuator_factory(i, table, params, now_s, q):
                return EmulatedActuator(i, table, params, now_s, q, force_gain_unit)
        self.actuators = {i: actuator_factory(i, table, params, now_s, q)
                          for i, q in zip(actuator_ids, initial_positions_rad)}
        self.silent_ids: set[int] = set()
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
            a.tick(now_s)

    def handle(self, frame: BearFrame, now_s: float) -> list[bytes]:
        """Status packets answering one instruction (empty for writes)."""
        self.requests += 1
        inst = frame.code
        if inst == Instruction.BULK_COMM:
            return self._bulk(frame, now_s)
        if frame.id == BROADCAST_ID:
            targets = [a for i, a in self.actuators.items() if i not in self.silent_ids]
        elif frame.id in self.actuators and frame.id not in self.silent_ids:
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
            if a is None or aid in self.silent_ids:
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


@dataclass(frozen=True)
class WireModel:
    """Time on the RS-485 wire: every byte takes 10 bit times (start, 8 data, stop) at
    ``baudrate``, and an actuator starts its reply ``turnaround_s`` after the request's last
    byte (the BEAR's processing and the transceiver's direction change). A reply therefore
    reaches the host ``transmit_s(request) + turnaround_s + transmit_s(replies)`` after the host
    sent the request: the USB adapter's write returns at once, so that is how long the host's
    read blocks on the robot. The pty itself moves bytes instantly."""

    baudrate: int = 8_000_000
    turnaround_s: float = 20e-6

    def __post_init__(self) -> None:
        if self.baudrate <= 0 or not 0 <= self.turnaround_s < 0.01:
            raise ValueError(f"wire model: baudrate {self.baudrate} must be > 0 and "
                             f"turnaround {self.turnaround_s} s in [0, 0.01)")

    def transmit_s(self, n_bytes: int) -> float:
        return n_bytes * 10.0 / self.baudrate


class BearEmulator(PtyEmulator):
    """A BEAR chain on a pty at ``link_path``.

    Args:
        link_path: where the port appears (a symlink).
        actuator_ids: the emulated actuators.
        faults: fault injection on replies (per status packet) and port vanishing.
        model: an existing :class:`BearBusModel` (default: a fresh one for the IDs).
        wire: a :class:`WireModel`: replies leave after the wire time of the exchange (default:
            at once, as before the wire was modelled).

    Scripted faults on top of ``faults`` (set from the loop thread or under :attr:`lock`):
    :attr:`stray_prefix` is sent before the replies of every request (an RS-485 turnaround
    glitch); while ``now < corrupt_until_s`` every reply has one bit flipped (checksum errors);
    ``model.silent_ids`` actuators neither hear nor answer.
    """

    tick_s = 0.002

    def __init__(self, link_path: str, actuator_ids: Sequence[int] = (1, 2, 3),
                 faults: FaultConfig | None = None, model: BearBusModel | None = None,
                 state_file: str | None = None, state_period_s: float = 0.1,
                 wire: WireModel | None = None):
        super().__init__(link_path, faults, state_file, state_period_s)
        self.model = model or BearBusModel(actuator_ids, now_s=time.monotonic())
        self._parser = BearStreamParser()
        self.wire = wire
        self.stray_prefix = b""
        self.corrupt_until_s = -math.inf
        self.corrupted_scripted = 0
        self.on_frame = None
        """Called after every request was handled, ``on_frame(now)`` (the world's hook)."""

    def on_plug(self, now: float) -> None:
        self._parser.reset()

    def on_bytes(self, data: bytes, now: float) -> None:
        out = []
        wire = self.wire
        for ev in self._parser.feed(data):
            if isinstance(ev, BearFrame):
                for reply in self.model.handle(ev, now):
                    if now < self.corrupt_until_s:
                        b = bytearray(reply)
                        b[len(b) // 2] ^= 0x10
                        reply = bytes(b)
                        self.corrupted_scripted += 1
                    reply, delay = self.faults.outgoing(reply)
                    if reply is None:
                        continue
                    if delay:
                        self.schedule(reply, now + delay)
                    else:
                        out.append(reply)
                if self.on_frame is not None:
                    self.on_frame(now)
            elif ev.kind != "garbage":
                self.model.corrupt_packet()
        if out:  # all replies of one request in one write, as they follow each other on the bus
            payload = self.stray_prefix + b"".join(out)
            if wire is None:
                self._write(payload)
            else:
                self.schedule(payload, now + wire.transmit_s(len(data)) + wire.turnaround_s
                              + wire.transmit_s(len(payload)))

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
    parser.add_argument("--force-gain-unit", choices=FORCE_GAIN_UNITS, default="a_per_rad",
                        help="how the actuators read p_gain_force/d_gain_force (mode 3)")
    args = parser.parse_args(argv)
    try:
        model = BearBusModel(args.ids, now_s=time.monotonic(),
                             initial_positions_rad=args.initial_positions_rad,
                             force_gain_unit=args.force_gain_unit)
        emulator = BearEmulator(args.link, args.ids, faults_from_args(args), model,
                                args.state_file, args.state_period_s)
    except ValueError as exc:
        parser.error(str(exc))
    return run_cli(emulator)


if __name__ == "__main__":
    sys.exit(main())
