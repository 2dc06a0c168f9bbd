r"""VN-100 emulator: binary output at the rate set through register 75, ASCII register commands
(RRG, WRG, WNV, RFS, RST), baud-rate changes, and asynchronous ASCII output, on a pty.

Run it in a thread (:class:`Vn100Emulator`) or as a process::

    python -m nabi_hw.emulators.vn100 --link /tmp/nabi_imu [--baud 115200] \
        [--ypr-deg 90 0 0] [--yaw-rate-rad-per-s 0.1] [--corrupt-probability 0.01] ...

It starts like a factory-fresh sensor: 115200 baud, async ASCII YMR at 40 Hz, binary outputs
off. The baud rate is real in the sense that matters: the emulator reads the rate the host set
on the pty (termios2) and, when it differs from its own, garbles what it sends and ignores what
it receives, as a UART would -- so the driver's negotiation is exercised, not assumed.

Motion: a rigid body with constant yaw rate and optional sinusoidal roll/pitch, orientation
in NED of the body FRD frame; specific force ``f_B = R_NED_FRD^T (0, 0, -g)`` (reads -9.81 on z
when level and still); angular rate from the Z-Y-X Euler rates.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from typing import Sequence

from ..core.vn100_ascii import AsciiMessage
from ..core.vn100_binary import BinaryFieldTable, BinaryLayout
from ..core.vn100_checksums import ascii_checksum
from ..core.vn100_errors import Vn100ChecksumError
from ..core.vn100_frames import ypr_deg_to_quaternion_ned_frd
from ..core.vn100_output import FACTORY_BAUD, IMU_RATE_BASE_HZ, STANDARD_BAUDS, required_bps
from ..core.vn100_quaternion import Q_ENU_NED, Q_FRD_FLU, quaternion_multiply
from ..core.vn100_stream import Vn100StreamParser
from .pty_server import FaultConfig, PtyEmulator, add_fault_arguments, faults_from_args, run_cli

GRAVITY_M_PER_S2 = 9.80665
ASYNC_TYPES = {0: None, 1: "YPR", 2: "QTN", 14: "YMR"}
ASYNC_RATES_HZ = (1, 2, 4, 5, 10, 20, 25, 40, 50, 100, 200)
READ_ONLY = (1, 3, 4)


def factory_registers() -> dict[int, list[str]]:
    return {1: ["VN-100T-CR"], 3: ["0100012345"], 4: ["2.1.0.0"],
            5: [str(FACTORY_BAUD)], 6: ["14"], 7: ["40"],
            75: ["0", "0", "00"], 76: ["0", "0", "00"], 77: ["0", "0", "00"]}


def ascii_message(body: str) -> bytes:
    b = body.encode("ascii")
    return b"$" + b + f"*{ascii_checksum(b):02X}\r\n".encode("ascii")


@dataclass(frozen=True)
class Motion:
    """Emulated body motion (NED/FRD)."""

    ypr0_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rate_rad_per_s: float = 0.0
    roll_amplitude_deg: float = 0.0
    pitch_amplitude_deg: float = 0.0
    wobble_hz: float = 0.5


class Vn100Model:
    """Registers, output scheduling and the motion model (no I/O, explicit time)."""

    def __init__(self, now_s: float, motion: Motion | None = None, baud: int = FACTORY_BAUD,
                 wnv_delay_s: float = 0.05, table: BinaryFieldTable | None = None):
        self.table = table or BinaryFieldTable()
        self.motion = motion or Motion()
        self.flash = factory_registers()
        self.flash[5] = [str(baud)]
        self.registers = {k: list(v) for k, v in self.flash.items()}
        self.wnv_delay_s = wnv_delay_s
        self.baud = baud
        self._boot(now_s)
        self.commands = 0
        self.errors_sent = 0

    def _boot(self, now_s: float) -> None:
        self.t0_s = now_s
        self.baud = int(self.registers[5][0])
        self._layouts: dict[int, BinaryLayout | None] = {}
        self._next_binary: dict[int, float] = {}
        self._next_async = now_s
        self._apply_outputs(now_s)

    def _apply_outputs(self, now_s: float) -> None:
        for reg in (75, 76, 77):
            f = self.registers[reg]
            port, div = int(f[0]), int(f[1])
            if port == 0 or div == 0:
                self._layouts[reg] = None
                continue
            groups = int(f[2], 16)
            masks = [int(m, 16) for m in f[3:]]
            self._layouts[reg] = BinaryLayout(groups, masks, self.table)
            self._next_binary[reg] = now_s

    # ------------------------------------------------------------------ commands

    def error_reply(self, code: int) -> list[tuple[bytes, float]]:
        self.errors_sent += 1
        return [(ascii_message(f"VNERR,{code:02X}"), 0.0)]

    def handle(self, msg: AsciiMessage, now_s: float) -> tuple[list[tuple[bytes, float]],
                                                               str | None]:
        """Replies ``[(bytes, delay_s)]`` and an action to take after sending them
        (``"baud:<rate>"``, ``"reset"``)."""
        self.commands += 1
        cmd, fields = msg.command, msg.fields
        if cmd == "RRG":
            if len(fields) != 1:
                return self.error_reply(5 if not fields else 6), None
            try:
                reg = int(fields[0])
            except ValueError:
                return self.error_reply(7), None
            if reg not in self.registers:
                return self.error_reply(8), None
            return [(ascii_message(",".join([f"VNRRG,{reg:02d}"] + self.registers[reg])),
                     0.0)], None
        if cmd == "WRG":
            if len(fields) < 2:
                return self.error_reply(5), None
            try:
                reg = int(fields[0])
            except ValueError:
                return self.error_reply(7), None
            if reg in READ_ONLY:
                return self.error_reply(9), None
            if reg not in self.registers:
                return self.error_reply(8), None
            values = list(fields[1:])
            code, action = self._check_write(reg, values)
            if code:
                return self.error_reply(code), None
            reply = ascii_message(",".join([f"VNWRG,{reg:02d}"] + values))
            if reg == 5:
                return [(reply, 0.0)], f"baud:{int(values[0])}"
            self.registers[reg] = values
            if reg in (75, 76, 77):
                self._apply_outputs(now_s)
            return [(reply, 0.0)], None
        if cmd == "WNV":
            if fields:
                return self.error_reply(6), None
            self.flash = {k: list(v) for k, v in self.registers.items()}
            return [(ascii_message("VNWNV"), self.wnv_delay_s)], None
        if cmd == "RFS":
            self.flash = factory_registers()
            self.registers = factory_registers()
            return [(ascii_message("VNRFS"), 0.0)], "reset"
        if cmd == "RST":
            return [(ascii_message("VNRST"), 0.0)], "reset"
        return self.error_reply(4), None

    def _check_write(self, reg: int, values: list[str]) -> tuple[int, str | None]:
        try:
            if reg == 5:
                if len(values) != 1:
                    return 6, None
                baud = int(values[0])
                if baud not in STANDARD_BAUDS:
                    return 7, None
                if self._output_bps() > baud:
                    return 12, None
                return 0, None
            if reg == 6:
                if len(values) != 1:
                    return 6, None
                return (0 if int(values[0]) in ASYNC_TYPES else 7), None
            if reg == 7:
                if len(values) != 1:
                    return 6, None
                return (0 if int(values[0]) in ASYNC_RATES_HZ else 7), None
            if reg in (75, 76, 77):
                if len(values) < 3:
                    return 5, None
                port, div, groups = int(values[0]), int(values[1]), int(values[2], 16)
                if port not in (0, 1, 2, 3) or div < 0 or div > 0xFFFF or groups > 0xFF:
                    return 7, None
                ngroups = bin(groups).count("1")
                if len(values) - 3 != ngroups:
                    return (5 if len(values) - 3 < ngroups else 6), None
                if port == 0 or div == 0:
                    return 0, None
                masks = [int(m, 16) for m in values[3:]]
                try:
                    layout = BinaryLayout(groups, masks, self.table)
                except ValueError:
                    return 7, None
                if required_bps(layout.length, IMU_RATE_BASE_HZ / div) > self.baud:
                    return 12, None
                return 0, None
        except ValueError:
            return 7, None
        return 0, None

    def _output_bps(self) -> float:
        total = 0.0
        for reg, layout in self._layouts.items():
            if layout is not None:
                total += required_bps(layout.length, IMU_RATE_BASE_HZ / int(self.registers[reg][1]))
        return total

    def set_baud(self, baud: int) -> None:
        self.baud = baud
        self.registers[5] = [str(baud)]

    def reset(self, now_s: float) -> None:
        self.registers = {k: list(v) for k, v in self.flash.items()}
        self._boot(now_s)

    # ------------------------------------------------------------------ output

    def state(self, t_s: float) -> dict[str, object]:
        """The sensor's measurements ``t_s`` seconds after start-up (NED/FRD)."""
        m = self.motion
        w = 2 * math.pi * m.wobble_hz
        yaw = math.radians(m.ypr0_deg[0]) + m.yaw_rate_rad_per_s * t_s
        pitch = math.radians(m.ypr0_deg[1] + m.pitch_amplitude_deg * math.sin(w * t_s))
        roll = math.radians(m.ypr0_deg[2] + m.roll_amplitude_deg * math.sin(w * t_s))
        dyaw = m.yaw_rate_rad_per_s
        dpitch = math.radians(m.pitch_amplitude_deg) * w * math.cos(w * t_s)
        droll = math.radians(m.roll_amplitude_deg) * w * math.cos(w * t_s)
        sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
        # body rates from Z-Y-X Euler rates
        gyro = (droll - sp * dyaw, cr * dpitch + sr * cp * dyaw, -sr * dpitch + cr * cp * dyaw)
        # specific force in FRD: R^T (0, 0, -g); third column of R^T is (-sp, sr cp, cr cp)
        g = GRAVITY_M_PER_S2
        accel = (g * sp, -g * sr * cp, -g * cr * cp)
        ypr = (math.degrees(yaw), math.degrees(pitch), math.degrees(roll))
        q = ypr_deg_to_quaternion_ned_frd(ypr)
        wrapped = ((ypr[0] + 180.0) % 360.0) - 180.0
        mag = (0.2 * math.cos(yaw), -0.2 * math.sin(yaw), 0.45)
        return {"time_startup_ns": int(t_s * 1e9), "ypr_deg": (wrapped, ypr[1], ypr[2]),
                "quaternion_xyzw": tuple(float(v) for v in q),
                "angular_rate_rad_per_s": gyro, "accel_m_per_s2": accel,
                "imu_accel_m_per_s2": accel, "imu_gyro_rad_per_s": gyro,
                "mag_gauss": mag, "temperature_c": 25.0, "pressure_kpa": 101.3}

    def due(self, now_s: float, max_burst: int = 40) -> list[bytes]:
        """Messages due by ``now_s`` (binary packets and async ASCII)."""
        out: list[bytes] = []
        for reg, layout in self._layouts.items():
            if layout is None:
                continue
            period = int(self.registers[reg][1]) / IMU_RATE_BASE_HZ
            t = self._next_binary[reg]
            n = 0
            while t <= now_s and n < max_burst:
                out.append(layout.encode(self.state(t - self.t0_s)))
                t += period
                n += 1
            if t <= now_s:  # fell behind (starved emulator): skip, as a gap in TimeStartup
                t = now_s + period
            self._next_binary[reg] = t
        kind = ASYNC_TYPES.get(int(self.registers[6][0]))
        if kind is not None and now_s >= self._next_async:
            self._next_async = max(self._next_async + 1.0 / int(self.registers[7][0]), now_s)
            out.append(self._async(kind, self.state(now_s - self.t0_s)))
        return out

    def next_due(self) -> float | None:
        times = [self._next_binary[r] for r, lay in self._layouts.items() if lay is not None]
        if ASYNC_TYPES.get(int(self.registers[6][0])) is not None:
            times.append(self._next_async)
        return min(times) if times else None

    @staticmethod
    def _async(kind: str, s: dict) -> bytes:
        y, p, r = s["ypr_deg"]
        if kind == "YPR":
            return ascii_message(f"VNYPR,{y:+09.3f},{p:+08.3f},{r:+08.3f}")
        if kind == "QTN":
            x, yq, z, w = s["quaternion_xyzw"]
            return ascii_message(f"VNQTN,{x:+.6f},{yq:+.6f},{z:+.6f},{w:+.6f}")
        m, a, g = s["mag_gauss"], s["accel_m_per_s2"], s["angular_rate_rad_per_s"]
        vals = [f"{y:+09.3f}", f"{p:+08.3f}", f"{r:+08.3f}"] + [f"{v:+07.4f}" for v in m] + \
            [f"{v:+07.3f}" for v in a] + [f"{v:+08.6f}" for v in g]
        return ascii_message("VNYMR," + ",".join(vals))

    def snapshot(self) -> dict:
        return {"registers": {str(k): v for k, v in self.registers.items()}, "baud": self.baud,
                "commands": self.commands, "errors_sent": self.errors_sent}


