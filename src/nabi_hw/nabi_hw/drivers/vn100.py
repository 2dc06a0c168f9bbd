"""VectorNav VN-100 driver: open, negotiate the baud rate, configure binary output register 75,
and read timestamped samples; statistics and reconnection.

Sequence at :meth:`Vn100.open` (protocols.md, "VectorNav VN-100"):

1. refuse at construction a baud rate too slow for the configured fields and rate
   (:class:`~nabi_hw.core.vn100_protocol.InsufficientBaudError`);
2. open the port and find the sensor's rate: for each candidate of
   :func:`~nabi_hw.core.vn100_protocol.baud_search_order` set the host port, send
   ``$VNRRG,5`` and wait ``probe_timeout_s`` for a valid answer;
3. if it is not the target, ``$VNWRG,5,<target>`` (answered at the old rate), switch the host,
   confirm with ``$VNRRG,5``;
4. asynchronous ASCII output off (``$VNWRG,6,0``), then ``$VNWRG,75,...`` for the binary output;
   optionally ``$VNWNV`` to save.

Samples are stamped on the host clock from the sensor's TimeStartup through a
:class:`~nabi_hw.core.clock_sync.ClockOffsetEstimator`, which removes USB burstiness. When the
port fails, :meth:`Vn100.read` returns no samples, and later calls try to reopen it with
back-off; each try probes one candidate baud rate. Meanwhile a call waits, as a read of a
silent port would: up to ``read_timeout_s``, sleeping until the next try is due, so that a
caller's loop does not spin; no call blocks for more than about ``read_timeout_s`` plus one
``probe_timeout_s`` plus the configuration round trips.
"""
from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from ..core.clock_sync import ClockOffsetEstimator
from ..core.vn100_ascii import (AsciiMessage, Register, encode_read_register,
                                encode_write_register, encode_write_settings,
                                register_reply_values)
from ..core.vn100_binary import Vn100Sample
from ..core.vn100_errors import (Vn100ChecksumError, Vn100CrcError, Vn100DeviceError, Vn100Error,
                                 Vn100FormatError, Vn100GarbageError, Vn100ProtocolError,
                                 Vn100TimeoutError, Vn100TruncatedError)
from ..core.vn100_output import (BinaryOutputConfig, baud_search_order, check_baud,
                                 encode_set_baud)
from ..core.vn100_stream import Vn100StreamParser
from .reconnect import ReconnectingTransport
from .transport import TransportError, TransportFactory


@dataclass(frozen=True)
class Vn100Statistics:
    packets: int
    """Valid binary packets."""
    missed_packets: int
    """Gaps in TimeStartup longer than 1.5 output periods, counted in periods."""
    crc_errors: int
    ascii_checksum_errors: int
    format_errors: int
    truncated: int
    garbage_bytes: int
    device_errors: int
    """``$VNERR`` received."""
    async_messages: int
    """Other ASCII messages received while streaming."""
    timeouts: int
    disconnects: int
    reconnects: int
    reconnect_failures: int
    late_writes: int
    """Commands the port could not take at once (output buffer full) that went out after
    waiting for room."""
    clock_offset_ns: int | None
    """Current host - sensor clock offset estimate."""
    baudrate: int | None
    """Rate the link runs at now (None while disconnected)."""


