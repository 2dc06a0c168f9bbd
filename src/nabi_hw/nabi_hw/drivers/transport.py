"""Byte transports the drivers talk through: a serial port (pyserial) or anything alike.

The drivers never touch pyserial directly; they take a *transport factory*
``factory(path, baudrate, timeout_s) -> ByteTransport`` so that tests and benchmarks can hand
them an in-memory byte source (:class:`ScriptedTransport`) and measure the driver's own
software time without any device. Every I/O failure surfaces as :class:`TransportError`.

Writes do not go through pyserial's ``write``: with a write timeout it raises
``SerialTimeoutException`` whenever the deadline has passed by the time it looks at the clock,
also after ``os.write`` took every byte (it checks the clock before it counts the bytes
written, and again after the loop) -- so a writing thread descheduled for longer than the
timeout (garbage collection, the other core busy) saw "Write timeout" for a request that had
gone out whole, and the driver took the port for lost. Without a timeout it waits for room
after every write, forever if the other end stops reading. :meth:`SerialTransport.write` hands
the bytes to the kernel itself and waits only while the kernel's output buffer is full.
"""
from __future__ import annotations

import math
import os
import select
import time
from collections.abc import Callable
from typing import Protocol

from nabi_model.errors import NabiError


class TransportError(NabiError):
    """The port failed (vanished, I/O error). ``path`` names it."""

    def __init__(self, path: str, message: str):
        self.path = path
        super().__init__(f"{path}: {message}")


class PortUnavailableError(TransportError):
    """The port cannot be opened (missing device, no permission)."""


class ByteTransport(Protocol):
    """What a driver needs from a port. All methods raise :class:`TransportError` on failure.

    A transport may count ``late_writes`` (an int attribute): writes the port could not take
    at once and that went out after waiting for room; drivers report it where present.
    """

    def write(self, data: bytes) -> None:
        """Send all bytes (hand them to the kernel: when this returns they are on their way)."""

    def read(self, size: int) -> bytes:
        """Wait until ``size`` bytes arrived or the timeout passed; return what arrived."""

    def read_available(self, max_size: int) -> bytes:
        """Return what is buffered (up to ``max_size``); if nothing, wait up to the timeout
        for the first byte."""

    def read_buffered(self, max_size: int) -> bytes:
        """Return what is buffered (up to ``max_size``), possibly nothing; never waits."""

    def discard_input(self) -> None:
        """Drop everything received and not yet read."""

    def set_baudrate(self, baudrate: int) -> None: ...

    def close(self) -> None: ...


TransportFactory = Callable[[str, int, float], ByteTransport]
"""``factory(path, baudrate, timeout_s)``; raises :class:`PortUnavailableError`."""


WRITE_STALL_TIMEOUT_S = 1.0
"""How long the kernel may refuse every byte of a write before the port counts as lost. At
8 Mbit/s a USB adapter's 4 KiB buffer drains in 5 ms; a port that takes nothing for a second
is stuck (flow control, a hung adapter), not slow."""