def ros_to_device(orientation_enu_flu_xyzw, gyro_flu_rad_s, accel_flu_m_s2) -> dict:
    """A sample in ROS frames (orientation of FLU in ENU, body vectors in FLU) as the device
    reports it: orientation of FRD in NED, body vectors in FRD, yaw/pitch/roll in degrees --
    the inverse of ``vn100_protocol.to_enu_flu`` (both frame changes are half turns, their own
    inverses)."""
    q = quaternion_multiply(quaternion_multiply(Q_ENU_NED, orientation_enu_flu_xyzw), Q_FRD_FLU)
    q = q / math.sqrt(float(q @ q))
    if q[3] < 0:
        q = -q
    x, y, z, w = (float(v) for v in q)
    yaw = math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    pitch = math.degrees(math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))))
    roll = math.degrees(math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)))
    g0, g1, g2 = (float(v) for v in gyro_flu_rad_s)
    a0, a1, a2 = (float(v) for v in accel_flu_m_s2)
    gyro, accel = (g0, -g1, -g2), (a0, -a1, -a2)
    return {"ypr_deg": (yaw, pitch, roll), "quaternion_xyzw": (x, y, z, w),
            "angular_rate_rad_per_s": gyro, "accel_m_per_s2": accel,
            "imu_accel_m_per_s2": accel, "imu_gyro_rad_per_s": gyro,
            "mag_gauss": (0.2, 0.0, 0.45), "temperature_c": 25.0, "pressure_kpa": 101.3}


