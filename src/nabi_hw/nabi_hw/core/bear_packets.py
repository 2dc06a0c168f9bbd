"""BEAR bus packets: framing, instruction and error codes, single-actuator requests and their
replies (protocols.md, "BEAR bus"). No I/O.

Framing (half-duplex RS-485)::

    instruction  FF FF | ID | LEN | INST | params... | CHK
    status       FF FF | ID | LEN | ERR  | data...   | CHK

``LEN`` counts the bytes after itself (params or data + 2) and
``CHK = 255 - (sum of ID .. last param/data byte) mod 256``, so a valid packet's bytes from ID
through CHK sum to 255 modulo 256 -- that is how both encoder and decoder check it, with
``sum(bytes)`` running at C speed rather than a Python loop over bytes.
"""
from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass
from typing import Sequence

from .bear_errors import (BearChecksumError, BearGarbageError, BearIdError, BearLengthError,
                          BearStatusByteError, BearTruncatedError)
from .bear_registers import Register

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
MAX_ACTUATOR_ID = 252
MAX_BULK_REGISTERS = 15
"""R and W are 4-bit fields of the bulk request."""
MIN_LEN = 2
"""A packet's LEN counts at least the INST/ERR byte and the checksum."""
ERROR_BYTE_MARKER = 0x80
"""Bit 7 of every reply's error byte is set; 0x80 alone means no error."""


class Instruction(enum.IntEnum):
    """Instruction codes (protocols.md, "Instructions")."""

    PING = 0x01
    READ_STAT = 0x02
    WRITE_STAT = 0x03
    READ_CFG = 0x04
    WRITE_CFG = 0x05
    SAVE_CFG = 0x06
    SET_POSI = 0x08
    BULK_COMM = 0x12


class ErrorFlags(enum.IntFlag):
    """The low seven bits of a reply's error byte (protocols.md, "Error byte")."""

    NONE = 0
    COMMUNICATION = 0x01
    """Warning: corrupt packet received; clears itself."""
    OVERHEAT = 0x02
    """Warning: above temp_limit_low."""
    ABSOLUTE_POSITION = 0x04
    WATCHDOG = 0x08
    """Watchdog timeout or e-stop."""
    JOINT_LIMIT = 0x10
    HARDWARE = 0x20
    """Voltage or MOSFET driver."""
    INITIALIZATION = 0x40
    """Corrupt flash, needs calibration."""


WARNING_FLAGS = ErrorFlags.COMMUNICATION | ErrorFlags.OVERHEAT
FAULT_FLAGS = (ErrorFlags.ABSOLUTE_POSITION | ErrorFlags.WATCHDOG | ErrorFlags.JOINT_LIMIT
               | ErrorFlags.HARDWARE | ErrorFlags.INITIALIZATION)


@dataclass(frozen=True, slots=True)
class BearFrame:
    """One well-formed packet.

    Attributes:
        id: actuator ID (0..252) or 0xFE (broadcast, instructions only).
        code: the instruction (instruction packets) or the error byte (status packets).
        data: params (instruction) or data (status), without header, LEN, code and checksum.
    """

    id: int
    code: int
    data: bytes

    def to_bytes(self) -> bytes:
        return encode_packet(self.id, self.code, self.data)

    @property
    def error_flags(self) -> ErrorFlags:
        """Error flags of a status packet (``code`` read as the error byte)."""
        return ErrorFlags(self.code & 0x7F)


def checksum(body: bytes) -> int:
    """``255 - sum(body) mod 256`` over the bytes from ID through the last param/data byte."""
    return 0xFF - (sum(body) & 0xFF)


def _check_id(actuator_id: int, allow_broadcast: bool = False) -> None:
    if isinstance(actuator_id, bool) or not isinstance(actuator_id, int):
        raise ValueError(f"actuator ID must be an int, got {actuator_id!r}")
    if not (0 <= actuator_id <= MAX_ACTUATOR_ID or (allow_broadcast
                                                   and actuator_id == BROADCAST_ID)):
        raise ValueError(f"actuator ID {actuator_id} not in 0..{MAX_ACTUATOR_ID}")


def encode_packet(actuator_id: int, code: int, params: bytes = b"") -> bytes:
    """``FF FF ID LEN code params CHK``."""
    _check_id(actuator_id, allow_broadcast=True)
    if not 0 <= code <= 0xFF:
        raise ValueError(f"instruction/error code {code} not a byte")
    length = len(params) + 2
    if length > 0xFF:
        raise ValueError(f"packet too long: {len(params)} param bytes (LEN {length} > 255)")
    body = bytes((actuator_id, length, code)) + bytes(params)
    return HEADER + body + bytes((checksum(body),))


def decode_error_byte(value: int) -> ErrorFlags:
    """Named flags of a reply's error byte.

    Raises:
        BearStatusByteError: bit 7 is clear, so this is not an error byte at all.
    """
    if not value & ERROR_BYTE_MARKER:
        raise BearStatusByteError("error byte lacks bit 7", bytes((value & 0xFF,)))
    return ErrorFlags(value & 0x7F)


