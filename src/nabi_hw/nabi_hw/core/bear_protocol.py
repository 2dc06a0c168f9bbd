"""BEAR actuator bus protocol: packet encoding and decoding, no I/O (protocols.md, "BEAR bus").

Framing (half-duplex RS-485)::

    instruction  FF FF | ID | LEN | INST | params... | CHK
    status       FF FF | ID | LEN | ERR  | data...   | CHK

``LEN`` counts the bytes after itself (params or data + 2) and
``CHK = 255 - (sum of ID .. last param/data byte) mod 256``, so a valid packet's bytes from ID
through CHK sum to 255 modulo 256 -- that is how both encoder and decoder check it, with
``sum(bytes)`` running at C speed rather than a Python loop over bytes.

Bulk communication (instruction 0x12, broadcast ID 0xFE) reads R and writes W status registers of
M actuators in one request::

    FF FF FE LEN 12 | M | (R<<4)|W | R read addresses | W write addresses |
        M x (ID + W x 4 data bytes) | CHK          LEN = 2 + R + W + M(1 + 4W) + 2

and each actuator answers, in the listed order, with its own ``4R + 6``-byte status packet.
:class:`BulkExchange` precomputes the request layout and the reply layout once so that one bus
cycle costs two ``struct`` calls and M checksum sums.

Every malformed input becomes a typed :class:`BearProtocolError` carrying the offending bytes;
:class:`BearStreamParser` turns an arbitrary byte stream into frames and such errors and
resynchronises on the next header, and never raises on bad input.
"""
from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass
from typing import Iterable, Sequence, Union

from nabi_model.errors import NabiError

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


# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------

def _hex(data: bytes, limit: int = 48) -> str:
    text = data[:limit].hex(" ")
    return text + (f" ... ({len(data)} bytes)" if len(data) > limit else "")


class BearError(NabiError):
    """Base of every error about the BEAR bus."""


class BearProtocolError(BearError):
    """Bytes that are not a valid packet. ``data`` holds the offending bytes."""

    kind = "protocol"

    def __init__(self, message: str, data: bytes = b""):
        self.data = bytes(data)
        super().__init__(f"{message} [{_hex(self.data)}]" if self.data else message)


class BearChecksumError(BearProtocolError):
    """A complete packet whose checksum does not match."""

    kind = "checksum"

    def __init__(self, data: bytes, expected: int | None = None, received: int | None = None):
        self.expected = expected
        self.received = received
        detail = f" (expected 0x{expected:02X}, got 0x{received:02X})" if expected is not None \
            and received is not None else ""
        super().__init__(f"BEAR checksum mismatch{detail}", data)


class BearLengthError(BearProtocolError):
    """A LEN field out of range, or a packet of the wrong length for what was asked."""

    kind = "length"


class BearIdError(BearProtocolError):
    """A valid packet from an actuator that was not asked, or asked already this exchange."""

    kind = "id"

    def __init__(self, message: str, data: bytes, received_id: int):
        self.received_id = received_id
        super().__init__(message, data)


class BearTruncatedError(BearProtocolError):
    """A packet cut short: input ended (timeout) or the next header came before its end."""

    kind = "truncated"


class BearGarbageError(BearProtocolError):
    """Bytes between packets that do not start a header; skipped while resynchronising."""

    kind = "garbage"


class BearStatusByteError(BearProtocolError):
    """A reply whose error byte lacks bit 7, so it cannot be a status packet."""

    kind = "status_byte"


class BearTimeoutError(BearError):
    """No (complete) reply within the reply timeout. ``data`` holds what did arrive."""

    def __init__(self, message: str, data: bytes = b"", missing_ids: Sequence[int] = ()):
        self.data = bytes(data)
        self.missing_ids = tuple(missing_ids)
        super().__init__(f"{message} [{_hex(self.data)}]" if self.data else message)


# --------------------------------------------------------------------------------------------
# Packets
# --------------------------------------------------------------------------------------------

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


# --------------------------------------------------------------------------------------------
# Bulk communication
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class BulkRequestFields:
    """A decoded bulk request (what an actuator sees). ``writes[i]`` are the raw 4-byte values
    for ``ids[i]`` in ``write_addresses`` order."""

    read_addresses: tuple[int, ...]
    write_addresses: tuple[int, ...]
    ids: tuple[int, ...]
    writes: tuple[tuple[bytes, ...], ...]