class Vn100(ReconnectingTransport):
    """One VN-100 on one serial port (reconnecting: :mod:`.reconnect`).

    Args:
        port: device path.
        baudrate: target baud rate (checked against ``output``).
        output: binary output configuration (fields, 400 or 800 Hz, register 75).
        transport_factory: ``factory(path, baudrate, timeout_s)``; default pyserial.
        read_timeout_s: longest wait of :meth:`read` for the first byte.
        command_timeout_s: longest wait for the reply of a configuration command.
        probe_timeout_s: wait per candidate baud rate during negotiation.
        save_settings: send ``$VNWNV`` after configuring (flash wear: only when changed).
        host_clock_ns: host clock for stamps (default ``time.time_ns``; a node passes its
            ROS clock).
        reconnect_min_s, reconnect_max_s: back-off between reopen attempts.
        stale_after_s: no valid packet for this long while configured counts as a lost link
            (e.g. a sensor reset back to factory output): the driver then renegotiates.
    """

    def __init__(self, port: str, *, baudrate: int = 921600,
                 output: BinaryOutputConfig | None = None,
                 transport_factory: TransportFactory | None = None,
                 read_timeout_s: float = 0.01, command_timeout_s: float = 0.2,
                 probe_timeout_s: float = 0.06, save_settings: bool = False,
                 host_clock_ns: Callable[[], int] = time.time_ns,
                 reconnect_min_s: float = 0.05, reconnect_max_s: float = 1.0,
                 stale_after_s: float = 0.5, max_pending_samples: int = 4096):
        super().__init__(port, transport_factory, reconnect_min_s=reconnect_min_s,
                         reconnect_max_s=reconnect_max_s, clock=time.monotonic)
        self.output = output if output is not None else BinaryOutputConfig()
        check_baud(baudrate, self.output)
        for name, v in (("read_timeout_s", read_timeout_s),
                        ("command_timeout_s", command_timeout_s),
                        ("probe_timeout_s", probe_timeout_s)):
            if not 0 < v <= 5.0:
                raise ValueError(f"{name} {v} not in (0, 5] s")
        if not stale_after_s > 0:
            raise ValueError(f"stale_after_s {stale_after_s} must be > 0")
        self.stale_after_s = stale_after_s
        self._last_packet_ns = 0
        self.target_baudrate = baudrate
        self.read_timeout_s = read_timeout_s
        self.command_timeout_s = command_timeout_s
        self.probe_timeout_s = probe_timeout_s
        self.save_settings = save_settings
        self._host_ns = host_clock_ns
        self._ready = False
        self._baudrate: int | None = None
        self._last_known_baud: int | None = None
        self._probe_index = 0
        self._parser = Vn100StreamParser(self.output.table)
        self._clock = ClockOffsetEstimator()
        self._pending: deque[Vn100Sample] = deque(maxlen=max_pending_samples)
        self._period_ns = int(round(1e9 / self.output.rate_hz))
        self._last_sensor_ns: int | None = None
        self._counts = dict(packets=0, missed_packets=0, crc_errors=0, ascii_checksum_errors=0,
                            format_errors=0, truncated=0, garbage_bytes=0, device_errors=0,
                            async_messages=0, timeouts=0)
        self.model: str | None = None

    # ---------------------------------------------------------------- connection

    @property
    def connected(self) -> bool:
        """Port open and the sensor configured."""
        return self._ready

    @property
    def baudrate(self) -> int | None:
        return self._baudrate

    def open(self) -> None:
        """Open, negotiate the baud rate, configure the binary output.

        Raises:
            PortUnavailableError: the port cannot be opened (names the path).
            Vn100TimeoutError: no VN-100 answered at any baud rate.
            Vn100DeviceError: the sensor refused a setting (e.g. insufficient baud).
        """
        if self._transport is None:
            self._transport = self._factory(self.port, self.target_baudrate,
                                            self.read_timeout_s)
            self._baudrate = self.target_baudrate
        self._ever_opened = True
        try:
            found = None
            for baud in baud_search_order(self.target_baudrate, self._last_known_baud):
                if self._probe(baud):
                    found = baud
                    break
            if found is None:
                raise Vn100TimeoutError(f"{self.port}: no VN-100 answered $VNRRG,5 at any baud "
                                        f"rate")
            self._configure()
            self._ready = True
        except TransportError as exc:
            self._lost(exc)
            raise
        except Vn100Error:
            self.close()
            raise

    def close(self) -> None:
        self._drop_transport()
        self._ready = False

    def _drop_transport(self) -> None:
        self._baudrate = None
        super()._drop_transport()

    def _lost(self, exc: Exception) -> None:
        super()._lost(exc)
        self._ready = False
        self._parser.reset()
        self._clock.reset()
        self._last_sensor_ns = None

    @staticmethod
    def _mono_ns() -> int:
        return time.monotonic_ns()

    def _try_reconnect(self) -> None:
        now = self._reconnect_clock()
        if not self._reconnect_due(now):
            return
        order = baud_search_order(self.target_baudrate, self._last_known_baud)
        baud = order[self._probe_index % len(order)]
        try:
            if self._transport is None:
                self._transport = self._factory(self.port, baud, self.read_timeout_s)
                self._baudrate = baud
            if self._probe(baud):
                self._configure()
                self._ready = True
                self._reconnected()
                self._probe_index = 0
                return
            self._probe_index += 1
            # keep the port open; the next call probes the next candidate rate
            self._next_reconnect_s = now
            if self._probe_index % len(order) == 0:
                self._reconnect_failed(now, Vn100TimeoutError(
                    f"{self.port}: no VN-100 answered at any baud rate"))
        except TransportError as exc:
            self._drop_transport()
            self._reconnect_failed(now, exc)
        except Vn100Error as exc:
            self._reconnect_failed(now, exc)

    def _probe(self, baud: int) -> bool:
        """Is a VN-100 answering at ``baud``? Leaves the port at ``baud`` if so."""
        tr = self._transport
        tr.set_baudrate(baud)
        self._baudrate = baud
        tr.discard_input()
        probe_parser = Vn100StreamParser(self.output.table)
        try:
            values = self._command(encode_read_register(Register.BAUD_RATE),
                                   Register.BAUD_RATE, self.probe_timeout_s, probe_parser)
        except (Vn100TimeoutError, Vn100ProtocolError, Vn100DeviceError):
            return False
        try:
            sensor_baud = int(values[0])
        except (IndexError, ValueError):
            return False
        if sensor_baud != baud:
            return False
        self._last_known_baud = baud
        return True

    def _configure(self) -> None:
        tr = self._transport
        if self._baudrate != self.target_baudrate:
            self._command(encode_set_baud(self.target_baudrate), Register.BAUD_RATE)
            tr.set_baudrate(self.target_baudrate)
            self._baudrate = self.target_baudrate
            tr.discard_input()
            for attempt in range(3):
                try:
                    self._command(encode_read_register(Register.BAUD_RATE), Register.BAUD_RATE,
                                  self.probe_timeout_s)
                    break
                except (Vn100TimeoutError, Vn100ProtocolError):
                    if attempt == 2:
                        raise
            self._last_known_baud = self.target_baudrate
        self._command(encode_write_register(Register.ASYNC_ASCII_TYPE, 0),
                      Register.ASYNC_ASCII_TYPE)
        try:
            self.model = self._command(encode_read_register(Register.MODEL), Register.MODEL)[0]
        except (IndexError, Vn100Error):
            self.model = None
        self._command(self.output.command(), self.output.register)
        if self.save_settings:
            self._command(encode_write_settings(), None, timeout_s=1.5)
        self._parser.reset()
        self._clock.reset()
        self._last_sensor_ns = None
        self._last_packet_ns = self._mono_ns()

    # ---------------------------------------------------------------- commands

    def _command(self, packet: bytes, register: int | None, timeout_s: float | None = None,
                 parser: Vn100StreamParser | None = None) -> tuple[str, ...]:
        """Send one ASCII command and wait for its reply; samples that stream in meanwhile are
        kept for :meth:`read`.

        Raises:
            Vn100TimeoutError, Vn100DeviceError, Vn100FormatError, TransportError.
        """
        tr = self._transport
        if tr is None:
            raise TransportError(self.port, "not connected")
        command = packet[3:6].decode("ascii")
        timeout_s = self.command_timeout_s if timeout_s is None else timeout_s
        use_main = parser is None
        parser = self._parser if parser is None else parser
        tr.write(packet)
        deadline = self._mono_ns() + int(timeout_s * 1e9)
        while True:
            chunk = tr.read_available(4096)
            if chunk:
                receive_ns = self._host_ns()
                for ev in parser.feed(chunk):
                    if isinstance(ev, AsciiMessage) and ev.command == command:
                        if register is None:
                            return ev.fields
                        try:
                            return register_reply_values(ev, register)
                        except Vn100FormatError:
                            continue  # a reply for another register: keep waiting
                    if isinstance(ev, Vn100DeviceError):
                        if use_main:
                            self._counts["device_errors"] += 1
                        raise ev
                    if use_main:
                        self._handle(ev, receive_ns)
            if self._mono_ns() >= deadline:
                self._counts["timeouts"] += 1 if use_main else 0
                raise Vn100TimeoutError(f"{self.port}: no reply to {packet.strip()!r} within "
                                        f"{timeout_s * 1e3:.0f} ms at {self._baudrate} baud")

    def read_register(self, register: int) -> tuple[str, ...]:
        """``$VNRRG``; returns the register's fields as strings."""
        return self._guarded(lambda: self._command(encode_read_register(register), register))

    def write_register(self, register: int, *values: object) -> tuple[str, ...]:
        """``$VNWRG``; returns the echoed fields."""
        return self._guarded(lambda: self._command(encode_write_register(register, *values),
                                                   register))

    def _guarded(self, fn):
        try:
            return fn()
        except TransportError as exc:
            self._lost(exc)
            raise

    # ---------------------------------------------------------------- streaming

    def _handle(self, ev, receive_ns: int) -> None:
        c = self._counts
        if isinstance(ev, Vn100Sample):
            c["packets"] += 1
            self._last_packet_ns = self._mono_ns()
            t = ev.time_startup_ns
            if t is not None:
                last = self._last_sensor_ns
                if last is not None and t > last:
                    gap = t - last
                    if gap > 1.5 * self._period_ns:
                        c["missed_packets"] += int(round(gap / self._period_ns)) - 1
                self._last_sensor_ns = t
                ev.host_time_ns = self._clock.update(t, receive_ns)
            else:
                ev.host_time_ns = receive_ns
            self._pending.append(ev)
        elif isinstance(ev, Vn100CrcError):
            c["crc_errors"] += 1
        elif isinstance(ev, Vn100ChecksumError):
            c["ascii_checksum_errors"] += 1
        elif isinstance(ev, Vn100GarbageError):
            c["garbage_bytes"] += len(ev.data)
        elif isinstance(ev, Vn100TruncatedError):
            c["truncated"] += 1
        elif isinstance(ev, Vn100FormatError):
            c["format_errors"] += 1
        elif isinstance(ev, Vn100DeviceError):
            c["device_errors"] += 1
            self.last_fault = ev
        elif isinstance(ev, AsciiMessage):
            c["async_messages"] += 1

    def read(self, max_samples: int | None = None) -> list[Vn100Sample]:
        """Samples received since the last call (waits up to ``read_timeout_s`` if none).

        Never raises for device or port trouble: a failed port is closed, counted, and
        reopened by later calls with back-off; meanwhile this waits up to ``read_timeout_s``
        (trying to reopen whenever the back-off allows) and returns ``[]``.
        """
        if not self._ready:
            if self._pending or not self._wait_for_link():
                return self._drain(max_samples)
        if not self._pending:
            try:
                chunk = self._transport.read_available(4096)
            except TransportError as exc:
                self._lost(exc)
                return self._drain(max_samples)
            if chunk:
                receive_ns = self._host_ns()
                for ev in self._parser.feed(chunk):
                    self._handle(ev, receive_ns)
            if not self._pending and \
                    self._mono_ns() - self._last_packet_ns > self.stale_after_s * 1e9:
                self._counts["timeouts"] += 1
                self._lost(Vn100TimeoutError(f"{self.port}: no valid packet for "
                                             f"{self.stale_after_s:.2f} s"))
        return self._drain(max_samples)

    def _wait_for_link(self) -> bool:
        """:meth:`read` while the link is down: reopen when the back-off allows, sleep in
        between, up to ``read_timeout_s`` in all (a port never opened is never retried). True
        once the sensor is configured again."""
        clock = self._reconnect_clock
        deadline_s = clock() + self.read_timeout_s
        while True:
            if self._ever_opened:
                self._try_reconnect()
                if self._ready:
                    return True
            now = clock()
            if now >= deadline_s:
                return False
            wake_s = min(deadline_s, self._next_reconnect_s) if self._ever_opened \
                else deadline_s
            time.sleep(max(0.0, wake_s - now))

    def _drain(self, max_samples: int | None) -> list[Vn100Sample]:
        p = self._pending
        if max_samples is None or max_samples >= len(p):
            out = list(p)
            p.clear()
            return out
        return [p.popleft() for _ in range(max_samples)]

    def statistics(self) -> Vn100Statistics:
        return Vn100Statistics(**self._counts, disconnects=self.disconnects,
                               reconnects=self.reconnects,
                               reconnect_failures=self.reconnect_failures,
                               late_writes=self.late_writes,
                               clock_offset_ns=self._clock.offset_ns, baudrate=self._baudrate)
