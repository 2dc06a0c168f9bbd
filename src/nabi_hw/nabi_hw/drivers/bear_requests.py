"""The BEAR chain driver's requests outside the bus cycle: single-actuator reads and writes
with their replies, configuration with read-back, and the modes and safety writes (watchdog,
gains riding along with the cycle, enable, disable, e-stop). No ROS.

:class:`BearRequests` is a part of :class:`~nabi_hw.drivers.bear_bus.BearBus` (its base), kept
apart from the bus cycle; it uses what the bus holds: the port and its transport
(:meth:`_ensure_connected`, :meth:`_lost`), the register table, the actuator IDs, the reply
timeout and retries, the counters (:meth:`_count`) and the error bytes
(:meth:`_note_error_byte`), and it stages the gain writes the cycle sends
(``_pending_writes``, ``_pending_repeats``).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

from ..core.bear_bulk import WriteLayout
from ..core.bear_errors import (BearError, BearGarbageError, BearIdError, BearProtocolError,
                                BearTimeoutError)
from ..core.bear_packets import (BROADCAST_ID, BearFrame, PingReply, decode_ping_reply,
                                 decode_read_reply, encode_ping, encode_read, encode_save_config,
                                 encode_write)
from ..core.bear_registers import Mode, TorqueEnable
from ..core.bear_stream import BearStreamParser
from .bear_readings import RegisterReply
from .transport import ByteTransport, TransportError


class BearRequests:
    """Requests of a :class:`~nabi_hw.drivers.bear_bus.BearBus` outside the bus cycle (see the
    module docstring)."""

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
