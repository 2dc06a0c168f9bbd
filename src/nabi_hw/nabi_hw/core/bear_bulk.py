"""BEAR bulk communication and precomputed per-cycle write packets. No I/O.

Bulk communication (instruction 0x12, broadcast ID 0xFE) reads R and writes W status registers of
M actuators in one request::

    FF FF FE LEN 12 | M | (R<<4)|W | R read addresses | W write addresses |
        M x (ID + W x 4 data bytes) | CHK          LEN = 2 + R + W + M(1 + 4W) + 2

and each actuator answers, in the listed order, with its own ``4R + 6``-byte status packet.
:class:`BulkExchange` precomputes the request layout and the reply layout once so that one bus
cycle costs two ``struct`` calls and M checksum sums. :class:`WriteLayout` does the same for
config values written every cycle (bulk cannot reach config registers).
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Sequence

from .bear_errors import BearIdError, BearLengthError, BearProtocolError, BearStatusByteError
from .bear_packets import (BROADCAST_ID, ERROR_BYTE_MARKER, HEADER, MAX_BULK_REGISTERS,
                           BearFrame, Instruction, _check_id, _same_bank, checksum,
                           encode_packet)
from .bear_registers import Register
from .bear_stream import BearStreamParser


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
