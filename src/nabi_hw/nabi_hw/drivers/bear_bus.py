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

:class:`BearBus` is written in three parts: the port and its reconnection
(:mod:`.reconnect`, shared with the VN-100 driver), the bus cycle and the status poll (here),
and the requests outside the cycle -- single-actuator reads and writes, configuration, modes
and safety writes (:mod:`.bear_requests`); what it returns is in :mod:`.bear_readings`.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from ..core.bear_bulk import BulkExchange, WriteLayout
from ..core.bear_errors import (BearChecksumError, BearGarbageError, BearIdError,
                                BearLengthError, BearProtocolError, BearStatusByteError,
                                BearTimeoutError, BearTruncatedError)
from ..core.bear_packets import ERROR_BYTE_MARKER, encode_write
from ..core.bear_registers import RegisterTable, default_register_table
from .bear_readings import BusStatistics, ChainReading, RegisterReply
from .bear_requests import BearRequests
from .reconnect import ReconnectingTransport
from .transport import TransportError, TransportFactory

__all__ = ["BearBus", "ChainReading", "RegisterReply", "BusStatistics",
           "DEFAULT_READ_REGISTERS", "DEFAULT_WRITE_REGISTERS"]

DEFAULT_READ_REGISTERS = ("present_position", "present_velocity", "present_iq")
DEFAULT_WRITE_REGISTERS = ("goal_position", "goal_iq")
LATENCY_WINDOW = 4096
LATENCY_MASK = LATENCY_WINDOW - 1


class _Counters:
    __slots__ = ("cycles", "complete_cycles", "timeouts", "checksum_errors", "length_errors",
                 "id_errors", "truncated", "garbage_bytes", "status_byte_errors", "retries")

    def __init__(self) -> None:
        for name in self.__slots__:
            setattr(self, name, 0)


def _percentile(sorted_values: list[float], q: float) -> float:
    k = min(len(sorted_values) - 1, max(0, int(round(q * (len(sorted_values) - 1)))))
    return sorted_values[k]


class BearBus(BearRequests, ReconnectingTransport):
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