def decode_bulk_request(frame: BearFrame) -> BulkRequestFields:
    """Split the params of a BULK_COMM instruction.

    Raises:
        BearLengthError: the params do not have the length M, R and W imply.
    """
    p = frame.data
    raw = frame.to_bytes()
    if len(p) < 2:
        raise BearLengthError("bulk request shorter than M and R/W", raw)
    m, rw = p[0], p[1]
    r, w = rw >> 4, rw & 0x0F
    expected = 2 + r + w + m * (1 + 4 * w)
    if len(p) != expected:
        raise BearLengthError(f"bulk request M={m} R={r} W={w} needs {expected} param bytes, "
                              f"got {len(p)}", raw)
    reads = tuple(p[2:2 + r])
    writes_at = tuple(p[2 + r:2 + r + w])
    ids, values = [], []
    off = 2 + r + w
    for _ in range(m):
        ids.append(p[off])
        values.append(tuple(p[off + 1 + 4 * k:off + 5 + 4 * k] for k in range(w)))
        off += 1 + 4 * w
    return BulkRequestFields(reads, writes_at, tuple(ids), tuple(values))


@dataclass(slots=True)
class BulkParseResult:
    """What a (possibly damaged) bulk reply stream held.

    Attributes:
        values: ``{id: tuple of R values}`` for every actuator with a valid reply.
        error_bytes: ``{id: error byte}`` for the same actuators.
        errors: typed errors for everything else, in stream order.
        missing_ids: asked actuators without a valid reply, in request order.
        pending_bytes: parsed with ``complete=False``: bytes held back as the start of a packet
            whose rest has not arrived yet (0 with ``complete=True``).
    """

    values: dict[int, tuple]
    error_bytes: dict[int, int]
    errors: list[BearProtocolError]
    missing_ids: tuple[int, ...]
    pending_bytes: int = 0


