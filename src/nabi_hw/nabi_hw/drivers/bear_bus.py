"""BEAR actuator chain driver: one serial port, several actuators, one bulk exchange per cycle.

The protocol lives in :mod:`nabi_hw.core.bear_protocol`; this module adds the port, bounded
timeouts and retries, statistics, and reconnection:

* every exchange waits at most ``reply_timeout_s`` (1-2 ms on the robot) per try, and
  ``1 + retries`` tries; an actuator that missed ``lost_after_cycles`` cycles in a row gets no
  more retries until it answers again, so a missing actuator costs one timeout per cycle and
  never hangs the loop;
* :meth:`BearBus.cycle` never raises for bus trouble: timeouts, corrupt replies and a vanished
  port are counted, named in :attr:`ChainReading.fault`, and the last good values are returned
  flagged stale. Only programming errors (wrong number of goals, NaN/inf goals) raise
  ``ValueError``;
* when the port vanishes, the driver closes it and reopens it by path with exponential back-off
  (one non-blocking open attempt per cycle at most), re-programs the BEAR watchdog and resends
  the gains, but never re-enables torque on its own. A write that had to wait for room in the
  port's output buffer is a late write (counted), not a lost port; a port that takes no byte
  for :data:`~nabi_hw.drivers.transport.WRITE_STALL_TIMEOUT_S` is lost.

The BEAR's own watchdog (config ``watchdog_timeout``) is a second line of defence behind the
node's command watchdog; note that the actuator only enforces it in mode 0 with torque enabled.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from ..core.bear_protocol import (BROADCAST_ID, ERROR_BYTE_MARKER, BearChecksumError,
                                  BearError, BearFrame, BearGarbageError, BearIdError,
                                  BearLengthError, BearProtocolError, BearStatusByteError,
                                  BearStreamParser, BearTimeoutError, BearTruncatedError,
                                  BulkExchange, ErrorFlags, PingReply, WriteLayout,
                                  decode_ping_reply, decode_read_reply, encode_ping,
                                  encode_read, encode_save_config, encode_write)
from ..core.bear_registers import Mode, RegisterTable, TorqueEnable, default_register_table
from .reconnect import ReconnectingTransport
from .transport import ByteTransport, TransportError, TransportFactory

DEFAULT_READ_REGISTERS = ("present_position", "present_velocity", "present_iq")
DEFAULT_WRITE_REGISTERS = ("goal_position", "goal_iq")
LATENCY_WINDOW = 4096
LATENCY_MASK = LATENCY_WINDOW - 1


@dataclass(slots=True)
class ChainReading:
    """The chain's state after one cycle.

    Attributes:
        stamp_s: ``clock()`` when the cycle ended.
        actuator_ids: the chain's actuators, in bus order.
        register_names: the bulk-read registers, e.g. present_position, _velocity, _iq.
        values: ``values[k][i]`` = register k of actuator i (SI units: rad, rad/s, A); the
            last good value where this cycle's reply was missing.
        fresh: per actuator, True if its reply arrived valid this cycle.
        error_bytes: per actuator, the last error byte received from it by any exchange --
            this cycle's reply, else the latest of an earlier cycle, poll, read or ping
            (0x80 = no error; 0 = none yet).
        fault: the first thing that went wrong this cycle (typed), or None; set even when a
            retry then recovered every reply (``fresh`` tells).
        connected: whether the port was open at the end of the cycle.
    """

    stamp_s: float
    actuator_ids: tuple[int, ...]
    register_names: tuple[str, ...]
    values: tuple[tuple, ...]
    fresh: tuple[bool, ...]
    error_bytes: tuple[int, ...]
    fault: Exception | None
    connected: bool

    @property
    def all_fresh(self) -> bool:
        return all(self.fresh)

    def column(self, register_name: str) -> tuple:
        """One read register across the actuators."""
        return self.values[self.register_names.index(register_name)]

    def error_flags(self, index: int) -> ErrorFlags:
        """Named flags of actuator ``index`` (position in ``actuator_ids``)."""
        return ErrorFlags(self.error_bytes[index] & 0x7F)


class RegisterReply(NamedTuple):
    """What one actuator answered to a read: the values and its reply's error byte."""

    values: tuple
    """In the order the registers were asked, in the registers' units."""
    error_byte: int
    """0x80 = no error; the low seven bits are :class:`ErrorFlags`."""

    @property
    def error_flags(self) -> ErrorFlags:
        return ErrorFlags(self.error_byte & 0x7F)


