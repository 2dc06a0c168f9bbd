"""The half both serial drivers share: one port, opened by path, dropped when it fails, and
reopened with exponential back-off.

:class:`ReconnectingTransport` is the base of :class:`~nabi_hw.drivers.bear_bus.BearBus` and
:class:`~nabi_hw.drivers.vn100.Vn100`. It holds the transport, counts disconnects, reconnects
and failed reopen attempts, keeps the last fault, and schedules the attempts: the first
``reconnect_min_s`` after the loss, then after each failed attempt twice the previous wait, at
most ``reconnect_max_s``; a successful one resets the wait. What an attempt is (BEAR: open the
port, re-program the watchdog; VN-100: reopen, probe one candidate baud rate per call, configure)
stays with each driver, which calls :meth:`_reconnect_due`, :meth:`_reconnected` and
:meth:`_reconnect_failed` around it.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Self

from .transport import ByteTransport, TransportFactory, open_serial


class ReconnectingTransport:
    """Owner of one port that reconnects (see the module docstring).

    Args:
        port: device path.
        transport_factory: ``factory(path, baudrate, timeout_s)``; default pyserial.
        reconnect_min_s, reconnect_max_s: back-off between reopen attempts.
        clock: monotonic seconds, for the back-off.

    Attributes:
        disconnects: times the port was lost (:meth:`_lost`).
        reconnects: successful reopen attempts.
        reconnect_failures: failed reopen attempts.
        last_fault: the latest loss or failed attempt (an exception), or None.

    Raises:
        ValueError: an empty port, or not ``0 < reconnect_min_s <= reconnect_max_s``.
    """

    def __init__(self, port: str, transport_factory: TransportFactory | None, *,
                 reconnect_min_s: float, reconnect_max_s: float, clock: Callable[[], float]):
        if not isinstance(port, str) or not port:
            raise ValueError(f"port must be a non-empty path, got {port!r}")
        if not 0 < reconnect_min_s <= reconnect_max_s:
            raise ValueError("need 0 < reconnect_min_s <= reconnect_max_s")
        self.port = port
        self._factory: TransportFactory = transport_factory or open_serial
        self._reconnect_clock = clock
        self._reconnect_min_s = reconnect_min_s
        self._reconnect_max_s = reconnect_max_s
        self._backoff_s = reconnect_min_s
        self._next_reconnect_s = 0.0
        self._transport: ByteTransport | None = None
        self._ever_opened = False
        self._late_writes_before = 0  # of the transports closed since
        self.disconnects = 0
        self.reconnects = 0
        self.reconnect_failures = 0
        self.last_fault: Exception | None = None

    def open(self) -> None:
        """Open the port and set the device up (each driver's own)."""
        raise NotImplementedError

    def close(self) -> None:
        self._drop_transport()

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def late_writes(self) -> int:
        """Writes the port could not take at once (its output buffer full) and that went out
        after waiting for room, over every transport this driver opened."""
        return self._late_writes_before + getattr(self._transport, "late_writes", 0)

    def _drop_transport(self) -> None:
        """Close the transport, if open, keeping its count of late writes."""
        tr, self._transport = self._transport, None
        if tr is not None:
            self._late_writes_before += getattr(tr, "late_writes", 0)
            tr.close()

    def _lost(self, exc: Exception) -> None:
        """The port failed: close it, count it, and allow the first reopen attempt
        ``reconnect_min_s`` from now."""
        self._drop_transport()
        self.disconnects += 1
        self._backoff_s = self._reconnect_min_s
        self._next_reconnect_s = self._reconnect_clock() + self._reconnect_min_s
        self.last_fault = exc

    def _reconnect_due(self, now: float) -> bool:
        """Whether the back-off allows a reopen attempt at ``now`` (``clock()`` seconds)."""
        return now >= self._next_reconnect_s

    def _reconnected(self) -> None:
        """A reopen attempt succeeded: count it; the next loss starts the back-off anew."""
        self.reconnects += 1
        self._backoff_s = self._reconnect_min_s

    def _reconnect_failed(self, now: float, exc: Exception) -> None:
        """A reopen attempt started at ``now`` failed: count it and double the wait."""
        self.reconnect_failures += 1
        self._backoff_s = min(2 * self._backoff_s, self._reconnect_max_s)
        self._next_reconnect_s = now + self._backoff_s
        self.last_fault = exc