class BulkExchange:
    """Precomputed layout of one bulk exchange: fixed actuators, read and write registers.

    Build once per chain; then per cycle :meth:`encode` the goals and :meth:`decode` the
    replies. Only status registers are allowed (bulk is status-only).

    Args:
        actuator_ids: the M actuators, in the order they will answer.
        read_registers: R status registers to read (0..15).
        write_registers: W writable status registers to write (0..15).
    """

    def __init__(self, actuator_ids: Sequence[int], read_registers: Sequence[Register],
                 write_registers: Sequence[Register]):
        ids = tuple(actuator_ids)
        if not ids:
            raise ValueError("bulk exchange needs at least one actuator")
        for i in ids:
            _check_id(i)
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate actuator IDs in {ids}")
        reads, writes = tuple(read_registers), tuple(write_registers)
        if len(reads) > MAX_BULK_REGISTERS or len(writes) > MAX_BULK_REGISTERS:
            raise ValueError(f"bulk allows at most {MAX_BULK_REGISTERS} read and write registers")
        if not reads and not writes:
            raise ValueError("bulk exchange reads and writes nothing")
        for r in reads + writes:
            if r.bank != "status":
                raise ValueError(f"bulk reaches status registers only, not config.{r.name}")
        for r in writes:
            if r.read_only:
                raise ValueError(f"status.{r.name} is read-only")
        m, nr, nw = len(ids), len(reads), len(writes)
        length = 2 + nr + nw + m * (1 + 4 * nw) + 2
        if length > 0xFF:
            raise ValueError(f"bulk request LEN {length} > 255: too many actuators/registers")
        self.actuator_ids = ids
        self.read_registers = reads
        self.write_registers = writes

        head = bytes((BROADCAST_ID, length, Instruction.BULK_COMM, m, (nr << 4) | nw)) + \
            bytes(r.address for r in reads) + bytes(r.address for r in writes)
        self._buf = bytearray(HEADER + head + bytes(m * (1 + 4 * nw)) + b"\x00")
        self._data_offset = 2 + len(head)
        self._stride_w = 1 + nw
        self._block = struct.Struct("<" + ("B" + "".join(r.struct_code for r in writes)) * m)
        self._args: list = []
        for i in ids:
            self._args.append(i)
            self._args.extend(0 if r.type == "u32" else 0.0 for r in writes)
        self._f32_columns = tuple(k for k, r in enumerate(writes) if r.type == "f32")
        if not writes:
            self._block.pack_into(self._buf, self._data_offset, *self._args)
            self._buf[-1] = checksum(self._buf[2:-1])
            self._fixed_request = bytes(self._buf)
        else:
            self._fixed_request = None

        self.request_length = len(self._buf)
        self.has_reply = nr > 0
        self.frame_length = 4 * nr + 6
        self.reply_length = m * self.frame_length if nr else 0
        self._frame_len_field = 4 * nr + 2
        self._value_codes = "".join(r.struct_code for r in reads)
        self._reply = struct.Struct("<" + ("2sBBB" + self._value_codes + "B") * m)
        self._values_one = struct.Struct("<" + self._value_codes)
        self._stride_r = 5 + nr
        self._headers = (HEADER,) * m
        self._lens = (self._frame_len_field,) * m
        fl = self.frame_length
        self._checksum_slices = tuple(slice(off + 2, off + fl)
                                      for off in range(0, self.reply_length, fl))
        self._column_slices = tuple(slice(4 + k, None, self._stride_r) for k in range(nr))
        self._index = {aid: k for k, aid in enumerate(ids)}

    def encode(self, *columns: Sequence[float]) -> bytes:
        """Request bytes for one cycle.

        Args:
            columns: one sequence of M values per write register, in ``write_registers``
                order (e.g. goal positions in rad, then goal iq in A).

        Raises:
            ValueError: wrong number of columns or values, NaN/inf, or a value that does not fit.
        """
        if self._fixed_request is not None:
            if columns:
                raise ValueError("this bulk exchange writes nothing")
            return self._fixed_request
        if len(columns) != len(self.write_registers):
            raise ValueError(f"expected {len(self.write_registers)} columns "
                             f"({', '.join(r.name for r in self.write_registers)}), "
                             f"got {len(columns)}")
        args = self._args
        sw = self._stride_w
        try:
            for k, col in enumerate(columns):
                args[1 + k::sw] = col
            for k in self._f32_columns:
                # one C-speed sum catches NaN and +-inf in the whole column
                if not math.isfinite(sum(args[1 + k::sw])):
                    raise ValueError(f"{self.write_registers[k].name}: non-finite value in "
                                     f"{list(args[1 + k::sw])}")
            self._block.pack_into(self._buf, self._data_offset, *args)
        except (struct.error, TypeError, OverflowError) as exc:
            raise ValueError(f"bulk write values do not fit the registers: {exc}") from None
        buf = self._buf
        buf[-1] = 0xFF - (sum(buf[2:-1]) & 0xFF)
        return bytes(buf)

    def decode(self, data: bytes) -> tuple[tuple[tuple, ...], tuple[int, ...]] | None:
        """Fast path: all M replies, complete and valid, in order.

        Returns:
            ``(columns, error_bytes)`` where ``columns[k][i]`` is read register k of actuator i
            and ``error_bytes[i]`` its error byte; or None if anything is off (then call
            :meth:`parse` to find out what).
        """
        if len(data) != self.reply_length or not self.has_reply:
            return None
        v = self._reply.unpack(data)
        s = self._stride_r
        if v[0::s] != self._headers or v[1::s] != self.actuator_ids or v[2::s] != self._lens:
            return None
        errs = v[3::s]
        if min(errs) < ERROR_BYTE_MARKER:
            return None
        for sl in self._checksum_slices:  # bytes ID..CHK of a valid packet sum to 255 mod 256
            if sum(data[sl]) & 0xFF != 0xFF:
                return None
        return tuple(map(v.__getitem__, self._column_slices)), errs

    def parse(self, data: bytes, complete: bool = True) -> BulkParseResult:
        """Slow path: salvage valid replies from damaged input and name every fault.

        Args:
            data: everything received for this exchange.
            complete: True if no more bytes will come (a trailing partial packet is then a
                :class:`BearTruncatedError`).
        """
        parser = BearStreamParser(max_length=self._frame_len_field)
        events = parser.feed(data)
        if complete:
            events.extend(parser.flush())
        pending = parser.pending
        values: dict[int, tuple] = {}
        errbytes: dict[int, int] = {}
        errors: list[BearProtocolError] = []
        for ev in events:
            if isinstance(ev, BearProtocolError):
                errors.append(ev)
                continue
            raw = ev.to_bytes()
            if ev.id not in self._index:
                errors.append(BearIdError(f"reply from unexpected ID {ev.id}", raw, ev.id))
            elif ev.id in values and len(ev.data) == 4 * len(self.read_registers) \
                    and ev.code & ERROR_BYTE_MARKER:
                # a late reply of the previous exchange came first: the later one is fresher
                errors.append(BearIdError(f"second reply from ID {ev.id}", raw, ev.id))
                values[ev.id] = self._values_one.unpack(ev.data)
                errbytes[ev.id] = ev.code
            elif ev.id in values:
                errors.append(BearIdError(f"second reply from ID {ev.id}", raw, ev.id))
            elif len(ev.data) != 4 * len(self.read_registers):
                errors.append(BearLengthError(
                    f"reply from ID {ev.id} holds {len(ev.data)} data bytes, expected "
                    f"{4 * len(self.read_registers)}", raw))
            elif not ev.code & ERROR_BYTE_MARKER:
                errors.append(BearStatusByteError(f"error byte of ID {ev.id} lacks bit 7", raw))
            else:
                values[ev.id] = self._values_one.unpack(ev.data)
                errbytes[ev.id] = ev.code
        missing = tuple(i for i in self.actuator_ids if i not in values)
        return BulkParseResult(values, errbytes, errors, missing, pending)

    def encode_reply(self, actuator_id: int, values: Sequence[float],
                     error_byte: int = ERROR_BYTE_MARKER) -> bytes:
        """The status packet an actuator answers with (emulators, tests and benchmarks)."""
        data = self._values_one.pack(*values)
        return encode_packet(actuator_id, error_byte, data)