@dataclass(frozen=True)
class BusStatistics:
    """Counters since the bus object was made (they survive reconnections)."""

    cycles: int
    complete_cycles: int
    """Cycles in which every actuator's reply arrived valid."""
    timeouts: int
    """Expected replies of which nothing arrived within the reply timeout, per actuator, per
    try. A reply that arrived damaged is counted only in its own counter below, never here
    (in a bulk exchange also one so mangled that only bytes outside any packet are left of
    it: a whole reply's worth of garbage stands for one reply)."""
    checksum_errors: int
    """Replies whose checksum did not match."""
    length_errors: int
    """Replies with a LEN out of range or the wrong number of data bytes."""
    id_errors: int
    """Valid replies from an actuator not asked, or a second reply from one."""
    truncated: int
    """Replies cut short (by the timeout, or by the next header)."""
    garbage_bytes: int
    """Bytes outside any packet (line noise, stray bytes)."""
    status_byte_errors: int
    """Replies whose error byte lacks bit 7."""
    retries: int
    """Extra tries of a bulk exchange."""
    disconnects: int
    """Times the port was lost: it vanished or failed (EIO), or took no byte of a write for
    :data:`~nabi_hw.drivers.transport.WRITE_STALL_TIMEOUT_S`."""
    reconnects: int
    reconnect_failures: int
    late_writes: int
    """Writes the port could not take at once (its output buffer full) and that went out after
    waiting for room: a slow or stuck line, not a lost port."""
    latency_p50_s: float | None
    latency_p99_s: float | None
    latency_max_s: float | None
    """Exchange round trip (write to last reply decoded) over the last 4096 cycles."""
    per_actuator_misses: dict[int, int] = field(default_factory=dict)


class _Counters:
    __slots__ = ("cycles", "complete_cycles", "timeouts", "checksum_errors", "length_errors",
                 "id_errors", "truncated", "garbage_bytes", "status_byte_errors", "retries")

    def __init__(self) -> None:
        for name in self.__slots__:
            setattr(self, name, 0)


def _percentile(sorted_values: list[float], q: float) -> float:
    k = min(len(sorted_values) - 1, max(0, int(round(q * (len(sorted_values) - 1)))))
    return sorted_values[k]


