"""Byte transports the drivers talk through: a serial port (pyserial) or anything alike.

The drivers never touch pyserial directly; they take a *transport factory*
``factory(path, baudrate, timeout_s) -> ByteTransport`` so that tests and benchmarks can hand
them an in-memory byte source (:class:`ScriptedTransport`) and measure the driver's own
software time without any device. Every I/O failure surfaces as :class:`TransportError`.
"""
from __future__ import annotations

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
    """What a driver needs from a port. All methods raise :class:`TransportError` on failure."""

    def write(self, data: bytes) -> None:
        """Send all bytes."""

    def read(self, size: int) -> bytes:
        """Wait until ``size`` bytes arrived or the timeout passed; return what arrived."""

    def read_available(self, max_size: int) -> bytes:
        """Return what is buffered (up to ``max_size``); if nothing, wait up to the timeout
        for the first byte."""

    def discard_input(self) -> None:
        """Drop everything received and not yet read."""

    def set_baudrate(self, baudrate: int) -> None: ...

    def close(self) -> None: ...


TransportFactory = Callable[[str, int, float], ByteTransport]
"""``factory(path, baudrate, timeout_s)``; raises :class:`PortUnavailableError`."""


class SerialTransport:
    """A pyserial port in raw mode with a fixed read timeout.

    The timeout is set once at open: changing a pyserial timeout reconfigures the port, which
    costs a system call per change, too much for a kHz loop.
    """

    def __init__(self, path: str, baudrate: int, timeout_s: float):
        import termios

        import serial  # deferred: importing a driver module opens nothing and needs no pyserial

        self.path = path
        # termios.error is not an OSError: a tcflush on a vanished pty raises it
        self._serial_exceptions = (serial.SerialException, OSError, termios.error, ValueError,
                                   TypeError, AttributeError)
        try:
            self._port = serial.Serial(path, baudrate=baudrate, timeout=timeout_s,
                                       write_timeout=max(0.05, 10 * timeout_s), exclusive=True)
        except (serial.SerialException, OSError, termios.error, ValueError) as exc:
            raise PortUnavailableError(path, f"cannot open: {exc}") from None
        try:
            self._port.set_low_latency_mode(True)  # FTDI latency timer 1 ms where supported
        except (AttributeError, OSError, termios.error, ValueError, NotImplementedError,
                serial.SerialException):
            pass  # ptys and some adapters do not support it

    def write(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except self._serial_exceptions as exc:
            raise TransportError(self.path, f"write failed: {exc}") from None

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