class SerialTransport:
    """A pyserial port in raw mode with a fixed read timeout.

    The timeout is set once at open: changing a pyserial timeout reconfigures the port, which
    costs a system call per change, too much for a kHz loop.

    :meth:`write` gives the bytes to the kernel with one non-blocking ``os.write``; only if the
    kernel's output buffer is full does it wait for room, and only a buffer that stays full for
    ``write_stall_timeout_s`` (no byte taken; judged by a last look after the deadline, so a
    thread that was not scheduled meanwhile is not mistaken for a stuck port) is a
    :class:`TransportError`. ``late_writes`` counts the writes that had to wait. A port that
    vanished fails at once (EIO), as before.
    """

    write_stall_timeout_s = WRITE_STALL_TIMEOUT_S

    def __init__(self, path: str, baudrate: int, timeout_s: float):
        import termios

        import serial  # deferred: importing a driver module opens nothing and needs no pyserial

        self.path = path
        # termios.error is not an OSError: a tcflush on a vanished pty raises it
        self._serial_exceptions = (serial.SerialException, OSError, termios.error, ValueError,
                                   TypeError, AttributeError)
        self.late_writes = 0
        try:
            # no pyserial write timeout: writes bypass pyserial (see the module docstring)
            self._port = serial.Serial(path, baudrate=baudrate, timeout=timeout_s,
                                       write_timeout=None, exclusive=True)
        except (serial.SerialException, OSError, termios.error, ValueError) as exc:
            raise PortUnavailableError(path, f"cannot open: {exc}") from None
        self._fd = self._port.fileno()  # pyserial opens it O_NONBLOCK
        self._writable = select.poll()
        self._writable.register(self._fd, select.POLLOUT)
        try:
            self._port.set_low_latency_mode(True)  # FTDI latency timer 1 ms where supported
        except (AttributeError, OSError, termios.error, ValueError, NotImplementedError,
                serial.SerialException):
            pass  # ptys and some adapters do not support it

    def write(self, data: bytes) -> None:
        try:
            n = os.write(self._fd, data)
        except BlockingIOError:
            n = 0
        except OSError as exc:
            raise TransportError(self.path, f"write failed: {exc}") from None
        if n != len(data):
            self._write_rest(memoryview(data)[n:])

    def _write_rest(self, rest: memoryview) -> None:
        """The kernel's output buffer is full: wait for room, hand over the rest."""
        self.late_writes += 1
        stall_s = self.write_stall_timeout_s
        deadline = time.monotonic() + stall_s
        while rest:
            left_s = deadline - time.monotonic()
            if left_s > 0:
                self._room(math.ceil(left_s * 1e3))
            elif not self._room(0):  # a last look: room that came while we were not running
                raise TransportError(self.path, f"write failed: the port took no byte for "
                                                f"{stall_s:g} s ({len(rest)} bytes left)")
            try:
                n = os.write(self._fd, rest)
            except BlockingIOError:
                continue
            except OSError as exc:
                raise TransportError(self.path, f"write failed: {exc}") from None
            if n:
                rest = rest[n:]
                deadline = time.monotonic() + stall_s

    def _room(self, timeout_ms: int) -> bool:
        """Wait up to ``timeout_ms`` for room in the output buffer."""
        return any(ev & select.POLLOUT for _, ev in self._writable.poll(timeout_ms))

    def read(self, size: int) -> bytes:
        try:
            return self._port.read(size)
        except self._serial_exceptions as exc:
            raise TransportError(self.path, f"read failed: {exc}") from None

    def read_available(self, max_size: int) -> bytes:
        try:
            port = self._port
            waiting = port.in_waiting
            if waiting:
                return port.read(min(waiting, max_size))
            data = port.read(1)
            if data and max_size > 1:
                waiting = port.in_waiting
                if waiting:
                    data += port.read(min(waiting, max_size - 1))
            return data
        except self._serial_exceptions as exc:
            raise TransportError(self.path, f"read failed: {exc}") from None

    def read_buffered(self, max_size: int) -> bytes:
        try:
            waiting = self._port.in_waiting
            return self._port.read(min(waiting, max_size)) if waiting else b""
        except self._serial_exceptions as exc:
            raise TransportError(self.path, f"read failed: {exc}") from None

    def discard_input(self) -> None:
        try:
            self._port.reset_input_buffer()
        except self._serial_exceptions as exc:
            raise TransportError(self.path, f"flush failed: {exc}") from None

    def set_baudrate(self, baudrate: int) -> None:
        try:
            self._port.baudrate = baudrate
        except self._serial_exceptions as exc:
            raise TransportError(self.path, f"cannot set {baudrate} baud: {exc}") from None

    def close(self) -> None:
        try:
            self._port.close()
        except self._serial_exceptions:
            pass


def open_serial(path: str, baudrate: int, timeout_s: float) -> SerialTransport:
    """The default transport factory."""
    return SerialTransport(path, baudrate, timeout_s)


class ScriptedTransport:
    """In-memory transport: each write is answered by ``responder(request) -> reply bytes``.

    Nothing waits: a read returns what the responder produced (possibly less than asked, as
    after a timeout). Used by unit tests and by the software-time benchmark.
    """

    def __init__(self, responder: Callable[[bytes], bytes], path: str = "<memory>"):
        self.path = path
        self._responder = responder
        self._rx = bytearray()
        self.closed = False
        self.baudrate: int | None = None
        self.writes = 0
        self.late_writes = 0

    def _check(self) -> None:
        if self.closed:
            raise TransportError(self.path, "closed")

    def write(self, data: bytes) -> None:
        self._check()
        self.writes += 1
        reply = self._responder(bytes(data))
        if reply:
            self._rx += reply

    def read(self, size: int) -> bytes:
        self._check()
        rx = self._rx
        if len(rx) == size:  # the common case: exactly one reply waiting
            data = bytes(rx)
            rx.clear()
            return data
        data = bytes(rx[:size])
        del rx[:size]
        return data

    def read_available(self, max_size: int) -> bytes:
        return self.read(min(max_size, len(self._rx)))

    read_buffered = read_available  # nothing here ever waits

    def feed(self, data: bytes) -> None:
        """Inject unsolicited bytes (e.g. a streaming sensor)."""
        self._rx += data

    def discard_input(self) -> None:
        self._check()
        if self._rx:
            self._rx.clear()

    def set_baudrate(self, baudrate: int) -> None:
        self._check()
        self.baudrate = baudrate

    def close(self) -> None:
        self.closed = True