class SampledVn100Model(Vn100Model):
    """A VN-100 that reports samples given to it (:meth:`set_sample`, ROS frames) instead of
    its own motion model: the hardware-in-the-loop world feeds it the simulator's IMU model
    (nabi_sim.core.imu), so the robot's imu_manager decodes the simulated robot's motion byte
    for byte. Each output packet carries the newest sample at its due time."""

    def __init__(self, now_s: float, baud: int = FACTORY_BAUD, **kwargs):
        super().__init__(now_s, None, baud, **kwargs)
        self._sample = ((0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 9.80665))

    def set_sample(self, orientation_enu_flu_xyzw, gyro_flu_rad_s, accel_flu_m_s2) -> None:
        """Keep the newest sample (converted only when a packet goes out)."""
        self._sample = (orientation_enu_flu_xyzw, gyro_flu_rad_s, accel_flu_m_s2)

    def state(self, t_s: float) -> dict[str, object]:
        out = ros_to_device(*self._sample)
        out["time_startup_ns"] = int(t_s * 1e9)
        return out


class Vn100Emulator(PtyEmulator):
    """A VN-100 on a pty at ``link_path``.

    Scripted fault: while ``time.monotonic() < corrupt_until_s`` every message sent has one
    bit flipped (CRC / checksum errors at the host)."""

    tick_s = 0.01

    def __init__(self, link_path: str, faults: FaultConfig | None = None,
                 model: Vn100Model | None = None, state_file: str | None = None,
                 state_period_s: float = 0.1):
        super().__init__(link_path, faults, state_file, state_period_s)
        self.model = model or Vn100Model(time.monotonic())
        self._parser = Vn100StreamParser()
        self.ignored_input_bytes = 0
        self.corrupt_until_s = -math.inf
        self.corrupted_scripted = 0
        self._actions: list[tuple[float, str]] = []

    def _baud_matches(self) -> bool:
        host = self.link.host_baudrate()
        return host is None or host == self.model.baud

    def transform_output(self, data: bytes) -> bytes:
        if data and time.monotonic() < self.corrupt_until_s:
            b = bytearray(data)
            b[len(b) // 2] ^= 0x08
            data = bytes(b)
            self.corrupted_scripted += 1
        if self._baud_matches():
            return data
        return self.faults.garble(len(data))

    def on_plug(self, now: float) -> None:
        self._parser.reset()

    def on_bytes(self, data: bytes, now: float) -> None:
        if not self._baud_matches():
            self.ignored_input_bytes += len(data)
            return
        for ev in self._parser.feed(data):
            if isinstance(ev, AsciiMessage):
                replies, action = self.model.handle(ev, now)
                last = now
                for reply, delay in replies:
                    if delay:
                        self.schedule(reply, now + delay)
                        last = now + delay
                    else:
                        self.send(reply, now)
                if action:
                    # after the reply has left (at least one byte time at the old rate)
                    self._actions.append((last + 0.002, action))
            elif isinstance(ev, Vn100ChecksumError):
                for reply, _ in self.model.error_reply(3):
                    self.send(reply, now)

    def on_tick(self, now: float) -> float | None:
        if self._actions:
            keep = []
            for at, action in self._actions:
                if now < at:
                    keep.append((at, action))
                elif action.startswith("baud:"):
                    self.model.set_baud(int(action[5:]))
                elif action == "reset":
                    self.model.reset(now)
            self._actions = keep
        for msg in self.model.due(now):
            self.send(msg, now)
        nxt = self.model.next_due()
        if self._actions:
            first = min(a for a, _ in self._actions)
            nxt = first if nxt is None else min(nxt, first)
        return nxt

    def snapshot(self) -> dict:
        snap = self.model.snapshot()
        snap["faults"] = self.fault_counts()
        snap["ignored_input_bytes"] = self.ignored_input_bytes
        return snap


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m nabi_hw.emulators.vn100",
                                     description="Emulated VectorNav VN-100 on a pty.")
    add_fault_arguments(parser)
    parser.add_argument("--baud", type=int, default=FACTORY_BAUD, choices=STANDARD_BAUDS)
    parser.add_argument("--ypr-deg", type=float, nargs=3, default=(0.0, 0.0, 0.0))
    parser.add_argument("--yaw-rate-rad-per-s", type=float, default=0.0)
    parser.add_argument("--roll-amplitude-deg", type=float, default=0.0)
    parser.add_argument("--pitch-amplitude-deg", type=float, default=0.0)
    args = parser.parse_args(argv)
    motion = Motion(tuple(args.ypr_deg), args.yaw_rate_rad_per_s, args.roll_amplitude_deg,
                    args.pitch_amplitude_deg)
    model = Vn100Model(time.monotonic(), motion, args.baud)
    emulator = Vn100Emulator(args.link, faults_from_args(args), model, args.state_file,
                             args.state_period_s)
    return run_cli(emulator)


if __name__ == "__main__":
    sys.exit(main())