class WriteLayout:
    """Precomputed WRITE_STAT/WRITE_CFG packets, one per actuator, same registers each.

    For config values written every cycle while enabled (e.g. direct-force gains, which bulk
    cannot reach since it is status-only): one ``struct`` call and M checksum sums per cycle.
    """

    def __init__(self, actuator_ids: Sequence[int], registers: Sequence[Register]):
        ids = tuple(actuator_ids)
        regs = tuple(registers)
        if not ids or not regs:
            raise ValueError("write layout needs actuators and registers")
        for i in ids:
            _check_id(i)
        bank = _same_bank(regs)
        for r in regs:
            if r.read_only:
                raise ValueError(f"{r.bank}.{r.name} is read-only")
        inst = Instruction.WRITE_STAT if bank == "status" else Instruction.WRITE_CFG
        self.actuator_ids = ids
        self.registers = regs
        n = len(regs)
        self.packet_length = 4 + 1 + 5 * n + 1
        self._args: list = []
        for aid in ids:  # FF FF, ID, LEN, INST, (address, value) x n, CHK
            self._args += [HEADER, aid, 5 * n + 2, inst]
            for r in regs:
                self._args += [r.address, 0 if r.type == "u32" else 0.0]
            self._args.append(0)
        fmt = "<" + ("2sBBB" + "".join("B" + r.struct_code for r in regs) + "B") * len(ids)
        self._struct = struct.Struct(fmt)
        self._stride = 4 + 2 * n + 1
        self._buf = bytearray(self._struct.size)
        # per column: (slice into args, lower bound or None, upper bound or None, is f32)
        self._columns = tuple(
            (slice(5 + 2 * k, None, self._stride),
             None if r.minimum == -math.inf else r.minimum,
             None if r.maximum == math.inf else r.maximum, r.type == "f32")
            for k, r in enumerate(regs))

    def encode(self, *columns: Sequence[float]) -> bytes:
        """Packets for one value per actuator per register (``registers`` order).

        Raises:
            ValueError: wrong shape, NaN/inf, or a value outside the register's range.
        """
        if len(columns) != len(self.registers):
            raise ValueError(f"expected {len(self.registers)} columns, got {len(columns)}")
        args = self._args
        try:
            for (sl, lo, hi, f32), col in zip(self._columns, columns):
                args[sl] = col
                vals = args[sl]
                if f32 and not math.isfinite(sum(vals)):  # one sum catches NaN and inf
                    raise ValueError(f"non-finite value in {vals}")
                if (lo is not None and min(vals) < lo) or (hi is not None and max(vals) > hi):
                    raise ValueError(f"{vals} outside [{lo}, {hi}]")
            self._struct.pack_into(self._buf, 0, *args)
        except (struct.error, TypeError, OverflowError) as exc:
            raise ValueError(f"write values do not fit the registers: {exc}") from None
        buf = self._buf
        pl = self.packet_length
        for off in range(0, len(buf), pl):
            buf[off + pl - 1] = 0xFF - (sum(buf[off + 2:off + pl - 1]) & 0xFF)
        return bytes(buf)