def decode_packet(data: bytes) -> BearFrame:
    """Decode exactly one packet occupying all of ``data``.

    Raises:
        BearTruncatedError, BearLengthError, BearChecksumError, BearGarbageError.
    """
    data = bytes(data)
    if len(data) < 6:
        raise BearTruncatedError(f"{len(data)} bytes is shorter than any packet", data)
    if data[:2] != HEADER:
        raise BearGarbageError("packet does not start with FF FF", data)
    length = data[3]
    if length < MIN_LEN:
        raise BearLengthError(f"LEN {length} < {MIN_LEN}", data)
    if len(data) < 4 + length:
        raise BearTruncatedError(f"LEN {length} needs {4 + length} bytes, got {len(data)}",
                                 data)
    if len(data) > 4 + length:
        raise BearLengthError(f"LEN {length} means {4 + length} bytes, got {len(data)}", data)
    if sum(data[2:]) & 0xFF != 0xFF:
        raise BearChecksumError(data, checksum(data[2:-1]), data[-1])
    return BearFrame(data[2], data[4], data[5:-1])


def _same_bank(registers: Sequence[Register]) -> str:
    if not registers:
        raise ValueError("no registers given")
    banks = {r.bank for r in registers}
    if len(banks) != 1:
        raise ValueError(f"registers of one request must share a bank, got {sorted(banks)}")
    return banks.pop()


def encode_ping(actuator_id: int) -> bytes:
    return encode_packet(actuator_id, Instruction.PING)


def encode_read(actuator_id: int, registers: Sequence[Register]) -> bytes:
    """READ_STAT or READ_CFG (by the registers' bank) of one or more registers."""
    _check_id(actuator_id)
    bank = _same_bank(registers)
    inst = Instruction.READ_STAT if bank == "status" else Instruction.READ_CFG
    return encode_packet(actuator_id, inst, bytes(r.address for r in registers))


def encode_write(actuator_id: int, items: Sequence[tuple[Register, float]]) -> bytes:
    """WRITE_STAT or WRITE_CFG of ``(register, value)`` pairs; values checked against the table.

    ``actuator_id`` may be 0xFE (broadcast). Raises ValueError for read-only registers,
    non-finite or out-of-range values.
    """
    _check_id(actuator_id, allow_broadcast=True)
    bank = _same_bank([r for r, _ in items])
    inst = Instruction.WRITE_STAT if bank == "status" else Instruction.WRITE_CFG
    params = b"".join(bytes((r.address,)) + r.pack(r.check(v)) for r, v in items)
    return encode_packet(actuator_id, inst, params)


def encode_save_config(actuator_id: int) -> bytes:
    """SAVE_CFG: config to flash (about 10k write endurance; never while enabled)."""
    return encode_packet(actuator_id, Instruction.SAVE_CFG)


def encode_set_position(actuator_id: int, position_rad: float, tolerance_rad: float) -> bytes:
    """SET_POSI: absolute position and tolerance (battery-backed encoder models only)."""
    _check_id(actuator_id)
    if not (math.isfinite(position_rad) and math.isfinite(tolerance_rad)):
        raise ValueError("SET_POSI position and tolerance must be finite")
    return encode_packet(actuator_id, Instruction.SET_POSI,
                         struct.pack("<ff", position_rad, tolerance_rad))


def decode_read_reply(frame: BearFrame, expected_id: int,
                      registers: Sequence[Register]) -> tuple[float | int, ...]:
    """Values of a READ_STAT/READ_CFG reply, in the order the registers were asked.

    Raises:
        BearIdError: the reply is from another actuator.
        BearLengthError: the reply does not hold 4 bytes per register.
        BearStatusByteError: the error byte lacks bit 7.
    """
    raw = frame.to_bytes()
    if frame.id != expected_id:
        raise BearIdError(f"reply from ID {frame.id}, expected {expected_id}", raw, frame.id)
    if len(frame.data) != 4 * len(registers):
        raise BearLengthError(f"reply holds {len(frame.data)} data bytes, expected "
                              f"{4 * len(registers)} for {len(registers)} registers", raw)
    decode_error_byte(frame.code)
    fmt = "<" + "".join(r.struct_code for r in registers)
    return struct.unpack(fmt, frame.data)


@dataclass(frozen=True, slots=True)
class PingReply:
    """Reply to PING. ``data`` is the raw payload (firmware/hardware version)."""

    id: int
    error_flags: ErrorFlags
    data: bytes

    @property
    def versions(self) -> tuple[int, ...]:
        """Firmware and hardware version: two u32 when the payload is 8 bytes, else bytes."""
        if len(self.data) == 8:
            return struct.unpack("<II", self.data)
        return tuple(self.data)


def decode_ping_reply(frame: BearFrame, expected_id: int) -> PingReply:
    if frame.id != expected_id:
        raise BearIdError(f"ping reply from ID {frame.id}, expected {expected_id}",
                          frame.to_bytes(), frame.id)
    return PingReply(frame.id, decode_error_byte(frame.code), frame.data)
