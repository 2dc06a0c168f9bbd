"""What a BEAR chain's driver returns: the reading of one bus cycle, one actuator's register
reply, and the bus counters. Plain data, no I/O.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

from ..core.bear_packets import ErrorFlags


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