# --------------------------------------------------------------------------------------------
# Stream parser
# --------------------------------------------------------------------------------------------

BearEvent = Union[BearFrame, BearProtocolError]


class BearStreamParser:
    """Incremental parser: feed bytes in any chunks, get frames and typed errors in order.

    It never raises on bad input and never waits: what cannot be decided yet stays buffered
    until more bytes or :meth:`flush` (end of input, e.g. a reply timeout). Each input byte ends
    up in exactly one frame or one error. Resynchronisation: garbage before a header is one
    :class:`BearGarbageError`; a bad LEN or checksum skips to the next ``FF FF`` after the
    failed header, so a real packet hidden behind a corrupt one is still found.

    Args:
        max_length: largest LEN accepted (255 accepts everything; a driver that knows its
            replies passes their LEN so a corrupt LEN is caught at once, not after a timeout).
    """

    def __init__(self, max_length: int = 0xFF):
        if not MIN_LEN <= max_length <= 0xFF:
            raise ValueError(f"max_length {max_length} not in {MIN_LEN}..255")
        self._max_length = max_length
        self._buf = bytearray()

    @property
    def pending(self) -> int:
        """Bytes buffered, waiting for the rest of a packet."""
        return len(self._buf)

    def reset(self) -> None:
        self._buf.clear()

    def feed(self, data: bytes) -> list[BearEvent]:
        buf = self._buf
        buf += data
        out: list[BearEvent] = []
        n = len(buf)
        pos = 0
        max_len = self._max_length
        while pos < n:
            i = buf.find(HEADER, pos)
            if i < 0:
                end = n - 1 if buf[n - 1] == 0xFF else n  # a lone FF may start the next header
                if end > pos:
                    out.append(BearGarbageError("bytes outside any packet", buf[pos:end]))
                pos = end
                break
            if i > pos:
                out.append(BearGarbageError("bytes outside any packet", buf[pos:i]))
                pos = i
            if i + 4 > n:
                break
            ident = buf[i + 2]
            if ident == 0xFF:  # FF FF FF: the header starts one byte later
                out.append(BearGarbageError("bytes outside any packet", buf[i:i + 1]))
                pos = i + 1
                continue
            length = buf[i + 3]
            if length < MIN_LEN or length > max_len or ident == 0xFD:
                j = self._next_header(i + 2, n)
                cls = BearIdError if ident == 0xFD else BearLengthError
                if cls is BearIdError:
                    out.append(BearIdError("ID 0xFD is not an actuator", buf[i:j], ident))
                else:
                    out.append(BearLengthError(f"LEN {length} outside {MIN_LEN}..{max_len}",
                                               buf[i:j]))
                pos = j
                continue
            end = i + 4 + length
            if end > n:
                break
            if sum(buf[i + 2:end]) & 0xFF == 0xFF:
                out.append(BearFrame(ident, buf[i + 4], bytes(buf[i + 5:end - 1])))
                pos = end
                continue
            j = buf.find(HEADER, i + 2, min(end + 1, n))  # a header starting inside it
            if j < 0:
                out.append(BearChecksumError(buf[i:end], checksum(buf[i + 2:end - 1]),
                                             buf[end - 1]))
                pos = end
            else:
                out.append(BearTruncatedError("packet cut short by the next header", buf[i:j]))
                pos = j
        del buf[:pos]
        return out

    def _next_header(self, start: int, n: int) -> int:
        j = self._buf.find(HEADER, start)
        if j >= 0:
            return j
        return n - 1 if self._buf[n - 1] == 0xFF and n - 1 >= start else n

    def flush(self) -> list[BearEvent]:
        """End of input: whatever is buffered is a truncated packet."""
        if not self._buf:
            return []
        data = bytes(self._buf)
        self._buf.clear()
        if data.startswith(HEADER):
            return [BearTruncatedError("input ended inside a packet", data)]
        return [BearGarbageError("bytes outside any packet", data)]


def iter_frames(events: Iterable[BearEvent]) -> list[BearFrame]:
    """Just the frames of a parser's output."""
    return [e for e in events if isinstance(e, BearFrame)]