class BearBus(ReconnectingTransport):
    """One chain of BEAR actuators on one serial port (reconnecting: :mod:`.reconnect`).

    Args:
        port: device path (e.g. ``/dev/ttyUSB0`` or an emulator's link).
        actuator_ids: actuators on this chain, in the order of the bulk exchange.
        baudrate: bus rate (8 Mbps standard).
        read_registers: status registers read every cycle.
        write_registers: status registers written every cycle; :meth:`cycle` takes one column
            of values per register, in this order.
        reply_timeout_s: longest wait for the replies of one try.
        retries: extra tries of an exchange that failed.
        lost_after_cycles: consecutive missed cycles after which an actuator gets no retries.
        watchdog_timeout_s: if set, programmed into every actuator at :meth:`open` and after
            every reconnection (0 turns the BEAR watchdog off).
        transport_factory: ``factory(path, baudrate, timeout_s)``; default pyserial.
        clock: monotonic seconds (injectable for tests).
        reconnect_min_s, reconnect_max_s: back-off between reopen attempts.
    """

    def __init__(self, port: str, actuator_ids: Sequence[int], *,
                 baudrate: int = 8_000_000,
                 read_registers: Sequence[str] = DEFAULT_READ_REGISTERS,
                 write_registers: Sequence[str] = DEFAULT_WRITE_REGISTERS,
                 reply_timeout_s: float = 0.002,
                 retries: int = 1,
                 lost_after_cycles: int = 3,
                 watchdog_timeout_s: float | None = None,
                 register_table: RegisterTable | None = None,
                 transport_factory: TransportFactory | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 reconnect_min_s: float = 0.02,
                 reconnect_max_s: float = 1.0):
        super().__init__(port, transport_factory, reconnect_min_s=reconnect_min_s,
                         reconnect_max_s=reconnect_max_s, clock=clock)
        if not 0 < reply_timeout_s <= 1.0:
            raise ValueError(f"reply_timeout_s {reply_timeout_s} not in (0, 1] s")
        if retries < 0:
            raise ValueError(f"retries {retries} < 0")
        if lost_after_cycles < 1:
            raise ValueError(f"lost_after_cycles {lost_after_cycles} < 1")
        if watchdog_timeout_s is not None and not 0 <= watchdog_timeout_s <= 10.0:
            raise ValueError(f"watchdog_timeout_s {watchdog_timeout_s} not in [0, 10] s")
        self.baudrate = baudrate
        self.registers = register_table if register_table is not None \
            else default_register_table()
        self._bulk = BulkExchange(actuator_ids,
                                  [self.registers.status(n) for n in read_registers],
                                  [self.registers.status(n) for n in write_registers])
        self.actuator_ids = self._bulk.actuator_ids
        self.read_register_names = tuple(read_registers)
        self.write_register_names = tuple(write_registers)
        self.reply_timeout_s = reply_timeout_s
        self.retries = retries
        self.lost_after_cycles = lost_after_cycles
        self.watchdog_timeout_s = watchdog_timeout_s
        self._clock = clock
        self._perf = time.perf_counter

        self._counters = _Counters()
        m = len(self.actuator_ids)
        nr = len(self.read_register_names)
        self._latency: list[float] = [0.0] * LATENCY_WINDOW
        self._latency_i = 0
        self._cols: tuple[tuple, ...] = tuple((0.0,) * m for _ in range(nr))
        self._errs: tuple[int, ...] = (0,) * m
        self._misses = [0] * m
        self._any_misses = False
        self._total_misses = [0] * m
        self._all_true = (True,) * m
        self._all_false = (False,) * m
        self._pending_writes = b""
        self._pending_repeats = 0
        self._gain_layouts: dict[tuple[str, ...], WriteLayout] = {}
        self._poll_layouts: dict[tuple[str, ...], BulkExchange] = {}

    # ---------------------------------------------------------------- connection

    @property
    def connected(self) -> bool:
        return self._transport is not None

    def open(self) -> None:
        """Open the port and program the watchdog (if configured).

        Raises:
            PortUnavailableError: the port does not exist or cannot be opened (names the path).
            BearError: the watchdog could not be programmed.
        """
        if self._transport is None:
            self._transport = self._factory(self.port, self.baudrate, self.reply_timeout_s)
            self._ever_opened = True
        if self.watchdog_timeout_s is not None:
            self.set_watchdog(self.watchdog_timeout_s)

    def _ensure_connected(self) -> bool:
        if self._transport is not None:
            return True
        if not self._ever_opened:
            return False
        now = self._clock()
        if not self._reconnect_due(now):
            return False
        try:
            self._transport = self._factory(self.port, self.baudrate, self.reply_timeout_s)
        except TransportError as exc:
            self._reconnect_failed(now, exc)
            return False
        self._reconnected()
        try:
            self._after_reconnect()
        except TransportError as exc:
            self._lost(exc)
            return False
        return True

    def _after_reconnect(self) -> None:
        """Restore what the driver owns on the actuators (not torque: never re-enabled here)."""
        tr = self._transport
        if self.watchdog_timeout_s is not None:
            reg = self.registers.config("watchdog_timeout")
            us = int(round(self.watchdog_timeout_s * 1e6))
            tr.write(b"".join(encode_write(i, [(reg, us)]) for i in self.actuator_ids))
        if self._pending_writes:
            self._pending_repeats = max(self._pending_repeats, 3)

    # ---------------------------------------------------------------- the cycle

    def cycle(self, *columns: Sequence[float]) -> ChainReading:
        """One bulk exchange: write the goals, read the measurements.

        Args:
            columns: one sequence of values per write register (``write_registers`` order),
                each with one value per actuator (``actuator_ids`` order), SI units.

        Returns:
            The chain's reading; never raises for bus faults (see :attr:`ChainReading.fault`).

        Raises:
            ValueError: wrong number of columns or values, or a NaN/inf goal.
        """
        bulk = self._bulk
        request = bulk.encode(*columns)
        c = self._counters
        c.cycles += 1
        if self._pending_repeats:
            request = self._pending_writes + request
            self._pending_repeats -= 1
        tr = self._transport
        if tr is None:
            if not self._ensure_connected():
                return self._reading(self._all_false, self.last_fault or TransportError(
                    self.port, "not connected"))
            tr = self._transport
        if not bulk.has_reply:
            try:
                tr.write(request)
            except TransportError as exc:
                self._lost(exc)
                return self._reading(self._all_false, exc)
            c.complete_cycles += 1
            return self._reading(self._all_true, None)
        # fast path: one try, every reply valid, in order -- two struct calls and M sums
        perf = self._perf
        t0 = perf()
        try:
            tr.discard_input()
            tr.write(request)
            data = tr.read(bulk.reply_length)
        except TransportError as exc:
            self._lost(exc)
            return self._finish(None, exc)
        decoded = bulk.decode(data)
        if decoded is None:
            return self._slow_cycle(request, data, t0)
        lat = self._latency
        lat[self._latency_i & LATENCY_MASK] = perf() - t0
        self._latency_i += 1
        self._cols, self._errs = decoded
        if self._any_misses:
            self._misses = [0] * len(self._misses)
            self._any_misses = False
        c.complete_cycles += 1
        return ChainReading(self._clock(), self.actuator_ids, self.read_register_names,
                            decoded[0], self._all_true, decoded[1], None, True)

    def _slow_cycle(self, request: bytes, data: bytes, t0: float) -> ChainReading:
        """Something was off: read on if a reply is unfinished, salvage, count, retry (unless
        an actuator is lost)."""
        bulk = self._bulk
        c = self._counters
        perf = self._perf
        m = len(self.actuator_ids)
        cols = [list(col) for col in self._cols]
        errs = list(self._errs)
        fresh = [False] * m
        fault: Exception | None = None
        tries = 1 + (self.retries if max(self._misses) < self.lost_after_cycles else 0)
        for attempt in range(tries):
            if attempt:
                c.retries += 1
                t0 = perf()
                try:
                    tr = self._transport
                    tr.discard_input()
                    tr.write(request)
                    data = tr.read(bulk.reply_length)
                except TransportError as exc:
                    self._lost(exc)
                    fault = fault or exc
                    break
                decoded = bulk.decode(data)
                if decoded is not None:
                    self._record_latency(perf() - t0)
                    cols = [list(col) for col in decoded[0]]
                    errs = list(decoded[1])
                    fresh = [True] * m
                    break
            received = bytearray(data)
            lost = self._read_on(bulk, received, t0 + self.reply_timeout_s)
            fault = fault or lost
            data = bytes(received)
            result = bulk.parse(data)
            first = self._count(result.errors, result.missing_ids, data, bulk.frame_length)
            fault = fault or first  # (not "fault or self._count(...)": a retry's faults count)
            index = bulk._index
            for aid, values in result.values.items():
                i = index[aid]
                fresh[i] = True
                for k, v in enumerate(values):
                    cols[k][i] = v
                errs[i] = result.error_bytes[aid]
            if all(fresh):
                self._record_latency(perf() - t0)
                break
            if lost is not None:
                break
        self._cols = tuple(tuple(col) for col in cols)
        self._errs = tuple(errs)
        return self._finish(tuple(fresh), fault)

    def _read_on(self, layout: BulkExchange, received: bytearray,
                 deadline: float) -> TransportError | None:
        """The replies of one try did not decode: read on while they are visibly unfinished --
        a packet begun and not ended, or fewer reply bytes than expected besides the bytes
        that belong to no packet (a stray byte before the replies pushes the end of the last
        one out of a read of the exact reply length) -- until every actuator's reply is whole
        or nothing more comes: waiting for it until the try's reply timeout has passed, after
        that taking only what has already arrived (what came while this thread was not
        running). Replies that are whole but damaged (a checksum) end it at once, for the
        retry; so does a read that waited out the timeout (a missing actuator costs no second
        timeout). A reply whose header was hit reads as noise with the packet still to come,
        which costs the wait. Appends to ``received``; returns the port's failure (after
        counting the port lost) or None."""
        tr = self._transport
        while True:
            result = layout.parse(bytes(received), complete=False)
            if not result.missing_ids:
                return None
            stray = sum(len(e.data) for e in result.errors if isinstance(e, BearGarbageError))
            if not result.pending_bytes and len(received) - stray >= layout.reply_length:
                return None
            try:
                if self._perf() < deadline:
                    chunk = tr.read_available(layout.reply_length)
                else:
                    chunk = tr.read_buffered(layout.reply_length)
            except TransportError as exc:
                self._lost(exc)
                return exc
            if not chunk:
                return None
            received += chunk

    def _finish(self, fresh: tuple[bool, ...] | None, fault: Exception | None) -> ChainReading:
        if fresh is None:  # the port failed before anything arrived
            fresh = self._all_false
        if all(fresh):
            self._counters.complete_cycles += 1
        for i, ok in enumerate(fresh):
            if ok:
                self._misses[i] = 0
            else:
                self._misses[i] += 1
                self._total_misses[i] += 1
        self._any_misses = any(self._misses)
        return self._reading(fresh, fault)

    def _reading(self, fresh: tuple[bool, ...], fault: Exception | None) -> ChainReading:
        return ChainReading(self._clock(), self.actuator_ids, self.read_register_names,
                            self._cols, fresh, self._errs, fault, self._transport is not None)

    def _record_latency(self, dt: float) -> None:
        self._latency[self._latency_i & LATENCY_MASK] = dt
        self._latency_i += 1

    def _count(self, errors: Sequence[BearProtocolError], missing: Sequence[int],
               data: bytes, frame_length: int | None = None) -> Exception | None:
        """Count what went wrong in one try of an exchange; returns the first fault.

        Each error goes to its own counter. ``timeouts`` gets only the missing replies of
        which nothing arrived: each damaged reply (checksum, length, cut short, status byte,
        from an ID not asked) stands for one missing actuator, and so does each
        ``frame_length`` of bytes outside any packet (a reply whose header was hit leaves
        nothing else); a second reply of an actuator that did answer stands for none.
        """
        c = self._counters
        first: Exception | None = None
        damaged = 0
        noise = 0
        for e in errors:
            if isinstance(e, BearGarbageError):
                c.garbage_bytes += len(e.data)
                noise += len(e.data)
            else:
                if isinstance(e, BearChecksumError):
                    c.checksum_errors += 1
                elif isinstance(e, BearLengthError):
                    c.length_errors += 1
                elif isinstance(e, BearIdError):
                    c.id_errors += 1
                elif isinstance(e, BearTruncatedError):
                    c.truncated += 1
                elif isinstance(e, BearStatusByteError):
                    c.status_byte_errors += 1
                if not (isinstance(e, BearIdError) and e.received_id in self._bulk._index):
                    damaged += 1
            if first is None:
                first = e
        if missing:
            arrived = damaged + (noise // frame_length if frame_length else 0)
            if len(missing) > arrived:
                c.timeouts += len(missing) - arrived
            if first is None:
                first = BearTimeoutError(
                    f"{self.port}: no reply from actuator(s) {', '.join(map(str, missing))} "
                    f"within {self.reply_timeout_s * 1e3:.1f} ms", data, missing)
        return first

    def poll(self, names: Sequence[str]) -> dict[int, tuple | None]:
        """One bulk read, no writes, of other status registers on every actuator -- e.g.
        torque_enable, input_voltage, temperatures, error_status -- for a slower status loop
        beside :meth:`cycle`. One try (read on while a reply is unfinished, as in
        :meth:`cycle`); None for an actuator that did not answer. Never raises for bus faults
        (they are counted).

        Raises:
            KeyError: unknown register. ValueError: more than 15 registers.
        """
        key = tuple(names)
        layout = self._poll_layouts.get(key)
        if layout is None:
            layout = BulkExchange(self.actuator_ids, [self.registers.status(n) for n in key], [])
            self._poll_layouts[key] = layout
        out: dict[int, tuple | None] = dict.fromkeys(self.actuator_ids)
        tr = self._transport
        if tr is None and not self._ensure_connected():
            return out
        t0 = self._perf()
        try:
            tr = self._transport
            tr.discard_input()
            tr.write(layout.encode())
            data = tr.read(layout.reply_length)
        except TransportError as exc:
            self._lost(exc)
            return out
        decoded = layout.decode(data)
        if decoded is not None:
            for i, aid in enumerate(self.actuator_ids):
                out[aid] = tuple(col[i] for col in decoded[0])
            self._errs = decoded[1]
            return out
        received = bytearray(data)
        self._read_on(layout, received, t0 + self.reply_timeout_s)
        data = bytes(received)
        result = layout.parse(data)
        self._count(result.errors, result.missing_ids, data, layout.frame_length)
        out.update(result.values)
        for aid, code in result.error_bytes.items():
            self._note_error_byte(aid, code)
        return out

    def last_error_byte(self, actuator_id: int) -> int:
        """The last error byte received from an actuator of this chain by any exchange (bulk
        cycle, poll, read, ping): 0x80 = no error, 0 = none received yet.

        Raises:
            KeyError: not an actuator of this chain.
        """
        return self._errs[self._bulk._index[actuator_id]]

    def _note_error_byte(self, actuator_id: int, code: int) -> None:
        i = self._bulk._index.get(actuator_id)
        if i is not None and code & ERROR_BYTE_MARKER:
            errs = list(self._errs)
            errs[i] = code
            self._errs = tuple(errs)

    # ---------------------------------------------------------------- statistics

    def statistics(self) -> BusStatistics:
        c = self._counters
        lat = sorted(self._latency[:min(self._latency_i, LATENCY_WINDOW)])
        p50 = _percentile(lat, 0.5) if lat else None
        p99 = _percentile(lat, 0.99) if lat else None
        return BusStatistics(
            cycles=c.cycles, complete_cycles=c.complete_cycles, timeouts=c.timeouts,
            checksum_errors=c.checksum_errors, length_errors=c.length_errors,
            id_errors=c.id_errors, truncated=c.truncated, garbage_bytes=c.garbage_bytes,
            status_byte_errors=c.status_byte_errors, retries=c.retries,
            disconnects=self.disconnects, reconnects=self.reconnects,
            reconnect_failures=self.reconnect_failures, late_writes=self.late_writes,
            latency_p50_s=p50, latency_p99_s=p99, latency_max_s=lat[-1] if lat else None,
            per_actuator_misses=dict(zip(self.actuator_ids, self._total_misses)))

    # ---------------------------------------------------------------- requests with a reply

    def _require_transport(self) -> ByteTransport:
        if self._transport is None and not self._ensure_connected():
            raise TransportError(self.port, "not connected")
        return self._transport

    def _request(self, packet: bytes, expected_id: int, tries: int | None = None) -> BearFrame:
        """Send one packet and wait for the status packet of ``expected_id``.

        A try in which a reply arrived damaged (corrupt, cut short) or from another ID counts
        that in its own counter, not in ``timeouts``; only a try in which nothing but noise
        arrived is a timeout there.

        Raises:
            BearTimeoutError: no valid reply after all tries (callers retry on it); the message
                names the damaged reply if one arrived in the last try.
            TransportError: the port failed (the bus then reconnects on later calls).
        """
        tries = 1 + self.retries if tries is None else tries
        last: BearError | None = None
        for _ in range(tries):
            tr = self._require_transport()
            parser = BearStreamParser()
            received = bytearray()
            answered: BearProtocolError | None = None
            try:
                tr.discard_input()
                tr.write(packet)
                deadline = self._perf() + self.reply_timeout_s
                while True:
                    chunk = tr.read_available(256)
                    received += chunk
                    for ev in parser.feed(chunk):
                        if isinstance(ev, BearFrame):
                            if ev.id == expected_id:
                                self._note_error_byte(ev.id, ev.code)
                                return ev
                            ev = BearIdError(f"reply from ID {ev.id}, expected {expected_id}",
                                             ev.to_bytes(), ev.id)
                        self._count([ev], (), b"")
                        if not isinstance(ev, BearGarbageError):
                            answered = ev
                    if not chunk and self._perf() >= deadline:
                        break
                    if self._perf() >= deadline + self.reply_timeout_s:
                        break
            except TransportError as exc:
                self._lost(exc)
                raise
            for ev in parser.flush():  # a reply still incomplete at the timeout: cut short
                self._count([ev], (), b"")
                if not isinstance(ev, BearGarbageError):
                    answered = ev
            if answered is None:
                self._counters.timeouts += 1
                what = "no reply"
            else:
                what = f"no valid reply ({answered})"
            last = BearTimeoutError(f"{self.port}: {what} from actuator {expected_id} within "
                                    f"{self.reply_timeout_s * 1e3:.1f} ms", bytes(received),
                                    (expected_id,))
        raise last

    def ping(self, ids: Sequence[int] | None = None) -> dict[int, PingReply | None]:
        """PING each actuator; None for those that do not answer.

        Raises:
            TransportError: the port failed.
        """
        out: dict[int, PingReply | None] = {}
        for i in (self.actuator_ids if ids is None else ids):
            try:
                out[i] = decode_ping_reply(self._request(encode_ping(i), i), i)
            except (BearTimeoutError, BearProtocolError):
                out[i] = None
        return out

    def read(self, actuator_id: int, names: Sequence[str], bank: str = "status") -> tuple:
        """Read registers of one actuator (values in the registers' units); the reply's error
        byte is in :meth:`last_error_byte`, or use :meth:`read_with_error`.

        Raises:
            BearTimeoutError, BearProtocolError, TransportError.
        """
        return self.read_with_error(actuator_id, names, bank).values

    def read_with_error(self, actuator_id: int, names: Sequence[str],
                        bank: str = "status") -> RegisterReply:
        """Read registers of one actuator: the values and the error byte of its reply (an
        actuator reports its faults in every reply, not only in the bulk exchange).

        Raises:
            BearTimeoutError, BearProtocolError, TransportError.
        """
        regs = [self._register(bank, n) for n in names]
        frame = self._request(encode_read(actuator_id, regs), actuator_id)
        return RegisterReply(decode_read_reply(frame, actuator_id, regs), frame.code)

    def write(self, actuator_id: int, values: Mapping[str, float], bank: str = "status") -> None:
        """Write registers of one actuator (or 0xFE: all); no reply comes.

        Raises:
            ValueError: unknown or read-only register, value out of range.
            TransportError: the port failed.
        """
        items = [(self._register(bank, n), v) for n, v in values.items()]
        packet = encode_write(actuator_id, items)
        tr = self._require_transport()
        try:
            tr.write(packet)
        except TransportError as exc:
            self._lost(exc)
            raise

    def _register(self, bank: str, name: str):
        if bank == "status":
            return self.registers.status(name)
        if bank == "config":
            return self.registers.config(name)
        raise ValueError(f"bank {bank!r} is not status/config")

    def write_all(self, values: Mapping[str, float], bank: str = "status",
                  verify: bool = False) -> None:
        """Write the same registers on every actuator of the chain, optionally reading back.

        Raises:
            BearError: ``verify`` and a value did not stick (names the actuator and register).
        """
        for i in self.actuator_ids:
            self.write(i, values, bank)
        if verify:
            self.verify(values, bank)

    def verify(self, values: Mapping[str, float], bank: str = "status") -> None:
        names = list(values)
        regs = [self._register(bank, n) for n in names]
        for i in self.actuator_ids:
            got = self.read(i, names, bank)
            for reg, want, have in zip(regs, values.values(), got):
                if reg.pack(reg.check(want) if not reg.read_only else want) != reg.pack(have):
                    raise BearError(f"{self.port}: actuator {i} {bank}.{reg.name} reads {have!r} "
                                    f"after writing {want!r}")

    def configure(self, config: Mapping[str, float], verify: bool = True) -> None:
        """Write config registers by name on every actuator (e.g. mode, limits, gains)."""
        self.write_all(config, "config", verify)

    def save_config(self) -> None:
        """SAVE_CFG on every actuator; refused while any is enabled (flash wear, manual).

        Raises:
            BearError: an actuator is enabled or does not answer.
        """
        for i in self.actuator_ids:
            (state,) = self.read(i, ["torque_enable"])
            if state != TorqueEnable.OFF:
                raise BearError(f"{self.port}: refusing SAVE_CFG, actuator {i} has "
                                f"torque_enable={state}")
        tr = self._require_transport()
        try:
            tr.write(b"".join(encode_save_config(i) for i in self.actuator_ids))
        except TransportError as exc:
            self._lost(exc)
            raise

    # ---------------------------------------------------------------- modes and safety

    def set_watchdog(self, timeout_s: float) -> None:
        """Program (and verify) the BEAR watchdog on every actuator; 0 turns it off.

        Raises:
            ValueError: outside 0..10 s. BearError: it did not stick.
        """
        if not 0 <= timeout_s <= 10.0:
            raise ValueError(f"watchdog timeout {timeout_s} s not in [0, 10]")
        self.watchdog_timeout_s = timeout_s
        self.configure({"watchdog_timeout": int(round(timeout_s * 1e6))}, verify=True)

    def set_mode(self, mode: Mode) -> None:
        self.configure({"mode": int(Mode(mode))}, verify=True)

    def set_gains(self, gains: Mapping[str, Sequence[float]], repeats: int = 3) -> None:
        """Stage per-actuator config writes (e.g. ``p_gain_force``, ``d_gain_force``) to ride
        along with the next ``repeats`` cycles (writes get no reply, so they are repeated).
        Cheap enough to call every cycle (a cached :class:`WriteLayout` per register set).

        Args:
            gains: register name -> one value per actuator (``actuator_ids`` order).

        Raises:
            ValueError: unknown register, wrong number of values, NaN/inf or out of range.
        """
        key = tuple(gains)
        layout = self._gain_layouts.get(key)
        if layout is None:
            layout = WriteLayout(self.actuator_ids, [self.registers.config(n) for n in key])
            self._gain_layouts[key] = layout
        try:
            self._pending_writes = layout.encode(*gains.values())
        except ValueError as exc:  # also wrong lengths: the layout's slices are exact
            raise ValueError(f"gains {', '.join(key)} for actuators {self.actuator_ids}: "
                             f"{exc}") from None
        self._pending_repeats = repeats if repeats > 0 else 1

    def enable(self) -> None:
        """torque_enable := 1 on every actuator (goals take effect at once)."""
        self.write_all({"torque_enable": int(TorqueEnable.ON)})

    def disable(self) -> None:
        """torque_enable := 0 on every actuator (also clears a latched e-stop)."""
        self.write_all({"torque_enable": int(TorqueEnable.OFF)})

    def estop(self, repeats: int = 2) -> None:
        """E-stop: torque_enable := 3 (hardware damping) on every actuator, sent ``repeats``
        times per actuator and once broadcast, since writes are not acknowledged. Never raises
        for a failed port (an absent bus cannot drive anything); the failure is counted."""
        reg = self.registers.status("torque_enable")
        one = b"".join(encode_write(i, [(reg, int(TorqueEnable.DAMPING))])
                       for i in self.actuator_ids)
        try:
            tr = self._require_transport()
            tr.write(one * max(1, repeats) + encode_write(BROADCAST_ID,
                                                          [(reg, int(TorqueEnable.DAMPING))]))
        except TransportError as exc:
            if self._transport is not None:
                self._lost(exc)
            self.last_fault = exc

    def torque_state(self) -> dict[int, TorqueEnable | int | None]:
        """torque_enable of every actuator (None where it does not answer)."""
        out: dict[int, TorqueEnable | int | None] = {}
        for i in self.actuator_ids:
            try:
                (v,) = self.read(i, ["torque_enable"])
                try:
                    out[i] = TorqueEnable(v)
                except ValueError:
                    out[i] = v
            except (BearTimeoutError, BearProtocolError):
                out[i] = None
        return out
